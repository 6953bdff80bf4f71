"""The cRBM experiment on grasp trajectories (report section 3.2): the action window and
resampling against a closed-form movement, the small classifiers against finite differences and
a separable problem, and ``grasp-testbed crbm train | generate | classify`` end to end on
sensor files in the check-grasps format."""

import json
import math

import numpy as np
import pytest

from sim.cli import main as cli_main
from sim.harness import crbm as harness_crbm
from trackers.motion_models.classifiers import FeedForward, confusion
from trackers.motion_models.trajectories import Normaliser, action_frames, action_window

HZ = 240.0


def _min_jerk(t, t0, t1):
    """Position share 0..1 of a minimum-jerk movement from t0 to t1."""
    s = np.clip((t - t0) / (t1 - t0), 0, 1)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def _threshold_share(level=0.05):
    """tau where the min-jerk speed 30 tau^2 (1 - tau)^2 is ``level`` of its peak 30/16."""
    x = math.sqrt(level * 30 / 16 / 30)  # tau (1 - tau)
    return (1 - math.sqrt(1 - 4 * x)) / 2


def _stream(t, t0=0.5, t1=2.0, target=(0.0, -0.25, 0.1), finger_delay=0.0, noise=0.0, rng=None):
    """(S, 4, 3): the palm and three tips moving together by ``target`` metres (min jerk), the
    tips ``finger_delay`` s later."""
    base = np.array([[0.0, 0.25, 0.8], [-0.04, 0.13, 0.8], [-0.01, 0.11, 0.8], [0.0, 0.25, 0.8]])
    pos = np.repeat(base[None], len(t), 0)
    for s in range(4):
        d = 0.0 if s == 3 else finger_delay
        pos[:, s] += _min_jerk(t, t0 + d, t1 + d)[:, None] * np.asarray(target)
    if noise:
        pos += rng.normal(0, noise, pos.shape)
    return pos


def test_action_window_of_a_minimum_jerk_reach():
    """Start and end at 5 % of the peak speed, as the closed form of a minimum-jerk reach puts
    them, within 1/30 s, also under the tracker's noise (measured: 6-14 ms; the 0.1 s
    smoothing and displacement widen the speed profile, which at its flat foot moves the 5 %
    crossing by a few samples); a fingertip that moves on after the palm stops extends the end
    by its delay."""
    t = np.arange(0, 3.0, 1 / HZ)
    tau = _threshold_share()
    want = (0.5 + tau * 1.5, 0.5 + (1 - tau) * 1.5)
    got = action_window(t, _stream(t))
    assert got == pytest.approx(want, abs=1 / 30)
    noisy = _stream(t, noise=0.76e-3 / math.sqrt(3), rng=np.random.default_rng(0))
    assert action_window(t, noisy) == pytest.approx(want, abs=1 / 30)
    late = action_window(t, _stream(t, finger_delay=0.3))
    assert late[0] == pytest.approx(want[0], abs=1 / 30) and late[1] == pytest.approx(want[1] + 0.3, abs=1 / 30)
    with pytest.raises(ValueError, match="does not move"):
        action_window(t, np.zeros((len(t), 4, 3)))
    with pytest.raises(ValueError, match="expected"):
        action_window(t, np.zeros((len(t), 4)))


def test_action_frames_are_the_movement_resampled():
    """100 frames of 12 values (sensor-major x y z); the first and last frames lie on the
    movement at the window's ends (the min-jerk position there, within the smoothing's
    averaging of a nearly still hand: 0.5 mm), evenly spaced in time."""
    t = np.arange(0, 3.0, 1 / HZ)
    target = np.array([0.0, -0.25, 0.1])
    frames, (t0, t1) = action_frames(t, _stream(t, target=target))
    assert frames.shape == (100, 12)
    for k, tk in ((0, t0), (99, t1)):
        palm = np.array([0.0, 0.25, 0.8]) + _min_jerk(np.array([tk]), 0.5, 2.0)[0] * target
        np.testing.assert_allclose(frames[k, 9:12], palm, atol=5e-4)
    mid = np.array([0.0, 0.25, 0.8]) + _min_jerk(np.array([(t0 + t1) / 2]), 0.5, 2.0)[0] * target
    np.testing.assert_allclose(frames[49:51, 9:12].mean(0), mid, atol=2e-3)  # about the midpoint in time


