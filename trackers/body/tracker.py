"""``mass-spring-body``: the whole-body tracker of [FHD09] (GRASP D3 report section 2.1) on a
robot head's stereo camera.

Per frame (after the initialisation):

1. both images are rectified; the left one gives the edge image and the motion image
   (:mod:`.measurement`), both give the head's skin and stereo depth (:mod:`.head`);
2. the head point of the mass-spring model (:mod:`.model`) is put where the head tracker
   says, the rest of the model moved by 80 % of that translation;
3. the four extremity filters (:mod:`.limbs`) predict with the current model state, score
   against the images with the occlusion grid of the model's other parts, and estimate;
4. their estimates are inserted into the model with masses from their spreads, and the model
   is simulated under gravity for the frame's interval (:data:`PHYSICS_STEPS` Verlet steps,
   starting at rest). The trunk's points (neck, waist, pelvis) feel ``trunk_gravity`` times
   gravity (default 30, our choice): at 30 frames/s one frame's gravity moves a point by 5 mm,
   a ninth of what it does at the paper's 10 Hz, and the trunk, hung from the head point
   alone, then pivots about it toward the camera where the image cannot see (measured on the
   wave scene, the mean 3D error of persons 1-5 falls from 98 to 89 mm; gravity scaled on the
   limb points as well pulls raised limbs down and doubles the 2D error);
5. each filter's particles are moved by the model's correction of its estimate (the two-way
   coupling of the paper's Fig. 3), and the model state is the frame's estimate.

Initialisation ([FHD09] Sec. III-C), from the images alone (the harness's ``--init none``):
the first frame is the background model; then the head tracker looks for a head-sized skin
blob in the foreground; when it finds one the model, scaled to the body height that the
head's height above the floor implies and facing the camera, is hung from the head and
relaxed (re-scaled while the head's height estimate changes; its build factor, all radii, is
fitted to the limbs' edges at the match, :meth:`MassSpringBodyTracker._fit_build`), and each frame its limbs' edge
score is compared with the image's edges there and beside them, the paper's test. When they
match (:data:`MATCH_EDGE`, :data:`MATCH_PEAK`, :data:`MATCH_FOREGROUND`), the colour model is
captured and the filters start; the colour model keeps learning from the tracked state for ``learn_frames``
frames, then it is fixed and the background subtraction is no longer used. Until then, and
whenever the head is lost (the search starts again), the step returns Lost with the reason.

Beyond the paper (our additions): ``limb_stereo`` (on by default) weighs every limb's cylinders
against a disparity map of the rectified pair computed once per frame (:mod:`.limbs`,
:mod:`.measurement`; its time is ``stereo`` in ``timing``); ``hand_proposal`` (a share of the
arms' particles, 0.1 by default) draws arm hypotheses from the skin blobs that could be a hand
(:mod:`.hands`); ``hand_stereo`` (off) weighs each hand's depth against the stereo depth of the
skin around it. The paper's tracker, whose claims BENCHMARKS.md measures, is
``limb_stereo=false, hand_proposal=0``: the paper's single view leaves the limbs' depth to the
motion model, and on the wave scene over seeds 0-2 that tracker averages 77 mm over the five
persons (persons 3 and 5: 87 and 99 mm) with 4 limbs lost in 15 runs, ours 33 mm (27-45) with
none (BENCHMARKS.md; the docstring of :mod:`.limbs`).

Output: a :class:`trackers.protocol.KeypointEstimate` with the 16 points of the model in 3D
(named ``prefix`` + the point, the testbed's ``person/head``, ...) and their projections
through each real camera of the frame (lens included). ``timing`` holds the time split the
paper reports: image processing, head tracking, the filters' motion model, their
measurement, and the physics.
"""

from __future__ import annotations

import time

import numpy as np

from trackers.protocol import KeypointEstimate, Lost
from trackers.registry import register

