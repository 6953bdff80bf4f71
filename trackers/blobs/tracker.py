"""The three-layer skin-colour tracker of report section 2.3 under the harness protocol.

One camera (the rig's first, the report's tracker is monocular). Per frame: the background
model gives the foreground (layer 1's ``F``), the learned skin model ``P(H | C, F)``, a
Gaussian smoothing of the probabilities over ``smooth_px`` (neighbouring pixels vote: it
closes thin gaps such as a neck's shadow under the chin and removes the speckle of
skin-like clothing), layer 2 the blobs, layer 3 the hypotheses. ``smooth_px`` and
``min_area`` are given for 640 pixels of image width and scale with it (linearly and
quadratically). The defaults were chosen on ``scenarios/blobs/face_hands.yaml`` with a
training sequence of another seed (BENCHMARKS.md lists what they give there and on
``two_people.yaml``). The skin model is the declared initialisation
(``init["skin_model"]``, a :class:`trackers.blobs.layer1.SkinModel` learned from training
frames with their masks, which the harness makes from a training sequence; the report
learns it from hand-segmented frames). :func:`render_state` draws the report's Figure 2.9
(input, foreground, probabilities, hypotheses with their 95 % ellipses).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..protocol import BlobEstimate
from ..registry import register
from . import layer1, layer2, layer3


@register("skin-blobs")
class SkinBlobTracker:
    """The report's three-layer skin-colour blob tracker (section 2.3) on the rig's first camera."""

    kind = "blobs"
    needs = "people"

    def __init__(self, t_max: float = 0.6, t_min: float = 0.3, min_area: int = 600, *, smooth_px: float = 4.0,
                 **hypothesis_params):
        self.params = dict(t_max=t_max, t_min=t_min, min_area=min_area, smooth_px=smooth_px, **hypothesis_params)
        self._hyp_params = hypothesis_params

    def reset(self, rig, init):
        if not init or "skin_model" not in init:
            raise ValueError("skin-blobs needs a skin model as its declared init (learned from training frames)")
        self.skin = init["skin_model"]
        self.bg = layer1.BackgroundModel()
        self.hyp = layer3.HypothesisTracker(**self._hyp_params)
        self.last = None

    def step(self, frame):
        img = next(iter(frame.images.values()))
        fg = self.bg.apply(img)
        prob = self.skin.probability(img, fg)
        p = self.params
        k = img.shape[1] / 640.0
        if p["smooth_px"] > 0:
            prob = cv2.GaussianBlur(prob, (0, 0), p["smooth_px"] * k)
        lab, n = layer2.blobs(prob, p["t_max"], p["t_min"], min_area=max(1, int(round(p["min_area"] * k * k))))
        ids = self.hyp.step(lab, n, frame.time_s)
        hyps = []
        for h in self.hyp.supported():
            hyps.append({"id": h.id, "centre_px": h.g.mean[:2].tolist(),
                         "position_ellipse": [v.tolist() if hasattr(v, "tolist") else v for v in h.ellipse("position")],
                         "velocity_ellipse": [v.tolist() if hasattr(v, "tolist") else v for v in h.ellipse("velocity")]})
        self.last = (img, fg, prob, lab, ids)
        return BlobEstimate(ids, hyps)


_COLOURS = np.array([(230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
                     (70, 240, 240), (240, 50, 230)], np.uint8)


def _label(panel: np.ndarray, text: str) -> np.ndarray:
    out = panel.copy()
    size = min(0.5, 0.95 * out.shape[1] / (19 * len(text)))  # Hershey simplex: about 19 px a character at 1.0
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, size, 1)
    cv2.rectangle(out, (0, 0), (min(out.shape[1] - 1, w + 8), h + 10), (0, 0, 0), -1)
    cv2.putText(out, text, (4, h + 5), cv2.FONT_HERSHEY_SIMPLEX, size, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def render_state(tracker: SkinBlobTracker, scale: float = 1.0) -> np.ndarray:
    """Figure 2.9 as one RGB image, a 2 x 2 grid of labelled panels at ``scale`` of the input:
    the input, layer 1's foreground, P(skin | colour, foreground), and the hypotheses: their
    pixels in their colours, each one's extent (the 2-sigma ellipse of its pixels), its 95 %
    position ellipse (the Kalman filter's centre uncertainty, often a few pixels) and its
    velocity (an arrow, the motion over 0.2 s)."""
    img, fg, prob, lab, ids = tracker.last
    hyp = np.zeros_like(img)
    for h in tracker.hyp.hyps:
        hyp[ids == h.id] = _COLOURS[(h.id - 1) % len(_COLOURS)]
    for h in tracker.hyp.hyps:
        col = tuple(int(c) for c in _COLOURS[(h.id - 1) % len(_COLOURS)])
        c, axes, ang = h.ellipse("position")
        vel, _, _ = h.ellipse("velocity")
        centre = (int(round(c[0])), int(round(c[1])))
        vv, uu = np.nonzero(ids == h.id)
        if len(uu) >= 3:  # the extent of the pixels the hypothesis holds
            w, V = np.linalg.eigh(np.cov(np.stack([uu, vv]).astype(float)))
            ext = 2 * np.sqrt(np.maximum(w, 0))
            cv2.ellipse(hyp, centre, (max(1, int(ext[1])), max(1, int(ext[0]))),
                        float(np.degrees(np.arctan2(V[1, 1], V[0, 1]))), 0, 360, col, 1, cv2.LINE_AA)
        cv2.ellipse(hyp, centre, (max(1, int(axes[0])), max(1, int(axes[1]))), float(np.degrees(ang)), 0, 360,
                    (255, 255, 255), 1, cv2.LINE_AA)
        tip = (int(round(c[0] + 0.2 * vel[0])), int(round(c[1] + 0.2 * vel[1])))
        cv2.arrowedLine(hyp, centre, tip, (255, 255, 255), 1, cv2.LINE_AA, tipLength=0.2)
        cv2.putText(hyp, str(h.id), (centre[0] + 6, centre[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.6, col, 2)
    grey = lambda m: np.dstack([np.clip(m * 255, 0, 255)] * 3).astype(np.uint8)  # noqa: E731
    top = np.hstack([_label(img, "input"), _label(grey(fg), "foreground (layer 1)")])
    bottom = np.hstack([_label(grey(prob), "P(skin | colour, foreground)"),
                        _label(hyp, "hypotheses: pixels, extent, 95% position, velocity")])
    grid = np.vstack([top, bottom])
    if scale == 1.0:
        return grid
    return cv2.resize(grid, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
