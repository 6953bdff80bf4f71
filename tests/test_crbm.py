"""The conditional RBM of report section 3.2 (trackers/motion_models/crbm.py) against brute
force on a model small enough to enumerate, and its training, generation and files."""

import itertools

import numpy as np
import pytest

from trackers.motion_models.crbm import CRBM


def _model(seed=0, nv=4, nh=3, order=2, scale=0.5):
    rng = np.random.default_rng(seed)
    m = CRBM.new(nv, nh, order, rng, scale=scale)
    m.b_v, m.b_h = rng.normal(0, 0.5, nv), rng.normal(0, 0.5, nh)
    return m, rng


def _energy(m, v, h, u):
    bv, bh = m.dynamic_biases(u)
    return 0.5 * ((v - bv) ** 2).sum() - h @ bh - v @ m.W @ h


def test_free_energy_and_conditionals_match_enumeration():
    m, rng = _model()
    v, u = rng.normal(size=4), rng.normal(size=8)
    hs = np.array(list(itertools.product([0, 1], repeat=3)), float)
    e = np.array([_energy(m, v, h, u) for h in hs])
    # F(v|u) = -log sum_h exp(-E): exact up to float rounding
    assert m.free_energy(v, u) == pytest.approx(-np.log(np.exp(-e).sum()), abs=1e-12)
    p = np.exp(-e - (-e).max())
    p /= p.sum()
    assert np.allclose(m.hidden_probs(v, u), p @ hs, atol=1e-12)  # E[h | v, u] by enumeration
    # p(v | h, u) is N(bv* + W h, I): its mean is where the energy's gradient in v vanishes
    h = hs[5]
    mean = m.visible_mean(h, u)
    eps = 1e-6
    grad = [(_energy(m, mean + eps * d, h, u) - _energy(m, mean - eps * d, h, u)) / (2 * eps) for d in np.eye(4)]
    assert np.allclose(grad, 0, atol=1e-6)


def _toy(rng, n=6, T=40):
    """Sequences of a noisy 2-D oscillation (a tiny problem with a dynamics to learn)."""
    out = []
    for _ in range(n):
        ph, w = rng.uniform(0, 2 * np.pi), rng.uniform(0.25, 0.35)
        t = np.arange(T)
        out.append(np.column_stack([np.sin(w * t + ph), np.cos(w * t + ph)]) + rng.normal(0, 0.05, (T, 2)))
    return out


def test_cd_lowers_the_reconstruction_error():
    rng = np.random.default_rng(1)
    data = _toy(rng)
    m = CRBM.new(2, 16, 3, rng)
    v, u = m.cases(data)
    before = m.reconstruction_error(v, u)
    errs = m.train(data, epochs=60, rate=0.01, batch=20, momentum=0.5, rng=rng)
    assert errs[-1] < 0.5 * before and errs[-1] < errs[0]
    # and it generates the oscillation: ten frames on from a real start stay near the truth
    gen = m.generate(data[0][:3], 10, gibbs=30, rng=np.random.default_rng(2))
    assert np.sqrt(((gen - data[0][3:13]) ** 2).mean()) < 0.5  # the signal's own RMS is 0.7


def test_generation_is_deterministic_under_a_seed():
    m, _ = _model()
    start = np.random.default_rng(5).normal(size=(2, 4))
    a = m.generate(start, 7, rng=np.random.default_rng(9))
    b = m.generate(start, 7, rng=np.random.default_rng(9))
    c = m.generate(start, 7, rng=np.random.default_rng(10))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_save_and_load_round_trip_exactly(tmp_path):
    m, _ = _model()
    path = m.save(tmp_path / "m.npz", mean=np.arange(4.0))
    n, extra = CRBM.load(path)
    for name in ("W", "b_v", "b_h", "A", "B"):
        assert np.array_equal(getattr(m, name), getattr(n, name))
    assert (n.n_visible, n.n_hidden, n.order) == (4, 3, 2) and np.array_equal(extra["mean"], np.arange(4.0))


def test_bad_inputs_name_what_is_wrong(tmp_path):
    m, _ = _model()
    with pytest.raises(ValueError, match="no such model file"):
        CRBM.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=1)
    with pytest.raises(ValueError, match="not a cRBM model"):
        CRBM.load(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="sequence 0: 2 frames"):
        m.cases([np.zeros((2, 4))])
    with pytest.raises(ValueError, match="the start must be"):
        m.generate(np.zeros((1, 4)), 3, rng=np.random.default_rng(0))