from . import hands
from . import head as hd
from . import measurement as ms
from . import model as mdl
from .limbs import DEPTH_SIGMA_M, LIMB_PARTICLES, LimbFilter, hand_centre

PHYSICS_STEPS = 3
#: ``hand_stereo`` (our addition; off by default, the paper's tracker has stereo for the head
#: alone): the arms' filters also weigh their hand's depth against the stereo depth of the
#: skin around its predicted projection (:func:`trackers.body.head.hand_depth`,
#: :data:`trackers.body.limbs.DEPTH_HUBER`), the hand's radius taken as HAND_RADIUS times
#: the forearm's.
HAND_RADIUS = hands.HAND_RADIUS
#: ``hand_proposal`` (our addition): the share of each arm filter's particles drawn from the skin
#: blobs that could be its hand (:mod:`trackers.body.hands`); 0 turns it off.
HAND_PROPOSAL = 0.1
#: ``limb_stereo`` (our addition, on by default): every limb filter's log-likelihood less
#: ``stereo_weight`` times the mean Huber loss of its cylinders' disparities against the
#: stereo disparity map (:func:`trackers.body.measurement.limb_stereo_loss`).
STEREO_WEIGHT = 5.0
#: The relaxed pose matches the image when every limb's edge score is at least MATCH_EDGE and
#: MATCH_PEAK times its score moved sideways by MATCH_SHIFT of its radii (the edges are where
#: the model hangs the limb, not merely somewhere), and the limbs' surface samples are on
#: average at least MATCH_FOREGROUND foreground (a person stands there: a weak test, since
#: clothes the colour of the wall leave holes in the background subtraction).
MATCH_EDGE = 0.12
MATCH_PEAK = 1.4
MATCH_SHIFT = 3.0
MATCH_FOREGROUND = 0.5
#: The turns of the relaxed model tried at the match (0: facing the camera; the paper assumes
#: the person faces it, a person standing sideways never matches a frontal model).
MATCH_YAWS_DEG = (0.0, -30.0, 30.0, -60.0, 60.0, -90.0, 90.0)
#: The build factors tried at the match (the persons of the spec: 0.92-1.12).
BUILDS = np.round(np.arange(0.8, 1.31, 0.05), 2)
HEIGHT_RANGE_M = (1.3, 2.2)
#: The model's cylinders for projection and occlusion: the head is a sphere on its point.
SEGMENTS = {name: ((mdl.HEAD, mdl.HEAD) if name == "head" else ab) for name, ab in mdl.CYLINDERS.items()}


