#!/usr/bin/env python3
"""Checked-in regression baselines of every shipped tracker on a short deterministic sequence:
``tests/test_baselines.py`` (run by ``make test``) fails when a tracker got worse than its
baseline under the default tolerances of its kind (sim/harness/metrics.py), so a worse tracker
fails CI. After a deliberate change (a better tracker, a new scene), refresh them and commit
the new files::

    python scripts/tracker_baselines.py --refresh        # rewrites tests/baselines/*.json

The scenes are small versions of the shipped ones (the generator is deterministic: the same
seed gives the same bytes), so the whole check takes about 20 s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASELINES = REPO / "tests" / "baselines"
#: tracker -> (scenario, overrides, training overrides or None)
CASES = {
    "ukf-rigid-hand": ("scenarios/tracking/white_rigid.yaml",
                       ["rig.size_px=[512,384]", "rig.focal_px=550", "duration_s=1.0"], None),
    # the reach and the close of the study's grasp, the model's own look (the realistic hand: the studies)
    "ukf-hand": ("scenarios/grasp/cylinder_cylindrical.yaml", ["duration_s=2.4", "subject.hand_appearance=model"], None),
    # the reach alone (the particle filter takes 0.4 s a frame; its grasp is tests/test_hand_pf.py)
    "pf-hand": ("scenarios/grasp/cylinder_cylindrical.yaml", ["duration_s=1.5", "subject.hand_appearance=model"], None),
    # the relaxed stance (the self-initialisation) and the wave's fast raise of the right arm
    "mass-spring-body": ("scenarios/body/wave.yaml", ["duration_s=2.0"], None),
    "skin-blobs": ("scenarios/blobs/face_hands.yaml",
                   ["rig.size_px=[160,120]", "rig.focal_px=135", "rig.distortion=[0,0,0,0,0]", "duration_s=2.0"],
                   {"seed": 7}),
}
#: what a baseline keeps of a summary: the numbers and what they are of, not where they were made
DROP = ("sequence", "scenario_sha256", "step_time_mean_s")


def current_scores(work: Path, only=None) -> dict:
    """{tracker: score summary} of every case, generated and run in ``work``."""
    sys.path.insert(0, str(REPO))
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    from sim import scenario
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from sim.simulate import generate

    out = {}
    for name, (path, over, train) in CASES.items():
        if only and name not in only:
            continue
        seq = generate(scenario.load(REPO / path, overrides=over), work / f"{name}_seq", log=lambda s: None)
        tr = None
        if train is not None:
            tr = generate(scenario.load(REPO / path, overrides=over, seed=train["seed"]), work / f"{name}_train",
                          log=lambda s: None)
        res = track(name, seq, work / f"{name}.json", train=tr)
        s = score(res, work / f"{name}_scores")
        out[name] = {k: v for k, v in s.items() if k not in DROP}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--refresh", action="store_true", help="rewrite tests/baselines/*.json from the current trackers")
    ap.add_argument("--only", action="append", help="this tracker's baseline only (repeatable)")
    a = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(limits=1):
        scores = current_scores(Path(tmp), a.only)
    for name, s in scores.items():
        print(f"{name}: " + ", ".join(f"{k} {v:.4g}" for k, v in s.items() if isinstance(v, float)))
        if a.refresh:
            BASELINES.mkdir(parents=True, exist_ok=True)
            (BASELINES / f"{name}.json").write_text(json.dumps({"summary": s}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
