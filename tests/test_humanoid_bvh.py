"""BVH import: a file the test writes from known joint angles comes back as those angles."""

import math
import warnings

import numpy as np
import pytest
from conftest import REPO
from scipy.spatial.transform import Rotation

from sim import scenario
from sim.humanoid.bvh import (
    DEFAULT_MAP,
    BvhError,
    BvhMotion,
    C,
    _hinges,
    hinge_rotation,
    read_bvh,
)
from models.humanoid.spec import JOINT_DOFS, load_spec
from sim.scene import build_scene

# a CMU-like skeleton: Hips > Spine > Spine1 > Neck > Head, clavicles between Spine1 and the arms
CHAIN = [("Hips", None), ("Spine", "Hips"), ("Spine1", "Spine"), ("Neck", "Spine1"), ("Head", "Neck")] + [
    (f"{S}{b}", p) for S in ("Left", "Right") for b, p in (
        ("Shoulder", "Spine1"), ("Arm", f"{S}Shoulder"), ("ForeArm", f"{S}Arm"), ("Hand", f"{S}ForeArm"),
        ("UpLeg", "Hips"), ("Leg", f"{S}UpLeg"), ("Foot", f"{S}Leg"))]


def _write(path, frames_deg: list[dict], yaw_deg: list[float], dt=1 / 30):
    """Each frame: our angles per mapped joint (degrees, our hinge order); the unmapped joints
    (Spine1, the clavicles, Head) stay at rest. Rotations are written as BVH Z X Y Euler angles
    (SciPy's conversion), in BVH axes."""
    children = {n: [c for c, p in CHAIN if p == n] for n, _ in CHAIN}
    out, order = ["HIERARCHY"], []  # order: the joints as the file lists them (the channel order)

    def emit(name, depth):
        order.append(name)
        pad = "  " * depth
        out.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        out.append(f"{pad}{{")
        out.append(f"{pad}  OFFSET 0.0 {0 if depth == 0 else 10.0} 0.0")
        chans = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if depth == 0 else "3 Zrotation Xrotation Yrotation"
        out.append(f"{pad}  CHANNELS {chans}")
        if not children[name]:
            out.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0.0 5.0 0.0", f"{pad}  }}"])
        for c in children[name]:
            emit(c, depth + 1)
        out.append(f"{pad}}}")

    emit("Hips", 0)
    inv = {v: k for k, v in DEFAULT_MAP.items()}
    out += ["MOTION", f"Frames: {len(frames_deg)}", f"Frame Time: {dt}"]
    for angles, yaw in zip(frames_deg, yaw_deg):
        row = []
        for name in order:
            if name == "Hips":
                R = C.T @ Rotation.from_euler("z", yaw, degrees=True).as_matrix() @ C
                row += [1.0, 95.0, 2.0]
            elif name in inv and inv[name] in angles:
                ours = inv[name]
                side, joint = ours.split("_", 1) if "_" in ours else (None, ours)
                R = C.T @ hinge_rotation(_hinges(joint, side), np.radians(angles[ours])) @ C
            else:
                R = np.eye(3)
            with warnings.catch_warnings():  # a 90 degree X rotation is gimbal-locked in ZXY: still exact
                warnings.simplefilter("ignore", UserWarning)
                row += list(Rotation.from_matrix(R).as_euler("ZXY", degrees=True))
        out.append(" ".join(f"{v:.10f}" for v in row))
    path.write_text("\n".join(out) + "\n")


POSES = [
    {"left_shoulder": [40, 20, 10], "left_elbow": [30], "right_hip": [25, -10, 5], "right_knee": [45], "waist": [10, 5, -8]},
    {"left_shoulder": [80, -30, -20], "right_elbow": [90], "left_wrist": [20, 10], "neck": [-15, 10, 30],
     "left_ankle": [15, -10]},
]


def test_known_angles_come_back(tmp_path):
    p = tmp_path / "m.bvh"
    _write(p, POSES, [0.0, 30.0])
    m = BvhMotion(read_bvh(p), load_spec())
    assert m.duration_s == pytest.approx(1 / 30)
    for f, pose in enumerate(POSES):
        got = m.angles_deg(f / 30)
        for ours in DEFAULT_MAP:
            joint = ours.split("_", 1)[1] if "_" in ours else ours
            want = pose.get(ours, [0.0] * len(JOINT_DOFS[joint]))
            for d, w in zip(JOINT_DOFS[joint], want):
                assert got[f"{ours}_{d}"] == pytest.approx(w, abs=1e-5), (f, ours, d)  # 1e-5 deg: the solver's tolerance
    assert m.yaw_rad(1 / 30) == pytest.approx(math.radians(30))
    assert m.angles_deg(0.5 / 30)["left_elbow_flexion"] == pytest.approx(15.0, abs=1e-5)  # halfway, linearly


def test_a_scenario_plays_a_bvh_file(tmp_path):
    p = tmp_path / "m.bvh"
    _write(p, POSES, [0.0, 30.0], dt=0.5)
    scn = scenario.load(REPO / "scenarios/body/wave.yaml", overrides=[
        "rig.size_px=[64,48]", "rig.focal_px=54", f"subject.motions=[{{type: bvh, file: '{p}', duration_s: 1.0}}]"])
    motion = build_scene(scn).humanoid.motion
    assert np.degrees(motion.angles_rad(0.5))[list(motion_names()).index("right_elbow_flexion")] == pytest.approx(90, abs=1e-5)
    assert motion.yaw_rad(0.75) == pytest.approx(math.radians(30))  # the last frame held


def motion_names():
    from models.humanoid.spec import JOINT_NAMES

    return JOINT_NAMES


@pytest.mark.parametrize("text,match", [
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n", "line 4: expected a number|the file ends early"),
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 1 Wrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n",
     "line 5: unknown channel 'Wrotation'"),
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 1 Zrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0\n",
     "the file ends early"),
])
def test_malformed_bvh_names_file_and_line(tmp_path, text, match):
    p = tmp_path / "bad.bvh"
    p.write_text(text)
    with pytest.raises(BvhError, match=str(p).replace(".", r"\.") + ".*(" + match + ")"):
        read_bvh(p)


def test_scenario_refuses_a_bvh_without_the_joints(tmp_path):
    p = tmp_path / "few.bvh"
    p.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 1 Zrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n")
    with pytest.raises(scenario.ScenarioError, match=r"subject\.motions\[0\]\.file.*no joint named 'Spine'"):
        scenario.load(REPO / "scenarios/body/wave.yaml", overrides=[f"subject.motions=[{{type: bvh, file: '{p}'}}]"])