@register("mass-spring-body")
class MassSpringBodyTracker:
    kind = "keypoints"
    needs = "people"

    def __init__(self, seed: int = 0, limb_particles: int = LIMB_PARTICLES, head_particles: int = hd.HEAD_PARTICLES,
                 occlusion: bool = True, learn_frames: int = 10, depth_ratio: float = 1.0,
                 kappa: float = 60.0, depth_noise: float = 1.0, layers: int = 3, trunk_gravity: float = 30.0,
                 velocity_gain: float = 1.0, hand_edges: bool = True, hand_stereo: bool = False,
                 limb_stereo: bool = True, stereo_weight: float = STEREO_WEIGHT, hand_proposal: float = HAND_PROPOSAL,
                 prefix: str = "person/"):
        for key, v, lo in (("limb_particles", limb_particles, 2), ("head_particles", head_particles, 2),
                           ("learn_frames", learn_frames, 1), ("layers", layers, 1)):
            if int(v) != v or v < lo:
                raise ValueError(f"{key}: expected an integer >= {lo}, got {v!r}")
        if not 0.3 <= float(depth_ratio) <= 2.0:
            raise ValueError(f"depth_ratio: expected 0.3..2.0, got {depth_ratio!r}")
        for key, v in (("trunk_gravity", trunk_gravity), ("velocity_gain", velocity_gain)):
            if not float(v) >= 0:
                raise ValueError(f"{key}: expected >= 0, got {v!r}")
        if not float(depth_noise) >= 0:
            raise ValueError(f"depth_noise: expected >= 0, got {depth_noise!r}")
        if not float(stereo_weight) > 0:
            raise ValueError(f"stereo_weight: expected > 0, got {stereo_weight!r}")
        if not 0.0 <= float(hand_proposal) <= 0.5:
            raise ValueError(f"hand_proposal: expected a share of the arms' particles in 0..0.5, got {hand_proposal!r}")
        if not float(kappa) > 0:
            raise ValueError(f"kappa: expected > 0, got {kappa!r}")
        self.params = {"seed": int(seed), "limb_particles": int(limb_particles), "head_particles": int(head_particles),
                       "occlusion": bool(occlusion), "learn_frames": int(learn_frames),
                       "depth_ratio": float(depth_ratio), "kappa": float(kappa), "depth_noise": float(depth_noise), "layers": int(layers), "trunk_gravity": float(trunk_gravity),
                       "velocity_gain": float(velocity_gain), "hand_edges": bool(hand_edges),
                       "hand_stereo": bool(hand_stereo), "limb_stereo": bool(limb_stereo),
                       "stereo_weight": float(stereo_weight), "hand_proposal": float(hand_proposal),
                       "prefix": str(prefix)}

    # -- protocol ---------------------------------------------------------------------------
    def reset(self, rig, init):
        if init is not None:
            raise ValueError("mass-spring-body initialises itself from the images (--init none); it takes no "
                             "declared pose")
        self.rig = rig
        self.pair = ms.RectifiedPair(rig)
        self.rng = np.random.default_rng(self.params["seed"])
        self.state = "background"
        self.background = None
        self.g_prev = None
        self.t_prev = None
        self.skin = hd.SkinChroma()
        self.body = None
        self.timing = {k: 0.0 for k in ("image_s", "head_s", "motion_s", "measurement_s", "physics_s")}
        if self.params["limb_stereo"]:
            self.timing["stereo_s"] = 0.0  # the disparity map (``limb_stereo``)
        if self.params["hand_proposal"] > 0:
            self.timing["hands_s"] = 0.0  # the hand candidates from the skin (``hand_proposal``)
        self.tracked_frames = 0

    def step(self, frame):
        t0 = time.perf_counter()
        rig = frame.rig or self.rig
        names = [c.name for c in rig.cameras]
        left, right = self.pair.rectify(frame.images, names)
        T = self.pair.rect_from_world(rig)
        g = ms.grey(left)
        E = ms.edge_image(g, self.g_prev)
        motion = ms.motion_image(g, self.g_prev)
        dt = 1 / 30 if self.t_prev is None else max(1e-3, frame.time_s - self.t_prev)
        self.g_prev, self.t_prev = g, frame.time_s
        t1 = time.perf_counter()
        self.timing["image_s"] += t1 - t0
        if self.state == "background":
            self.background = (left, right)
            self.state = "head"
            return Lost("initialising: the first frame is the background model")
        if self.state == "head":
            fg = hd.foreground(left, self.background[0])
            found = hd.detect_head(self.pair, T, left, right, fg, self.skin, self._head_radius())
            if found is None:
                self.timing["head_s"] += time.perf_counter() - t1
                return Lost("initialising: no head-sized skin blob in the foreground")
            self._hang_model(found, rig)
        h = self.head.step(T, left, right)
        t2 = time.perf_counter()
        self.timing["head_s"] += t2 - t1
        if h is None:
            self.state = "head"
            self.skin = hd.SkinChroma()
            return Lost("the head is lost: searching again")
        if self.state == "match":  # (the match rebuilds the model: its height follows the head's)
            self._follow_head(h)
            return self._match(T, left, E, dt, rig)
        self._follow_head(h)
        est = self._track(T, left, right, E, motion, dt, rig, g)
        return est

    # -- initialisation ---------------------------------------------------------------------
    def _head_radius(self):
        return (self.body.radii["head"] if self.body is not None
                else float(mdl.load_spec().radii_h["head"]) * 1.75)

    def _hang_model(self, found, rig):
        pos, pix = found
        self.skin.fit(pix)
        self._build_model(pos, rig)
        self.head = hd.HeadTracker(self.pair, self.body.radii["head"], self.skin, self.rng,
                                   self.params["head_particles"])
        self.head.start(pos)
        self.state = "match"

    def _build_model(self, head_m, rig, yaw_deg: float = 0.0):
        """The relaxed model for the body height that the head's height implies, hung from the
        head and facing the camera turned by ``yaw_deg``."""
        H = float(np.clip(head_m[2] / mdl.HEAD_HEIGHT_H, *HEIGHT_RANGE_M))
        self.body = mdl.body_model(H, depth_ratio=self.params["depth_ratio"])
        to_cam = rig.left.center_m[:2] - np.asarray(head_m)[:2]
        a = np.radians(yaw_deg)
        facing = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ to_cam
        self.yaw_deg = float(yaw_deg)
        X = mdl.placed_stance(self.body, head_m, facing)
        self.X, self.X_prev = mdl.simulate(self.body, X, X, self.body.inv_mass, 1 / 30, steps=10)
        self.segments = np.array(list(SEGMENTS.values()))
        self.seg_radii = np.array([self.body.radii[n] * (1.15 if n == "head" else 1.0) for n in SEGMENTS])

    def _follow_head(self, h):
        d = h - self.X[mdl.HEAD]
        move = np.full((16, 1), mdl.HEAD_FOLLOW)
        move[mdl.HEAD] = 1.0
        self.X = self.X + move * d
        self.X_prev = self.X_prev + move * d

    def _zbuffers(self, T) -> dict:
        """Per limb, the occlusion grid of every other part of the model state."""
        parts = ms.parts_camera(mdl.extended_state(self.body, self.X), T, self.segments, self.seg_radii)
        names = list(SEGMENTS)
        return {limb: ms.zbuffer(parts[[k for k, n in enumerate(names) if n not in cyl]], self.pair)
                for limb, cyl in mdl.LIMB_CYLINDERS.items()}

    def _match(self, T, left, E, dt, rig):
        """The paper's test for the start of tracking: the relaxed model's edge score against
        the image (module docstring), for the model facing the camera and turned by each of
        :data:`MATCH_YAWS_DEG`; the best turn that passes wins."""
        t0 = time.perf_counter()
        fg = hd.foreground(left, self.background[0])
        fgimg = np.repeat((fg * 255).astype(np.float32)[..., None], 3, -1)
        full = np.full((2, ms.RINGS, 3), 255.0, np.float32)
        # sideways in the image: the rectified camera's x axis in the world
        aside_dir = np.linalg.inv(T)[:3, 0]
        head = self.X[mdl.HEAD].copy()
        best = None
        for yaw in MATCH_YAWS_DEG:
            self._build_model(head, rig, yaw)
            X, Xp = mdl.simulate(self.body, self.X, self.X_prev, self.body.inv_mass, dt, steps=PHYSICS_STEPS)
            self.X, self.X_prev = X, Xp
            Z = self._zbuffers(T)
            fgs, edges, aside = [], [], []
            for limb, idx in mdl.LIMBS.items():
                radii = [self.body.radii[c] for c in mdl.LIMB_CYLINDERS[limb]]
                pts = mdl.extended(self.body, limb, X[list(idx)])
                # the limb where the model hangs it, and moved sideways by MATCH_SHIFT radii either way
                cand = np.stack([pts, pts - MATCH_SHIFT * radii[0] * aside_dir, pts + MATCH_SHIFT * radii[0] * aside_dir])
                sc = ms.limb_scores(self.pair, T, cand, radii, E, fgimg, full, Z[limb], 0.0, np.zeros(2))
                fgs.append(sc[0, 1])
                edges.append(sc[0, 0])
                aside.append(sc[1:, 0].max())
            passed = all(e >= max(MATCH_EDGE, MATCH_PEAK * a) for e, a in zip(edges, aside)) and \
                np.mean(fgs) >= MATCH_FOREGROUND
            scores = {"yaw_deg": yaw, "foreground": [float(x) for x in fgs], "edge": [float(x) for x in edges],
                      "edge_aside": [float(x) for x in aside], "passed": bool(passed)}
            if best is None or (passed, np.mean(edges)) > (best[0]["passed"], np.mean(best[0]["edge"])):
                best = (scores, X, Xp, Z)
        scores, X, Xp, Z = best
        self._build_model(head, rig, scores["yaw_deg"])
        self.X, self.X_prev = X, Xp
        self.timing["measurement_s"] += time.perf_counter() - t0
        self.match_scores = scores
        if not scores["passed"]:
            return Lost(f"initialising: waiting for the relaxed pose (best turn {scores['yaw_deg']:g} deg: edge "
                        f"{min(scores['edge']):.2f} at the model, {max(scores['edge_aside']):.2f} beside it; "
                        f"foreground {np.mean(scores['foreground']):.2f})")
        self._fit_build(T, E, Z)
        self.colours = ms.ColourModel([c for cyl in mdl.LIMB_CYLINDERS.values() for c in cyl])
        self._learn(T, left, fg, Z)
        self.filters = {limb: LimbFilter(limb, self.body, self.rng, self.params["limb_particles"],
                                         depth_sigma=self.params["depth_noise"] * DEPTH_SIGMA_M,
                                         kappa=self.params["kappa"], use_occlusion=self.params["occlusion"],
                                         velocity_gain=self.params["velocity_gain"],
                                         hand_edges=self.params["hand_edges"])
                        for limb in mdl.LIMBS}
        for f in self.filters.values():
            f.start(self.X)
        self.learned = 1
        self.state = "track"
        return self._estimate(rig)

    def _fit_build(self, T, E, Z):
        """The build factor (all radii) whose limb outlines best meet the edges at the relaxed pose:
        the summed edge score of the four limbs over :data:`BUILDS`. A radius the model gets wrong
        otherwise becomes a depth error (a thicker person's limbs look nearer)."""
        img = np.zeros(E.shape + (3,), np.float32)  # the colour part is not used here
        ref = np.zeros((2, ms.RINGS, 3), np.float32)
        total = np.zeros(len(BUILDS))
        for limb, idx in mdl.LIMBS.items():
            radii = np.array([self.body.radii[c] for c in mdl.LIMB_CYLINDERS[limb]]) / self.body.build
            for k, b in enumerate(BUILDS):
                total[k] += ms.limb_scores(self.pair, T, mdl.extended(self.body, limb, self.X[list(idx)])[None], radii * b,
                                           E, img, ref, Z[limb],
                                           0.0, np.zeros(2))[0, 0]
        b = float(BUILDS[int(np.argmax(total))])
        self.body = mdl.body_model(self.body.height_m, build=b, depth_ratio=self.params["depth_ratio"])
        self.seg_radii = np.array([self.body.radii[n] * (1.15 if n == "head" else 1.0) for n in SEGMENTS])

    def _learn(self, T, left, fg, Z):
        pts = {limb: mdl.extended(self.body, limb, self.X[list(idx)]) for limb, idx in mdl.LIMBS.items()}
        self.colours.update(self.pair, T, pts, mdl.LIMB_CYLINDERS, self.body.radii, left, fg, Z)
        self.colours.background_level(self.background[0], self.rng)

    # -- tracking ---------------------------------------------------------------------------
    def _track(self, T, left, right, E, motion, dt, rig, grey_left):
        t0 = time.perf_counter()
        Z = self._zbuffers(T)
        cam = np.linalg.inv(T)[:3, 3]
        mh, mw = motion.shape
        scale = left.shape[1] / mw

        def motion_at(pts):
            uv, _ = self.pair.project(T, pts)
            iu = np.clip((uv[..., 0] / scale).astype(int), 0, mw - 1)
            iv = np.clip((uv[..., 1] / scale).astype(int), 0, mh - 1)
            return motion[iv, iu]

        D = None
        if self.params["limb_stereo"]:
            ts = time.perf_counter()
            D = ms.disparity_map(grey_left, ms.grey(right), self.pair)
            for f in self.filters.values():
                f.disparity = (D, self.params["stereo_weight"], self.pair.size)
            spent = time.perf_counter() - ts
            self.timing["stereo_s"] += spent
            t0 += spent  # the motion model's time without the stereo map's
        if self.params["hand_proposal"] > 0:
            ts = time.perf_counter()
            cands = hands.hand_candidates(self.pair, T, left, self.skin, self.X, self.body, D, right)
            for name in ("arm_left", "arm_right"):
                self.filters[name].proposal = (cands[name], self.params["hand_proposal"])
            spent = time.perf_counter() - ts
            self.timing["hands_s"] += spent
            t0 += spent  # the motion model's time without the hands' detection
        for f in self.filters.values():
            f.predict(self.X, self.X_prev, cam, motion_at)
        if self.params["hand_stereo"]:
            for name in ("arm_left", "arm_right"):
                f = self.filters[name]
                pm = f.particles.mean(0)
                hc = hand_centre(pm, mdl.extended(self.body, name, pm))
                obs = hd.hand_depth(self.pair, T, left, right, self.skin, hc,
                                    HAND_RADIUS * self.body.radii[mdl.LIMB_CYLINDERS[name][1]],
                                    head=(self.X[mdl.HEAD], self.body.radii["head"]))
                f.depth_obs = obs
        t1 = time.perf_counter()
        e_def = float(E.mean())
        img = left.astype(np.float32)
        est = {}
        for name, f in self.filters.items():
            def lik(pts, f=f, z=Z[name]):
                return f.loglik(self.pair, T, E, img, self.colours, z, e_def, pts)
            est[name] = f.weigh(self.X, lik, self.params["layers"])
        t2 = time.perf_counter()
        X = self.X.copy()
        inv = self.body.inv_mass.copy()
        for name, (mean, spread) in est.items():
            idx = list(mdl.LIMBS[name])
            X[idx] = mean
            inv[idx] = 1.0 / mdl.filter_mass(spread)
        gs = np.ones(16)
        gs[list(mdl.TRUNK)] = self.params["trunk_gravity"]
        Xn, _ = mdl.simulate(self.body, X, X, inv, dt, steps=PHYSICS_STEPS, gravity_scale=gs)
        for name, f in self.filters.items():
            f.shift(Xn[list(mdl.LIMBS[name])])
        self.X_prev, self.X = self.X, Xn
        if self.learned < self.params["learn_frames"]:
            fg = hd.foreground(left, self.background[0])
            self._learn(T, left, fg, self._zbuffers(T))
            self.learned += 1
        t3 = time.perf_counter()
        self.timing["motion_s"] += t1 - t0
        self.timing["measurement_s"] += t2 - t1
        self.timing["physics_s"] += t3 - t2
        self.tracked_frames += 1
        return self._estimate(rig)

    def _estimate(self, rig) -> KeypointEstimate:
        pre = self.params["prefix"]
        pts3 = {pre + n: self.X[k].copy() for k, n in enumerate(mdl.POINTS)}
        pts2 = {}
        for cam in rig.cameras:
            uv, _ = cam.project(self.X)
            pts2[cam.name] = {pre + n: uv[k] for k, n in enumerate(mdl.POINTS) if np.all(np.isfinite(uv[k]))}
        return KeypointEstimate(points_3d_m=pts3, points_2d_px=pts2)
