"""The ``grasp-testbed`` command line.

Errors a user can cause (a bad scenario, a missing file, unstable physics, a folder in the
way) print one line ``grasp-testbed: error: ...`` and exit with status 2; nothing is traced.
``score --baseline`` exits with status 1 when a metric got worse (a regression, not an
error), so CI can tell "worse" from "broken"; an interrupted run exits with 130.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
import zipfile
from pathlib import Path

SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def _setup_gl():
    # MuJoCo and PyOpenGL must agree on the platform, and both read it at import time.
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


class Progress:
    """A one-line progress bar on stderr (plain lines when stderr is not a terminal)."""

    def __init__(self, label: str, stream=sys.stderr):
        self.label, self.stream, self.t0 = label, stream, time.perf_counter()
        self.tty = stream.isatty()
        self.last = -1.0

    def __call__(self, done: int, total: int):
        now = time.perf_counter()
        if not self.tty and done < total and now - self.last < 5:
            return
        self.last = now
        el = now - self.t0
        rate = done / el if el > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else 0.0
        bar = "#" * int(30 * done / total)
        line = f"{self.label} [{bar:<30}] {done}/{total} frames  {rate:.1f} fps  eta {eta:.0f} s"
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        if self.tty and done == total:
            self.stream.write("\n")
        self.stream.flush()


def cmd_generate(a):
    from . import scenario
    from .simulate import generate

    scn = scenario.load(a.scenario, overrides=a.set, seed=a.seed)
    out = generate(scn, a.output, progress=None if a.quiet else Progress(scn.name), log=lambda s: print(s, file=sys.stderr))
    print(out)


def cmd_validate(a):
    """A dry run: resolve a scenario (with its overrides) and build its MuJoCo scene, or check
    every sequence of a set file; print the resolved scenario (or the set's sequences)."""
    from . import scenario
    from .studyset import expand

    raw = scenario.read_yaml(a.file)
    if isinstance(raw, dict) and raw.get("kind") == "set":
        if a.set or a.seed is not None:
            raise _Fail(f"{a.file}: --set and --seed apply to scenarios; a set file's cases say what they change")
        header, jobs = expand(a.file, trials=a.trials)
        for job in jobs:
            scenario.load(job["base"], overrides=job["overrides"])
        print(f"{a.file}: a set of {len(jobs)} sequences, all valid")
        if not a.quiet:
            for job in jobs:
                print(f"  {job['name']}")
        return
    from .scene import build_scene

    import mujoco

    from .groundtruth import deepest_penetration
    from .simulate import WARN_PENETRATION_M, Simulation

    if a.trials is not None:
        raise _Fail(f"{a.file}: --trials applies to set files; this is a scenario")
    scn = scenario.load(a.file, overrides=a.set, seed=a.seed)
    scene = build_scene(scn)
    sim = Simulation(scene)
    mujoco.mj_forward(scene.model, sim.data)
    depth, part_a, part_b = deepest_penetration(scene, sim.data)
    if depth > WARN_PENETRATION_M:
        print(f"warning: {a.file}: the scene starts with {part_a} {1000 * depth:.1f} mm inside {part_b}", file=sys.stderr)
    if not a.quiet:
        print(scn.to_yaml(), end="")
    print(f"{a.file}: valid; {scn.frame_count} frames at {scn['camera_fps']:g} fps, {scn.steps_per_frame} physics "
          f"steps per frame, {scene.model.ngeom} geoms, {len(scene.part_names)} parts", file=sys.stderr)


def _params(items) -> dict:
    """``--param key=value`` (values as YAML) -> {key: value}."""
    from models.specfile import load_yaml

    out = {}
    for item in items or []:
        if "=" not in item:
            raise _Fail(f"--param: {item!r}: a tracker parameter is KEY=VALUE")
        key, text = item.split("=", 1)
        out[key.strip()] = load_yaml(text)
    return out


def cmd_study(a):
    from threadpoolctl import threadpool_limits

    from .harness.study import run_study

    with threadpool_limits(limits=track_threads()):
        out = run_study(a.tracker, a.set_file, a.output, trials=a.trials, only=a.only, jobs=a.jobs,
                        params=_params(a.param), init=a.init, train=a.train, breakdown=a.breakdown,
                        log=lambda s: print(s, file=sys.stderr), executor=a.executor, scheduler=a.scheduler,
                        threads=track_threads(), sequences=a.sequences, odometry=not a.no_odometry)
    print(out)
    return _report_failed(json.loads((out / "study.json").read_text()).get("failed", []), "sequences of the study")


def _report_failed(failed: list, what: str) -> int:
    """EXIT_ERROR with one line naming the tasks that failed (a worker that kept dying, a tracker
    that raised, results that could not be scored); the rest of the run is written."""
    if not failed:
        return EXIT_OK
    names = ", ".join(f["name"] for f in failed[:5]) + (" ..." if len(failed) > 5 else "")
    print(f"grasp-testbed: error: {len(failed)} {what} failed ({names}): {failed[0]['error']}; "
          "the others are done (the same command runs only the failed ones again)", file=sys.stderr)
    return EXIT_ERROR


def cmd_generate_set(a):
    from .studyset import generate_set

    from .studyset import failed_tasks

    out = generate_set(a.set_file, a.output, jobs=a.jobs, trials=a.trials, log=lambda s: print(s, file=sys.stderr),
                       executor=a.executor, scheduler=a.scheduler)
    print(out)
    return _report_failed(failed_tasks(out), "sequences")


def cmd_check_grasps(a):
    from .studyset import check_grasps

    failed: list = []
    table = check_grasps(a.set_file, a.output, jobs=a.jobs, trials=a.trials, log=lambda s: print(s, file=sys.stderr),
                         executor=a.executor, scheduler=a.scheduler, failed=failed, joints_dir=a.joints,
                         sensors_dir=a.sensors)
    total = sum(t["trials"] for t in table.values())
    ok = sum(t["succeeded"] for t in table.values())
    for case, t in table.items():
        print(f"{case}: {t['succeeded']}/{t['trials']} succeeded ({100 * t['rate']:.0f} %), "
              f"deepest penetration {1000 * t['max_penetration_m']:.1f} mm")
    print(f"all: {ok}/{total} succeeded ({100 * ok / max(total, 1):.1f} %)")
    return _report_failed(failed, "trials")


def cmd_analyze_grasps(a):
    from .harness.analysis import analyze

    print(analyze(a.set_dir, a.output, log=lambda s: print(s, file=sys.stderr)))


def _info_set(path):
    from .studyset import read_set

    doc = read_set(path)
    h, seqs = doc["set"], doc["sequences"]
    print(f"set        {path}")
    print(f"name       {h.get('name')} (from {h.get('source')}): {h.get('description', '')}")
    print(f"sequences  {len(seqs)}, {sum(r.get('frames', 0) for r in seqs)} frames in all")
    cases = {}
    for r in seqs:
        cases[r.get("case")] = cases.get(r.get("case"), 0) + 1
    print("cases      " + ", ".join(f"{c} ({n})" for c, n in cases.items()))
    axes = {}
    for r in seqs:
        for k, v in r.get("values", {}).items():
            axes.setdefault(k, [])
            if v not in axes[k]:
                axes[k].append(v)
    for k, vs in axes.items():
        print(f"grid       {k}: {', '.join(map(str, vs))}")
    for case, t in doc.get("success", {}).items():
        print(f"grasps     {case}: {t['succeeded']}/{t['trials']} succeeded")


def cmd_info(a):
    from .dataset import Sequence

    if _is_set_folder(a.sequence):
        return _info_set(a.sequence)
    seq = Sequence(a.sequence)
    m = seq.meta
    gt = seq.groundtruth
    print(f"sequence   {seq.path}")
    print(f"scenario   {m['scenario']['name']} (from {m['scenario_source']}), seed {m['seed']}")
    print(f"frames     {len(seq)} at {m['camera_fps']:g} fps, cameras {', '.join(seq.camera_names)}, "
          f"{seq.rig.left.width}x{seq.rig.left.height}, baseline {seq.rig.baseline_m * 1000:.1f} mm")
    print(f"images     {', '.join(m['images'])}; renderer {m['render_backend']} ({m['render_quality']}), GL {m['gl_backend']}")
    print(f"objects    {', '.join(gt['object_names']) or '-'}")
    subj = m["scenario"].get("subject", {})
    extras = m.get("scene_extras", {})
    if subj.get("type") == "hand":
        line = f"hand       participant {subj.get('participant')}"
        g = extras.get("grasp")
        if g:
            line += (f"; {g.get('grasp')} grasp of {g.get('object')}: "
                     + ("success" if g.get("success") else "failed (" + "; ".join(g.get("failure", [])) + ")"))
        print(line)
    elif subj.get("type") == "humanoid":
        print(f"person     {extras.get('humanoid', {}).get('person', subj.get('person'))}"
              + (f" (external model {subj['model']})" if subj.get("model") else ""))
    print(f"keypoints  {len(gt['keypoint_names'])}, parts {len(gt['part_names'])}, contacts {len(gt['contact_frame'])}")
    pen = m.get("penetration")
    if pen and max(pen["initial_m"], pen["max_m"]) > 0.001:
        print(f"penetration at start {1000 * pen['initial_m']:.1f} mm ({' / '.join(pen['initial_parts'])}); deepest "
              f"{1000 * pen['max_m']:.1f} mm at frame {pen['max_frame']} ({' / '.join(pen['max_parts'])})")
    print("versions   " + ", ".join(f"{k} {v}" for k, v in m["versions"].items() if k != "platform"))
    seq.close()


def _is_set_folder(path) -> bool:
    p = Path(path)
    return p.is_dir() and not (p / "manifest.json").exists() and (p / "set.json").is_file()


def cmd_verify(a):
    from .dataset import verify
    from .studyset import verify_set

    if _is_set_folder(a.sequence):
        problems = verify_set(a.sequence)
        if problems:
            for p in problems[:20]:
                print(p, file=sys.stderr)
            raise _Fail(f"{a.sequence}: {len(problems)} problem(s) in the set's sequences")
        from .studyset import read_set

        print(f"{a.sequence}: OK, {len(read_set(a.sequence)['sequences'])} sequences complete and intact")
        return
    problems = verify(Path(a.sequence))
    if problems:
        for p in problems[:20]:
            print(p, file=sys.stderr)
        raise _Fail(f"{a.sequence}: {len(problems)} problem(s); the sequence is not complete and intact")
    print(f"{a.sequence}: OK")


def cmd_scenarios(a):
    from .scenario import describe

    root = Path(a.dir) if a.dir else SCENARIOS_DIR
    for p in sorted(root.rglob("*.yaml")):
        print(f"{str(p.relative_to(root)):40s} {describe(p)}")


def cmd_preview(a):
    from .preview import write_preview

    print(write_preview(a.sequence, a.output, a.frame))


def cmd_validate_projection(a):
    from .harness.projection import check_sequence

    print(check_sequence(a.sequence, a.output, worst=a.worst, every=a.every, progress=Progress("validate-projection"),
                         log=lambda s: print(s, file=sys.stderr)))


def cmd_probe(a):
    from .harness.probe import probe_sequence

    params = _params(a.param)
    out = a.output or f"{str(a.sequence).rstrip('/')}_probe"
    doc = probe_sequence(a.sequence, a.frame or [0], out, params=params, steps=a.steps,
                         log=lambda s: print(s, file=sys.stderr))
    for f in doc["frames"]:
        print(f"frame {f['frame']}: {f['within_tolerance']} of 26 DOF peak within tolerance")
    print(Path(out) / "probe.json")


def _int_list(text: str, what: str, example: str, lo: int) -> list[int]:
    """Comma-separated whole numbers >= ``lo``, sorted, duplicates dropped."""
    try:
        out = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what} like {example}, got {text!r}") from None
    if not out:
        raise argparse.ArgumentTypeError(f"no {what} given")
    if out[0] < lo:
        raise argparse.ArgumentTypeError(f"expected {what} >= {lo} like {example}, got {text!r}")
    return out


