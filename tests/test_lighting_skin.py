"""Lighting that changes over time (scene.lighting.end_*) and the adaptive skin model of
pf-hand: the light's closed form, the rendered table's colour, the skin segmentation IoU of the
scores against a hand-made case, and adaptation following a warming light."""

import numpy as np
import pytest
from conftest import REPO, write_scenario

from sim import scenario
from sim.dataset import Sequence
from sim.harness.metrics import skin_iou
from sim.simulate import generate
from sim.world import light_diffuse_at, lighting_changes


def test_the_light_changes_linearly_from_white_to_the_end_tint():
    light = {"diffuse": 0.6, "end_diffuse": 0.3, "end_tint_rgb": [1.0, 0.5, 0.0]}
    np.testing.assert_allclose(light_diffuse_at(light, 0.0, 4.0), [0.6, 0.6, 0.6])
    np.testing.assert_allclose(light_diffuse_at(light, 4.0, 4.0), [0.3, 0.15, 0.0])
    np.testing.assert_allclose(light_diffuse_at(light, 2.0, 4.0), [0.45, 0.375, 0.3])
    steady = {"diffuse": 0.6, "end_diffuse": None, "end_tint_rgb": [1.0, 1.0, 1.0]}
    assert not lighting_changes(steady) and lighting_changes(light)
    np.testing.assert_allclose(light_diffuse_at(steady, 3.0, 4.0), [0.6] * 3)


def test_a_warming_light_warms_the_rendered_table(tiny, tmp_path):
    """The renderer's own pixels: under lights that lose their blue, the table's blue falls
    against its red from the first frame to the last, and not with steady lights."""
    ratios = {}
    for name, tint in (("steady", [1.0, 1.0, 1.0]), ("warm", [1.0, 0.8, 0.3])):
        doc = dict(tiny)
        doc["scene"] = dict(doc.get("scene") or {}) | {"lighting": {"end_tint_rgb": tint}}
        doc["duration_s"] = 0.2
        seq = Sequence(generate(scenario.load(write_scenario(tmp_path / f"{name}.yaml", doc)), tmp_path / name,
                                log=lambda s: None))
        table = seq.groundtruth["part_names"].tolist().index("table")
        cam = seq.camera_names[0]
        r = []
        for i in (0, len(seq) - 1):
            px = seq.image(cam, "rgb", i)[seq.image(cam, "parts", i) == table].astype(float)
            r.append(px[:, 2].mean() / px[:, 0].mean())
        ratios[name] = r
        seq.close()
    assert ratios["steady"][1] == pytest.approx(ratios["steady"][0], rel=1e-3)
    assert ratios["warm"][1] < 0.9 * ratios["warm"][0], ratios


def test_skin_iou_against_a_hand_made_case():
    """Left half skin-coloured, right half blue-grey; the Gaussians at those two colours. The
    segmentation is the left half: IoU 1 against it, 1/2 against the left quarter (closed form)."""
    img = np.zeros((40, 80, 3), np.uint8)
    img[:, :40] = (200, 140, 110)
    img[:, 40:] = (90, 100, 120)
    s = (200 + 140 + 110)
    b = (90 + 100 + 120)
    skin = [200 / s, 140 / s, 1e-4, 0, 0, 1e-4]
    bg = [90 / b, 100 / b, 1e-4, 0, 0, 1e-4]
    truth = np.zeros((40, 80), bool)
    truth[:, :40] = True
    assert skin_iou(img, truth, skin, bg) == pytest.approx(1.0)
    truth[:, 20:] = False
    assert skin_iou(img, truth, skin, bg) == pytest.approx(0.5)


@pytest.fixture(scope="module")
def warming_grasp(tmp_path_factory):
    """Half a second of the cylinder grasp with the model's hand under lights turning orange."""
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                        overrides=["subject.hand_appearance=model", "duration_s=0.5",
                                   "scene.lighting.end_tint_rgb=[1.0, 0.6, 0.35]"])
    return generate(scn, tmp_path_factory.mktemp("light") / "seq", log=lambda s: None)


def test_the_adaptive_skin_model_follows_the_light(warming_grasp, tmp_path):
    """pf-hand's fixed skin model (skin_forgetting=1) keeps frame 0's colour; the adaptive one
    (0.7: a memory of about 3 frames) moves towards the hand's colour under the warmer light, so
    that at the last frame its skin mean is nearer the true hand pixels' chroma, and its skin
    segmentation's IoU (the scores' skin_iou_mean) is not below the fixed model's."""
    import json

    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from trackers.observation.skin import rg_chromaticity

    out = {}
    for lam in (1.0, 0.7):
        res = track("pf-hand", warming_grasp, tmp_path / f"r{lam}.json", params={"skin_forgetting": lam})
        last = json.loads(res.read_text())["frames"][-1]
        out[lam] = (np.array(last["info"]["skin_rg"][:2]), score(res, tmp_path / f"s{lam}")["skin_iou_mean"])
    seq = Sequence(warming_grasp)
    g = seq.groundtruth
    ids = [k for k, n in enumerate(g["part_names"]) if str(n).startswith("hand/")]
    i = len(seq) - 1
    cam = seq.camera_names[0]
    true_rg = rg_chromaticity(seq.image(cam, "rgb", i)[np.isin(seq.image(cam, "parts", i), ids)]).mean(0)
    seq.close()
    d_fixed, d_adapt = (np.linalg.norm(out[lam][0] - true_rg) for lam in (1.0, 0.7))
    assert d_adapt < 0.5 * d_fixed, (d_adapt, d_fixed)
    assert out[0.7][1] >= out[1.0][1] - 0.01, out
