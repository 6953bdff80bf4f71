"""Every registered tracker against every kind of scene (dm_control's suite_test habit): on a
scene it declares it handles (``needs``) it runs through the harness, its outputs are finite
and of the declared kind, and a second run gives the same estimates; on any other scene the
harness refuses with one line naming the sequence and what is missing."""

import json

import numpy as np
import pytest
from conftest import REPO

from sim import scenario
from sim.dataset import DatasetError
from sim.harness.tracking import sequence_contents, track
from sim.simulate import generate
import trackers.catalog  # noqa: F401  (registers the shipped trackers)
from trackers.registry import TRACKERS

SMALL = ["rig.size_px=[160,120]", "rig.focal_px=150", "rig.distortion=[0,0,0,0,0]"]
#: one short sequence of each kind of scene: what it shows -> (scenario, overrides)
SCENES = {
    "hand": ("tracking/white_rigid.yaml", ["rig.size_px=[256,192]", "rig.focal_px=275", "duration_s=0.3"]),
    "people": ("blobs/face_hands.yaml", SMALL + ["duration_s=0.4"]),
    "objects only": ("demo/drop_objects.yaml", SMALL + ["duration_s=0.2"]),
}



@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite")
    out = {}
    for kind, (path, over) in SCENES.items():
        scn = scenario.load(REPO / "scenarios" / path, overrides=over)
        out[kind] = generate(scn, root / kind.replace(" ", "_"), log=lambda s: None)
        # a second, independent training sequence for trackers that learn (another seed)
        out[kind + "/train"] = generate(scenario.load(REPO / "scenarios" / path, overrides=over, seed=11),
                                        root / (kind.replace(" ", "_") + "_train"), log=lambda s: None)
    return out


def _estimates(doc):
    """The estimates of a results file without the timings (which vary run to run)."""
    return [{k: v for k, v in f.items() if k != "step_s"} for f in doc["frames"]]


def _finite(x):
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(_finite(v) for v in x)
    return not isinstance(x, float) or np.isfinite(x)


@pytest.mark.parametrize("name", sorted(TRACKERS))
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_tracker_on_scene(name, scene, sequences, tmp_path):
    from sim.dataset import Sequence

    cls = TRACKERS[name]
    seq = Sequence(sequences[scene])
    has = sequence_contents(seq)
    seq.close()
    train = sequences[scene + "/train"]
    if cls.needs not in has:
        with pytest.raises(DatasetError, match=f"needs a sequence with {cls.needs}") as e:
            track(name, sequences[scene], tmp_path / "r.json", train=train)
        assert "\n" not in str(e.value) and str(sequences[scene]) in str(e.value)
        assert not (tmp_path / "r.json").exists()
        return
    a = json.loads(track(name, sequences[scene], tmp_path / "a.json", train=train).read_text())
    b = json.loads(track(name, sequences[scene], tmp_path / "b.json", train=train).read_text())
    assert a["kind"] == cls.kind and a["frames"] and _finite(a["frames"])
    assert _estimates(a) == _estimates(b)  # deterministic
    if cls.kind == "hand":
        tracked = [f for f in a["frames"] if "lost" not in f]
        assert tracked and all(np.shape(f["world_from_hand"]) == (4, 4) and len(f["joints_rad"]) == 20 for f in tracked)
    elif cls.kind == "keypoints":
        tracked = [f for f in a["frames"] if "lost" not in f]
        assert all(isinstance(f.get("keypoints_3d_m", {}), dict) for f in tracked)
        assert all(f["lost"].strip() for f in a["frames"] if "lost" in f)  # a reason for every lost frame
    else:
        with np.load(tmp_path / "a.labels.npz") as za, np.load(tmp_path / "b.labels.npz") as zb:
            assert za["labels"].shape[0] == len(a["frames"]) and np.array_equal(za["labels"], zb["labels"])
            assert za["labels"].max() > 0  # something was tracked