def _participant_list(text: str) -> list[int]:
    return _int_list(text, "participant numbers", "2,3,4,5", 1)


def cmd_synergies(a):
    from .harness import synergies

    if a.action == "learn":
        print(synergies.learn(a.joints, a.output, participants=set(a.participants) if a.participants else None,
                              kind=a.kind, clusters=a.clusters))
        return 0
    if not a.participants or not a.test:
        raise _Fail("synergies evaluate: give --participants (training) and --test (held out)")
    doc = synergies.evaluate(a.joints, a.output, train=a.participants, test=a.test, max_components=a.components,
                             clusters=a.clusters)
    for k, e, el in zip(doc["components"], doc["pca_error_deg"], doc["local_pca_error_deg"]):
        print(f"{k:2d} components: PCA {e:5.2f} deg, local PCA {el:5.2f} deg")
    print(Path(a.output) / "synergies.json")
    return 0


def _offsets(text: str) -> list[int]:
    return _int_list(text, "frame offsets", "0,10,20", 0)


def cmd_crbm(a):
    from .harness import crbm

    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    want = 1 if a.action == "train" else 2
    if len(a.paths) != want:
        raise _Fail("crbm train: give one folder, SET (crbm train SET -o MODEL)" if want == 1 else
                    f"crbm {a.action}: give MODEL and SET (crbm {a.action} MODEL SET -o DIR)")
    if a.action == "train":
        doc = crbm.train(a.paths[0], a.output, participants=set(a.participants) if a.participants else None,
                         hidden=a.hidden, order=a.order, epochs=a.epochs, rate=a.rate, k=a.cd, batch=a.batch,
                         momentum=a.momentum, weight_decay=a.weight_decay, seed=a.seed, log=log)
        print(f"{doc['model']}: {doc['actions']} actions of participants {doc['participants']}, "
              f"{doc['epochs']} epochs, {doc['epoch_s']:.3f} s per epoch")
        return 0
    model, data = a.paths
    if a.action == "generate":
        doc = crbm.generate(model, data, a.output, participants=set(a.participants) if a.participants else None,
                            offsets=a.offsets, gibbs=a.gibbs, seed=a.seed, log=log)
        print(f"{doc['frames_per_s']:.0f} frames/s generated")
    else:
        doc = crbm.classify(model, data, a.output, test=a.test, targets=a.target or crbm.TARGETS, seed=a.seed, log=log)
    print(Path(a.output) / f"{a.action}.json")
    return 0


