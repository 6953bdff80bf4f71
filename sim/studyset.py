"""Sets of sequences: a study file expands into one scenario per case, generated in parallel.

A set file (YAML, ``kind: set``)::

    schema_version: 1
    kind: set
    name: grasp_study
    description: one line
    base: cylinder_cylindrical.yaml       # scenario every case starts from (relative path)
    cases:                                # alternatives: a name and --set style overrides
      - name: cylinder_cylindrical
        set: {objects.0.type: cylinder, subject.grasp.type: cylindrical}
    grid:                                 # applied to every case: the cartesian product
      subject.participant: [1, 2, 3, 4, 5]
      subject.grasp.trial: {range: 20}    # --trials N replaces this axis by range(N)

Every case x grid point becomes one sequence folder ``OUT/<case>__<key>-<value>...``; all are
validated before anything is generated, so a bad case fails the whole set at once with its
name. Generation runs ``-j`` worker processes (each with its own OpenGL context); a
sequence that is already complete and intact is skipped and a half-written one resumes, so
the same command finishes an interrupted set. A finished sequence made from another scenario
than the set now gives for its name (an edited set file), or by an older generator
(``meta.json`` ``generator_version``), is an error, not reused. When all
are done, ``OUT/set.json`` lists every sequence with the SHA-256 of its manifest and its outcome (grasp success where there
is one), and ``OUT/summary.csv`` has one row per sequence.

:func:`check_grasps` runs the same expansion through the physics alone (no rendering,
nothing but one CSV written): the grasp success of a whole study in minutes.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import itertools
import json
import os
import re
import time
from pathlib import Path


from . import scenario as scenario_mod
from .scenario import ScenarioError


def _short(key: str) -> str:
    return {"subject.participant": "p", "subject.grasp.trial": "t"}.get(key, key.split(".")[-1])


#: At most this many sequences in one set (a typo in a range must not expand into millions).
MAX_SEQUENCES = 10_000
#: A name that becomes a folder: letters, digits and ``_ . + -``, not starting with a dot, at most 120 characters.
PLAIN_NAME = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,119}")


def plain_name(name: str, src: str, field: str) -> str:
    """``name`` if it can be a folder name inside the output folder (:data:`PLAIN_NAME`: no
    path separator, no ``..``, not empty); else ScenarioError naming the field."""
    if not isinstance(name, str) or not PLAIN_NAME.fullmatch(name):
        raise ScenarioError(src, field, f"{name!r} cannot name a sequence folder (letters, digits and _ . + -, "
                            "not starting with '.', at most 120 characters)")
    return name


def _name_text(name) -> str:
    """A set or case name as text: numbers are taken as written (``name: 2024``)."""
    if isinstance(name, (int, float)) and not isinstance(name, bool):
        return str(name)
    return name


def _value_text(value, index: int) -> str:
    """A grid value in a sequence name: a number or plain word as it is (``speed0.5``,
    ``pan_rate_deg_s-10``); anything else (a list, a path-like string) by its position in the
    axis (``position_m#2`` would not be plain, so ``position_m-v2``). The values themselves
    are in set.json."""
    text = str(value)
    if isinstance(value, bool) or not (isinstance(value, (int, float, str)) and PLAIN_NAME.fullmatch(text)):
        return f"-v{index}"
    return text


def _values(src: str, key: str, spec):
    if isinstance(spec, dict) and set(spec) == {"range"} and isinstance(spec["range"], int) \
            and not isinstance(spec["range"], bool) and 1 <= spec["range"] <= MAX_SEQUENCES:
        return list(range(spec["range"]))
    if isinstance(spec, list) and spec:
        return spec
    raise ScenarioError(src, f"grid.{key}", f"expected a non-empty list of values or {{range: N}} with 1 <= N <= "
                        f"{MAX_SEQUENCES}")


def expand(path, trials: int | None = None) -> tuple[dict, list[dict]]:
    """Read a set file; returns (header, jobs) where each job has name, base and overrides."""
    path = Path(path)
    src = str(path)
    raw = scenario_mod.read_yaml(path, "set file")
    if not isinstance(raw, dict) or raw.get("kind") != "set":
        raise ScenarioError(src, "kind", "a set file has kind: set")
    for key in raw:
        if key not in ("schema_version", "kind", "name", "description", "base", "cases", "grid"):
            raise ScenarioError(src, key, "unknown key (expected schema_version, kind, name, description, base, cases, grid)")
    if raw.get("schema_version") != 1:
        raise ScenarioError(src, "schema_version", "expected 1")
    if not isinstance(raw.get("base"), str) or not raw["base"]:
        raise ScenarioError(src, "base", "expected the scenario file every case starts from (a path)")
    base = path.parent / raw["base"]
    if not base.is_file():
        raise ScenarioError(src, "base", f"scenario file not found: {base}")
    if "name" in raw:
        plain_name(_name_text(raw["name"]), src, "name")
    if not isinstance(raw.get("description", ""), str):
        raise ScenarioError(src, "description", "expected a string")
    cases = raw.get("cases") or [{"name": raw.get("name", "case"), "set": {}}]
    if not isinstance(cases, list):
        raise ScenarioError(src, "cases", f"expected a list of cases, got {type(cases).__name__}")
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict):
        raise ScenarioError(src, "grid", "expected a mapping of scenario keys to value lists")
    axes = {str(k): _values(src, k, v) for k, v in grid.items()}
    if trials is not None:
        if not 1 <= trials <= MAX_SEQUENCES:
            raise ScenarioError("--trials", "", f"must be between 1 and {MAX_SEQUENCES}")
        axes["subject.grasp.trial"] = list(range(trials))
    total = len(cases)
    for values in axes.values():
        total *= len(values)
    if total > MAX_SEQUENCES:
        raise ScenarioError(src, "grid", f"the set expands into {total} sequences; at most {MAX_SEQUENCES}")
    jobs, names = [], set()
    for i, case in enumerate(cases):
        if not isinstance(case, dict) or "name" not in case or not isinstance(case.get("set", {}), dict) \
                or set(case) - {"name", "set"}:
            raise ScenarioError(src, f"cases[{i}]", "a case is {name: ..., set: {key: value, ...}}")
        case_name = plain_name(_name_text(case["name"]), src, f"cases[{i}].name")
        for combo_index, combo in zip(itertools.product(*(range(len(v)) for v in axes.values())),
                                      itertools.product(*axes.values()) if axes else [()]):
            over = dict(case.get("set", {}))
            over.update(zip(axes, combo))
            name = "__".join([case_name] + [f"{_short(k)}{_value_text(v, j)}"
                                            for k, v, j in zip(axes, combo, combo_index)])
            plain_name(name, src, "grid")
            if name in names:
                raise ScenarioError(src, f"cases[{i}].name", f"sequence name {name!r} occurs twice")
            names.add(name)
            jobs.append({"name": name, "case": case["name"], "base": str(base),
                         "overrides": [f"{k}={json.dumps(v)}" for k, v in over.items()], "values": dict(zip(axes, combo))})
    header = {"name": raw.get("name", path.stem), "description": raw.get("description", ""), "source": src}
    return header, jobs


def _run_task(task) -> dict:
    return _run_one(*task)


def failed_tasks(out_dir) -> list[dict]:
    """The sequences of a set folder whose generation failed (``failed`` of set.json)."""
    return read_set(out_dir).get("failed", [])


def _same_scenario(path: Path, scn) -> bool:
    """Whether a finished sequence's resolved scenario is ``scn``. The stored file is resolved
    again by this version's schema first, so that a field added since (whose default keeps the
    old behaviour) does not count as a difference; a file that no longer resolves is compared
    as text."""
    text = scn.to_yaml()
    stored = path.read_text()
    if stored == text:
        return True
    try:
        return scenario_mod.load(path).to_yaml() == text
    except (ScenarioError, OSError, ValueError):
        return False


def _run_one(job: dict, out_dir: str) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    from .dataset import DatasetError, SequenceBusy, verify
    from .simulate import GENERATOR_VERSION, generate

    dest = Path(out_dir) / job["name"]
    t0 = time.perf_counter()
    scn = scenario_mod.load(job["base"], overrides=job["overrides"])
    # another process generating the same sequence (two studies sharing a --sequences folder):
    # wait for it, then keep what it made
    def published() -> bool:  # a complete, intact sequence is there
        return dest.is_dir() and not verify(dest)

    status = None
    while status is None:
        if published():
            status = "kept"
            continue
        try:
            generate(scn, dest, log=lambda s: None)
            status = "generated"
        except SequenceBusy:
            time.sleep(BUSY_POLL_S)
        except DatasetError:
            if not published():  # not one published meanwhile
                raise
    if status == "kept":
        made_by = json.loads((dest / "meta.json").read_text()).get("generator_version", 1)
        if made_by != GENERATOR_VERSION:
            raise DatasetError(f"{dest}: made by an older generator (version {made_by}; this one is "
                               f"{GENERATOR_VERSION}: it renders and records differently); delete it, or generate "
                               "into another folder")
        if not _same_scenario(dest / "scenario.yaml", scn):  # the set file changed since
            raise DatasetError(f"{dest}: made from another scenario than the set now gives for {job['name']} (was "
                               "the set file edited?); delete it, or generate into another folder")
    meta = json.loads((dest / "meta.json").read_text())
    digest = hashlib.sha256((dest / "manifest.json").read_bytes()).hexdigest()
    grasp = meta.get("scene_extras", {}).get("grasp")
    return {"name": job["name"], "status": status, "seconds": time.perf_counter() - t0,
            "frames": meta["frame_count"], "manifest_sha256": digest, "grasp": grasp, "values": job["values"],
            "case": job["case"]}


#: seconds between looks at a sequence another process is generating (:func:`_run_one`)
BUSY_POLL_S = 2.0

#: Worker processes a set may ask for (each holds a MuJoCo model and a GL context).
MAX_JOBS = 64


def _check_jobs(jobs) -> int:
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise ScenarioError("-j", "", f"the number of worker processes must be between 1 and {MAX_JOBS}, got {jobs!r}")
    return jobs


def select(jobs: list[dict], only, src: str) -> list[dict]:
    """The jobs whose grid values match every ``KEY=VALUE`` of ``only`` (the value parsed as
    YAML, so ``--only rig.pan_rate_deg_s=10`` matches the number 10). ScenarioError for a key
    that is no axis of the set, or a selection that matches nothing."""
    from models.specfile import load_yaml

    out = list(jobs)
    for item in only or []:
        if "=" not in item:
            raise ScenarioError("--only", item, "a selection is KEY=VALUE (a grid axis and one of its values)")
        key, text = item.split("=", 1)
        axes = sorted({k for j in jobs for k in j["values"]})
        if key not in axes:
            raise ScenarioError("--only", key, f"not an axis of {src} (axes: {', '.join(axes) or 'none'})")
        value = load_yaml(text)
        out = [j for j in out if j["values"].get(key) == value]
        if not out:
            raise ScenarioError("--only", item, f"no sequence of {src} has this value")
    return out


def generate_set(set_file, out_dir, jobs: int = 1, *, trials: int | None = None, only=None, log=print,
                 executor: str = "local", scheduler: str | None = None) -> Path:
    """Generate (or resume, or keep) every sequence of a set file, or those that ``only``
    selects (:func:`select`); writes ``set.json`` and ``summary.csv`` for what was made. The
    tasks run on ``executor`` (:mod:`sim.executor`); a sequence whose worker kept dying is
    listed under ``failed`` in set.json (and returned by :func:`failed_tasks`), the others are
    made all the same."""
    from .executor import TaskFailed, check_executor, run_tasks

    _check_jobs(jobs)
    check_executor(executor, scheduler)
    header, todo = expand(set_file, trials)
    todo = select(todo, only, str(set_file))
    out = Path(out_dir)
    # validate every case before generating anything
    for job in todo:
        try:
            scenario_mod.load(job["base"], overrides=job["overrides"])
        except ScenarioError as e:
            raise ScenarioError(f"{set_file} (case {job['name']})", e.field, e.message) from None
    out.mkdir(parents=True, exist_ok=True)
    results, failed, t0 = [], [], time.perf_counter()
    tasks = [(j, str(out)) for j in todo]
    for n, (i, r) in enumerate(run_tasks(_run_task, tasks, executor=executor, jobs=jobs, scheduler=scheduler), 1):
        el = time.perf_counter() - t0
        if isinstance(r, TaskFailed):
            failed.append({"name": todo[i]["name"], "error": r.message})
            log(f"[{n}/{len(todo)}] {todo[i]['name']} FAILED: {r.message}")
            continue
        results.append(r)
        g = r["grasp"]
        outcome = "" if g is None else (" success" if g["success"] else " FAILED: " + "; ".join(g["failure"]))
        log(f"[{n}/{len(todo)}] {r['name']} {r['status']}{outcome}  (eta {el / n * (len(todo) - n):.0f} s)")
    results.sort(key=lambda r: r["name"])
    summary = success_table(results)
    failed.sort(key=lambda r: r["name"])
    doc = {"set": header, "sequences": results, "success": summary}
    if failed:
        doc["failed"] = failed
    tmp = out / "set.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, out / "set.json")
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.writer(f)
        keys = sorted({k for r in results for k in r["values"]})
        w.writerow(["name", "case", *keys, "frames", "grasp", "object", "success", "lift_m", "slip_m", "digits_in_contact"])
        for r in results:
            g = r["grasp"] or {}
            w.writerow([r["name"], r["case"], *[r["values"].get(k, "") for k in keys], r["frames"], g.get("grasp", ""),
                        g.get("object", ""), g.get("success", ""), g.get("lift_m", ""), g.get("slip_m", ""),
                        " ".join(g.get("digits_in_contact", []))])
    for case, s in summary.items():
        log(f"{case}: {s['succeeded']}/{s['trials']} grasps succeeded ({100 * s['rate']:.0f} %)")
    return out


def read_set(out_dir) -> dict:
    """The ``set.json`` of a set folder (written by :func:`generate_set`); ScenarioError-free
    DatasetError when the folder is not one."""
    from .dataset import DatasetError

    p = Path(out_dir) / "set.json"
    try:
        doc = json.loads(p.read_text())
        doc["set"], doc["sequences"]
    except FileNotFoundError:
        raise DatasetError(f"{out_dir}: neither a sequence (no manifest.json) nor a set folder (no set.json)") from None
    except (ValueError, KeyError, TypeError) as e:
        raise DatasetError(f"{p}: not a set.json of generate-set ({e.__class__.__name__})") from None
    return doc


def verify_set(out_dir) -> list[str]:
    """Problems of a set folder: every sequence of its ``set.json`` complete and intact
    (:func:`sim.dataset.verify`) and its manifest the one the set recorded."""
    from .dataset import verify

    doc, problems = read_set(out_dir), []
    for r in doc["sequences"]:
        seq = Path(out_dir) / r["name"]
        found = verify(seq)
        problems += [f"{r['name']}: {p}" for p in found]
        if not found:
            digest = hashlib.sha256((seq / "manifest.json").read_bytes()).hexdigest()
            if digest != r.get("manifest_sha256"):
                problems.append(f"{r['name']}: manifest.json differs from the one set.json recorded")
    return problems


def success_table(results) -> dict:
    """Grasp success rate per case (object x grasp type)."""
    table: dict = {}
    for r in results:
        if r["grasp"] is None:
            continue
        s = table.setdefault(r["case"], {"trials": 0, "succeeded": 0})
        s["trials"] += 1
        s["succeeded"] += bool(r["grasp"]["success"])
    for s in table.values():
        s["rate"] = s["succeeded"] / s["trials"]
    return table




CHECK_COLUMNS = ("name", "case", "participant", "trial", "success", "lift_m", "slip_m", "penetration_m",
                 "digits_in_contact", "failure")


def _check_one(job: dict) -> dict:
    from .simulate import grasp_trial

    import numpy as np

    scn = scenario_mod.load(job["base"], overrides=job["overrides"])
    v = grasp_trial(scn)
    if job.get("joints_dir"):  # the trial's joint angles, for learning synergies (FORMAT.md)
        out = Path(job["joints_dir"]) / f"{job['name']}.npz"
        tmp = out.with_name(out.name + ".tmp.npz")
        np.savez_compressed(tmp, joints_rad=v["joints_rad"], time_s=v["time_s"],
                            participant=int(scn["subject"]["participant"]), case=job["case"],
                            grasp_type=str(scn["subject"]["grasp"]["type"]), trial=int(scn["subject"]["grasp"]["trial"]),
                            success=bool(v["success"]))
        tmp.replace(out)
    if job.get("sensors_dir"):  # the trial's tracker-sensor stream, for motion models (FORMAT.md)
        from .hand.sensors import SENSOR_NAMES

        out = Path(job["sensors_dir"]) / f"{job['name']}.npz"
        tmp = out.with_name(out.name + ".tmp.npz")
        g = scn["subject"]["grasp"]
        objs = scn["objects"] or [{}]
        target = next((o for o in objs if o.get("name") == g.get("object")), objs[0])
        np.savez_compressed(tmp, sensor_names=np.array(SENSOR_NAMES), **{k: v[k] for k in (
            "sensor_time_s", "sensor_pos_m", "sensor_quat_wxyz", "sensor_measured_pos_m", "sensor_measured_quat_wxyz")},
            participant=int(scn["subject"]["participant"]), case=job["case"], grasp_type=str(g["type"]),
            object=str(target.get("type", "")), trial=int(g["trial"]), success=bool(v["success"]))
        tmp.replace(out)
    return {"name": job["name"], "case": job["case"], "participant": job["values"].get("subject.participant", ""),
            "trial": job["values"].get("subject.grasp.trial", ""), "success": v["success"], "lift_m": v["lift_m"],
            "slip_m": v["slip_m"], "penetration_m": v["penetration_m"],
            "digits_in_contact": " ".join(v["digits_in_contact"]), "failure": "; ".join(v["failure"])}


def check_grasps(set_file, out_csv=None, jobs: int = 1, *, trials: int | None = None, log=print,
                 executor: str = "local", scheduler: str | None = None, failed: list | None = None,
                 joints_dir=None, sensors_dir=None) -> dict:
    """Grasp success of every trial of a set, by physics alone, as :func:`success_table`
    (plus the deepest penetration per case). ``out_csv`` receives one row per trial as it
    finishes; rerunning with the same file skips the trials already in it (resume). Trials
    whose worker kept dying (:mod:`sim.executor`) are appended to ``failed`` and left out.
    With ``joints_dir`` every trial's joint angles are kept there as ``NAME.npz``, with
    ``sensors_dir`` its tracker-sensor stream (FORMAT.md; a trial already in the CSV but without
    its file is checked again)."""
    from .executor import TaskFailed, check_executor, run_tasks

    failed = [] if failed is None else failed
    _check_jobs(jobs)
    check_executor(executor, scheduler)
    _, todo = expand(set_file, trials)
    for job in todo:
        try:
            scenario_mod.load(job["base"], overrides=job["overrides"])
        except ScenarioError as e:
            raise ScenarioError(f"{set_file} (case {job['name']})", e.field, e.message) from None
    done: dict = {}
    if out_csv is not None and Path(out_csv).is_file():
        with open(out_csv, newline="") as f:
            for n, row in enumerate(csv.DictReader(f), start=2):
                try:
                    row["success"] = row["success"] == "True"
                    row["penetration_m"] = float(row["penetration_m"])
                    done[row["name"]] = row
                except (KeyError, TypeError, ValueError):
                    raise ScenarioError(str(out_csv), f"line {n}", "not a row of check-grasps (an interrupted or "
                                        "edited file?); delete the line or the file to check those trials again") from None
        log(f"resuming {out_csv}: {len(done)} of {len(todo)} trials already checked")
    if joints_dir is not None:
        Path(joints_dir).mkdir(parents=True, exist_ok=True)
        todo = [j | {"joints_dir": str(joints_dir)} for j in todo]
    if sensors_dir is not None:
        Path(sensors_dir).mkdir(parents=True, exist_ok=True)
        todo = [j | {"sensors_dir": str(sensors_dir)} for j in todo]
    rest = [j for j in todo if j["name"] not in done
            or (joints_dir is not None and not (Path(joints_dir) / f"{j['name']}.npz").is_file())
            or (sensors_dir is not None and not (Path(sensors_dir) / f"{j['name']}.npz").is_file())]
    # an empty file is new too: a run stopped before its first row leaves one (its header unflushed)
    new_file = out_csv is not None and (not Path(out_csv).is_file() or Path(out_csv).stat().st_size == 0)
    t0 = time.perf_counter()
    with open(out_csv, "a", newline="") if out_csv is not None else contextlib.nullcontext() as f:
        w = csv.DictWriter(f, CHECK_COLUMNS) if f is not None else None
        if new_file:
            w.writeheader()
            f.flush()
        for n, (i, r) in enumerate(run_tasks(_check_one, rest, executor=executor, jobs=jobs, scheduler=scheduler), 1):
            if isinstance(r, TaskFailed):
                failed.append({"name": rest[i]["name"], "error": r.message})
                log(f"[{n}/{len(rest)}] {rest[i]['name']} not checked: {r.message}")
                continue
            again = r["name"] in done  # checked before, run again for its joints file: one CSV row
            done[r["name"]] = r
            if w is not None and not again:
                w.writerow(r)
                f.flush()
            el = time.perf_counter() - t0
            if n % 10 == 0 or n == len(rest) or not r["success"]:
                log(f"[{n}/{len(rest)}] {r['name']}" + (" success" if r["success"] else " FAILED: " + r["failure"])
                    + f"  (eta {el / n * (len(rest) - n):.0f} s)")
    rows = [done[j["name"]] for j in todo if j["name"] in done]
    table = success_table([{"case": r["case"], "grasp": {"success": r["success"]}} for r in rows])
    for case, t in table.items():
        t["max_penetration_m"] = max(float(r["penetration_m"]) for r in rows if r["case"] == case)
    return table