def test_normaliser_round_trip_and_constant_dimension():
    rng = np.random.default_rng(1)
    acts = [rng.normal(3, 2, (100, 12)) for _ in range(4)]
    n = Normaliser.fit(acts)
    z = n.apply(np.concatenate(acts))
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-12)
    np.testing.assert_allclose(z.std(0), 1, atol=1e-12)
    np.testing.assert_allclose(n.invert(n.apply(acts[0])), acts[0], atol=1e-12)
    flat = [np.ones((5, 3))]
    with pytest.raises(ValueError, match="do not vary"):
        Normaliser.fit(flat)


@pytest.mark.parametrize("output,hidden", [("linear", 3), ("softmax", 3), ("softmax", 0)])
def test_feed_forward_gradients_match_finite_differences(output, hidden):
    """The back-propagated gradient of the loss (with the L2 term) equals central differences
    (step 1e-6: truncation ~1e-12, rounding ~1e-10 on losses of order 1)."""
    rng = np.random.default_rng(2)
    net = FeedForward(3, hidden, output)
    x, y = rng.normal(size=(20, 5)), rng.integers(0, 3, 20)
    net.fit(x, y, rng=rng, epochs=1)
    p = {k: v.copy() for k, v in net.params.items()}
    loss, g = net._loss_grads(x, y, p, 0.01)
    for k in p:
        for idx in [tuple(i) for i in np.argwhere(np.ones_like(p[k], bool))[:6]]:
            q = {kk: vv.copy() for kk, vv in p.items()}
            q[k][idx] += 1e-6
            up = net._loss_grads(x, y, q, 0.01)[0]
            q[k][idx] -= 2e-6
            down = net._loss_grads(x, y, q, 0.01)[0]
            assert g[k][idx] == pytest.approx((up - down) / 2e-6, abs=1e-7), (k, idx)


def test_feed_forward_learns_separated_classes_and_decides_per_action():
    """Three Gaussian classes 8 sd apart: the report's 3-unit network with its linear output
    (class numbers 1..3) and the softmax variant classify held-out actions without error."""
    rng = np.random.default_rng(3)
    centres = np.array([[0, 0], [8, 0], [0, 8.0]])
    x = np.concatenate([rng.normal(c, 1, (60, 2)) for c in centres])
    y = np.repeat(np.arange(3), 60)
    for output in ("linear", "softmax"):
        net = FeedForward(3, 3, output)
        net.fit(x, y, rng=np.random.default_rng(0), epochs=800, rate=0.02)
        pred = [net.predict_action(rng.normal(c, 1, (10, 2))) for c in centres for _ in range(5)]
        assert pred == [k for k in range(3) for _ in range(5)], output
    assert confusion([0, 1, 1], [0, 1, 0], 2).tolist() == [[1, 0], [1, 1]]
    with pytest.raises(ValueError, match="output"):
        FeedForward(3, 3, "sigmoid")
    with pytest.raises(ValueError, match="labels"):
        FeedForward(2).fit(x, y, rng=rng)


