"""Finger synergies: PCA against NumPy's eigen-decomposition of the covariance, the local PCA on
a curved set, the training postures of check-grasps --joints against the rendered sequence's
truth, and pf-hand in the reduced space."""

import json

import numpy as np
import pytest
from conftest import REPO, write_scenario

from sim import scenario
from sim.cli import main as cli_main
from sim.dataset import Sequence
from sim.harness import synergies as harness_syn
from sim.harness.crbm import load_actions
from sim.simulate import generate, grasp_trial
from trackers.hand.synergies import LocalPCASynergies, PCASynergies, load_synergies, reconstruction_error_deg


def _planar(n, rng, noise=1e-3):
    """Postures on a 2-D plane through a mean, plus a little noise: (n, 20), and the plane."""
    mean = rng.uniform(-0.5, 0.5, 20)
    plane = np.linalg.qr(rng.normal(size=(20, 2)))[0].T  # (2, 20) orthonormal rows
    z = rng.normal(size=(n, 2)) * [0.6, 0.3]
    return mean + z @ plane + rng.normal(size=(n, 20)) * noise, plane


def test_pca_is_the_covariance_eigenbasis():
    """The components are the covariance's eigenvectors (NumPy ``eigh``, up to sign) in order of
    eigenvalue, and the spread along each is its eigenvalue's square root (1e-9: round-off)."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 20)) @ rng.normal(size=(20, 20))
    m = PCASynergies.fit(X)
    w, V = np.linalg.eigh(np.cov(X.T))
    order = np.argsort(-w)
    for k in range(5):
        assert abs(abs(float(m.basis[k] @ V[:, order[k]])) - 1) < 1e-9
        assert m.std[k] == pytest.approx(np.sqrt(w[order[k]]), rel=1e-9)


def test_two_components_rebuild_postures_on_a_plane():
    """Postures on a plane (noise 1e-3 rad): two components rebuild them to the noise; one leaves
    the second direction's spread, 0.3 rad over 20 angles, an RMS of 0.3 / sqrt(20) (closed
    form; 5 %: the sample's spread from 400 postures); 99.9 % of the variance is in the first two."""
    rng = np.random.default_rng(1)
    X, _ = _planar(400, rng)
    m = PCASynergies.fit(X)
    assert reconstruction_error_deg(m, X, 2) < np.degrees(2e-3)
    assert reconstruction_error_deg(m, X, 1) == pytest.approx(np.degrees(0.3 / np.sqrt(20)), rel=0.05)
    assert m.explained()[1] > 0.999


def test_local_pca_follows_a_curved_set_better_than_one_plane():
    """Two clusters, each on its own line (a set one line cannot hold): with one component the
    local PCA (2 clusters) rebuilds them to the noise, the global PCA does not."""
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=20), rng.normal(size=20)
    da, db = np.linalg.qr(rng.normal(size=(20, 2)))[0].T
    X = np.concatenate([a + rng.normal(size=(200, 1)) * 0.3 * da, b + rng.normal(size=(200, 1)) * 0.3 * db])
    X += rng.normal(size=X.shape) * 1e-3
    local = LocalPCASynergies.fit(X, 2, seed=0)
    assert reconstruction_error_deg(local, X, 1) < np.degrees(2e-3)
    assert reconstruction_error_deg(PCASynergies.fit(X), X, 1) > 20 * reconstruction_error_deg(local, X, 1)


def test_saved_models_load_and_a_bad_file_is_named(tmp_path):
    rng = np.random.default_rng(3)
    X, _ = _planar(100, rng)
    PCASynergies.fit(X).save(tmp_path / "p.npz")
    LocalPCASynergies.fit(X, 3).save(tmp_path / "l.npz")
    assert np.allclose(load_synergies(tmp_path / "p.npz").reconstruct(X, 3), PCASynergies.fit(X).reconstruct(X, 3))
    assert isinstance(load_synergies(tmp_path / "l.npz"), LocalPCASynergies)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz: not a synergies file"):
        load_synergies(tmp_path / "bad.npz")


@pytest.fixture(scope="module")
def short_grasp(tmp_path_factory):
    base = tmp_path_factory.mktemp("syn")
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml",
                        overrides=["subject.hand_appearance=model", "duration_s=0.5"])
    return generate(scn, base / "seq", log=lambda s: None), base


