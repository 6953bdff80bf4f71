"""grasp-testbed inspect / view (sim/harness/inspector): the engine against validate-projection's
figures, saved postures that a scenario reads back, the port check, the pages in headless
chromium, and the Rerun export read back with rerun-sdk's own reader."""

import json
import socket
import time

import cv2
import numpy as np
import pytest
from conftest import REPO

from sim import cli
from sim.harness.inspector.app import App, PortTaken, Server, bind
from sim.harness.inspector.live import Inspector, StateError, default_state, limits, posture_yaml


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    from sim import scenario
    from sim.simulate import generate

    scn = scenario.load(REPO / "scenarios/tracking/white_rigid.yaml",
                        overrides=["duration_s=0.2", "rig.size_px=[256, 192]", "rig.focal_px=275"])
    return generate(scn, tmp_path_factory.mktemp("insp") / "white", log=lambda s: None)


@pytest.fixture(scope="module")
def results(seq, tmp_path_factory):
    """A hand tracker's results for ``seq``: the true pose, the palm 30 mm off from frame 3."""
    from sim.dataset import Sequence
    from sim.groundtruth import palm_pose

    s = Sequence(seq)
    gt = s.groundtruth
    frames = []
    for i in range(len(s)):
        W = palm_pose(gt, i)
        if i >= 3:
            W[:3, 3] += [0.03, 0.0, 0.0]
        frames.append({"frame": i, "step_s": 0.001, "world_from_hand": W.tolist(),
                       "joints_rad": gt["hand_joints_rad"][i].tolist()})
    s.close()
    path = tmp_path_factory.mktemp("res") / "offset.json"
    path.write_text(json.dumps({"tracker": "offset", "kind": "hand", "sequence": str(seq), "frames": frames}))
    return path


def _random_pose(state, rng, share=0.6):
    """Every joint drawn uniformly in the middle ``share`` of its limits."""
    for n, (lo, hi) in limits(state["participant"]).items():
        mid, half = (lo + hi) / 2, share * (hi - lo) / 2
        state["joints_deg"][n] = float(rng.uniform(mid - half, mid + half))
    return state


def test_inspector_figures_match_the_exact_model_and_drop_for_another_participant():
    """Participant 1 rendered with the exact quadric look is the tracker's model: the outline lies
    on the rendered boundary (validate-projection finds 0.2-0.3 px; 0.5 px allows the
    rasterised edge) and the IoU is above 0.98 at random poses. Participant 3 (8.5 % larger)
    makes both worse."""
    ins = Inspector()
    try:
        rng = np.random.default_rng(7)
        for _ in range(2):
            st = _random_pose(default_state(), rng)
            f = ins.frame(st)
            g = ins.figures(st)
            assert f["rendered_participant"] == 1 and f["appearance"] == "model"
            assert len(f["outline"]["visible"]) > 300
            assert g["iou"] > 0.98 and g["contour_mean_px"] < 0.5
            st["participant"] = 3
            g3 = ins.figures(st)
            assert g3["iou"] < g["iou"] - 0.02 and g3["contour_mean_px"] > 2 * g["contour_mean_px"]
        # the tracker's model changed instead: a longer index finger shows in the figures
        st = default_state()
        base = ins.figures(st)
        st["part"], st["part_params"] = "index", {"lengths_mm": [60.0, 35.0, 30.0]}
        assert ins.figures(st)["iou"] < base["iou"] - 0.005
        with pytest.raises(StateError, match="joints_deg: unknown joint 'index_twist'"):
            ins.frame({**default_state(), "joints_deg": {"index_twist": 3.0}})
        with pytest.raises(StateError, match="palm_position_m"):
            ins.frame({**default_state(), "palm_position_m": [0, 0]})
    finally:
        ins.close()


