"""report.html of score and study (sim/harness/report.py), loaded in a real headless browser:
Debian's chromium driven by Selenium through chromedriver (``make test`` installs both and
sets GRASP_TESTBED_REQUIRE_BROWSER=1, so that a missing browser fails there instead of
skipping)."""

import json

import numpy as np
import pytest
from conftest import REPO, small_hand_set

from sim import cli

#: A tracker that reports the true first pose, and from frame 6 on a palm 60 mm off: the
#: failure the report must show from frame 6 (above the 40 mm rule of sim/harness/report.py).
OFFSET = '''
import numpy as np
from trackers.protocol import Estimate

class Offset:
    kind, needs = "hand", "hand"

    def __init__(self):
        self.params = {}

    def reset(self, rig, init):
        self.init = init

    def step(self, frame):
        W = np.array(self.init["world_from_hand"], float)
        if frame.index >= 6:
            W[:3, 3] += [0.06, 0.0, 0.0]
        return Estimate(W, self.init["joints_rad"])
'''


def load(driver, page):
    """Open a page; (console messages of level SEVERE, images that failed, number of images)."""
    driver.get(page.resolve().as_uri())
    driver.get_log("browser")  # drop what an earlier page left
    driver.refresh()
    bad = driver.execute_script("return [...document.images].filter(i => !(i.complete && i.naturalWidth > 0))"
                                ".map(i => i.alt)")
    n = driver.execute_script("return document.images.length")
    severe = [m["message"] for m in driver.get_log("browser") if m["level"] == "SEVERE"]
    return severe, bad, n


def screenshot(driver, path):
    import cv2

    driver.save_screenshot(str(path))
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


@pytest.fixture(scope="module")
def hand_seq(tmp_path_factory):
    from sim import scenario
    from sim.simulate import generate

    scn = scenario.load(REPO / "scenarios/tracking/white_rigid.yaml",
                        overrides=["duration_s=0.4", "rig.size_px=[256, 192]", "rig.focal_px=275"])
    return generate(scn, tmp_path_factory.mktemp("rep") / "white", log=lambda s: None)


@pytest.fixture
def offset_tracker(tmp_path, monkeypatch):
    (tmp_path / "offset_tracker.py").write_text(OFFSET)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "offset_tracker:Offset"


def test_a_score_report_shows_the_failure_and_renders(hand_seq, offset_tracker, tmp_path, browser):
    res, out = tmp_path / "r.json", tmp_path / "s"
    assert cli.main(["track", offset_tracker, str(hand_seq), "-o", str(res)]) == 0
    assert cli.main(["score", str(res), "-o", str(out)]) == 0
    page = out / "report.html"
    text = page.read_text()
    # the content: what was scored, the failure from frame 6 with a strip around it, versions
    assert "offset_tracker:Offset" in text and json.loads((out / "scores.json").read_text())["summary"]["tracker"] in text
    assert "failure from frame 6:" in text and "6 failed frames in 1 run(s)" in text
    assert "mujoco" in text and "numpy" in text and "http" not in text  # self-contained
    severe, bad, n = load(browser, page)
    assert severe == [] and bad == []
    assert n == 1 + 2 * 3 + 5  # the plot, three worst frames (estimate and truth), a strip of frames 4-8
    shot = screenshot(browser, tmp_path / "shot.png")
    assert shot.std() > 20  # not a blank page
    # matplotlib's first line colour (#1f77b4) of the embedded error plot is on screen
    blue = np.all(np.abs(shot.astype(int) - [31, 119, 180]) <= 12, axis=2)
    assert blue.sum() > 200


def test_the_browser_check_catches_a_broken_image(hand_seq, offset_tracker, tmp_path, browser):
    """The check can fail: a page whose plot is cut short has a broken image."""
    res, out = tmp_path / "r.json", tmp_path / "s"
    assert cli.main(["track", offset_tracker, str(hand_seq), "-o", str(res)]) == 0
    assert cli.main(["score", str(res), "-o", str(out)]) == 0
    text = (out / "report.html").read_text()
    at = text.index("data:image/png;base64,") + len("data:image/png;base64,")
    broken = tmp_path / "broken.html"
    broken.write_text(text[:at] + "AAAA" + text[at + 4000:])
    _, bad, _ = load(browser, broken)
    assert len(bad) == 1


def test_a_study_report_links_its_sequences_and_renders(tmp_path, browser):
    set_file = small_hand_set(tmp_path, {"noise.pixel_sigma": [0, 60]}, duration_s=0.2, size_px=(160, 120),
                              focal_px=170)
    out = tmp_path / "study"
    assert cli.main(["study", "ukf-rigid-hand", str(set_file), "-o", str(out),
                     "--breakdown", "keypoint_error_mean_mm>1000"]) == 0
    page = out / "report.html"
    text = page.read_text()
    assert "Breakdown points" in text and "not reached" in text
    for name in ("n__pixel_sigma0", "n__pixel_sigma60"):
        assert f"scores/{name}/report.html" in text and (out / "scores" / name / "report.html").is_file()
    severe, bad, n = load(browser, page)
    assert severe == [] and bad == [] and n >= 2  # the curve and a worst frame at least
    assert screenshot(browser, tmp_path / "shot.png").std() > 20


def test_a_report_survives_estimates_far_off_the_image(hand_seq, tmp_path):
    """A detector that reports a keypoint at 1e10 px: scored (a large error), and the page is
    written with the point left undrawn (OpenCV cannot draw beyond its integer range)."""
    from sim.dataset import Sequence

    n = len(Sequence(hand_seq))
    frames = [{"frame": i, "step_s": 0.01, "keypoints_2d_px": {"left": {"hand/wrist": [1e10, -1e10]}}}
              for i in range(1, n)]
    res = tmp_path / "far.json"
    res.write_text(json.dumps({"tracker": "far", "kind": "keypoints", "sequence": str(hand_seq), "frames": frames}))
    assert cli.main(["score", str(res), "-o", str(tmp_path / "s")]) == 0
    text = (tmp_path / "s/report.html").read_text()
    assert "Worst frames" in text and "could not be drawn" not in text