def test_check_grasps_keeps_the_joint_angles_of_the_rendered_truth(short_grasp, tmp_path):
    """The physics-only trial (check-grasps) and the rendered sequence run the same physics: the
    kept joint angles equal the sequence's hand_joints_rad at every frame (1e-9 rad)."""
    seq, _ = short_grasp
    v = grasp_trial(scenario.load(seq / "scenario.yaml"))
    gt = Sequence(seq).groundtruth
    np.testing.assert_allclose(v["joints_rad"], gt["hand_joints_rad"], atol=1e-9)

    set_file = write_scenario(tmp_path / "set.yaml", {
        "schema_version": 1, "kind": "set", "name": "tiny", "base": str(REPO / "scenarios/grasp/cylinder_cylindrical.yaml"),
        "cases": [{"name": "c", "set": {"duration_s": 0.5, "subject.hand_appearance": "model"}}],
        "grid": {"subject.participant": [1, 2]}})
    assert cli_main(["check-grasps", str(set_file), "-o", str(tmp_path / "t.csv"), "--joints", str(tmp_path / "j")]) == 0
    files = sorted((tmp_path / "j").glob("*.npz"))
    assert len(files) == 2
    with np.load(files[0]) as z:
        assert z["joints_rad"].shape == (15, 20) and int(z["participant"]) == 1
        np.testing.assert_allclose(z["joints_rad"], gt["hand_joints_rad"], atol=1e-9)
    q, count = harness_syn.load_joints(tmp_path / "j", {2})
    assert count == {2: 1} and q.shape == (15, 20)
    with pytest.raises(ValueError, match="overlap"):
        harness_syn.evaluate(tmp_path / "j", tmp_path / "e", train=[1, 2], test=[2])


def test_check_grasps_keeps_the_sensor_stream_of_the_rendered_truth(short_grasp, tmp_path):
    """check-grasps --sensors keeps the trial's 240 Hz tracker-sensor stream: the same samples,
    true and measured (the same noise draws), as the rendered sequence's groundtruth."""
    seq, _ = short_grasp
    gt = Sequence(seq).groundtruth
    set_file = write_scenario(tmp_path / "set.yaml", {
        "schema_version": 1, "kind": "set", "name": "tiny", "base": str(REPO / "scenarios/grasp/cylinder_cylindrical.yaml"),
        "cases": [{"name": "c", "set": {"duration_s": 0.5, "subject.hand_appearance": "model"}}]})
    assert cli_main(["check-grasps", str(set_file), "-o", str(tmp_path / "t.csv"), "--sensors", str(tmp_path / "s")]) == 0
    (f,) = sorted((tmp_path / "s").glob("*.npz"))
    with np.load(f) as z:
        for k in ("sensor_time_s", "sensor_pos_m", "sensor_measured_pos_m", "sensor_measured_quat_wxyz"):
            np.testing.assert_allclose(z[k], gt[k], atol=1e-12, err_msg=k)
        assert z["sensor_pos_m"].shape[1:] == (8, 3) and str(z["object"]) == "cylinder"
        assert list(z["sensor_names"]) == list(gt["sensor_names"]) and str(z["grasp_type"]) == "cylindrical"
    # the cRBM's data reader gets the same action from the sensor file and from the rendered set
    (a,) = load_actions(tmp_path / "s")
    (b,) = load_actions(short_grasp[1])
    np.testing.assert_allclose(a["frames"], b["frames"], atol=1e-12)
    assert a["frames"].shape == (100, 12) and a["window_s"] == b["window_s"]
    assert all(a[k] == b[k] for k in ("participant", "grasp_type", "object", "trial", "success"))


def test_pf_hand_in_the_synergies_space(short_grasp, tmp_path):
    """pf-hand with 4 synergies (a PCA of postures from other participants' grasp programs:
    here the open hand and the grasp pre-shapes of this trial's frames, participant 2's)
    tracks the half second within 25 mm at the fingertips (measured: under 10 mm), and refuses
    a local-PCA model, which has no single subspace to search."""
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from trackers.catalog import get_tracker

    seq, base = short_grasp
    scn = scenario.load(REPO / "scenarios/grasp/cylinder_cylindrical.yaml", overrides=["subject.participant=2"])
    q = grasp_trial(scn)["joints_rad"]
    PCASynergies.fit(q).save(tmp_path / "pca.npz")
    res = track("pf-hand", seq, tmp_path / "r.json", params={"synergies": str(tmp_path / "pca.npz"), "components": 4})
    assert json.loads(res.read_text())["params"]["components"] == 4
    s = score(res, tmp_path / "s")
    assert s["lost_frames"] == 0 and s["fingertip_error_mean_mm"] < 25, s["fingertip_error_mean_mm"]
    LocalPCASynergies.fit(q, 2).save(tmp_path / "local.npz")
    with pytest.raises(ValueError, match="needs a PCA model"):
        get_tracker("pf-hand", synergies=str(tmp_path / "local.npz"))


