"""Generation end to end: format, ground truth against OpenCV, determinism, interruption
and resume, integrity checks, and physics failures."""

import json
import os
import signal
import subprocess
import sys
import time

import cv2
import mujoco
import numpy as np
import pytest

from conftest import REPO, write_scenario
from sim import scenario
from sim.dataset import Sequence, verify
from sim.scene import build_scene
from sim.simulate import Simulation, SimulationError, generate


def gen(tmp_path, doc, name="seq", **kw):
    p = write_scenario(tmp_path / f"{name}.yaml", doc)
    return generate(scenario.load(p, **kw), tmp_path / name, log=lambda s: None)


def image_files(seq_dir):
    return sorted(p.relative_to(seq_dir) for p in seq_dir.rglob("*.png"))


@pytest.fixture(scope="module")
def robot_head_seq(tmp_path_factory):
    """A short robot-head sequence (distorted lenses) with the tiny scene."""
    from conftest import TINY
    import copy

    doc = copy.deepcopy(TINY)
    doc["rig"].update(preset="robot-head", focal_px=None)
    doc["rig"].pop("focal_px")
    doc["rig"]["size_px"] = [160, 120]
    doc["rig"]["focal_px"] = 135.0  # 540.5 px scaled to 160 px wide
    doc["duration_s"] = 0.1
    tmp = tmp_path_factory.mktemp("rh")
    return gen(tmp, doc, "rh")


