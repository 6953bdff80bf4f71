"""The skin-blob tracker's layers (report section 2.3) on synthetic images with known truth."""

import json
import numpy as np
import pytest

from trackers.blobs import layer1, layer2, layer3


def _discs(t, shape=(200, 240)):
    """Three discs of radius 16 px on straight lines that pass close to (120, 100) at t = 1 s
    (their centres 8-12 px from it, so they overlap into one blob without coinciding) and
    part again: the report's Figure 2.11, three hypotheses in one blob. Identity image (a
    pixel belongs to the nearest disc centre)."""
    H, W = shape
    paths = [((40, 92), (80, 0)), ((200, 108), (-80, 0)), ((132, 20), (0, 80))]  # start, velocity (px/s)
    yy, xx = np.mgrid[:H, :W]
    ids = np.zeros(shape, int)
    best = np.full(shape, np.inf)
    for k, ((x0, y0), (vx, vy)) in enumerate(paths, start=1):
        cx, cy = x0 + vx * t, y0 + vy * t
        d = np.hypot(xx - cx, yy - cy)
        inside = (d <= 16) & (d < best)
        ids[inside], best[inside] = k, d[inside]
    return ids


def test_hysteresis_keeps_weak_pixels_connected_to_seeds_and_drops_small_blobs():
    p = np.zeros((60, 80))
    p[10:20, 10:30] = 0.4  # weak, but connected to a seed
    p[14, 15] = 0.9
    p[40:50, 40:60] = 0.4  # weak, no seed: dropped
    p[5, 70] = 0.95  # a seed, but 1 pixel: size-filtered
    lab, n = layer2.blobs(p, t_max=0.6, t_min=0.3, min_area=10)
    assert n == 1 and (lab[10:20, 10:30] == 1).all() and lab[40:50, 40:60].max() == 0 and lab[5, 70] == 0
    with pytest.raises(ValueError, match="t_min"):
        layer2.blobs(p, t_max=0.3, t_min=0.5)


def test_three_hypotheses_keep_their_identities_through_a_merge_and_split():
    """Figure 2.11: the three discs merge into one blob for several frames and separate;
    the hypotheses' pixels follow each disc through it: after the split every disc is
    covered by the hypothesis that had it before, and inside the merged blob at least 80 %
    of the pixels go to the right disc."""
    trk = layer3.HypothesisTracker()
    owner, inside_right, inside_all = {}, 0, 0
    for i in range(61):
        t = i / 30
        ids = _discs(t)
        lab, n = layer2.blobs((ids > 0).astype(float), 0.6, 0.3, min_area=10)
        out = trk.step(lab, n, t)
        for k in (1, 2, 3):
            if not (ids == k).any():  # hidden behind the others at the meeting point
                continue
            hyp, counts = np.unique(out[ids == k], return_counts=True)
            top = int(hyp[counts.argmax()])
            if i < 10:
                owner[k] = top
            elif n == 1 and len(np.unique(ids)) == 4:  # all three in one blob
                inside_all += int((ids == k).sum())
                inside_right += int((out[ids == k] == owner[k]).sum())
            if i > 50:
                assert top == owner[k], (i, k)
    assert len(set(owner.values())) == 3 and inside_all > 0
    assert inside_right / inside_all > 0.8
    # after the split each hypothesis sits on its disc: the centre and velocity of the closed
    # form (the centroid of a whole rasterised disc is its centre to well under 0.5 px), and
    # the true centre inside the 95 % position ellipse
    paths = [((40, 92), (80, 0)), ((200, 108), (-80, 0)), ((132, 20), (0, 80))]
    true = {owner[k]: (np.add(x0, np.multiply(v, 2.0)), np.array(v, float))
            for k, ((x0), v) in zip((1, 2, 3), paths)}
    assert sorted(h.id for h in trk.supported()) == sorted(true)
    for h in trk.supported():
        c, axes, ang = h.ellipse("position")
        vel, _, _ = h.ellipse("velocity")
        centre, v = true[h.id]
        assert np.linalg.norm(c - centre) < 0.5 and np.linalg.norm(vel - v) < 2.0
        R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        d = R.T @ (centre - c)
        assert (d ** 2 / axes ** 2).sum() <= 1.0


def _bar(t, split: bool):
    """A 20 x 60 px bar moving right at 60 px/s; ``split``: a 3 px gap across its middle."""
    img = np.zeros((120, 240))
    x0 = int(round(40 + 60 * t))
    img[30:90, x0:x0 + 20] = 1
    if split:
        img[58:61, x0:x0 + 20] = 0
    return img


def _run(trk, frames):
    counts = []
    for i, img in enumerate(frames):
        lab, n = layer2.blobs(img, 0.6, 0.3, min_area=10)
        out = trk.step(lab, n, i / 30)
        counts.append(len([h for h in np.unique(out) if h]))
    return counts


