"""Benchmark: shape calibration of the tracker's quadric hand (issue: the hand tracker without
help; report section 3.1.5, "estimate the shape of the model from a set of images").

Per participant 1-5 (the model's own appearance, grasp-lab rig 640x480, the study's cylinder
and box grasps): on frame 0, at the declared (true) initial pose, the global scale and the five
digit length factors are fitted to pf-hand's likelihood (:func:`trackers.hand.shape.calibrate_shape`,
as ``pf-hand --param calibrate_shape=true`` does), and the outline of the nominal and of the
calibrated hand at the true pose is compared with the rendered one over every 20th frame
(validate-projection's contour distance and silhouette IoU). Goal: the mismatch of participants
2-5 cut by at least half. Then ``grasp-testbed study pf-hand`` with and without the calibration
on participant 3's six grasps (the largest hand): fingertip error and lost frames.
One core per job (BLAS/OpenMP on one thread).

Usage: python bench/bench_shape.py [--append BENCHMARKS.md] [-j 2] [--sequences DIR]
"""

from __future__ import annotations

import benchmd

benchmd.environment(one_core=True)

import csv  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MARK = "<!-- bench_shape -->"
OUT = REPO / "output" / "shape_bench"
SET = REPO / "scenarios" / "studies" / "hand_grasps.yaml"
CASES = ("cylinder_cylindrical", "box_spherical")


def log(s):
    print(s, file=sys.stderr, flush=True)


def run(a) -> dict:
    from models.hand.spec import load_spec, scaled_spec
    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from sim.harness.projection import check_sequence
    from sim.harness.scoring import shape_against_truth
    from sim.harness.study import run_study
    from sim.studyset import generate_set
    from trackers.hand.likelihood import fit_colour_models, frame_evidence
    from trackers.hand.model import QuadricHand
    from trackers.hand.shape import calibrate_shape

    seqs = Path(a.sequences) if a.sequences else OUT / "sequences"
    only = ["subject.hand_appearance=model", "scene.background.type=texture"]
    generate_set(SET, seqs, jobs=a.jobs, trials=1, only=only, log=log)
    nominal = load_spec()
    rows = []
    for k in (1, 2, 3, 4, 5):
        for case in CASES:
            path = seqs / f"{case}__hand_appearancemodel__typetexture__p{k}__t0"
            log(f"bench_shape: {path.name} ...")
            seq = Sequence(path)
            gt, cams = seq.groundtruth, list(seq.rig.cameras)
            imgs = [seq.image(c, "rgb", 0) for c in seq.camera_names]
            W, q = palm_pose(gt, 0), gt["hand_joints_rad"][0]
            seq.close()
            col = fit_colour_models(QuadricHand(), cams, imgs, joints_rad=q, world_from_hand=W)
            t0 = time.perf_counter()
            ev = {f: [frame_evidence(imgs, cams, skin=col[0], background=col[1], factor=f)] for f in (4, 1)}
            r = calibrate_shape(ev[4], [(W, q)], nominal, fine_evidence=ev[1])
            dt = time.perf_counter() - t0
            nom = json.loads(check_sequence(path, OUT / "projection" / f"{path.name}_nominal", every=20,
                                            log=lambda s: None).read_text())["summary"]
            cal = json.loads(check_sequence(path, OUT / "projection" / f"{path.name}_calibrated", every=20,
                                            log=lambda s: None, spec=scaled_spec(nominal, r["scale"], r["digit_length"]),
                                            spec_note="calibrated on frame 0").read_text())["summary"]
            rows.append({"participant": k, "case": case, "time_s": dt, **shape_against_truth(r, k),
                         "contour_nominal_px": nom["contour_mean_px"], "contour_calibrated_px": cal["contour_mean_px"],
                         "iou_nominal": nom["iou_mean"], "iou_calibrated": cal["iou_mean"],
                         **{f"contour_{name}_px": _contour(path, spec, name) for name, spec in _references(r, k, nominal)}})
    tracking = {}
    for label, params in (("nominal", None), ("calibrated", {"calibrate_shape": True})):
        log(f"bench_shape: pf-hand, participant 3, {label} ...")
        d = run_study("pf-hand", SET, OUT / "studies" / label, only=only + ["subject.participant=3"], trials=1,
                      jobs=a.jobs, params=params, log=log, sequences=seqs)
        rs = list(csv.DictReader(open(d / "study.csv", newline="")))
        tracking[label] = {"sequences": len(rs), "fingertip_mean_mm": float(np.mean([float(x["fingertip_error_mean_mm"]) for x in rs])),
                           "lost_mean": float(np.mean([float(x["lost_frames"]) for x in rs]))}
    return {"calibration": rows, "tracking": tracking}