def cmd_shapes(a):
    from .harness import shapes

    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if a.action == "build-set":
        if a.set is not None:
            raise _Fail("shapes build-set: takes no SET (shapes build-set -o DIR)")
        print(shapes.build_set(a.output, kinds=a.kind or ("hand", "body"), jobs=a.jobs, log=log))
        return 0
    if a.set is None:
        raise _Fail("shapes evaluate: give the set folder (shapes evaluate DIR -o OUT)")
    doc = shapes.evaluate(a.set, a.output, jobs=a.jobs, methods=a.method, sweeps=not a.no_sweeps, log=log)
    for kind, k in doc["kinds"].items():
        print(f"{kind}: " + ", ".join(f"{m} {100 * r['bullseye']:.1f} %" for m, r in k["retrieval"].items())
              + f"; open prototypes {100 * k['open']['accuracy_all_prototypes']:.1f} %, joints "
              f"{k['open']['joint_error_px']['median']:.1f} px (median)")
    print(Path(a.output) / "shapes_eval.json")
    return 0


#: BLAS/OpenMP threads a tracker runs with (``GRASP_TESTBED_THREADS`` overrides). Measured on
#: the 2-core machines: the trackers' small matrix products run 2-3x slower when BLAS spreads
#: them over threads, and the benchmarks are taken on one.
DEFAULT_TRACK_THREADS = 1