def test_a_duplicate_born_in_a_one_frame_split_is_merged_after_merge_after_s():
    """One object whose blob splits for a single frame (frame 10) gets a second hypothesis;
    the two then share the one blob. The younger, which never had a blob to itself for
    ``solo_min_s``, is dropped once they have shared it for ``merge_after_s`` (1 s = 30
    frames, so by frame 41), and the older keeps its id. With the rule off the duplicate
    stays to the end."""
    frames = [_bar(i / 30, split=(i == 10)) for i in range(60)]
    trk = layer3.HypothesisTracker()
    counts = _run(trk, frames)
    assert counts[5] == 1 and max(counts[11:38]) == 2 and set(counts[42:]) == {1}
    assert [h.id for h in trk.supported()] == [1]
    off = layer3.HypothesisTracker(merge_after_s=0)
    assert set(_run(off, frames)[11:]) == {2}
    with pytest.raises(ValueError, match="merge_after_s"):
        layer3.HypothesisTracker(merge_after_s=-1)


def test_two_objects_that_were_apart_are_never_merged_however_long_they_share_a_blob():
    """Two bars apart for 1 s (each its own blob: ``solo_min_s`` passed; the second closing in
    at 30 px/s), then side by side in one blob for 2 s, twice ``merge_after_s``: both
    hypotheses live on (a hand resting on the face), each on its own bar."""
    def frame(i):
        img = np.zeros((120, 240))
        gap = max(0, 30 - i)
        img[30:90, 80:100] = 1
        img[30:90, 100 + gap:120 + gap] = 1
        return img
    trk = layer3.HypothesisTracker()
    frames = [frame(i) for i in range(90)]
    counts = _run(trk, frames)
    assert set(counts) == {2}
    assert sorted(h.id for h in trk.supported()) == [1, 2]
    lab, n = layer2.blobs(frames[-1], 0.6, 0.3, min_area=10)
    out = trk.step(lab, n, 90 / 30)
    assert n == 1 and np.unique(out[30:90, 80:100]).tolist() == [1] and np.unique(out[30:90, 100:120]).tolist() == [2]


def test_the_depth_gate_keeps_a_far_hypothesis_out_of_a_near_blob_it_passes_behind():
    """A far bar (its blobs at scale 0.4, 3.25 m) moves at 60 px/s behind a still near bar
    (scale 1.0, 1.3 m) and disappears there. Without the gate the far hypothesis, predicted
    onto the near bar, takes part in its blob and gets a share of its pixels; with it the
    near hypothesis keeps them all. A lone hypothesis whose blob's depth jumps by a factor 2
    (a bad stereo match) keeps its blob either way."""
    def frame(i):
        img = np.zeros((120, 240))
        x0 = 30 + 2 * i
        img[40:80, x0:x0 + 10] = 1  # far
        img[30:90, 100:130] = 1  # near: drawn last, in front
        lab, n = layer2.blobs(img, 0.6, 0.3, min_area=10)
        far_alone = x0 + 10 <= 100
        scales = [0.4, 1.0] if n == 2 else [1.0]
        if n == 2 and lab[60, 115] == 1:  # blob order follows the scan: the far one is left
            scales = scales[::-1]
        return lab, n, scales, far_alone

    def near_owner_share(gate):
        trk = layer3.HypothesisTracker(depth_gate=gate)
        shares = []
        for i in range(50):
            lab, n, scales, far_alone = frame(i)
            out = trk.step(lab, n, i / 30, blob_scale=scales)
            if i == 0:
                near = int(out[60, 115])
            if not far_alone and i > 40:
                shares.append(float((out[30:90, 100:130] == near).mean()))
        return min(shares)

    assert near_owner_share(1.5) == 1.0
    assert near_owner_share(0) < 0.9
    trk = layer3.HypothesisTracker(depth_gate=1.5)
    img = np.zeros((120, 240))
    img[30:90, 100:130] = 1
    lab, n = layer2.blobs(img, 0.6, 0.3, min_area=10)
    for i in range(10):
        out = trk.step(lab, n, i / 30, blob_scale=[1.0 if i % 2 else 0.5])
        assert np.unique(out[30:90, 100:130]).tolist() == [1]
    with pytest.raises(ValueError, match="depth_gate"):
        layer3.HypothesisTracker(depth_gate=0.5)


def test_skin_model_learns_p_h_given_colour_and_foreground():
    """Skin-coloured pixels in the foreground get a high probability, the same colour in the
    background a lower one when the training frames say so, other colours a low one."""
    rng = np.random.default_rng(0)
    H, W = 60, 80
    frames, skins, fgs = [], [], []
    for _ in range(4):
        img = np.full((H, W, 3), (90, 120, 160), np.uint8) + rng.integers(0, 6, (H, W, 3)).astype(np.uint8)
        skin = np.zeros((H, W), bool)
        skin[20:40, 20:40] = True
        img[skin] = (220, 170, 140)
        fg = skin.copy()
        img[5:10, 60:70] = (220, 170, 140)  # a skin-coloured background object
        frames.append(img)
        skins.append(skin)
        fgs.append(fg)
    m = layer1.SkinModel.fit(frames, skins, fgs, bins=32)
    p = m.probability(frames[0], fgs[0])
    assert p[30, 30] > 0.9 and p[7, 65] < 0.2 and p[50, 5] < 0.1
    bg = layer1.BackgroundModel(learn_frames=3)
    static = frames[0]
    for _ in range(3):
        assert not bg.apply(static).any()
    moved = static.copy()
    moved[45:55, 5:15] = (250, 250, 250)
    fg = bg.apply(moved)
    assert fg[50, 10] and not fg[30, 70]


