"""trackers.filters against the closed form: the exact Gaussian posterior of a linear-Gaussian
problem, computed by conditioning the joint Gaussian of all states and observations."""

import numpy as np
import pytest

from trackers.filters import particle as pf
from sim.harness.metrics import consistency
from trackers.filters.consistency import chi2_bounds, integrated_autocorrelation, nees, nis, time_average_bounds
from trackers.filters.covariance import FilterError, guard
from trackers.filters.kalman import Gaussian, ekf_predict, ekf_update, kf_predict, kf_update
from trackers.filters.ukf import error_covariance, julier_weights, merwe_weights, sigma_points, ukf_predict, ukf_update


def _problem(rng, n=4, m=2, steps=6):
    """A random stable linear-Gaussian system and one simulated run."""
    A = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    H = rng.normal(size=(m, n))
    Qh = rng.normal(size=(n, n)) * 0.1
    Q = Qh @ Qh.T + 0.01 * np.eye(n)
    Rh = rng.normal(size=(m, m)) * 0.2
    R = Rh @ Rh.T + 0.05 * np.eye(m)
    x0, P0 = rng.normal(size=n), np.eye(n) * 0.5
    x = rng.multivariate_normal(x0, P0)
    zs = []
    for _ in range(steps):
        x = A @ x + rng.multivariate_normal(np.zeros(n), Q)
        zs.append(H @ x + rng.multivariate_normal(np.zeros(m), R))
    return A, H, Q, R, x0, P0, np.array(zs)


def _exact_posterior(A, H, Q, R, x0, P0, zs):
    """p(x_k | z_1..k) of the last state by conditioning the joint Gaussian of
    (x_0..x_k, z_1..z_k): the closed form the Kalman filter must reproduce."""
    n, k = len(x0), len(zs)
    # states x_1..x_k as a linear map of (x_0, q_1..q_k): x_j = A^j x_0 + sum_i A^(j-i) q_i
    mean_x = np.zeros((k, n))
    blocks = []
    for j in range(1, k + 1):
        row = [np.linalg.matrix_power(A, j)] + [np.linalg.matrix_power(A, j - i) if i <= j else np.zeros((n, n))
                                               for i in range(1, k + 1)]
        blocks.append(np.hstack(row))
        mean_x[j - 1] = np.linalg.matrix_power(A, j) @ x0
    T = np.vstack(blocks)
    base = np.zeros(((k + 1) * n, (k + 1) * n))
    base[:n, :n] = P0
    for i in range(k):
        base[(i + 1) * n:(i + 2) * n, (i + 1) * n:(i + 2) * n] = Q
    Cx = T @ base @ T.T
    Hb = np.kron(np.eye(k), H)
    Cz = Hb @ Cx @ Hb.T + np.kron(np.eye(k), R)
    Cxz = Cx @ Hb.T
    mx, mz = mean_x.ravel(), Hb @ mean_x.ravel()
    G = Cxz @ np.linalg.inv(Cz)
    post_m = mx + G @ (zs.ravel() - mz)
    post_C = Cx - G @ Cxz.T
    return post_m[-n:], post_C[-n:, -n:]


@pytest.mark.parametrize("seed", range(5))
def test_kf_ekf_and_ukf_reproduce_the_closed_form_posterior(seed):
    """On a linear-Gaussian problem all three filters give the exact posterior to 1e-10:
    the KF by construction, the EKF because its linearisation is exact, the UKF because the
    unscented transform is exact for linear maps (both sigma-point families)."""
    A, H, Q, R, x0, P0, zs = _problem(np.random.default_rng(seed))
    m_ref, P_ref = _exact_posterior(A, H, Q, R, x0, P0, zs)
    n = len(x0)
    runs = {"kf": Gaussian(x0, P0), "kf_3.91": Gaussian(x0, P0), "ekf": Gaussian(x0, P0),
            "ukf_julier": Gaussian(x0, P0), "ukf_merwe": Gaussian(x0, P0)}
    wj, wm = julier_weights(n, 3 - n + 0.5), merwe_weights(n, alpha=0.5)
    for z in zs:
        g = kf_predict(runs["kf"], A, Q)
        runs["kf"] = kf_update(g, z, H, R=R)[0]
        g = kf_predict(runs["kf_3.91"], A, Q)
        runs["kf_3.91"] = kf_update(g, z, H, R=R, joseph=False)[0]
        g = ekf_predict(runs["ekf"], lambda x: A @ x, lambda x: A, Q=Q)
        runs["ekf"] = ekf_update(g, z, lambda x: H @ x, Hj=lambda x: H, R=R)[0]
        for key, w in (("ukf_julier", wj), ("ukf_merwe", wm)):
            g, _ = ukf_predict(runs[key], lambda X: X @ A.T, Q, w=w)
            runs[key] = ukf_update(g, z, lambda X: X @ H.T, R=R, w=w)[0]
    for key, g in runs.items():
        assert np.abs(g.mean - m_ref).max() < 1e-10, key
        assert np.abs(g.cov - P_ref).max() < 1e-10, key