def track_threads() -> int:
    """The thread policy of ``track``: ``GRASP_TESTBED_THREADS`` or :data:`DEFAULT_TRACK_THREADS`."""
    raw = os.environ.get("GRASP_TESTBED_THREADS", str(DEFAULT_TRACK_THREADS))
    if not (raw.isascii() and raw.isdigit()) or int(raw) < 1:
        raise _Fail(f"GRASP_TESTBED_THREADS: expected a whole number >= 1, got {raw!r}")
    return int(raw)


def cmd_track(a):
    from threadpoolctl import threadpool_limits

    from .harness.tracking import track

    with threadpool_limits(limits=track_threads()):
        _track(a, track)


def _track(a, track):
    if a.tracker_cmd is not None and a.sequence is None:  # track --tracker-cmd CMD SEQUENCE: one positional
        a.tracker, a.sequence = None, a.tracker
    if a.sequence is None:
        raise _Fail("track: give TRACKER SEQUENCE, or --tracker-cmd CMD SEQUENCE")
    print(track(a.tracker, a.sequence, a.output, init=a.init, params=_params(a.param), odometry=not a.no_odometry,
                progress=Progress(f"track {a.tracker or 'cmd'}"), train=a.train, viz_dir=a.viz,
                tracker_cmd=a.tracker_cmd))


def cmd_score(a):
    from .harness.metrics import compare, parse_tolerances
    from .harness.scoring import score

    tol = None
    if a.tolerances:  # checked before any work is done
        try:
            tol = parse_tolerances(json.loads(a.tolerances))
        except json.JSONDecodeError as e:
            raise _Fail(f"--tolerances: not valid JSON ({e.msg} at character {e.pos})") from None
    base = None
    if a.baseline:
        try:
            base = json.loads(Path(a.baseline).read_text())
        except json.JSONDecodeError as e:
            raise _Fail(f"{a.baseline}: not valid JSON ({e.msg} at line {e.lineno})") from None
        base = base.get("summary", base) if isinstance(base, dict) else None
        if not isinstance(base, dict):
            raise _Fail(f"{a.baseline}: not a scores.json (no summary)")
    if a.iou is not None and not 0 < a.iou <= 1:
        raise _Fail(f"--iou: expected an IoU in (0, 1], got {a.iou}")
    if a.results.endswith(".txt"):  # MOTChallenge boxes of any program
        from .harness.scoring import score_boxes

        if a.sequence is None:
            raise _Fail(f"{a.results}: a MOTChallenge file names no sequence: give --sequence SEQUENCE")
        s = score_boxes(a.results, a.sequence, a.output, camera=a.camera, tracker=a.tracker, iou_match=a.iou)
    else:
        for opt in ("sequence", "camera", "tracker"):
            if getattr(a, opt) is not None:
                raise _Fail(f"--{opt} applies to MOTChallenge text results (a .txt file); {a.results} names its own")
        s = score(a.results, a.output, iou_match=a.iou)
    for k, v in s.items():
        if k not in ("sequence", "scenario_sha256"):
            print(f"{k:28s} {v}")
    if base is not None:
        from .harness.report import write_score_report

        worse = compare(s, base, tol)
        out = Path(a.output) if a.output else Path(a.results).with_suffix("")
        write_score_report(a.results, out, regressions=worse, baseline=a.baseline)
        for w in worse:
            print(f"regression: {w}", file=sys.stderr)
        if worse:
            print(f"grasp-testbed: regression: {a.results}: {len(worse)} metric(s) worse than the baseline "
                  f"{a.baseline}", file=sys.stderr)
            return EXIT_REGRESSION
        print(f"no regression against {a.baseline}")


class _Fail(Exception):
    pass