@pytest.mark.parametrize("bins", [32, 64, 20])
def test_the_per_pixel_lookup_is_the_table_at_each_pixels_chroma_cell(bins):
    """The tracker's fast lookup (one gather on the 16-bit chroma) gives exactly the learned
    table's entry at the pixel's cell (``chroma_bins``) in each of the three rows: background,
    foreground, colour alone (unknown background), for every colour."""
    rng = np.random.default_rng(3)
    table = rng.random((2, bins * bins))
    m = layer1.SkinModel(table, bins, rng.random(bins * bins))
    img = rng.integers(0, 256, (50, 70, 3), np.uint8)
    fg = rng.random((50, 70)) < 0.5
    known = rng.random((50, 70)) < 0.7
    cells = layer1.chroma_bins(img, bins)
    rows = np.vstack([table, m.colour[None]]).astype(np.float32)
    assert np.array_equal(m.probability(img, fg), rows[fg.astype(int), cells])
    assert np.array_equal(m.probability(img, fg, known), rows[np.where(known, fg.astype(int), 2), cells])
    assert np.array_equal(m.colour_probability(img), rows[2, cells])


def test_the_harness_tracks_and_scores_a_skin_blob_scene(tmp_path):
    """The skin-blob scene at 160x120 for 2 s: the harness learns the skin model from a
    training sequence (another seed), runs the tracker on the first camera, and the scores
    come from py-motmetrics and TrackEval with the testbed's pixel score; tracking the
    training sequence itself is refused."""
    from conftest import REPO

    from sim import scenario
    from sim.harness.scoring import score
    from sim.harness.tracking import track
    from sim.simulate import generate

    small = ["rig.size_px=[160,120]", "rig.focal_px=135", "rig.distortion=[0,0,0,0,0]", "duration_s=2.0"]
    seq = generate(scenario.load(REPO / "scenarios/blobs/face_hands.yaml", overrides=small), tmp_path / "s",
                   log=lambda s: None)
    train = generate(scenario.load(REPO / "scenarios/blobs/face_hands.yaml", overrides=small, seed=7), tmp_path / "t",
                     log=lambda s: None)
    res = track("skin-blobs", seq, tmp_path / "res.json", train=train, viz_dir=tmp_path / "viz")
    s = score(res, tmp_path / "scores")
    import cv2

    states = sorted((tmp_path / "viz").glob("state_*.png"))
    assert len(states) == 6 and cv2.imread(str(states[-1])).shape == (240, 320, 3)  # 2 x 2 panels of 160 x 120
    assert (tmp_path / "scores" / "blobs.png").is_file()
    rows = json.loads((tmp_path / "scores" / "scores.json").read_text())["frames"]
    assert len(rows) == 60 and all(r["objects"] == 3 for r in rows)
    assert s["frames"] == 60 and s["objects"] == 180  # face and two hands in every frame
    for k in ("mota", "idf1", "hota", "deta", "assa", "pixel_identity_share"):
        assert s[k] is not None and np.isfinite(s[k]) and s[k] <= 1.0
    # measured on this excerpt: MOTA 1.0, IDF1 1.0, no switch, pixel share 0.88 (the 640x480
    # benchmark: 1.0 / 1.0 / 0.98); the bounds allow a few frames of rendering differences
    # between machines (5 of 180 objects), not a tracker that swaps or drops identities
    assert s["mota"] >= 0.97 and s["idf1"] >= 0.97 and s["id_switches"] == 0
    assert s["pixel_identity_share"] > 0.8
    # the same labels with two hypotheses swapped from frame 30 on: the scores must see it
    doc = json.loads(res.read_text())
    with np.load(res.with_suffix(".labels.npz")) as z:
        labels = z["labels"].copy()
    ids = [k for k in np.unique(labels[30]) if k][:2]
    late = labels[30:]
    a, b = late == ids[0], late == ids[1]
    late[a], late[b] = ids[1], ids[0]
    swapped = tmp_path / "swapped.json"
    np.savez_compressed(swapped.with_suffix(".labels.npz"), labels=labels)
    swapped.write_text(json.dumps(doc | {"labels": swapped.with_suffix(".labels.npz").name}))
    w = score(swapped, tmp_path / "scores_swapped")
    assert w["id_switches"] >= 2 and w["idf1"] < 0.8 and w["pixel_identity_share"] < s["pixel_identity_share"] - 0.2
    # and the default blob tolerances call it a regression against the first score
    from sim.harness.metrics import compare

    worse = compare(w, s)
    assert any(x.startswith("idf1") for x in worse) and any(x.startswith("id_switches") for x in worse)
    assert compare(s, s) == []
    with pytest.raises(ValueError, match="must not be the sequence tracked"):
        track("skin-blobs", seq, tmp_path / "r2.json", train=seq)
    with pytest.raises(ValueError, match="give a training sequence"):
        track("skin-blobs", seq, tmp_path / "r3.json")
