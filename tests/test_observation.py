"""trackers.observation against closed forms: a step edge at a known sub-pixel position,
brute-force distances, NumPy/SciPy Gaussians."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from trackers.observation import chamfer, edges, fusion, skin


def _step_image(u_edge, lo=60.0, hi=200.0, size=(80, 100)):
    """A vertical step edge at column u_edge (pixel centres at integers), each pixel the
    area average of the ideal step (what an anti-aliased camera records)."""
    h, w = size
    u = np.arange(w)
    cover = np.clip(u + 0.5 - u_edge, 0, 1)  # share of the pixel right of the edge
    return np.tile(lo + (hi - lo) * cover, (h, 1))


@pytest.mark.parametrize("u_edge", [50.0, 50.3, 51.75])
def test_edge_search_finds_a_step_along_the_normal(u_edge):
    img = _step_image(u_edge)
    uv = np.array([[45.0, 30.0], [55.0, 40.0], [47.2, 10.0]])
    n = np.array([[1.0, 0.0], [-1.0, 0.0], [np.cos(0.3), np.sin(0.3)]])
    off, found, resp = edges.search_edges(img, uv, n, half_length_px=10, sigma_px=1.5)
    assert found.all()
    # along a tilted normal the edge is reached after (u_edge - u) / cos(angle)
    expect = (u_edge - uv[:, 0]) / n[:, 0]
    assert off == pytest.approx(expect, abs=0.1)  # 0.1 px: the parabola through the sampled peak
    assert resp[0] > 0 and resp[1] < 0  # rising and falling along the normal
    off, found, _ = edges.search_edges(np.full((80, 100), 120.0), uv, n)
    assert not found.any() and np.isnan(off).all()
    assert not edges.search_edges(img, np.array([[20.0, 30.0]]), np.array([[1.0, 0.0]]), half_length_px=5)[1].any()


def test_distance_transform_and_chamfer_costs_match_brute_force():
    rng = np.random.default_rng(0)
    e = np.zeros((60, 70), bool)
    e[rng.integers(0, 60, 40), rng.integers(0, 70, 40)] = True
    dt = chamfer.distance_transform(e)
    ev = np.argwhere(e)
    yy, xx = np.mgrid[:60, :70]
    brute = np.sqrt(((np.stack([yy, xx], -1)[:, :, None, :] - ev[None, None]) ** 2).sum(-1)).min(-1)
    assert np.abs(dt - brute).max() < 1e-3  # OpenCV's precise mask is the exact Euclidean transform
    pts = np.column_stack([rng.integers(0, 70, 30), rng.integers(0, 60, 30)]).astype(float)
    d2 = brute[pts[:, 1].astype(int), pts[:, 0].astype(int)] ** 2
    assert chamfer.chamfer_cost(dt, pts) == pytest.approx(d2.mean(), rel=1e-4)  # (3.61)
    assert chamfer.chamfer_cost(dt, pts, tau=25.0) == pytest.approx(np.minimum(d2, 25.0).mean(), rel=1e-4)  # (3.62)
    assert chamfer.chamfer_cost(dt, np.array([[-5.0, 3.0]]), tau=9.0) == 9.0  # outside the image: tau


def test_oriented_chamfer_counts_an_edge_only_for_model_points_of_its_orientation():
    img = _step_image(50.0)  # a vertical edge: gradient along x
    e = chamfer.edge_map(img)
    dts = chamfer.oriented_transforms(img, e, channels=4)
    pts = np.array([[50.0, 40.0]])
    along = chamfer.oriented_chamfer_cost(dts, pts, np.array([[1.0, 0.0]]), tau=100.0)  # normal across the edge
    across = chamfer.oriented_chamfer_cost(dts, pts, np.array([[0.0, 1.0]]), tau=100.0)  # normal along it
    assert along < 1.0 and across == 100.0


def test_the_compiled_log_ratio_is_the_two_densities_difference_bit_for_bit():
    # The compiled one-pass kernel claims NumPy's operations in NumPy's order: equal, not close
    # (the hand trackers' estimates must not move when it replaces the two log_pdf calls), on
    # uint8 frames with black pixels (the (1/3, 1/3) branch) and on float images; and close to
    # SciPy's density, the independent reference, to 1e-9 (its own formula rounds differently).
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    img[:5, :5] = 0
    mask = np.zeros((37, 53), bool)
    mask[5:20, 10:30] = True
    g, bg = skin.ColourGaussian.fit(img, mask), skin.ColourGaussian.fit(img, ~mask)
    for rgb in (img, img.astype(float) * 0.7):
        lr = skin.log_ratio_image(rgb, g, bg)
        assert lr.shape == rgb.shape[:2] and np.array_equal(lr, g.log_pdf(rgb) - bg.log_pdf(rgb))
        rg = skin.rg_chromaticity(rgb)
        ref = multivariate_normal(g.mean, g.cov).logpdf(rg) - multivariate_normal(bg.mean, bg.cov).logpdf(rg)
        assert lr == pytest.approx(ref, abs=1e-9)


def test_skin_gaussian_and_silhouette_loglik_match_the_closed_forms():
    rng = np.random.default_rng(1)
    rgb = rng.uniform(20, 235, (40, 50, 3))
    mask = np.zeros((40, 50), bool)
    mask[10:25, 5:30] = True
    g = skin.ColourGaussian.fit(rgb, mask, min_var=0.0)
    x = skin.rg_chromaticity(rgb[mask])
    assert g.mean == pytest.approx(x.mean(0)) and g.cov == pytest.approx(np.cov(x.T, bias=True))
    ref = multivariate_normal(g.mean, g.cov).logpdf(skin.rg_chromaticity(rgb))
    assert g.log_pdf(rgb) == pytest.approx(ref, abs=1e-9)
    bg = skin.ColourGaussian.fit(rgb, ~mask)
    lr = skin.log_ratio_image(rgb, g, bg)
    sil = np.zeros_like(mask)
    sil[12:20, 8:20] = True
    assert skin.silhouette_loglik(lr, sil) == pytest.approx(lr[sil].sum())
    assert skin.rg_chromaticity(np.zeros(3)) == pytest.approx([1 / 3, 1 / 3])
    with pytest.raises(ValueError, match="at least 3 sample pixels"):
        skin.ColourGaussian.fit(rgb, np.zeros_like(mask))
    assert fusion.stack([1.0, 2.0], 3.0).tolist() == [1.0, 2.0, 3.0]
    assert fusion.fused_loglik(-2.0, -4.0, 1.0, w_colour=0.5) == -4.0
