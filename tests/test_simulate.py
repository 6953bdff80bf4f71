"""Simulation clock and image noise."""

import numpy as np
import pytest
import scipy.stats

from conftest import write_scenario
from sim import scenario
from sim.scene import build_scene
from sim.scenario import STREAMS, rng_stream
from sim.simulate import Simulation, apply_noise


def test_camera_ticks_fall_on_physics_steps(tmp_path, tiny):
    scn = scenario.load(write_scenario(tmp_path / "s.yaml", tiny))
    sim = Simulation(build_scene(scn))
    times = []
    for i in sim.frames(scn.frame_count, scn.steps_per_frame):
        times.append(sim.data.time)
        assert sim.steps == i * scn.steps_per_frame
    # 32 steps of 1/960 s per 1/30 s frame; float accumulation of dt stays below 1e-12 s
    assert np.allclose(times, np.arange(scn.frame_count) / 30, atol=1e-12, rtol=0)


@pytest.mark.parametrize("sigma", [0.7, 2.0, 5.0])
def test_pixel_noise_is_rounded_gaussian(sigma):
    flat = np.full((300, 400, 3), 128, np.uint8)
    noisy = apply_noise(flat, {"pixel_sigma": sigma, "blur_sigma_px": 0.0}, rng=rng_stream(3, STREAMS["pixel_noise"], 7, 1))
    n = noisy.astype(int).ravel() - 128
    # the exact law of round(N(0, sigma)): chi-square goodness of fit over the central values
    k = np.arange(-int(3 * sigma) - 1, int(3 * sigma) + 2)
    p = scipy.stats.norm.cdf((k + 0.5) / sigma) - scipy.stats.norm.cdf((k - 0.5) / sigma)
    observed = np.array([(n == v).sum() for v in k])
    rest = n.size - observed.sum()
    chi2, pval = scipy.stats.chisquare(np.append(observed, rest), np.append(p, 1 - p.sum()) * n.size)
    assert pval > 1e-4, (chi2, pval)
    # reproducible per (seed, frame, camera), different across frames
    again = apply_noise(flat, {"pixel_sigma": sigma, "blur_sigma_px": 0.0}, rng=rng_stream(3, STREAMS["pixel_noise"], 7, 1))
    other = apply_noise(flat, {"pixel_sigma": sigma, "blur_sigma_px": 0.0}, rng=rng_stream(3, STREAMS["pixel_noise"], 8, 1))
    assert np.array_equal(noisy, again) and not np.array_equal(noisy, other)


def test_noise_clips_and_blur_smooths():
    img = np.zeros((50, 50, 3), np.uint8)
    img[:, 25:] = 255
    out = apply_noise(img, {"pixel_sigma": 10.0, "blur_sigma_px": 0.0}, rng=rng_stream(0, STREAMS["pixel_noise"], 0, 0))
    assert out.dtype == np.uint8 and out[:, :20].min() == 0 and out[:, 30:].max() == 255
    blurred = apply_noise(img, {"pixel_sigma": 0.0, "blur_sigma_px": 2.0}, rng=rng_stream(0, STREAMS["pixel_noise"], 0, 0))
    assert 0 < blurred[25, 25, 0] < 255 and blurred[25, 0, 0] == 0


def test_frame_state_is_consistent(tmp_path, tiny):
    """At every tick the poses (what is rendered and stored) belong to the stored qpos."""
    import mujoco

    scn = scenario.load(write_scenario(tmp_path / "s.yaml", tiny))
    scene = build_scene(scn)
    sim = Simulation(scene)
    check = mujoco.MjData(scene.model)
    for i in sim.frames(4, scn.steps_per_frame):
        check.qpos[:] = sim.data.qpos
        mujoco.mj_kinematics(scene.model, check)
        assert np.array_equal(check.xpos, sim.data.xpos) and np.array_equal(check.site_xpos, sim.data.site_xpos)