def test_particle_filter_agrees_with_the_kalman_filter_within_monte_carlo_error():
    """SIR with each resampling scheme on a 2-D linear-Gaussian problem: the weighted mean is
    within 5 standard errors (posterior sd / sqrt(ESS), with ESS the smallest seen) of the
    Kalman mean at every step, and the weighted covariance within 15 %."""
    rng = np.random.default_rng(1)
    A, H, Q, R, x0, P0, zs = _problem(rng, n=2, m=1, steps=8)
    for scheme in pf.RESAMPLERS:
        prng = np.random.default_rng(2)
        N = 20000
        parts = prng.multivariate_normal(x0, P0, N)
        logw = np.full(N, -np.log(N))
        g = Gaussian(x0, P0)
        Ri = np.linalg.inv(R)
        for z in zs:
            parts, logw, _ = pf.sir_step(
                parts, logw, lambda p, r: p @ A.T + r.multivariate_normal(np.zeros(2), Q, len(p)),
                loglik=lambda p: -0.5 * np.einsum("ni,ij,nj->n", z - p @ H.T, Ri, z - p @ H.T), rng=prng, resample=scheme)
            g = kf_update(kf_predict(g, A, Q), z, H, R=R)[0]
            mean, cov = pf.weighted_mean_cov(parts, logw)
            se = np.sqrt(np.diag(g.cov) / (0.3 * N))
            assert (np.abs(mean - g.mean) < 5 * se).all(), scheme
            assert np.abs(np.diag(cov) / np.diag(g.cov) - 1).max() < 0.15, scheme


def _track_runs(q_scale, runs=100, steps=100):
    """NEES and NIS of the KF over seeded runs of a constant-velocity target; the filter
    assumes process noise ``q_scale`` times the true one."""
    dt = 0.1
    A = np.array([[1, dt], [0, 1.0]])
    Q = 0.5 * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    H = np.array([[1.0, 0]])
    R = np.array([[0.04]])
    E, V = np.zeros((runs, steps)), np.zeros((runs, steps))
    for r in range(runs):
        rng = np.random.default_rng(1000 + r)
        x = np.array([0.0, 1.0])
        g = Gaussian(np.array([0.0, 1.0]), np.diag([0.01, 0.01]))
        x = rng.multivariate_normal(g.mean, g.cov)
        for k in range(steps):
            x = A @ x + rng.multivariate_normal(np.zeros(2), Q)
            z = H @ x + rng.normal(0, 0.2, 1)
            g, inn = kf_update(kf_predict(g, A, q_scale * Q), z, H, R=R)
            E[r, k] = nees(x - g.mean, g.cov)
            V[r, k] = nis(inn.v, inn.S)
    return E.mean(0), V.mean(0)


def test_nees_and_nis_stay_inside_the_chi_square_bounds_and_a_mistuned_filter_fails():
    """Averaged over 100 seeded runs, NEES (2 dof) and NIS (1 dof) lie inside the 95 %
    bounds on at least 93 % of 100 steps (95 % expected; neighbouring steps share their runs,
    so the share varies by a few per cent with the seeds); with the process noise underestimated 100-fold
    the filter is overconfident and fails the same test."""
    lo2, hi2 = chi2_bounds(2, 100)
    lo1, hi1 = chi2_bounds(1, 100)
    e, v = _track_runs(1.0)
    assert ((e > lo2) & (e < hi2)).mean() >= 0.93
    assert ((v > lo1) & (v < hi1)).mean() >= 0.93
    e, v = _track_runs(0.01)
    assert ((e > lo2) & (e < hi2)).mean() < 0.5