def _write_trials(folder, participants=(1, 2, 3), trials=3, seed=0):
    """Sensor files in check-grasps --sensors' format: three 'grasp types' that reach towards
    different targets (each object its own type here), each participant a slightly different
    hand (tip offsets scaled), the tracker's noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 3.0, 1 / HZ)
    kinds = {"cylindrical": ("cylinder", (0.0, -0.25, 0.0)), "spherical": ("box", (0.0, -0.2, 0.12)),
             "pinch": ("matchbox", (0.08, -0.2, -0.05))}
    folder.mkdir(parents=True, exist_ok=True)
    for p in participants:
        for g, (obj, target) in kinds.items():
            for k in range(trials):
                tgt = np.asarray(target) + rng.normal(0, 0.005, 3)
                pos = np.zeros((len(t), 8, 3))
                s4 = _stream(t, t0=0.3 + rng.uniform(0, 0.1), t1=2.0 + rng.uniform(0, 0.2), target=tgt,
                             finger_delay=0.1)
                s4[:, :3] = s4[:, 3:4] + (s4[:, :3] - s4[:, 3:4]) * (0.9 + 0.05 * p)
                pos[:, [0, 1, 2, 7]] = s4
                pos[:, [3, 4, 5, 6]] = s4[:, [0]]
                q = np.tile([1.0, 0, 0, 0], (len(t), 8, 1))
                meas = pos + rng.normal(0, 0.44e-3, pos.shape)
                np.savez(folder / f"{obj}_{g}__p{p}__t{k}.npz", sensor_names=np.array(
                    ["thumb_tip", "index_tip", "middle_tip", "ring_tip", "little_tip", "thumb", "wrist", "palm"]),
                    sensor_time_s=t, sensor_pos_m=pos, sensor_quat_wxyz=q, sensor_measured_pos_m=meas,
                    sensor_measured_quat_wxyz=q, participant=p, case=f"{obj}_{g}", grasp_type=g, object=obj,
                    trial=k, success=True)


def test_crbm_commands_end_to_end(tmp_path):
    """train on participants 1-2, generate from several offsets, classify participant 3: the
    files and plots appear, the model keeps its normalisation and participants, the toy's grasp
    types (targets 10 cm apart, 10 x the per-trial scatter) are recognised, and generation is
    seeded (the same command twice gives the same numbers)."""
    data = tmp_path / "sensors"
    _write_trials(data)
    model = tmp_path / "m.npz"
    assert cli_main(["crbm", "train", str(data), "-o", str(model), "--participants", "1,2", "--hidden", "20",
                     "--epochs", "30"]) == 0
    m, norm, extra = harness_crbm._load_model(model)
    assert (m.n_visible, m.n_hidden, m.order) == (12, 20, 3) and list(extra["participants"]) == [1, 2]
    assert extra["errors"].shape == (30,) and extra["errors"][-1] < extra["errors"][0]
    for run in ("g1", "g2"):
        assert cli_main(["crbm", "generate", str(model), str(data), "-o", str(tmp_path / run), "--offsets", "0,30",
                         "--gibbs", "5"]) == 0
    g1, g2 = (json.loads((tmp_path / r / "generate.json").read_text()) for r in ("g1", "g2"))
    assert g1["error_mm"] == g2["error_mm"] and g1["offsets"] == [0, 30]
    assert len(g1["actions"]) == 27 and sum(a["held_out"] for a in g1["actions"]) == 9
    assert all(np.isfinite(e) for e in g1["error_mm"]["all"]) and g1["frames_per_s"] > 0
    for png in ("trajectories.png", "offsets.png", "offset_error.png"):
        assert (tmp_path / "g1" / png).stat().st_size > 10_000
    assert cli_main(["crbm", "classify", str(model), str(data), "-o", str(tmp_path / "c")]) == 0
    c = json.loads((tmp_path / "c" / "classify.json").read_text())
    assert c["test_participants"] == [3] and c["test_actions"] == 9
    res = c["targets"]["grasp_type"]["results"]
    assert set(res) == {"crbm", "crbm_softmax", "raw_frames", "raw_trajectory"}
    assert res["crbm_softmax"]["accuracy"] == 1.0 and res["raw_trajectory"]["accuracy"] == 1.0
    assert np.array(res["crbm"]["confusion"]).sum() == 9 and len(res["crbm"]["early_accuracy"]) == 10
    for png in ("activations.png", "classes.png", "early.png"):
        assert (tmp_path / "c" / png).stat().st_size > 10_000


def test_crbm_commands_refuse_bad_input(tmp_path, capsys):
    data = tmp_path / "sensors"
    _write_trials(data, participants=(1, 2), trials=1)
    model = tmp_path / "m.npz"
    assert cli_main(["crbm", "train", str(tmp_path / "none"), "-o", str(model)]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert cli_main(["crbm", "train", str(data), str(data), "-o", str(model)]) == 2
    assert "give one folder" in capsys.readouterr().err
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    bad = tmp_path / "badset"
    bad.mkdir()
    (bad / "x.npz").write_bytes(b"not a zip")
    assert cli_main(["crbm", "train", str(bad), "-o", str(model)]) == 2
    assert "x.npz: not a sensor-stream file" in capsys.readouterr().err
    assert cli_main(["crbm", "generate", str(tmp_path / "bad.npz"), str(data), "-o", str(tmp_path / "g")]) == 2
    assert "bad.npz" in capsys.readouterr().err
    assert cli_main(["crbm", "train", str(data), "-o", str(model), "--participants", "1", "--epochs", "2",
                     "--hidden", "5"]) == 0
    capsys.readouterr()
    assert cli_main(["crbm", "classify", str(model), str(data), "-o", str(tmp_path / "c"), "--test", "1"]) == 2
    assert "trained the model" in capsys.readouterr().err
    assert cli_main(["crbm", "generate", str(model), str(data), "-o", str(tmp_path / "g"), "--offsets", "99"]) == 2
    assert "offsets must lie in" in capsys.readouterr().err
    assert cli_main(["crbm", "train", str(data), "-o", str(model), "--rate", "1e3", "--epochs", "3"]) == 2
    assert "diverged" in capsys.readouterr().err