def test_a_saved_posture_reads_back_as_a_scenario(tmp_path):
    """The posture file merges into a hand scenario's subject and the scenario's initial joint
    angles are the saved ones (written to 0.001 degrees)."""
    from models.hand.spec import JOINT_NAMES
    from sim import scenario
    from sim.hand.postures import posture_rad
    from sim.hand.spec import participant_spec

    st = _random_pose(default_state(), np.random.default_rng(3))
    st["participant"] = 2
    doc = yaml_load(posture_yaml(st, "mine"))
    raw = yaml_load((REPO / "scenarios/inspect/hand.yaml").read_text())
    raw["subject"].update(doc["subject"])
    scn = scenario.resolve(raw, "mine.yaml", REPO / "scenarios/inspect")
    spec = participant_spec(2)
    q = posture_rad(scn["subject"]["posture"], spec.limits_rad, scn["subject"]["joints_deg"])
    want = np.clip(np.radians([st["joints_deg"][n] for n in JOINT_NAMES]), spec.limits_rad[:, 0], spec.limits_rad[:, 1])
    assert np.degrees(np.abs(q - want)).max() < 1e-3
    assert scn["subject"]["participant"] == 2


def yaml_load(text):
    import yaml

    return yaml.safe_load(text)


def test_a_taken_port_is_a_one_line_error(capsys):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    port = taken.getsockname()[1]
    try:
        with pytest.raises(PortTaken, match=f"127.0.0.1:{port} is already in use.*--port"):
            bind("127.0.0.1", port)
        assert cli.main(["inspect", "--port", str(port)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "already in use" in err[0]
    finally:
        taken.close()
    assert cli.main(["view", "/nonexistent/sequence", "--port", "0"]) == 2
    assert "not found" in capsys.readouterr().err


def _wait(driver, script, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = driver.execute_script(script)
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for: {script}; page error: {driver.execute_script('return window.__error')}")


def _canvas(driver, cid):
    """A screenshot of the element as the page shows it (RGB)."""
    driver.execute_script(f"document.getElementById('{cid}').scrollIntoView()")
    raw = driver.find_element("id", cid).screenshot_as_png
    return cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]


def _set_slider(driver, sid, value):
    driver.execute_script(f"const s = document.getElementById('{sid}'); s.value = {value}; "
                          "s.dispatchEvent(new Event('input'));")


def _settled(driver, n):
    """Wait for more than ``n`` redraws and for the figures of the last one."""
    _wait(driver, f"return window.__frames > {n} && window.__figures !== null && !window.__busy()")
    return driver.execute_script("return window.__frames")


@pytest.fixture(scope="module")
def server(seq, results, tmp_path_factory):
    srv = Server(App(sequence=seq, results=results, out_dir=tmp_path_factory.mktemp("out")), bind("127.0.0.1", 0)).start()
    yield srv
    srv.stop()


def test_inspector_page_moves_the_outline_and_shows_the_figures_live(server, browser):
    d = browser
    d.get(server.url + "inspect")
    d.get_log("browser")
    d.refresh()
    n = _settled(d, 0)
    severe = [m["message"] for m in d.get_log("browser") if m["level"] == "SEVERE"]
    assert severe == []
    before = _canvas(d, "projection")
    assert before.shape[:2] in ((480, 640), (482, 642))  # the canvas, with or without its 1 px border
    # a finger slider: the outline (and the render under it) move where the index finger is
    _set_slider(d, "j-index_flexion0", 70)
    n = _settled(d, n)
    after = _canvas(d, "projection")
    changed = np.abs(after.astype(int) - before.astype(int)).max(-1) > 40
    assert changed.sum() > 500
    green = lambda img: (img[..., 1] > 150) & (img[..., 0] < 80) & (img[..., 2] < 100)  # noqa: E731 the outline's colour
    assert (green(after) != green(before)).sum() > 200
    # a random pose of the nominal participant, then participant 3
    rng = np.random.default_rng(11)
    st = _random_pose(default_state(), rng)
    for name, v in st["joints_deg"].items():
        d.execute_script(f"window.__state().joints_deg['{name}'] = {v}; document.getElementById('j-{name}').value = {v};")
    _set_slider(d, "j-thumb_abduction", st["joints_deg"]["thumb_abduction"])
    n = _settled(d, n)
    nominal = d.execute_script("return window.__figures")
    assert nominal["iou"] > 0.98
    d.execute_script("const p = document.getElementById('participant'); p.value = '3'; p.dispatchEvent(new Event('change'));")
    n = _settled(d, n)
    other = d.execute_script("return window.__figures")
    assert other["iou"] < nominal["iou"] - 0.02
    assert d.execute_script("return window.__error") is None
    # save buttons write the posture and the PNG into the output folder
    d.execute_script("document.getElementById('savename').value = 'p3_random';")
    d.find_element("id", "saveposture").click()
    _wait(d, "return document.getElementById('saved').textContent.startsWith('saved')")
    d.find_element("id", "savepng").click()
    _wait(d, "return document.getElementById('saved').textContent.endsWith('.png')")
    out = server.app.out_dir
    assert "participant: 3" in (out / "postures" / "p3_random.yaml").read_text()
    png = cv2.imread(str(out / "views" / "p3_random.png"))
    assert png is not None and png.shape == (480, 640, 3)
    assert [m["message"] for m in d.get_log("browser") if m["level"] == "SEVERE"] == []


def test_sequence_viewer_steps_frames_and_shows_the_estimate(server, browser):
    d = browser
    d.get(server.url + "view")
    _wait(d, "return window.__shown && window.__shown.frame === 0")
    assert [m["message"] for m in d.get_log("browser") if m["level"] == "SEVERE"] == []
    shown = d.execute_script("return window.__shown")
    assert shown["estimate_points"][0] > 0 and shown["keypoints"][0] > 0
    first = _canvas(d, "cam-0")
    for k in (1, 2, 3):
        d.find_element("id", "next").click()
        _wait(d, f"return window.__shown && window.__shown.frame === {k}")
    shown = d.execute_script("return window.__shown")
    assert shown["error"] is not None and shown["error"] > 20  # the palm is 30 mm off from frame 3
    img = _canvas(d, "cam-0")
    red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    assert red.sum() > 30  # the estimate's crosses
    assert np.abs(img.astype(int) - first.astype(int)).max() > 0
    # the error plot links to frames: a click on its left end goes back to frame 0
    d.execute_script("const c = document.getElementById('plot'), r = c.getBoundingClientRect(); "
                     "c.dispatchEvent(new MouseEvent('click', {clientX: r.left + 40 * r.width / c.width, clientY: r.top + 50}));")
    _wait(d, "return window.__shown && window.__shown.frame === 0")
    assert d.execute_script("return window.__error") is None


def test_rerun_export_holds_every_frame(seq, results, tmp_path):
    """Read back with rerun-sdk's reader: every frame of both cameras' images, depth, 2D
    keypoints and the estimate, the 3D keypoints; the image bytes and keypoint positions
    are the sequence's own."""
    from sim.dataset import Sequence
    from sim.harness.inspector.rerun_export import component_values, read_back

    out = tmp_path / "seq.rrd"
    assert cli.main(["export-rerun", str(seq), "-o", str(out), "--results", str(results), "-q"]) == 0
    held = read_back(out)
    s = Sequence(seq)
    frames = list(range(len(s)))
    for cam in s.camera_names:
        for what in ("rgb", "depth", "keypoints", "estimate"):
            assert held[f"/world/{cam}/image/{what}"] == frames, (cam, what)
        assert held[f"/world/{cam}"] == frames and held[f"/world/{cam}/image"] == frames
    assert held["/world/keypoints"] == frames and held["/world/estimate"] == frames
    buf = component_values(out, "/world/left/image/rgb", "Image:buffer")
    k = len(s) - 1
    assert np.array_equal(np.asarray(buf[k][0], np.uint8).reshape(s.image("left", "rgb", k).shape), s.image("left", "rgb", k))
    gt = s.groundtruth
    pos = component_values(out, "/world/left/image/keypoints", "Points2D:positions")
    vis = gt["keypoints_visibility"][k, 0]
    assert np.allclose(np.asarray(pos[k], float), gt["keypoints_uv_px"][k, 0][vis > 0], atol=1e-3)  # float32 storage
    s.close()
    assert cli.main(["export-rerun", str(seq), "-o", str(tmp_path / "x.txt")]) == 2