def _ar1_nees_runs(phi: float, runs: int, steps: int, rng) -> np.ndarray:
    """(runs, steps) the NEES of 6-D errors that are an AR(1) process of coefficient ``phi``
    with unit stationary covariance: a consistent filter's errors, correlated in time."""
    x = rng.normal(size=(runs, 6))
    out = np.empty((runs, steps))
    for k in range(steps):
        x = phi * x + np.sqrt(1 - phi ** 2) * rng.normal(size=(runs, 6))
        out[:, k] = (x ** 2).sum(1)
    return out


def test_one_runs_time_averaged_nees_gets_an_interval_widened_by_its_correlation():
    """Consistent errors correlated over frames (AR(1), phi 0.9: the NEES's autocorrelation
    phi^(2k), tau = (1 + phi^2) / (1 - phi^2) = 9.5): counted as independent frames, 200 frames'
    mean NEES falls outside its 95 % interval in about half of the runs; with the interval
    widened by the series' own tau, in about a tenth (the estimated tau comes out low, 7.9, over
    200 frames: the tolerance of 0.2 allows for that and for 300 runs' binomial scatter, 1.7 %),
    and not much wider than it should be (at least 2 % outside, the median tau within 6-11).
    Independent frames keep the plain interval's 5 %; a covariance half the errors' (mean NEES
    12) is found overconfident in every run."""
    rng = np.random.default_rng(7)
    assert integrated_autocorrelation(np.ones(50)) == 1.0 and integrated_autocorrelation([1.0, 2.0]) == 1.0
    for phi, plain_at_least, widened_at_most in ((0.9, 0.4, 0.2), (0.0, 0.0, 0.09)):
        E = _ar1_nees_runs(phi, 300, 200, rng)
        outside, taus = {True: 0, False: 0}, []
        for v in E:
            for corr in outside:
                lo, hi, tau = time_average_bounds(v, [6] * len(v), correlated=corr)
                outside[corr] += not lo <= v.mean() / 6 <= hi
                taus += [tau] if corr else []
        assert outside[False] / len(E) >= plain_at_least
        assert outside[True] / len(E) <= widened_at_most
        if phi:  # not wider than it should be: some runs still fall outside, and tau is near 9.5
            assert outside[True] / len(E) >= 0.02 and 6.0 <= np.median(taus) <= 11.0
        else:
            assert np.median(taus) < 1.5
    lo, hi, tau = time_average_bounds(E[0], [6] * 200, correlated=False)
    assert tau == 1.0 and (6 * lo, 6 * hi) == pytest.approx(chi2_bounds(6, 200))  # that one is per run, not per dof
    E = _ar1_nees_runs(0.9, 100, 200, rng) * 2.0
    assert all(v.mean() / 6 > time_average_bounds(v, [6] * 200)[1] for v in E)
    # the scorer's verdict: frames without a value are left out of the series
    mean, verdict, _ = consistency([*E[0], None, float("nan")], [6] * 202, correlated=True)
    assert mean == pytest.approx(E[0].sum() / 1200) and verdict == "overconfident"


def test_degenerate_covariances_and_extreme_likelihoods_give_finite_results_or_clear_errors():
    # a singular (rank-1) covariance is repaired, not passed on
    P = np.outer([1.0, 2.0], [1.0, 2.0])
    G = guard(P)
    assert np.all(np.isfinite(G)) and np.linalg.eigvalsh(G).min() > 0
    g = Gaussian(np.zeros(2), P)
    x = sigma_points(g, julier_weights(2, 1.0))
    assert np.isfinite(x).all()
    g2, _ = ukf_update(ukf_predict(g, lambda X: X, np.zeros((2, 2)), w=julier_weights(2, 1.0))[0], np.array([1.0]),
                       lambda X: X[..., :1], R=np.array([[1e-12]]), w=julier_weights(2, 1.0))
    assert np.isfinite(g2.mean).all() and np.isfinite(g2.cov).all()
    # NaN in the input is a clear error, never a silent NaN
    with pytest.raises(FilterError, match="kf_update: non-finite"):
        kf_update(Gaussian(np.zeros(2), np.eye(2)), np.array([np.nan]), np.ones((1, 2)), R=np.eye(1))
    # log-likelihoods of -1000 for every particle: finite, uniform weights
    lw = pf.normalise_log_weights(np.full(10, -1000.0))
    assert np.allclose(np.exp(lw), 0.1)
    lw = pf.normalise_log_weights(np.array([-1000.0, -1001.0, -np.inf]))
    assert np.isfinite(lw[:2]).all() and np.exp(lw).sum() == pytest.approx(1.0)
    with pytest.raises(FilterError, match="zero likelihood"):
        pf.normalise_log_weights(np.full(3, -np.inf))