def test_format_is_readable_without_the_package(robot_head_seq):
    d = robot_head_seq
    meta = json.loads((d / "meta.json").read_text())
    assert meta["frame_count"] == 3 and meta["cameras"] == ["left", "right"]
    assert meta["versions"]["mujoco"] == mujoco.__version__ and meta["gl_backend"]
    with np.load(d / "groundtruth.npz", allow_pickle=False) as gt:
        assert gt["keypoints_uv_px"].shape == (3, 2, len(gt["keypoint_names"]), 2)
        assert gt["time_s"].tolist() == pytest.approx([0, 1 / 30, 2 / 30], abs=1e-12)
        parts = list(gt["part_names"])
    fs = cv2.FileStorage(str(d / "calib.yaml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("K_left").mat()
    assert K.shape == (3, 3) and fs.getNode("P2").mat().shape == (3, 4) and fs.getNode("Q").mat().shape == (4, 4)
    # calib.json: the same numbers, for a reader without OpenCV
    cj = json.loads((d / "calib.json").read_text())
    for key in ("K_left", "D_right", "world_from_right", "R", "T", "R1", "P2", "Q"):
        node = fs.getNode(key).mat()
        assert np.array_equal(np.asarray(cj[key]).reshape(node.shape), node), key
    assert (cj["image_width"], cj["image_height"]) == (160, 120)
    fs.release()
    rgb = cv2.imread(str(d / "left/rgb/000002.png"), cv2.IMREAD_UNCHANGED)
    depth = cv2.imread(str(d / "left/depth/000002.png"), cv2.IMREAD_UNCHANGED)
    ids = cv2.imread(str(d / "left/parts/000002.png"), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (120, 160, 3) and depth.dtype == np.uint16 and ids.dtype == np.uint8
    assert ids.max() < len(parts) and (depth > 0).mean() > 0.99


def test_ground_truth_projection_equals_opencv_with_stored_calibration(robot_head_seq):
    seq = Sequence(robot_head_seq)
    gt = seq.groundtruth
    fs = cv2.FileStorage(str(robot_head_seq / "calib.yaml"), cv2.FILE_STORAGE_READ)
    for c, name in enumerate(seq.camera_names):
        K, D = fs.getNode(f"K_{name}").mat(), fs.getNode(f"D_{name}").mat()
        assert np.abs(D).max() > 0.1  # the robot head's lenses are distorted
        T = np.linalg.inv(fs.getNode(f"world_from_{name}").mat())
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        for f in range(len(seq)):
            X = gt["keypoints_world_m"][f]
            ref, _ = cv2.projectPoints(X, rvec, T[:3, 3], K, D)
            front = gt["keypoints_depth_m"][f, c] > 0
            assert np.abs(gt["keypoints_uv_px"][f, c][front] - ref.reshape(-1, 2)[front]).max() < 1e-6
            ref0, _ = cv2.projectPoints(X, rvec, T[:3, 3], K, None)
            assert np.abs(gt["keypoints_uv_undistorted_px"][f, c][front] - ref0.reshape(-1, 2)[front]).max() < 1e-6
    fs.release()
    seq.close()


def test_image_truth_agrees_with_the_pixels(robot_head_seq):
    seq = Sequence(robot_head_seq)
    gt = seq.groundtruth
    f = len(seq) - 1
    for c, cam in enumerate(seq.camera_names):
        parts = seq.image(cam, "parts", f)
        depth = seq.image(cam, "depth", f)
        counts = np.bincount(parts.ravel(), minlength=len(gt["part_names"]))
        assert np.array_equal(counts, gt["part_pixel_count"][f, c])
        for p in np.flatnonzero(counts):
            v, u = np.nonzero(parts == p)
            assert gt["part_bbox_px"][f, c, p].tolist() == [u.min(), v.min(), u.max(), v.max()]
        # stored rendered depth at keypoints equals the depth PNG within its 0.1 mm step
        inside = gt["keypoints_in_image"][f, c]
        uv = np.rint(gt["keypoints_uv_px"][f, c][inside]).astype(int)
        assert np.abs(depth[uv[:, 1], uv[:, 0]] - gt["keypoints_rendered_depth_m"][f, c][inside]).max() <= 0.5e-4 + 1e-7
        vis = gt["keypoints_visible"][f, c]
        assert not vis[~inside].any() and (gt["keypoints_unoccluded"][f, c] >= vis).all()
        # an object's centre is inside the object: never visible by the depth test
        names = list(gt["keypoint_names"])
        assert not vis[names.index("box0/center")]
    seq.close()


def test_determinism_and_resume_give_identical_sequences(tmp_path, tiny):
    a = gen(tmp_path, tiny, "a")
    b = gen(tmp_path, tiny, "b")
    with np.load(a / "groundtruth.npz") as ga, np.load(b / "groundtruth.npz") as gb:
        assert ga.files == gb.files
        for k in ga.files:
            assert ga[k].tobytes() == gb[k].tobytes(), k
    files = image_files(a)
    assert files == image_files(b) and len(files) == 6 * 2 * 3
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    # a different seed moves the randomly placed box
    c = gen(tmp_path, tiny, "c", seed=5)
    with np.load(a / "groundtruth.npz") as ga, np.load(c / "groundtruth.npz") as gc:
        assert not np.array_equal(ga["object_pos_m"][0], gc["object_pos_m"][0])


def test_interrupted_generation_is_invisible_and_resumes(tmp_path, tiny):
    tiny["duration_s"] = 1.5  # 45 frames
    p = write_scenario(tmp_path / "long.yaml", tiny)
    out = tmp_path / "long"
    partial = tmp_path / ".long.partial"
    cmd = [sys.executable, "-m", "sim.cli", "generate", str(p), "-o", str(out), "-q"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)

    def frames_done():
        return len(list((partial / "gt").glob("*.npz"))) if (partial / "gt").exists() else 0

    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and frames_done() < 8:
        time.sleep(0.02)
    assert proc.poll() is None, "generation finished before it could be interrupted"
    os.killpg(proc.pid, signal.SIGKILL)  # as hard as a power cut: no cleanup runs
    proc.wait()
    done = frames_done()
    assert 8 <= done < 45
    assert not out.exists()
    assert verify(partial) and verify(out)  # neither is a complete sequence
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stderr
    assert verify(out) == [] and not partial.exists()
    assert json.loads((out / "meta.json").read_text())["resumed_frames"] >= 8
    ref = gen(tmp_path, tiny, "ref")
    with np.load(out / "groundtruth.npz") as g1, np.load(ref / "groundtruth.npz") as g2:
        for k in g2.files:
            assert g1[k].tobytes() == g2[k].tobytes(), k
    for rel in image_files(ref):
        assert (out / rel).read_bytes() == (ref / rel).read_bytes(), rel


def test_verify_detects_a_flipped_byte_and_cli(tmp_path, tiny):
    tiny["duration_s"] = 0.05
    d = gen(tmp_path, tiny, "v")
    assert verify(d) == []
    target = d / "right/depth/000000.png"
    raw = bytearray(target.read_bytes())
    raw[len(raw) // 2] ^= 0x01
    target.write_bytes(bytes(raw))
    problems = verify(d)
    assert problems == ["right/depth/000000.png: SHA-256 differs from the manifest"]
    r = subprocess.run([sys.executable, "-m", "sim.cli", "verify", str(d)], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 2 and "1 problem" in r.stderr
    (d / "stray.txt").write_text("x")
    assert "stray.txt: not in the manifest" in verify(d)


def test_existing_output_and_foreign_partial_are_refused(tmp_path, tiny):
    tiny["duration_s"] = 0.05
    gen(tmp_path, tiny, "x")
    with pytest.raises(Exception, match="already exists"):
        gen(tmp_path, tiny, "x")
    partial = tmp_path / ".y.partial"
    partial.mkdir()
    (partial / "scenario.yaml").write_text("name: other\n")
    with pytest.raises(Exception, match="different scenario"):
        gen(tmp_path, tiny, "y")
    assert (partial / "scenario.yaml").read_text() == "name: other\n"  # nothing was deleted


def test_a_second_writer_of_the_same_sequence_waits_or_is_refused(tmp_path, tiny):
    """While one process generates a sequence, a second ``generate`` of the same folder is
    refused with SequenceBusy before it writes anything, and a study's worker
    (:func:`sim.studyset._run_one`) waits: when the first publishes, it keeps what the first
    made ("kept"); when the first gives up instead (a failed run), it generates the sequence
    itself, resuming the partial folder. The first here is a writer held open in this process:
    its lock is the folder's ``flock``, which a second open of the folder cannot take either."""
    import shutil
    import threading

    from sim.dataset import SequenceBusy, SequenceWriter
    from sim.studyset import _run_one

    tiny["duration_s"] = 0.1
    p = write_scenario(tmp_path / "s.yaml", tiny)
    scn = scenario.load(p)
    job = {"name": "s", "base": str(p), "overrides": [], "values": {}, "case": "s"}
    for publishes in (True, False):
        shutil.rmtree(tmp_path / "s", ignore_errors=True)
        first = SequenceWriter(tmp_path / "s", scn.to_yaml(), ["left", "right"], outputs=scn["outputs"])
        with pytest.raises(SequenceBusy, match="being generated by another process"):
            generate(scn, tmp_path / "s", log=lambda s: None)
        assert sorted(x.name for x in (tmp_path / ".s.partial").iterdir()) == ["gt", "left", "right", "scenario.yaml"]
        got = {}
        waiter = threading.Thread(target=lambda: got.update(_run_one(job, str(tmp_path))))
        waiter.start()
        time.sleep(1.0)
        assert waiter.is_alive() and not (tmp_path / "s").exists()  # waiting, not generating
        if publishes:  # the first's sequence, published while it still holds the lock
            made = generate(scn, tmp_path / "elsewhere", log=lambda s: None)
            os.replace(made, tmp_path / "s")
            shutil.rmtree(tmp_path / ".s.partial")
        first.close()
        first.release()
        waiter.join(timeout=120)
        assert got["status"] == ("kept" if publishes else "generated") and verify(tmp_path / "s") == []


def test_reader_iterates_frames(robot_head_seq):
    """The reader against the files themselves (OpenCV reading the PNGs, FORMAT.md's
    conventions) and against the truth the generator computed from the renderer's buffers."""
    seq = Sequence(robot_head_seq)
    frames = list(seq.frames())
    gt = seq.groundtruth
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.time_s for f in frames] == pytest.approx([0, 1 / 30, 2 / 30], abs=1e-12)
    for f in frames:
        assert list(f.images) == ["left", "right"]  # in the rig's order
        for c, cam in enumerate(f.images):
            png = cv2.imread(str(robot_head_seq / cam / "rgb" / f"{f.index:06d}.png"), cv2.IMREAD_UNCHANGED)
            assert np.array_equal(f.images[cam], png[..., ::-1])  # RGB, not OpenCV's BGR
            raw = cv2.imread(str(robot_head_seq / cam / "depth" / f"{f.index:06d}.png"), cv2.IMREAD_UNCHANGED)
            depth = seq.image(cam, "depth", f.index)
            assert depth.dtype == np.float32 and np.allclose(depth, raw * 1e-4, atol=1e-7)
            parts = seq.image(cam, "parts", f.index)
            counts = np.bincount(parts.ravel(), minlength=gt["part_pixel_count"].shape[-1])
            assert np.array_equal(counts, gt["part_pixel_count"][f.index, c])
        # a still rig: the frame's rig is the calibration
        for a, b in zip(f.rig.cameras, seq.rig.cameras):
            assert np.allclose(a.world_from_cam, b.world_from_cam, atol=1e-12) and np.array_equal(a.K, b.K)
    assert seq.frame(1, odometry=False).rig is None
    seq.close()


def test_physics_failure_names_scenario_and_time(tmp_path, tiny, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends warnings to MUJOCO_LOG.TXT in the working folder
    scn = scenario.load(write_scenario(tmp_path / "boom.yaml", tiny))
    sim = Simulation(build_scene(scn))
    sim.step(10)
    sim.data.qvel[:] = 1e30  # as if a solver blew up
    with pytest.raises(SimulationError, match=r"boom.yaml: t=0\.0104 s \(physics step 11\): MuJoCo warning mjWARN_BADQVEL"):
        sim.step(1)


def test_format_md_example_runs(robot_head_seq, capsys):
    """FORMAT.md's reading example works on a real sequence without importing this package."""
    text = (REPO / "FORMAT.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    code = code.replace('seq = "output/cup_grasp"', f'seq = "{robot_head_seq}"')
    code = code.replace('index("cup")', 'index("cup1")').replace("000010", "000002").replace("[10, 0, cup]", "[2, 0, cup]")
    assert "import sim" not in code and "from sim" not in code
    exec(compile(code, "FORMAT.md", "exec"), {})
    a, b = capsys.readouterr().out.split()
    assert a == b and int(a) > 0


def test_stale_manifest_from_a_crash_before_rename(tmp_path, tiny):
    import shutil

    tiny["duration_s"] = 0.05
    done = gen(tmp_path, tiny, "z")
    # a run that died after writing its manifest but before renaming the folder leaves this
    shutil.copytree(done, tmp_path / ".z2.partial")
    out = gen(tmp_path, tiny, "z2")
    assert verify(out) == []


def test_object_box_covers_geoms_on_child_bodies(tmp_path, tiny):
    (tmp_path / "twig.xml").write_text(
        "<mujoco><worldbody><body name='twig'><freejoint/><body name='leaf' pos='0 0 0.05'>"
        "<geom type='box' size='0.04 0.04 0.04'/></body></body></worldbody></mujoco>")
    tiny["objects"] = [{"type": "mjcf", "name": "twig", "file": "twig.xml", "position_m": [0, 0, 0.8]}]
    tiny["duration_s"] = 0.05
    d = gen(tmp_path, tiny, "t")
    seq = Sequence(d)
    gt = seq.groundtruth
    box = gt["object_box_px"][0, 0, 0]
    pbox = gt["part_bbox_px"][0, 0, list(gt["part_names"]).index("twig")]
    assert np.isfinite(box).all()
    # the projected geom box encloses the rendered pixels (to half a pixel)
    assert box[0] <= pbox[0] + 0.5 and box[1] <= pbox[1] + 0.5 and box[2] >= pbox[2] - 0.5 and box[3] >= pbox[3] - 0.5
    seq.close()


@pytest.mark.parametrize("damage", ["calib.yaml", "groundtruth.npz", "meta.json"])
def test_damaged_sequence_is_a_one_line_error(tmp_path, tiny, damage):
    tiny["duration_s"] = 0.05
    d = gen(tmp_path, tiny, "dmg")
    (d / damage).write_bytes(b"\x00garbage{")
    r = subprocess.run([sys.executable, "-m", "sim.cli", "info", str(d)], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith("grasp-testbed: error: ") and damage in r.stderr


def test_fast_and_compact_colour_pngs_hold_the_same_pixels(tmp_path, tiny, monkeypatch):
    """outputs.rgb_png changes the encoder, not the image: fpng's files and libpng's decode to
    the same pixels (OpenCV reads both); without fpng installed, fast falls back to libpng."""
    import copy

    import sim.dataset as ds

    compact = copy.deepcopy(tiny)
    compact.setdefault("outputs", {})["rgb_png"] = "compact"
    a, b = gen(tmp_path, tiny, "fast"), gen(tmp_path, compact, "compact")
    rgb = [p for p in image_files(a) if p.parts[1] == "rgb"]
    assert rgb
    for rel in rgb:
        fa, fb = cv2.imread(str(a / rel), cv2.IMREAD_UNCHANGED), cv2.imread(str(b / rel), cv2.IMREAD_UNCHANGED)
        assert fa.dtype == np.uint8 and np.array_equal(fa, fb), rel
        if ds._fpng is not None:
            assert (a / rel).read_bytes() != (b / rel).read_bytes()  # really another encoder
    monkeypatch.setattr(ds, "_fpng", None)
    out = tmp_path / "x.png"
    img = (np.arange(48 * 3, dtype=np.uint8).reshape(4, 12, 3))
    ds._write_png(out, img, "rgb", rgb_png="fast")
    assert np.array_equal(cv2.imread(str(out))[..., ::-1], img)