def test_the_refinement_in_the_synergies_space_stays_in_it_and_finds_a_peak_in_it(tmp_path):
    """With synergies, pf-hand's refinement ascends over the palm and the k coefficients:
    ``2 (6 + k) + 4`` poses an iteration, the fingers always ``mean + c @ basis`` (clipped), and
    on a concave objective whose peak lies in that space (a quadratic in the 26 coordinates) it
    gets to the peak."""
    from trackers.catalog import get_tracker

    rng = np.random.default_rng(3)
    PCASynergies.fit(rng.normal(0.6, 0.2, size=(200, 20)) * rng.uniform(0.2, 1.0, 20)).save(tmp_path / "pca.npz")
    pf = get_tracker("pf-hand", synergies=str(tmp_path / "pca.npz"), components=4, pivot_m=0.0, refine=25)
    B, sig = pf.synergy
    mean = np.r_[0.1, 0.2, 0.5, 0.05, -0.1, 0.2, np.asarray(pf.limits).mean(1)]  # mid-range fingers
    c_true = 2.0 * sig * np.array([1.0, -0.5, 0.8, -1.0])  # two noise steps along each component
    peak = mean.copy()
    peak[:6] += np.r_[0.003, -0.002, 0.004, 0.02, -0.03, 0.01]
    peak[6:] = mean[6:] + c_true @ B
    assert np.allclose(pf.clip(peak[6:]), peak[6:])  # the peak is inside the joint limits
    scale = np.r_[[1 / 0.004] * 3, [1 / 0.04] * 3, [1 / 0.08] * 20]
    seen = []

    def loglik(ev, P, part):
        seen.append(P.copy())
        return -(((P - peak) * scale) ** 2).sum(1)

    pf._loglik = loglik
    r = pf._refine_in_synergies(None, mean, pf.params)
    k = len(sig)
    assert r["evaluations"] == 1 + 25 * (2 * (6 + k) + 4)
    fingers = np.vstack(seen)[:, 6:] - mean[6:]
    coeff, *_ = np.linalg.lstsq(B.T, fingers.T, rcond=None)
    np.testing.assert_allclose(coeff.T @ B, fingers, atol=1e-9)  # every pose tried is in the subspace
    # the step halves to 1/2^25 of a noise step: the peak to a fraction of a noise step
    np.testing.assert_allclose(r["x"], peak, atol=1e-3 * 0.08)
    assert r["value"] >= r["start"]


def test_synergies_cli_errors_name_what_is_wrong(tmp_path, capsys):
    assert cli_main(["synergies", "learn", str(tmp_path / "none"), "-o", str(tmp_path / "m.npz")]) != 0
    assert "no joint-angle files" in capsys.readouterr().err


def test_the_residual_prior_is_the_gaussian_off_the_first_components(tmp_path):
    """pf-hand's ``residual_prior`` (module docstring, "Synergies"): for postures drawn from a
    Gaussian, the prior's log-density equals the full 20-D Gaussian's (the sample covariance's
    inverse, NumPy) less its part along the first ``components`` directions (the covariance's
    eigenvectors, ``eigh``), up to a constant (1e-6 relative: round-off over 20 dimensions);
    it is 0 on the subspace; a direction whose training spread is under
    :data:`trackers.hand.pf_hand.RESIDUAL_FLOOR_RAD` is scored with the floor; ``_loglik`` adds
    it, weighted; and it needs synergies."""
    from trackers.catalog import get_tracker
    from trackers.hand.pf_hand import RESIDUAL_FLOOR_RAD

    rng = np.random.default_rng(4)
    A = rng.normal(size=(20, 20)) * np.linspace(0.4, 0.03, 20)  # spreads all above the floor
    X = rng.normal(0.5, 1.0, size=(3000, 20)) @ A
    PCASynergies.fit(X).save(tmp_path / "pca.npz")
    k = 4
    pf = get_tracker("pf-hand", synergies=str(tmp_path / "pca.npz"), components=k, residual_prior=2.0)
    m = load_synergies(tmp_path / "pca.npz")
    assert (m.std > RESIDUAL_FLOOR_RAD).all()
    C = np.cov(X.T)
    w, V = np.linalg.eigh(C)
    top = V[:, np.argsort(-w)[:k]]
    q = X[:5] + rng.normal(size=(5, 20)) * 0.05
    d = q - X.mean(0)
    full = -0.5 * np.einsum("ni,ij,nj->n", d, np.linalg.inv(C), d)
    along = -0.5 * (((d @ top) ** 2) / np.sort(w)[::-1][:k]).sum(1)
    np.testing.assert_allclose(pf.residual_logprior(q), full - along, rtol=1e-6)
    on = m.mean + rng.normal(size=(3, k)) @ m.basis[:k]
    np.testing.assert_allclose(pf.residual_logprior(on), 0.0, atol=1e-12)

    class Flat:  # an image likelihood that says nothing: what is left is the weighted prior
        def loglik(self, ev, joints, W, part=None):
            return np.zeros(len(joints))

    pf.likelihood, pf.R0 = Flat(), np.eye(3)
    P = np.column_stack([np.zeros((5, 6)), q])
    np.testing.assert_allclose(pf._loglik(None, P, None), 2.0 * pf.residual_logprior(q))

    m.std[-1] = RESIDUAL_FLOOR_RAD / 10  # a direction the training hardly spread along
    m.save(tmp_path / "thin.npz")
    thin = get_tracker("pf-hand", synergies=str(tmp_path / "thin.npz"), components=k, residual_prior=1.0)
    off = m.mean + 0.02 * m.basis[-1]
    assert thin.residual_logprior(off[None])[0] == pytest.approx(-0.5 * (0.02 / RESIDUAL_FLOOR_RAD) ** 2)
    with pytest.raises(ValueError, match="residual_prior needs synergies"):
        get_tracker("pf-hand", residual_prior=1.0)