def test_resamplers_keep_the_weights_in_expectation():
    """Each scheme draws particle i about N w_i times: systematic within one copy of N w_i,
    stratified within two (a particle's weight spans at most two strata more than its
    share), residual at least floor(N w_i) times (its deterministic part) and multinomial
    within 5 binomial sd."""
    rng = np.random.default_rng(0)
    w = rng.random(50) ** 3
    w /= w.sum()
    N = len(w)
    for name, fn in pf.RESAMPLERS.items():
        counts = np.bincount(fn(w, np.random.default_rng(3)), minlength=N)
        assert counts.sum() == N
        if name in ("multinomial", "residual"):
            assert (np.abs(counts - N * w) <= 5 * np.sqrt(N * w * (1 - w)) + 1).all(), name
            if name == "residual":
                assert (counts >= np.floor(N * w)).all()
        else:
            assert (np.abs(counts - N * w) < (2 if name == "stratified" else 1) + 1e-9).all(), name


def test_annealing_finds_the_main_peak_of_a_two_peaked_likelihood():
    """A narrow main peak at 3 (sd 2 cm, 94 % of the posterior mass) and a broad lesser one at
    -2, 500 particles spread over [-4, 4]: after 5 annealing layers most of the weight sits
    on the main peak carried by many distinct particles (ESS ~50); one plain weighting
    (a single layer, beta = 1) hits the peak with a handful (ESS ~5)."""
    def loglik(x):
        a = -0.5 * ((x[:, 0] - 3.0) / 0.02) ** 2
        b = -0.5 * ((x[:, 0] + 2.0) / 0.5) ** 2 - 6.0
        return np.logaddexp(a, b)

    start = np.random.default_rng(0).uniform(-4, 4, (500, 1))
    out = {}
    for layers, betas, noise in ((5, [0.01, 0.03, 0.1, 0.3, 1.0], [0.3, 0.15, 0.07, 0.03, 0.0]), (1, [1.0], [0.0])):
        x, lw = pf.annealed_step(start, lambda p, r: p, loglik, rng=np.random.default_rng(10), betas=betas,
                                 noise_scales=noise)
        w = np.exp(lw)
        out[layers] = (w[np.abs(x[:, 0] - 3) < 0.06].sum(), 1 / (w ** 2).sum())
    assert out[5][0] > 0.9 and out[5][1] > 3 * out[1][1]
    with pytest.raises(ValueError, match="increase and end at 1"):
        pf.annealed_step(start, lambda p, r: p, loglik, rng=np.random.default_rng(0), betas=[0.5, 0.2], noise_scales=[0.1, 0.1])


def test_the_ukf_matches_filterpy_on_a_nonlinear_problem():
    """Range and bearing of a target moving on a curve (nonlinear h), 20 steps: our UKF with
    scaled sigma points, fresh points drawn from the predicted Gaussian for the update (as
    FilterPy does), equals FilterPy's UnscentedKalmanFilter, an independent implementation
    of the same algorithm, to 1e-9 (FilterPy is a test dependency only)."""
    fp = pytest.importorskip("filterpy.kalman")
    dt = 0.1

    def fx(x, dt_=dt):
        return np.array([x[0] + dt_ * x[2], x[1] + dt_ * x[3], x[2] * np.cos(0.1) - x[3] * np.sin(0.1),
                         x[2] * np.sin(0.1) + x[3] * np.cos(0.1)])

    def hx(x):
        return np.array([np.hypot(x[0], x[1]), np.arctan2(x[1], x[0])])

    Q, R = np.eye(4) * 1e-3, np.diag([0.01, 1e-4])
    pts = fp.MerweScaledSigmaPoints(4, alpha=0.3, beta=2.0, kappa=0.0)
    ref = fp.UnscentedKalmanFilter(dim_x=4, dim_z=2, dt=dt, hx=hx, fx=fx, points=pts)
    ref.x, ref.P, ref.Q, ref.R = np.array([5.0, 1.0, 0.2, 0.5]), np.eye(4) * 0.1, Q, R
    w = merwe_weights(4, alpha=0.3, beta=2.0, kappa=0.0)
    g = Gaussian(ref.x.copy(), ref.P.copy())
    rng = np.random.default_rng(0)
    x = ref.x.copy()
    for _ in range(20):
        x = fx(x)
        z = hx(x) + rng.normal(0, [0.1, 0.01])
        ref.predict()
        ref.update(z)
        g, X = ukf_predict(g, lambda S: np.stack([fx(s) for s in S.reshape(-1, 4)]).reshape(S.shape), Q, w=w)
        g, _ = ukf_update(g, z, lambda S: np.stack([hx(s) for s in S.reshape(-1, 4)]).reshape(S.shape[:-1] + (2,)),
                          R=R, w=w)
        assert np.abs(g.mean - ref.x).max() < 1e-9 and np.abs(g.cov - ref.P).max() < 1e-9