def _references(r: dict, k: int, nominal):
    """The hands the calibrated one is set beside: the coarse stage's, the participant's true
    scale and lengths at the nominal girth (the best the six factors can do), and the
    participant's whole hand (girth too: what the projection check leaves at zero mismatch)."""
    from models.hand.spec import scaled_spec
    from sim.hand.spec import PARTICIPANTS

    p = PARTICIPANTS[k]
    return (("coarse", scaled_spec(nominal, r["coarse"]["scale"], r["coarse"]["digit_length"])),
            ("true_lengths", scaled_spec(nominal, p.scale, p.digit_length)),
            ("true_hand", scaled_spec(nominal, p.scale, p.digit_length, p.girth)))


def _contour(path: Path, spec, name: str) -> float:
    from sim.harness.projection import check_sequence

    out = check_sequence(path, OUT / "projection" / f"{path.name}_{name}", every=20, log=lambda s: None, spec=spec,
                         spec_note=name)
    return float(json.loads(out.read_text())["summary"]["contour_mean_px"])


def render(doc, a) -> list[str]:
    lines = [MARK, "## Shape calibration of the quadric hand", "",
             f"{benchmd.machine_line()} "
             f"Run `python bench/bench_shape.py` ({doc['wall_s'] / 60:.0f} min with -j {doc.get('jobs', a.jobs)}).", "",
             "Frame 0 of the cylinder and the box grasps (model appearance, 640x480), at the true initial pose, "
             "coarse to fine (the skin silhouette in 4 x 4 blocks as the filter has it, then at full resolution "
             "from the coarse result: trackers/hand/shape.py); the outline against the rendered hand over every "
             "20th frame at the true poses (the model mismatch alone). Beside it the outline of the coarse stage's "
             "hand, of the participant's true scale and digit lengths at the nominal girth (the best the six "
             "factors can reach), and of the participant's whole hand (the girth too: what the check reads at no "
             "mismatch). The girth (radii) is not calibrated (trackers/hand/shape.py says why).", "",
             "| participant | case | scale est / true | digit factors est (true) | calibration time (s) | "
             "contour distance nominal -> calibrated (px) | cut | coarse stage (px) | true lengths (px) | "
             "true hand (px) | silhouette IoU nominal -> calibrated |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["calibration"]:
        dl = ", ".join(f"{d} {r['shape_digit_length'][d]:.3f} ({r['shape_digit_length_true'][d]:.2f})"
                       for d in r["shape_digit_length"])
        cut = 1 - r["contour_calibrated_px"] / r["contour_nominal_px"]
        lines.append(f"| {r['participant']} | {r['case']} | {r['shape_scale']:.3f} / {r['shape_scale_true']:.3f} | {dl} | "
                     f"{r['time_s']:.1f} | {r['contour_nominal_px']:.2f} -> {r['contour_calibrated_px']:.2f} | "
                     f"{100 * cut:.0f} % | {r['contour_coarse_px']:.2f} | {r['contour_true_lengths_px']:.2f} | "
                     f"{r['contour_true_hand_px']:.2f} | {r['iou_nominal']:.3f} -> {r['iou_calibrated']:.3f} |")
    mism = [r for r in doc["calibration"] if r["participant"] != 1]
    cuts = [1 - r["contour_calibrated_px"] / r["contour_nominal_px"] for r in mism]
    met = sum(c >= 0.5 for c in cuts)
    lines += ["", f"Goal (issue 17: participants 2-5's mismatch cut by at least half): {met} of {len(mism)} grasps; "
              f"the least cut {100 * min(cuts):.0f} %. {'Reached' if met == len(mism) else 'NOT reached'}."]
    t = doc["tracking"]
    lines += ["", "`pf-hand` on participant 3's six grasps (trial 0): fingertip error "
              f"{t['nominal']['fingertip_mean_mm']:.1f} mm with the nominal hand, "
              f"{t['calibrated']['fingertip_mean_mm']:.1f} mm with `calibrate_shape=true` (keypoints scored through "
              "the tracker's calibrated hand); lost frames "
              f"{t['nominal']['lost_mean']:.1f} and {t['calibrated']['lost_mean']:.1f} per sequence.", ""]
    return lines


def _arguments(ap):
    ap.add_argument("--sequences", help="the hand_grasps set's sequence folder to share (default: under output/)")


def main():
    benchmd.saved_main(MARK, OUT / "shape.json", run, render, _arguments)


if __name__ == "__main__":
    main()