def _serve(a, **app_kw):
    """inspect and view: bind first (a taken port is a one-line error), then serve until Ctrl-C."""
    from .harness.inspector.app import App, Server, bind

    if a.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"grasp-testbed: warning: listening on {a.host}: anyone who can reach this machine can use the app",
              file=sys.stderr)
    sock = bind(a.host, a.port)
    try:
        app = App(out_dir=a.output, quality=a.quality, **app_kw)
    except BaseException:
        sock.close()
        raise
    server = Server(app, sock)
    page = "view" if app.sequence is not None else ""
    print(f"grasp-testbed: serving {server.url}{page} (Ctrl-C stops; saved postures and views go to {app.out_dir})",
          flush=True)
    server.serve()


def cmd_inspect(a):
    from .harness.inspector.live import StateError, default_state

    if a.scenario is not None:
        try:
            default_state(a.scenario)  # a scenario the page cannot start from fails here, not in the browser
        except StateError as e:
            raise _Fail(str(e)) from None
    _serve(a, scenario=a.scenario)


def cmd_view(a):
    _serve(a, sequence=a.sequence, results=a.results)


def cmd_export_rerun(a):
    from .harness.inspector.rerun_export import export

    path = export(a.sequence, a.output, results=a.results, every=a.every,
                  progress=None if a.quiet else Progress("export-rerun"))
    print(path)


#: Exit statuses (documented in the README): 0 done; 1 a regression found by ``score
#: --baseline`` (the inputs were fine, the tracker got worse); 2 bad input or a failure
#: (one line on stderr); 130 interrupted.
EXIT_OK, EXIT_REGRESSION, EXIT_ERROR, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Parser(argparse.ArgumentParser):
    """argparse with the command line's one-line errors: ``grasp-testbed: error: ...`` and status
    2 (``--help`` still prints the usage)."""

    def error(self, message):
        self.exit(EXIT_ERROR, f"grasp-testbed: error: {self.prog}: {message} (see {self.prog} --help)\n")


def _count(lo: int):
    """argparse type: a whole number >= ``lo``."""
    def parse(text):
        if not (text.isascii() and text.lstrip("-").isdigit()) or int(text) < lo:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {lo}, got {text!r}")
        return int(text)
    return parse


def _executor_options(p):
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="where the tasks run: a local process pool of -j workers (default), or Dask")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --executor dask: join this cluster "
                   "(tcp://host:8786); without it a LocalCluster of -j workers is started")


def mujoco_fatal():
    import mujoco

    return mujoco.FatalError


