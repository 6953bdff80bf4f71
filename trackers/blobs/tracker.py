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

**Camera motion** (``camera_motion``; :mod:`.motion`): ``none`` assumes a still camera (the
report's tracker); ``odometry`` moves the background model and the hypotheses with the
rotation between the frames' rigs (the harness's declared odometry; without a rig in the
frame nothing moves); ``detect`` finds global image motion itself, then shifts the
hypotheses by the image's dominant shift and forgets the background, falling back to colour
alone (``P(H | C)``) until the model has learned the new view; ``auto`` (default) uses the odometry where the frame has a rig and detects otherwise.
A still camera gives the same result under every choice.

**Scale** (``scale``; :mod:`.depth`): ``fixed`` keeps ``min_area`` in pixels (the report's
filter); ``depth`` measures each blob's depth by stereo (the second camera) and keeps it when
its area reaches what ``min_area`` is at the reference depth, scaled by the inverse square of
the depth, scales the hypotheses' pixel spreads by the inverse depth and keeps a far
hypothesis out of a near blob that a near one takes (the depth gate, :mod:`.layer3`). A blob
without a stereo match keeps the fixed filter.

**Colour cells** (``skin_bins``, per chroma axis): 32 by default. With 32 the dark skin of a
person under the room's lights shares its cell with the grey wall, and so do the wall's
texture colours that a panning head uncovers; 64 separates both (measured on
``two_people.yaml``: MOTA 0.64 with 32, 0.84 with 64; on the panning set the
still-camera tracker scores 1.0 up to 40 deg/s with 64, 0.42-0.55 with 32). 32 stays the default so that the studies keep
showing what the background model and the camera motion do to the report's tracker.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..protocol import BlobEstimate
from ..registry import register
from . import depth, layer1, layer2, layer3, motion

CAMERA_MOTION = ("none", "odometry", "detect", "auto")
SCALES = ("fixed", "depth")


@register("skin-blobs")
class SkinBlobTracker:
    """The report's three-layer skin-colour blob tracker (section 2.3) on the rig's first camera."""

    kind = "blobs"
    needs = "people"

    def __init__(self, t_max: float = 0.6, t_min: float = 0.3, min_area: int = 600, *, smooth_px: float = 4.0,
                 camera_motion: str = "auto", scale: str = "fixed", motion_min_px: float = 1.0, skin_bins: int = 32,
                 **hypothesis_params):
        if camera_motion not in CAMERA_MOTION:
            raise ValueError(f"camera_motion: {camera_motion!r} is not one of {', '.join(CAMERA_MOTION)}")
        if scale not in SCALES:
            raise ValueError(f"scale: {scale!r} is not one of {', '.join(SCALES)}")
        if not (isinstance(skin_bins, int) and 8 <= skin_bins <= 256):
            raise ValueError(f"skin_bins: expected a whole number of chroma cells per axis in 8..256, got {skin_bins!r}")
        self.params = dict(t_max=t_max, t_min=t_min, min_area=min_area, smooth_px=smooth_px, camera_motion=camera_motion,
                           scale=scale, motion_min_px=motion_min_px, skin_bins=skin_bins, **hypothesis_params)
        #: the chroma cells per axis of the skin model this tracker wants as its declared init (the
        #: harness learns it so from the training sequence)
        self.skin_bins = skin_bins
        self._hyp_params = hypothesis_params

    def reset(self, rig, init):
        if not init or "skin_model" not in init:
            raise ValueError("skin-blobs needs a skin model as its declared init (learned from training frames)")
        self.skin = init["skin_model"]
        self.rig = rig
        self.bg = layer1.BackgroundModel()
        self.hyp = layer3.HypothesisTracker(**self._hyp_params)
        self.global_motion = motion.GlobalMotion(self.params["motion_min_px"])
        self.prev_cam = None
        self.camera_moved = False
        self.last = None
        if self.params["scale"] == "depth" and (rig is None or len(rig.cameras) < 2):
            raise ValueError("scale=depth needs a stereo rig (two cameras)")

    def _follow_camera(self, frame, img):
        """Camera motion (module docstring): move or forget the background and the hypotheses."""
        mode = self.params["camera_motion"]
        self.camera_moved = False
        if mode == "none":
            return
        if frame.rig is not None and mode in ("odometry", "auto"):
            cam = frame.rig.cameras[0]
            prev, self.prev_cam = self.prev_cam, cam
            if prev is not None and motion.rotation_angle_deg(motion.rotation_between(prev, cam)) > 1e-3:
                self.bg.warp(*motion.source_maps(prev, cam))
                self.hyp.move(lambda uv: motion.moved_points(prev, cam, uv))
                self.camera_moved = True
        elif mode in ("detect", "auto"):
            if self.global_motion.moving(img):
                self.bg.forget()
                shift = np.asarray(self.global_motion.last_shift, float)
                self.hyp.move(lambda uv: uv + shift)  # the image's dominant shift carries the hypotheses
                self.camera_moved = True

    def step(self, frame):
        names = list(frame.images)
        img = frame.images[names[0]]
        self._follow_camera(frame, img)
        fg = self.bg.apply(img)
        prob = self.skin.probability(img, fg, self.bg.known())
        p = self.params
        k = img.shape[1] / 640.0
        if p["smooth_px"] > 0:
            prob = cv2.GaussianBlur(prob, (0, 0), p["smooth_px"] * k)
        fixed_area = max(1, int(round(p["min_area"] * k * k)))
        scales = None
        if p["scale"] == "depth":
            rig = frame.rig if frame.rig is not None else self.rig
            lab, n = layer2.blobs(prob, p["t_max"], p["t_min"], min_area=depth.floor_area(p["min_area"], rig.cameras[0]))
            lab, n, scales = depth.filter_by_depth(lab, n, frame.images[names[1]], self.skin, rig, p["min_area"],
                                                   fixed_area, smooth_px=p["smooth_px"] * k)
        else:
            lab, n = layer2.blobs(prob, p["t_max"], p["t_min"], min_area=fixed_area)
        ids = self.hyp.step(lab, n, frame.time_s, scales)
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
