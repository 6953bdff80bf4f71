"""Benchmark and experiment: the skin-colour blob tracker (report section 2.3) at 640x480.

The skin-blob scenes (``scenarios/blobs/face_hands.yaml``: hands across the face, over each
other, out of view and back; ``two_people.yaml``: a second person) and two failure cases
(face_hands with the camera panning from 2 s, tracked with the declared odometry and by the
report's still-camera tracker),
each generated once into ``output/experiments/`` (reused while it verifies and the generator
version is the same) with a training sequence of another seed
(seed 7, 3 s), tracked by ``skin-blobs`` on the first camera and scored
(py-motmetrics, TrackEval, the pixel identity share). One core (BLAS threads = 1); the step
time is the tracker's own.

Usage: python bench/bench_blobs.py [--append BENCHMARKS.md]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import argparse  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent

MARK = "<!-- bench_blobs -->"
PAN = ["rig.pan_start_s=2.0", "rig.pan_rate_deg_s=10", "rig.pan_max_deg=20"]
#: label -> (scenario, overrides, tracker parameters); the sequences of the same scenario and
#: overrides are shared (the slug is the label's head)
CASES = {
    "face and hands (default scene)": ("scenarios/blobs/face_hands.yaml", [], {}),
    "two people": ("scenarios/blobs/two_people.yaml", [], {}),
    "camera panning from 2 s: the tracker with odometry (default)": ("scenarios/blobs/face_hands.yaml", PAN, {}),
    "camera panning from 2 s: the report's still-camera tracker (camera_motion=none)": (
        "scenarios/blobs/face_hands.yaml", PAN, {"camera_motion": "none"}),
}


def _generate(name, path, overrides, seed=None, extra=()):
    from sim import scenario
    from sim.simulate import generate

    out = REPO / "output" / "experiments" / name
    if not benchmd.reusable(out):
        shutil.rmtree(out, ignore_errors=True)  # unfinished, damaged or of an older generator
        print(f"bench_blobs: generating {name} ...", file=sys.stderr, flush=True)
        generate(scenario.load(REPO / path, overrides=[*overrides, *extra], seed=seed), out, log=lambda s: None)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--append", default=str(REPO / "BENCHMARKS.md"))
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from sim.harness.scoring import score
    from sim.harness.tracking import track

    rows = []
    for label, (path, over, params) in CASES.items():
        slug = "blobs_" + label.split(" (")[0].split(":")[0].strip().replace(" ", "_")
        seq = _generate(slug, path, over)
        train = _generate(Path(path).stem + "_train", path, [], seed=7, extra=["duration_s=3.0"])
        tag = "_".join(f"{k}_{v}" for k, v in params.items())
        res = REPO / "output" / "experiments" / f"{slug}{'_' + tag if tag else ''}_skin.json"
        print(f"bench_blobs: tracking {slug} {params or ''} ...", file=sys.stderr, flush=True)
        track("skin-blobs", seq, res, train=train, params=params)
        rows.append((label, path, over, score(res)))
    lines = [MARK, "", "## The skin-colour blob tracker (bench/bench_blobs.py)", "",
             "`skin-blobs` on the first camera at 640x480, its skin model learned from a training sequence of the same "
             "scene with another seed (3 s); one core. MOTA, IDF1, switches and fragmentations from py-motmetrics, HOTA "
             "from TrackEval (objects matched by mask IoU >= 0.2); pixel share: skin pixels given to their own identity "
             "(overall / inside merged blobs). Identities: each head, each hand with its bare forearm. Goals: MOTA >= 0.9, "
             "IDF1 >= 0.9; 640x480 at 60 fps.", "",
             "| sequence | frames | MOTA | IDF1 | HOTA | switches | fragmentations | false pos. | misses | "
             "pixel share | in merged blobs | step | fps |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, path, over, s in rows:
        lines.append(f"| {label} (`{path}`{', ' + ' '.join(over) if over else ''}) | {s['frames']} | {s['mota']:.3f} | "
                     f"{s['idf1']:.3f} | {s['hota']:.3f} | {s['id_switches']} | {s['fragmentations']} | "
                     f"{s['false_positives']} | {s['misses']} | {s['pixel_identity_share']:.3f} | "
                     f"{(s['pixel_identity_share_merged'] or 0):.3f} | {1e3 * s['step_time_mean_s']:.1f} ms | "
                     f"{1 / s['step_time_mean_s']:.0f} |")
    lines.append("")
    path = benchmd.replace_section(a.append, MARK, lines)
    print(f"appended to {path}")


if __name__ == "__main__":
    main()