def main(argv=None):
    _setup_gl()
    p = _Parser(prog="grasp-testbed", description="Synthetic stereo sequences with exact ground truth.")
    sub = p.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="generate (or resume) a sequence from a scenario file")
    g.add_argument("scenario", help="scenario YAML file (docs/SCENARIO_FIELDS.md lists its fields)")
    g.add_argument("-o", "--output", required=True, help="sequence folder to create")
    g.add_argument("--seed", type=int, help="replace the scenario's seed")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(fn=cmd_generate)
    va = sub.add_parser("validate", help="dry run: resolve a scenario and build its scene (or check a set file), "
                        "print the resolved scenario; nothing is written")
    va.add_argument("file", metavar="SCENARIO_OR_SET")
    va.add_argument("--seed", type=int, help="replace the scenario's seed")
    va.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    va.add_argument("--trials", type=_count(1), help="set files: replace the set's trial axis by range(TRIALS)")
    va.add_argument("-q", "--quiet", action="store_true", help="print only the verdict")
    va.set_defaults(fn=cmd_validate)
    for name, fn, help_, out_help, out_required in (
            ("generate-set", cmd_generate_set, "generate every sequence of a set file (a study or a sweep)",
             "folder for the set's sequences", True),
            ("check-grasps", cmd_check_grasps, "grasp success of every trial of a set, by physics alone (no images)",
             "CSV with one row per trial; an existing one is resumed", False)):
        gs = sub.add_parser(name, help=help_)
        gs.add_argument("set_file", help="set file (YAML with kind: set)")
        gs.add_argument("-o", "--output", required=out_required, help=out_help)
        gs.add_argument("-j", "--jobs", type=_count(1), default=1, help="worker processes (default 1; at most 64)")
        gs.add_argument("--trials", type=_count(1), help="replace the set's trial axis by range(TRIALS)")
        _executor_options(gs)
        if name == "check-grasps":
            gs.add_argument("--joints", metavar="DIR", help="keep every trial's joint angles there (NAME.npz), "
                            "e.g. to learn finger synergies from (grasp-testbed synergies)")
            gs.add_argument("--sensors", metavar="DIR", help="keep every trial's tracker-sensor stream there "
                            "(NAME.npz, 240 Hz), e.g. to learn a motion model from")
        gs.set_defaults(fn=fn)
    st = sub.add_parser("study", help="a tracker over a failure family: generate a set, track and score every "
                        "sequence, aggregate each metric against each swept variable (study.csv, aggregate.csv, PNG)")
    st.add_argument("tracker", help="registered tracker name (ukf-rigid-hand, ukf-hand, pf-hand, skin-blobs, mass-spring-body) or package.module:Class")
    st.add_argument("set_file", help="set file (YAML with kind: set)")
    st.add_argument("-o", "--output", required=True, help="study folder (sequences/, results/, scores/, CSV, PNG)")
    st.add_argument("-j", "--jobs", type=_count(1), default=1, help="worker processes for generation and tracking "
                    "(default 1: tracking in this process)")
    st.add_argument("--sequences", help="the set's sequence folder (default OUTPUT/sequences): studies of several "
                    "trackers over one set share it, generated once")
    st.add_argument("--trials", type=_count(1), help="replace the set's trial axis by range(TRIALS)")
    st.add_argument("--only", action="append", default=[], metavar="KEY=VALUE", help="only the sequences with this grid value")
    st.add_argument("--param", action="append", default=[], metavar="KEY=VALUE", help="a tracker parameter")
    st.add_argument("--init", default="first-frame-truth", choices=("first-frame-truth", "none"))
    st.add_argument("--train", help="the training sequence (or folder of sequences) of a skin-colour model: blob "
                    "trackers always, hand trackers with --init none")
    st.add_argument("--no-odometry", action="store_true", help="do not give the tracker the rig's pose per frame "
                    "(as track --no-odometry)")
    st.add_argument("--breakdown", metavar="METRIC>T", help="report where METRIC's mean first crosses T "
                    "(e.g. 'keypoint_error_mean_mm>20' or 'mota<0.8')")
    _executor_options(st)
    st.set_defaults(fn=cmd_study)
    an = sub.add_parser("analyze-grasps", help="grand-averaged sensor trajectories, via-points and variability of a grasp set")
    an.add_argument("set_dir", help="folder written by generate-set")
    an.add_argument("-o", "--output", help="folder for CSV and PNG (default: SET_DIR/analysis)")
    an.set_defaults(fn=cmd_analyze_grasps)
    i = sub.add_parser("info", help="describe a sequence or a set folder")
    i.add_argument("sequence", help="sequence folder, or a set folder of generate-set")
    i.set_defaults(fn=cmd_info)
    v = sub.add_parser("verify", help="re-hash a sequence (or every sequence of a set folder) against its manifest")
    v.add_argument("sequence", help="sequence folder, or a set folder of generate-set")
    v.set_defaults(fn=cmd_verify)
    s = sub.add_parser("scenarios", help="list scenario files with their descriptions")
    s.add_argument("--dir", help="folder to list (default: the package's scenarios/)")
    s.set_defaults(fn=cmd_scenarios)
    pv = sub.add_parser("preview", help="draw a frame with its ground truth")
    pv.add_argument("sequence", help="sequence folder")
    pv.add_argument("-o", "--output", help="PNG to write (default: SEQUENCE_preview.png)")
    pv.add_argument("--frame", type=int, help="frame index (default: the last)")
    pv.set_defaults(fn=cmd_preview)
    vp = sub.add_parser("validate-projection", help="project the tracker's quadric hand at the true pose of every frame "
                        "of a hand sequence and compare with the rendered outlines and visibility")
    vp.add_argument("sequence", help="sequence folder of a hand scene")
    vp.add_argument("-o", "--output", help="folder for report.json and overlays (default: SEQUENCE_projection)")
    vp.add_argument("--worst", type=_count(0), default=3, help="overlays of this many worst views (default 3)")
    vp.add_argument("--every", type=_count(1), default=1, help="check every K-th frame (default 1)")
    vp.set_defaults(fn=cmd_validate_projection)
    pr = sub.add_parser("probe", help="the hand particle filter's likelihood along each DOF through the true pose of "
                        "chosen frames (where does it peak, how flat is it): why a hand tracker fails")
    pr.add_argument("sequence", help="sequence folder of a hand scene")
    pr.add_argument("--frame", type=_count(0), action="append", help="frame index (repeatable; default 0)")
    pr.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="a likelihood parameter of pf-hand (tau_px2, sigma_px, w_edge, w_silhouette, stride, factor) "
                    "or the model's forearm_m")
    pr.add_argument("--steps", type=_count(3), default=41, help="samples across each DOF's span (default 41)")
    pr.add_argument("-o", "--output", help="folder for probe.json and the plots (default: SEQUENCE_probe)")
    pr.set_defaults(fn=cmd_probe)
    sy = sub.add_parser("synergies", help="finger synergies from check-grasps --joints files: learn a model for "
                        "pf-hand, or its reconstruction error against the number of components")
    sy.add_argument("action", choices=("learn", "evaluate"))
    sy.add_argument("joints", help="folder of NAME.npz joint-angle files (check-grasps --joints)")
    sy.add_argument("-o", "--output", required=True, help="learn: the model .npz; evaluate: a folder for "
                    "synergies.json and synergies.png")
    sy.add_argument("--participants", type=_participant_list, help="the training participants (e.g. 2,3,4,5; "
                    "learn: default all)")
    sy.add_argument("--test", type=_participant_list, help="evaluate: the held-out participants (e.g. 1)")
    sy.add_argument("--kind", choices=("pca", "local-pca"), default="pca", help="learn: the model (default pca)")
    sy.add_argument("--clusters", type=_count(1), default=4, help="local PCA's clusters (default 4)")
    sy.add_argument("--components", type=_count(1), default=10, help="evaluate: up to this many (default 10)")
    sy.set_defaults(fn=cmd_synergies)
    cr = sub.add_parser("crbm", help="conditional RBMs on grasp trajectories (report 3.2): train on some participants' "
                        "sensor streams, generate actions from real starts, classify grasp type and object")
    cr.add_argument("action", choices=("train", "generate", "classify"))
    cr.add_argument("paths", nargs="+", metavar="MODEL SET", help="train: SET; generate, classify: MODEL SET. "
                    "SET: a folder of check-grasps --sensors files, or a grasp set folder")
    cr.add_argument("-o", "--output", required=True, help="train: the model .npz; generate, classify: a folder for "
                    "the JSON and the plots")
    cr.add_argument("--participants", type=_participant_list, help="train: the training participants (default all); "
                    "generate: the actions to start from (default all)")
    cr.add_argument("--test", type=_participant_list, help="classify: the held-out participants (default: all that "
                    "did not train the model)")
    cr.add_argument("--target", choices=("grasp_type", "object"), action="append",
                    help="classify: what to classify (repeatable; default both)")
    cr.add_argument("--hidden", type=_count(1), default=150, help="train: hidden units (default 150)")
    cr.add_argument("--order", type=_count(1), default=3, help="train: past frames (default 3)")
    cr.add_argument("--epochs", type=_count(1), default=200, help="train: epochs (default 200)")
    cr.add_argument("--rate", type=float, default=1e-3, help="train: learning rate (default 1e-3)")
    cr.add_argument("--cd", type=_count(1), default=1, help="train: CD-k steps (default 1)")
    cr.add_argument("--batch", type=_count(1), default=100, help="train: frames per mini-batch (default 100)")
    cr.add_argument("--momentum", type=float, default=0.9, help="train: momentum (default 0.9)")
    cr.add_argument("--weight-decay", type=float, default=2e-4, help="train: weight decay (default 2e-4)")
    cr.add_argument("--offsets", type=_offsets, default=[0, 10, 20, 30, 40, 50, 60],
                    help="generate: start frames (default 0,10,...,60)")
    cr.add_argument("--gibbs", type=_count(1), default=30, help="generate: Gibbs iterations per frame (default 30)")
    cr.add_argument("--seed", type=_count(0), default=0, help="random seed (default 0)")
    cr.set_defaults(fn=cmd_crbm)
    sh = sub.add_parser("shapes", help="contour matching (report 2.2): render hand and body posture silhouettes, "
                        "then score retrieval (bull's-eye), open-contour matching and joint transfer against baselines")
    sh.add_argument("action", choices=("build-set", "evaluate"))
    sh.add_argument("set", nargs="?", metavar="DIR", help="evaluate: the folder build-set wrote")
    sh.add_argument("-o", "--output", required=True, help="build-set: the set folder; evaluate: the results folder")
    sh.add_argument("--kind", choices=("hand", "body"), action="append", help="build-set: which sets (default both)")
    sh.add_argument("--method", choices=("elastic", "elastic_uniform", "elastic_local", "idsc", "hu", "shape_context"), action="append",
                    help="evaluate: the methods (default all)")
    sh.add_argument("--no-sweeps", action="store_true", help="evaluate: skip the noise, occlusion and scale sweeps")
    sh.add_argument("-j", "--jobs", type=_count(1), default=2, help="processes (default 2)")
    sh.set_defaults(fn=cmd_shapes)
    tr = sub.add_parser("track", help="run a tracker over a sequence (it sees frames, calibration and the declared init)")
    tr.add_argument("tracker", help="registered tracker name (ukf-rigid-hand, ukf-hand, pf-hand, skin-blobs, mass-spring-body), or a user's tracker "
                    "by import path, package.module:Class")
    tr.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="a tracker parameter (the value as YAML: --param q_rotation=20)")
    tr.add_argument("sequence", nargs="?", help="sequence folder to track")
    tr.add_argument("--tracker-cmd", metavar="CMD", help="run a program in its own process instead, speaking the frame "
                    "protocol of FORMAT.md on its stdin and stdout (then give only SEQUENCE)")
    tr.add_argument("-o", "--output", required=True, help="results JSON to write")
    tr.add_argument("--init", default="first-frame-truth", choices=("first-frame-truth", "none"),
                    help="what the tracker is given at the first frame (default: the true first pose)")
    tr.add_argument("--no-odometry", action="store_true",
                    help="do not give the tracker the rig's pose per frame (a panning head's own odometry); "
                    "it then has only the calibration of frame 0")
    tr.add_argument("--train", help="the training sequence (or folder of sequences) a skin-colour model is learned "
                    "from: blob trackers always, hand trackers with --init none (never the tracked sequence)")
    tr.add_argument("--viz", help="blob trackers: draw every 10th frame's state (input, foreground, probabilities, "
                    "hypotheses) into this folder")
    tr.set_defaults(fn=cmd_track)
    for name, help_ in (("inspect", "the hand model's slider page (report 3.1.1.6): all 26 DOF, the camera and the "
                          "quadrics, the model's outline over the MuJoCo render with the contour distance and IoU live"),
                        ("view", "browse a sequence in the browser: both cameras, the truth, a tracker's estimate and "
                         "its error per frame")):
        w = sub.add_parser(name, help=help_)
        if name == "inspect":
            w.add_argument("--scenario", help="a hand scenario to start from (default scenarios/inspect/hand.yaml)")
        else:
            w.add_argument("sequence", help="sequence folder")
            w.add_argument("--results", help="a tracker's results JSON of this sequence (grasp-testbed track)")
        w.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
        w.add_argument("--port", type=_count(0), default=8765, help="port (default 8765; 0 picks a free one)")
        w.add_argument("-o", "--output", default="inspect_output", help="folder for saved postures and PNG views "
                       "(default ./inspect_output)")
        w.add_argument("--quality", choices=("draft", "fast", "high"), default="draft",
                       help="render quality of the inspector (default draft: no supersampling, the fastest redraw)")
        w.set_defaults(fn=cmd_inspect if name == "inspect" else cmd_view)
    er = sub.add_parser("export-rerun", help="a sequence (images, depth, cameras, keypoints, an estimate) as a Rerun "
                        "recording (.rrd) for the Rerun viewer")
    er.add_argument("sequence", help="sequence folder")
    er.add_argument("-o", "--output", required=True, help=".rrd file to write")
    er.add_argument("--results", help="a tracker's results JSON of this sequence: its estimate goes in too")
    er.add_argument("--every", type=_count(1), default=1, help="every K-th frame (default 1)")
    er.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    er.set_defaults(fn=cmd_export_rerun)
    sc = sub.add_parser("score", help="score a tracker's results against the ground truth (and a baseline)")
    sc.add_argument("results", help="results JSON written by track (or by any program, FORMAT.md), or a "
                    "MOTChallenge text file of boxes and ids (.txt, with --sequence)")
    sc.add_argument("--sequence", help="MOTChallenge results: the sequence they are of")
    sc.add_argument("--camera", help="MOTChallenge results: the camera they are of (default: the rig's first)")
    sc.add_argument("--tracker", help="MOTChallenge results: the tracker's name in the scores (default: the file's name)")
    sc.add_argument("-o", "--output", help="folder for scores.json and errors.png (default: RESULTS without .json)")
    sc.add_argument("--iou", type=float, help="blob trackers: the IoU a match needs (default 0.2 for label images; "
                    "0.5, MOTChallenge's, for boxes)")
    sc.add_argument("--baseline", help="a stored scores.json: exit non-zero when a metric got worse")
    sc.add_argument("--tolerances", help='JSON of per-metric tolerances, e.g. \'{"palm_error_mean_mm": [1, 3.0]}\'')
    sc.set_defaults(fn=cmd_score)
    a = p.parse_args(argv)

    from .dataset import DatasetError
    from .scenario import ScenarioError
    from .simulate import SimulationError

    installed, previous = _terminate_as_interrupt()
    try:
        rc = a.fn(a)
    except BrokenPipeError:  # the reader went away (`grasp-testbed scenarios | head`): not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (so that the exit's flush does not fail again)
        return EXIT_OK
    except (ScenarioError, SimulationError, DatasetError, _Fail, OSError, KeyError, ValueError, ArithmeticError,
            zipfile.BadZipFile) as e:
        text = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
        if isinstance(e, OSError) and e.filename is not None and e.strerror:  # the path first, as the others
            text = f"{e.filename}: {e.strerror.lower()}" + (
                " (a file is expected there, not a folder)" if isinstance(e, IsADirectoryError) else "")
        msg = text.splitlines()[0] if text.strip() else e.__class__.__name__
        print(f"grasp-testbed: error: {msg}", file=sys.stderr)
        return EXIT_ERROR
    except mujoco_fatal() as e:
        print(f"grasp-testbed: error: MuJoCo failed: {str(e).splitlines()[0] if str(e) else e.__class__.__name__}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("grasp-testbed: interrupted; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if installed:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
    return rc or EXIT_OK


def _sigterm(signum, frame):
    raise KeyboardInterrupt


def _terminate_as_interrupt():
    """SIGTERM (``kill PID``, a batch system's time limit) ends a command as Ctrl-C does: the
    process pool's workers are stopped (:mod:`sim.executor`: they would otherwise run on, and
    keep writing, after their parent died), partial work stays for a resume, and the exit status
    is 130. Ctrl-C reaches the whole process group; a SIGTERM only the process it is sent to.
    Installed for the command's run only, in the main thread (where Python allows handlers);
    returns whether it was installed and the handler it replaced."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return False, None
    return True, signal.signal(signal.SIGTERM, _sigterm)


if __name__ == "__main__":
    sys.exit(main())