def test_angle_residual_hooks_take_the_short_way_round():
    """A bearing measured at -179 degrees of a state predicted at +179 degrees: with the
    wrapping residual the UKF moves the estimate 2 degrees across the +-180 seam; without
    it the innovation is -358 degrees and the estimate is thrown to the other side."""
    wrap = lambda a, b: (a - b + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    w = julier_weights(1, 2.0)
    g = Gaussian(np.array([np.radians(179.0)]), np.array([[np.radians(2.0) ** 2]]))
    z = np.array([np.radians(-179.0)])
    R = np.array([[np.radians(2.0) ** 2]])
    good, _ = ukf_update(g, z, lambda X: X, R=R, w=w, residual_z=wrap)
    bad, _ = ukf_update(g, z, lambda X: X, R=R, w=w)
    assert abs(np.degrees(wrap(good.mean, np.radians(180.0)))[0]) < 0.01  # halfway: on the seam
    assert abs(np.degrees(bad.mean[0])) < 5  # dragged through zero, the long way


def test_kalman_filter_smoother_and_loglik_against_pykalman_robot_data():
    """pykalman's robot data set ships filtered and smoothed means and covariances and the
    log-likelihoods of its EM run, computed independently (in MATLAB); our sequence filter,
    RTS smoother and log-likelihood reproduce them to rounding (1e-9 relative: 500 steps of
    5x5 algebra), its masked observation included."""
    datasets = pytest.importorskip("pykalman.datasets")
    from trackers.filters.kalman import kf_filter, rts_smooth

    d = datasets.load_robot()
    model = dict(A=d.transition_matrix, H=d.observation_matrix, u=d.transition_offsets, d=d.observation_offset,
                 x0=d.initial_state_mean, P0=d.initial_state_covariance)
    run = kf_filter(d.observations, Q=d.transition_covariance, R=d.observation_covariance, **model)
    fm = np.array([g.mean for g in run.filtered])
    fc = np.array([g.cov for g in run.filtered])
    assert np.allclose(fm, d.filtered_state_means, rtol=1e-9, atol=1e-9)
    assert np.allclose(fc, d.filtered_state_covariances, rtol=1e-9, atol=1e-12)
    sm = rts_smooth(run, d.transition_matrix)
    assert np.allclose([g.mean for g in sm], d.smoothed_state_means, rtol=1e-9, atol=1e-9)
    assert np.allclose([g.cov for g in sm], d.smoothed_state_covariances, rtol=1e-9, atol=1e-12)
    missing = np.ma.getmaskarray(d.observations).any(1)
    assert missing.sum() >= 1 and np.array_equal(run.logliks == 0, missing)  # a masked step only predicts
    # EM's first log-likelihood is that of the initial covariances
    first = kf_filter(d.observations, Q=d.initial_transition_covariance, R=d.initial_observation_covariance, **model)
    assert first.loglik == pytest.approx(float(d.loglikelihoods[0]), rel=1e-10)


def test_update_loglik_is_the_gaussian_density_and_the_ekf_takes_constant_jacobians():
    """The innovation's log-likelihood equals SciPy's multivariate normal log-density; an EKF
    given constant matrices is the linear filter exactly."""
    from scipy.stats import multivariate_normal

    from trackers.filters.kalman import ekf_predict, ekf_update

    rng = np.random.default_rng(3)
    A = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    H = rng.normal(size=(2, 4))
    Q, R = np.diag([0.1, 0.2, 0.1, 0.3]), np.diag([0.5, 0.4])
    g = Gaussian(rng.normal(size=4), np.eye(4))
    z = rng.normal(size=2)
    kp = kf_predict(g, A, Q)
    ku, inn = kf_update(kp, z, H, R=R)
    assert inn.loglik == pytest.approx(multivariate_normal(H @ kp.mean, inn.S).logpdf(z), rel=1e-12)
    ep = ekf_predict(g, lambda x: A @ x, A, Q=Q)
    eu, einn = ekf_update(ep, z, lambda x: H @ x, Hj=H, R=R)
    assert np.allclose(ep.cov, kp.cov, atol=0) and np.allclose(eu.mean, ku.mean, atol=1e-15)
    assert einn.loglik == pytest.approx(inn.loglik, rel=1e-15)


def test_ukf_update_with_a_true_noise_gives_the_joseph_covariance():
    """A linear model (the UKF is then exact): the gain of the assumed noise R, the covariance
    under the true noise R_true is the Joseph form (I - K H) P (I - K H)^T + K R_true K^T in
    closed form; the mean is the update's."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(4, 4))
    P = A @ A.T + np.eye(4)
    g = Gaussian(rng.normal(size=4), P)
    H = rng.normal(size=(6, 4))
    R, R_true = np.eye(6) * 0.5, np.eye(6) * 3.0
    z = rng.normal(size=6)
    w = julier_weights(4, 0.0)
    plain, _ = ukf_update(g, z, lambda X: X @ H.T, R=R, w=w)
    honest, _ = ukf_update(g, z, lambda X: X @ H.T, R=R, w=w, R_true=R_true)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    I_KH = np.eye(4) - K @ H
    assert np.allclose(honest.mean, plain.mean)
    assert np.allclose(honest.cov, I_KH @ P @ I_KH.T + K @ R_true @ K.T, atol=1e-9)


def test_the_error_covariance_of_a_mis_specified_filter_is_the_closed_form_and_matches_monte_carlo():
    """A linear model: the gain of the filter's own P and R applied when the error before the
    update has covariance P_err and the noise is R_true. Closed form: (I - K H) P_err
    (I - K H)^T + K R_true K^T with K = P H^T (H P H^T + R)^-1; with P_err = P and R_true = R
    it is the filter's own covariance. And by simulation: 20,000 draws of the prior error and of
    the noise, the sample covariance of the updated error within 5 % (a covariance estimated
    from N draws has a relative standard error about sqrt(2 / N) = 1 %)."""
    rng = np.random.default_rng(11)
    A = rng.normal(size=(4, 4))
    P = A @ A.T + np.eye(4)
    B = rng.normal(size=(4, 4))
    P_err = B @ B.T + 2 * np.eye(4)
    g = Gaussian(rng.normal(size=4), P)
    H = rng.normal(size=(6, 4))
    R, R_true = np.eye(6) * 0.5, np.eye(6) * 3.0
    w = julier_weights(4, 0.0)
    X = sigma_points(g, w)
    Z = X @ H.T
    got = error_covariance(P_err, g, X, Z, R=R, R_true=R_true, w=w)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    I_KH = np.eye(4) - K @ H
    assert np.allclose(got, I_KH @ P_err @ I_KH.T + K @ R_true @ K.T, atol=1e-9)
    own, _ = ukf_update(g, rng.normal(size=6), lambda X: X @ H.T, R=R, w=w)
    assert np.allclose(error_covariance(P, g, X, Z, R=R, R_true=R, w=w), own.cov, atol=1e-9)
    e0 = rng.multivariate_normal(np.zeros(4), P_err, size=20000)
    v = rng.multivariate_normal(np.zeros(6), R_true, size=20000)
    e1 = e0 - (e0 @ H.T + v) @ K.T  # x_hat - x after the update, the prior error e0
    assert np.allclose(np.cov(e1.T), got, rtol=0.05, atol=0.05 * np.abs(got).max())


def test_the_correlation_time_of_an_ar1_sequence():
    """Residuals r_k = rho r_{k-1} + e_k have the integrated autocorrelation (1 + rho) / (1 - rho)
    (9 for rho = 0.8); independent ones 1. 20,000 samples in 10 runs: the estimate within 10 %."""
    from trackers.hand.edge_measurement import correlation_time

    rng = np.random.default_rng(5)
    runs = []
    for _ in range(10):
        r = np.zeros(2000)
        e = rng.normal(size=2000)
        for k in range(1, 2000):
            r[k] = 0.8 * r[k - 1] + e[k]
        runs.append(r)
    assert correlation_time(np.concatenate(runs), [2000] * 10, max_lag=60) == pytest.approx(9.0, rel=0.1)
    assert correlation_time(rng.normal(size=5000), [5000]) == pytest.approx(1.0, abs=0.1)


def test_the_noise_history_pools_the_residual_statistics_over_frames():
    """NoiseHistory: frames of 150 AR(1) edge residuals (rho 0.6, unit innovations: variance
    1 / (1 - 0.36) = 1.5625 px^2, integrated autocorrelation (1 + 0.6) / (1 - 0.6) = 4, the
    closed forms). One frame's estimate of the inflated variance tau * mean(r^2) = 6.25 px^2
    scatters (its spread over 200 frames above 25 % of the value); pooled with memory 0.99 the last 100
    frames' estimates lie within 15 % of it (from frame 100 on the pooled weight is 63 frames or
    more of 150 residuals: the estimate's standard error about 6 %, and it runs about 2.5 % low,
    the lags' truncation and the runs' ends: 15 % is over two standard errors). After the noise
    doubles (the residuals times 2) the pool forgets the past: 300 frames later within 15 % of
    four times the value (a pool that never forgot would give 2.8 times). Memory 0 gives
    the frame's own statistics (inflated_noise without a history), each part of the hand is
    pooled under its own key, and a memory outside [0, 1) is refused."""
    from scipy.signal import lfilter

    from trackers.hand.edge_measurement import EdgeMeasurement, NoiseHistory, inflated_noise, inflated_noise_by_part

    rng = np.random.default_rng(11)
    truth = 4.0 * 1.5625
    pooled, single, zero = NoiseHistory(0.99), [], NoiseHistory(0.0)
    est = []
    for _ in range(200):
        r = lfilter([1.0], [1, -0.6], rng.normal(size=160))[10:]  # started 10 samples early: stationary
        m = EdgeMeasurement(r, [(None, np.arange(150), None, None, 150)])
        one = inflated_noise(m, r, 0.5)[0]
        single.append(one)
        assert inflated_noise(m, r, 0.5, history=zero)[0] == pytest.approx(one, rel=1e-12)
        est.append(inflated_noise(m, r, 0.5, history=pooled)[0])
    assert np.std(single) > 0.25 * truth
    assert np.allclose(est[100:], truth, rtol=0.15)
    for _ in range(300):
        r = 2 * lfilter([1.0], [1, -0.6], rng.normal(size=160))[10:]
        last = inflated_noise(EdgeMeasurement(r, [(None, np.arange(150), None, None, 150)]), r, 0.5, history=pooled)[0]
    assert last == pytest.approx(4 * truth, rel=0.15)

    # parts: a white part (1 px) and the AR(1) part pooled apart, each to its own value
    parts = NoiseHistory(0.99)
    for _ in range(150):
        a = rng.normal(size=150)
        b = lfilter([1.0], [1, -0.6], rng.normal(size=160))[10:]
        z = np.r_[a, b]
        m = EdgeMeasurement(z, [(None, np.arange(300), None, None, 300)])
        var = inflated_noise_by_part(m, z, 0.5, np.r_[np.zeros(150, int), np.ones(150, int)], history=parts)
    assert var[0] == pytest.approx(1.0, rel=0.15) and var[-1] == pytest.approx(truth, rel=0.15)
    with pytest.raises(ValueError, match="memory"):
        NoiseHistory(1.0)


def test_the_memory_factor_of_an_averaging_filter_under_repeating_errors():
    """An exponentially weighted average x_t = a x_{t-1} + (1 - a) e_t of AR(1) errors (lag-1
    correlation rho): the variance of x over its variance under independent errors of the same
    size is (1 + a rho) / (1 - a rho) (edge_measurement.memory_factor). Simulated with 400,000
    steps per case: the ratio within 4 % (the variance estimates' sampling error over the
    sequences' correlation time is under 1 %)."""
    from scipy.signal import lfilter

    from trackers.hand.edge_measurement import memory_factor

    rng = np.random.default_rng(11)
    n = 400_000
    white = rng.normal(size=n)
    for rho, a in [(0.0, 0.8), (0.7, 0.2), (0.7, 0.8), (0.9, 0.5), (0.95, 0.95)]:
        e = lfilter([np.sqrt(1 - rho ** 2)], [1, -rho], rng.normal(size=n))  # unit-variance AR(1)
        x_corr = lfilter([1 - a], [1, -a], e)[1000:]
        x_white = lfilter([1 - a], [1, -a], white)[1000:]
        assert np.var(x_corr) / np.var(x_white) == pytest.approx(memory_factor(rho, a), rel=0.04), (rho, a)
    assert memory_factor(0.8, 0.0) == 1.0 and memory_factor(-0.3, 0.9) == 1.0
    assert memory_factor(0.8, 1.0) == pytest.approx(9.0)


def test_the_frame_to_frame_correlation_of_edge_residuals():
    """Residuals of outline samples that repeat from frame to frame as AR(1) with rho = 0.6,
    the kept samples changing (a random 70 % of 300 in each of two cameras): the estimate
    within 0.05 of 0.6 after 200 frames; independent residuals give about 0."""
    from trackers.hand.edge_measurement import EdgeMeasurement, FrameToFrameCorrelation

    rng = np.random.default_rng(3)
    for rho in (0.6, 0.0):
        fc = FrameToFrameCorrelation()
        state = rng.normal(size=(2, 300))
        est = []
        for _ in range(200):
            state = rho * state + np.sqrt(1 - rho ** 2) * rng.normal(size=state.shape)
            per, z = [], []
            for c in range(2):
                keep = np.sort(rng.choice(300, 210, replace=False))
                per.append((None, keep, np.zeros((210, 2)), np.zeros((210, 2)), 300))
                z.append(state[c, keep])
            m = EdgeMeasurement(np.concatenate(z), per)
            est.append(fc.update(m, m.z))
        assert est[-1] == pytest.approx(rho, abs=0.05)


def test_the_inflated_noise_of_each_part_of_the_hand_is_its_own():
    """Edge residuals of two parts, white with spread 1 px (the palm's samples) and AR(1) with
    rho = 0.8 and spread 4 px (a digit the estimate misses), interleaved along the outline in two
    cameras: each residual's variance is inflated_noise over its own part's residuals alone
    (the closed form for the white part: tau 1, max(sigma^2, mean r^2)), a part with fewer than
    MIN_PART_SAMPLES residuals takes the whole measurement's, and part_nis is the marginal NIS of
    the part's components (against the explicit sub-block solve, and for a diagonal S the sum
    of v^2 / s over the part)."""
    from scipy.signal import lfilter

    from trackers.hand.edge_measurement import (MIN_PART_SAMPLES, EdgeMeasurement, inflated_noise,
                                                inflated_noise_by_part, part_nis)

    rng = np.random.default_rng(5)
    per, z, groups = [], [], []
    for c in range(2):
        g = np.r_[np.zeros(300, int), np.ones(300, int)]
        r = np.where(g == 0, rng.normal(size=600),
                     4 * lfilter([np.sqrt(1 - 0.64)], [1, -0.8], rng.normal(size=600)))
        per.append((None, np.arange(600), np.zeros((600, 2)), np.zeros((600, 2)), 600))
        z.append(r)
        groups.append(g)
    z, groups = np.concatenate(z), np.concatenate(groups)
    m = EdgeMeasurement(z, per)
    var = inflated_noise_by_part(m, z, 0.5, groups)
    palm = groups == 0
    sub = EdgeMeasurement(z[palm], [(None, np.arange(300), None, None, 600)] * 2)
    digit = EdgeMeasurement(z[~palm], [(None, np.arange(300), None, None, 600)] * 2)
    assert np.allclose(var[palm], inflated_noise(sub, z[palm], 0.5)[0])
    assert np.allclose(var[~palm], inflated_noise(digit, z[~palm], 0.5)[0])
    assert var[palm][0] == pytest.approx(1.0, rel=0.25)  # white, unit spread: tau about 1
    assert var[~palm][0] > 16 * 5  # spread 4 px, correlated over about (1 + 0.8) / (1 - 0.8) = 9 samples
    few = groups.copy()
    few[:MIN_PART_SAMPLES - 1] = 2
    v2 = inflated_noise_by_part(m, z, 0.5, few)
    assert np.allclose(v2[few == 2], inflated_noise(m, z, 0.5)[0])

    A = rng.normal(size=(1200, 1200)) / 40
    S = A @ A.T + np.eye(1200)
    v = rng.normal(size=1200)
    expect = v[palm] @ np.linalg.solve(S[np.ix_(palm, palm)], v[palm]) / palm.sum()
    assert part_nis(v, S, groups) == pytest.approx(expect)
    d = rng.uniform(0.5, 2.0, 1200)
    assert part_nis(v, np.diag(d), groups, part=1) == pytest.approx(np.sum(v[~palm] ** 2 / d[~palm]) / 600)
    assert part_nis(v, S, few, part=2) is None
