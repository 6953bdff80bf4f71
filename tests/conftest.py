"""Shared fixtures. The GL platform must be chosen before anything imports mujoco or OpenGL."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import copy  # noqa: E402
import shutil  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402

REPO = Path(__file__).resolve().parent.parent

#: A small, fast scenario: 160x120 images, 6 frames, two objects on the table.
TINY = {
    "schema_version": 1,
    "name": "tiny",
    "description": "test scene",
    "seed": 0,
    "duration_s": 0.2,
    "camera_fps": 30,
    "physics_dt_s": "1/960",
    "rig": {"preset": "grasp-lab", "size_px": [160, 120], "focal_px": 200.0,
            "position_m": [-0.95, 0.0, 1.30], "look_at_m": [0.0, 0.0, 0.80]},
    "scene": {"background": {"type": "texture"}},
    "objects": [
        {"type": "box", "position_m": {"uniform": [[-0.1, -0.1, 0.76], [0.0, 0.0, 0.80]]}},
        {"type": "cup", "position_m": [0.05, 0.12, 0.80], "euler_deg": [0, 0, 30]},
    ],
    "noise": {"pixel_sigma": 2.0},
}


@pytest.fixture
def tiny():
    """A deep copy of the tiny scenario document (edit freely)."""
    return copy.deepcopy(TINY)


def write_scenario(path: Path, doc) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False) if not isinstance(doc, str) else doc)
    return path


def small_hand_set(folder: Path, grid: dict, *, duration_s: float = 0.3, size_px=(256, 192), focal_px: float = 275,
                   name: str = "noise") -> Path:
    """A set file of the rigid white-background hand scene, small and short, over ``grid``
    (one case ``n``); returns its path (the base scenario is written beside it)."""
    base = yaml.safe_load((REPO / "scenarios/tracking/white_rigid.yaml").read_text())
    base.update(duration_s=duration_s)
    base["rig"].update(size_px=list(size_px), focal_px=focal_px)
    (folder / "base.yaml").write_text(yaml.safe_dump(base))
    doc = {"schema_version": 1, "kind": "set", "name": name, "base": "base.yaml",
           "cases": [{"name": "n", "set": {}}], "grid": grid}
    p = folder / "set.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


@pytest.fixture(scope="module")
def browser():
    """Debian's headless chromium driven by Selenium through chromedriver (``make test``
    installs both and sets GRASP_TESTBED_REQUIRE_BROWSER=1, so that a missing browser fails
    there instead of skipping)."""
    if not (CHROMIUM and DRIVER):
        if os.environ.get("GRASP_TESTBED_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium and chromedriver are required (apt-get install chromium chromium-driver)")
        pytest.skip("no chromium/chromedriver on this machine (make test installs them)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1800",
                "--disable-dev-shm-usage", "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--no-first-run"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield driver
    driver.quit()
