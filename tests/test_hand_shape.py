"""Shape calibration of the quadric hand: the scaled spec against the participants', the
calibration on a rendered frame of a larger hand against its true factors, and the scores that
set the estimate beside the truth."""

import json

import numpy as np
import pytest
from conftest import REPO

from models.hand.spec import load_spec, scaled_spec
from sim import scenario
from sim.hand.spec import PARTICIPANTS, participant_spec
from sim.simulate import generate


def test_scaled_spec_is_the_participants_hand():
    p = PARTICIPANTS[3]
    a, b = participant_spec(3), scaled_spec(load_spec(), p.scale, p.digit_length, p.girth)
    assert a.hand_length_m == b.hand_length_m and a.palm == b.palm
    for da, db in zip(a.digits, b.digits):
        np.testing.assert_allclose(da.lengths_m, db.lengths_m)
        np.testing.assert_allclose(da.radii_m, db.radii_m)
    assert scaled_spec(load_spec()).digits == load_spec().digits  # unit factors change nothing


@pytest.fixture(scope="module")
def large_hand(tmp_path_factory):
    """A fifth of a second of the cylinder grasp by participant 3 (scale 1.085, little finger
    0.96, thumb 1.03, girth 1.08) with the model's appearance."""
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                        overrides=["subject.hand_appearance=model", "subject.participant=3", "duration_s=0.2"])
    return generate(scn, tmp_path_factory.mktemp("shape") / "p3", log=lambda s: None)


def test_calibration_finds_the_larger_hand(large_hand, tmp_path):
    """At the true first pose the calibration finds the scale within 0.015 (measured: exact) and
    halves the outline's distance from the rendered hand (validate-projection's measure;
    measured 1.75 -> 0.52 px), the full-resolution stage (the digits alone, the scale kept) no
    worse than the coarse one; pf-hand with calibrate_shape reports the factors and the scores
    put them beside participant 3's."""
    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose
    from sim.harness.projection import check_sequence
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from trackers.hand.likelihood import fit_colour_models, frame_evidence
    from trackers.hand.model import QuadricHand
    from trackers.hand.shape import calibrate_shape

    seq = Sequence(large_hand)
    gt, cams = seq.groundtruth, list(seq.rig.cameras)
    imgs = [seq.image(c, "rgb", 0) for c in seq.camera_names]
    W, q = palm_pose(gt, 0), gt["hand_joints_rad"][0]
    seq.close()
    col = fit_colour_models(QuadricHand(), cams, imgs, joints_rad=q, world_from_hand=W)
    ev = {f: [frame_evidence(imgs, cams, skin=col[0], background=col[1], factor=f)] for f in (4, 1)}
    r = calibrate_shape(ev[4], [(W, q)], load_spec(), fine_evidence=ev[1])
    assert r["scale"] == pytest.approx(1.085, abs=0.015) and r["loglik"] > r["loglik_nominal"]
    assert r["scale"] == r["coarse"]["scale"]

    def contour(name, spec=None):
        return json.loads(check_sequence(large_hand, tmp_path / name, log=lambda s: None, spec=spec).read_text())["summary"]["contour_mean_px"]

    nom = contour("n")
    coarse = contour("coarse", scaled_spec(load_spec(), r["coarse"]["scale"], r["coarse"]["digit_length"]))
    fine = contour("fine", scaled_spec(load_spec(), r["scale"], r["digit_length"]))
    assert coarse < 0.5 * nom and fine < 0.5 * nom, (nom, coarse, fine)
    # the full-resolution stage refines, it does not wander off: no farther than the coarse
    # stage's outline plus 0.03 px (measured on this fifth of a second: 0.55 -> 0.52 px)
    assert fine < coarse + 0.03, (coarse, fine)

    s = score(track("pf-hand", large_hand, tmp_path / "r.json", params={"calibrate_shape": True}), tmp_path / "s")
    assert s["shape_scale_true"] == 1.085 and s["shape_digit_length_true"]["little"] == 0.96
    assert s["shape_scale_error"] < 0.015, s["shape_scale"]
