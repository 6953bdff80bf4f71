"""The inspector's engine: one hand pose, camera and model shape in, the MuJoCo render of that
pose with the tracker's quadric outline over it and the validate-projection figures out
(GRASP D3 report section 3.1.1.6, the slider GUI of the hand model).

A **state** (a JSON mapping, :func:`default_state` gives a complete one) holds

- ``participant`` (1..5) and ``appearance`` (``model``: the exact quadric look; ``realistic``:
  the skinned hand) of the *rendered* hand;
- ``palm_position_m`` and ``palm_euler_deg`` (intrinsic x-y-z, as a scenario's
  ``subject.position_m`` / ``euler_deg``): the palm's 6 DOF, ``world_from_hand``;
- ``joints_deg``: the 20 joint angles by name (:data:`models.hand.spec.JOINT_NAMES`), clipped
  to the rendered participant's limits;
- ``rig``: the stereo rig as a scenario's ``rig`` section (``preset``, ``size_px``,
  ``focal_px``, ``principal_offset_px``, ``distortion``, ``baseline_m``, ``position_m``,
  ``look_at_m``); the inspector shows the left camera;
- ``part`` and ``part_params``: the shape of the tracker's model (the nominal hand by default):
  for a digit ``lengths_mm`` (3) and ``radii_mm`` (4), for the palm ``length_mm``,
  ``half_width_mm``, ``half_thickness_mm``, ``cap_length_mm``;
- ``orbit``: ``azimuth_deg``, ``elevation_deg`` of the 3D model view.

What costs what: a change of the participant, the appearance or the rig's intrinsics builds
and compiles a new scene (a fraction of a second; the last :data:`KEEP_SCENES` are kept); the
rig's position and look-at point only move the MuJoCo cameras; the pose and the model's shape
only pose the model and render again. All MuJoCo and GL calls must come from one thread
(the app runs them on its single render thread).

The figures are :func:`sim.harness.projection.score_view`'s, the same as
``grasp-testbed validate-projection``: the mean contour distance of the model's visible
outline to the rendered parts' boundaries, the visibility agreement and the silhouette IoU.
"""

from __future__ import annotations

import base64
import copy
import dataclasses
import math
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
BASE_SCENARIO = REPO / "scenarios" / "inspect" / "hand.yaml"
KEEP_SCENES = 3
#: the rig fields that need a new scene (the renderer's image size and lens)
INTRINSICS = ("preset", "size_px", "focal_px", "principal_offset_px", "distortion", "baseline_m", "toe_in_deg")
#: the 3D model view: image size and its camera's distance from the palm
ORBIT_SIZE_PX, ORBIT_DISTANCE_M = (360, 300), 0.6
PALM_PARAMS = ("length_mm", "half_width_mm", "half_thickness_mm", "cap_length_mm")


class StateError(ValueError):
    """A state field the inspector cannot use; the message names the field."""


def _vec(state, key, n):
    v = state.get(key)
    try:
        a = np.asarray(v, float).reshape(-1)
    except (TypeError, ValueError):
        raise StateError(f"{key}: expected {n} numbers, got {v!r}") from None
    if a.shape != (n,) or not np.isfinite(a).all():
        raise StateError(f"{key}: expected {n} finite numbers, got {v!r}")
    return a


def nominal_spec():
    from models.hand.spec import load_spec

    return load_spec()


def part_params(spec, part: str) -> dict:
    """The editable shape parameters of ``part`` (``palm`` or a digit) of a hand spec, mm."""
    if part == "palm":
        p = spec.palm
        return {"length_mm": 1000 * p.length_m, "half_width_mm": 1000 * p.half_width_m,
                "half_thickness_mm": 1000 * p.half_thickness_m, "cap_length_mm": 1000 * p.cap_length_m}
    d = spec.digit(part)
    return {"lengths_mm": [1000 * x for x in d.lengths_m], "radii_mm": [1000 * x for x in d.radii_m]}


def with_part_params(spec, part: str | None, params: dict | None):
    """``spec`` with the shape parameters of one part replaced (module docstring)."""
    from models.hand.spec import DIGITS

    if not part or not params:
        return spec
    if part == "palm":
        vals = {}
        for k in PALM_PARAMS:
            if k in params:
                try:
                    v = float(params[k])
                except (TypeError, ValueError):
                    raise StateError(f"part_params.{k}: expected a number of mm, got {params[k]!r}") from None
                if not (0.5 <= v <= 300):
                    raise StateError(f"part_params.{k}: {v} mm is not a palm size (0.5..300 mm)")
                vals[k[:-3] + "_m"] = v / 1000
        return dataclasses.replace(spec, palm=dataclasses.replace(spec.palm, **vals))
    if part not in DIGITS:
        raise StateError(f"part: {part!r} is not palm or a digit ({', '.join(DIGITS)})")
    new = {}
    for k, n in (("lengths_mm", 3), ("radii_mm", 4)):
        if k in params:
            a = _vec(params, k, n)
            if (a <= 0.5).any() or (a > 200).any():
                raise StateError(f"part_params.{k}: every value must lie in (0.5, 200] mm, got {a.tolist()}")
            new[k[:-3] + "_m"] = tuple(float(x) / 1000 for x in a)
    digits = tuple(dataclasses.replace(x, **new) if x.name == part else x for x in spec.digits)
    return dataclasses.replace(spec, digits=digits)


def default_state(scenario_path=BASE_SCENARIO) -> dict:
    """A complete state from a hand scenario (its participant, appearance, palm pose, posture
    and rig)."""
    from models.hand.spec import JOINT_NAMES

    from ...hand.postures import posture_rad
    from ...hand.spec import participant_spec
    from ...scenario import load

    scn = load(scenario_path)
    subj = scn["subject"]
    if subj["type"] != "hand":
        raise StateError(f"{scenario_path}: subject.type: the inspector needs a hand scenario, got {subj['type']!r}")
    spec = participant_spec(subj["participant"])
    q = posture_rad(subj["posture"], spec.limits_rad, subj["joints_deg"])
    rig = {k: copy.deepcopy(scn["rig"][k]) for k in INTRINSICS + ("position_m", "look_at_m")}
    return {"participant": int(subj["participant"]), "appearance": subj["hand_appearance"],
            "palm_position_m": list(map(float, subj["position_m"])), "palm_euler_deg": list(map(float, subj["euler_deg"])),
            "joints_deg": {n: float(np.degrees(v)) for n, v in zip(JOINT_NAMES, q)},
            "rig": rig, "part": "index", "part_params": {}, "orbit": {"azimuth_deg": 30.0, "elevation_deg": 35.0}}


def limits(participant: int) -> dict:
    """Joint name -> [lo, hi] degrees of a participant's hand (the sliders' ranges)."""
    from models.hand.spec import JOINT_NAMES

    from ...hand.spec import participant_spec

    lim = np.degrees(participant_spec(participant).limits_rad)
    return {n: [float(a), float(b)] for n, (a, b) in zip(JOINT_NAMES, lim)}


def world_from_hand(state) -> np.ndarray:
    from models.transforms import quat_from_euler_xyz, transform_from_pos_quat

    return transform_from_pos_quat(_vec(state, "palm_position_m", 3), quat_from_euler_xyz(_vec(state, "palm_euler_deg", 3)))


def joint_angles_rad(state, spec) -> np.ndarray:
    """(20,) radians from ``state['joints_deg']`` (missing joints: 0), clipped to ``spec``'s limits."""
    from models.hand.spec import JOINT_NAMES

    j = state.get("joints_deg") or {}
    if not isinstance(j, dict):
        raise StateError("joints_deg: expected a mapping of joint name to degrees")
    unknown = sorted(set(j) - set(JOINT_NAMES))
    if unknown:
        raise StateError(f"joints_deg: unknown joint {unknown[0]!r}")
    try:
        q = np.radians([float(j.get(n, 0.0)) for n in JOINT_NAMES])
    except (TypeError, ValueError):
        raise StateError("joints_deg: every angle must be a number") from None
    lim = spec.limits_rad
    return np.clip(q, lim[:, 0], lim[:, 1])


def orbit_camera(state, target_m):
    """The 3D model view's camera: on a sphere of :data:`ORBIT_DISTANCE_M` around ``target_m``
    (the middle of the hand's keypoints)."""
    from models.camera import Camera, look_at

    o = state.get("orbit") or {}
    az, el = math.radians(float(o.get("azimuth_deg", 30.0))), math.radians(float(o.get("elevation_deg", 35.0)))
    el = max(-1.45, min(1.45, el))  # look_at needs a horizontal component of the viewing direction
    eye = np.asarray(target_m) + ORBIT_DISTANCE_M * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    w, h = ORBIT_SIZE_PX
    K = np.array([[420.0, 0, (w - 1) / 2], [0, 420.0, (h - 1) / 2], [0, 0, 1]])
    return Camera("orbit", K, np.zeros(5), look_at(eye, target_m), (w, h))


def encode_jpeg(rgb: np.ndarray, quality: int = 90) -> str:
    import cv2

    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(rgb[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality])
    return base64.b64encode(buf.tobytes()).decode("ascii")


def _points(uv, sel) -> list:
    return np.round(uv[sel], 2).tolist()


class _LiveScene:
    """One compiled scene with its renderer and state."""

    def __init__(self, scn, quality: str):
        import mujoco

        from models.hand.kinematics import BODY_NAMES

        from ...render.mujoco_backend import MujocoRenderer
        from ...scene import build_scene

        self.scenario = scn
        self.scene = build_scene(scn)
        self.renderer = MujocoRenderer(self.scene, quality=quality)
        self.data = mujoco.MjData(self.scene.model)
        self.scene.initialize(self.data)
        h = self.scene.hand
        m = self.scene.model
        self.palm_qadr = int(m.jnt_qposadr[m.body_jntadr[h.palm_body]])
        self.body_part_ids = np.array([self.scene.part_names.index(f"hand/{b}") for b in BODY_NAMES])

    def close(self):
        self.renderer.close()


class Inspector:
    """Renders states (module docstring). Not thread-safe: call from one thread."""

    def __init__(self, scenario_path=BASE_SCENARIO, *, quality: str = "draft"):
        from ...schema import read_yaml

        self.scenario_path = Path(scenario_path)
        self.raw = read_yaml(self.scenario_path)
        self.quality = quality
        self._scenes: OrderedDict = OrderedDict()
        self._model_cache: tuple | None = None
        self._last = None
        self.defaults = default_state(self.scenario_path)

    def close(self):
        for s in self._scenes.values():
            s.close()
        self._scenes.clear()

    # -- scenes ---------------------------------------------------------------------------
    def _scenario(self, state):
        from ...scenario import ScenarioError, resolve

        raw = copy.deepcopy(self.raw)
        rig = state.get("rig") or {}
        raw["rig"] = {**raw.get("rig", {}), **{k: rig[k] for k in INTRINSICS + ("position_m", "look_at_m") if rig.get(k) is not None}}
        subj = raw.setdefault("subject", {})
        subj["participant"] = int(state.get("participant", subj.get("participant", 1)))
        subj["hand_appearance"] = state.get("appearance", subj.get("hand_appearance", "realistic"))
        raw.setdefault("outputs", {})["depth"] = True
        try:
            return resolve(raw, str(self.scenario_path), self.scenario_path.parent)
        except ScenarioError as e:
            raise StateError(str(e)) from None

    def _live(self, state):
        """The scene for the state's participant, appearance and rig intrinsics (built once;
        the rig's position and look-at point are the state's, checked here)."""
        rig = state.get("rig") or {}
        if not isinstance(rig, dict):
            raise StateError("rig: expected a mapping (a scenario's rig section)")
        key = repr((state.get("participant"), state.get("appearance"), [rig.get(k) for k in INTRINSICS]))
        live = self._scenes.get(key)
        if live is None:
            scn = self._scenario(state)
            live = _LiveScene(scn, self.quality)
            self._scenes[key] = live
            while len(self._scenes) > KEEP_SCENES:
                self._scenes.popitem(last=False)[1].close()
        self._scenes.move_to_end(key)
        return live

    def _rig(self, live, state):
        from models.camera import look_at, make_stereo_rig

        r = dict(live.scenario["rig"])
        rig = state.get("rig") or {}
        for k in ("position_m", "look_at_m"):
            if rig.get(k) is not None:
                r[k] = _vec(rig, k, 3).tolist()
        d = np.subtract(r["look_at_m"], r["position_m"])
        if np.linalg.norm(d[:2]) < 1e-6 * max(np.linalg.norm(d), 1e-12):
            raise StateError("rig.look_at_m: the rig cannot look straight up or down, nor at its own position")
        try:
            return make_stereo_rig(look_at(r["position_m"], r["look_at_m"]), r["size_px"], r["focal_px"],
                                   baseline_m=r["baseline_m"], distortion=r["distortion"],
                                   principal_offset_px=r["principal_offset_px"], toe_in_deg=r["toe_in_deg"])
        except ValueError as e:
            raise StateError(f"rig: {e}") from None

    def _model(self, state):
        from trackers.hand.model import QuadricHand

        part, params = state.get("part"), state.get("part_params") or {}
        if not isinstance(params, dict):
            raise StateError("part_params: expected a mapping")
        key = repr((part, sorted((k, repr(v)) for k, v in params.items())))
        if self._model_cache is None or self._model_cache[0] != key:
            self._model_cache = (key, QuadricHand(with_part_params(nominal_spec(), part, params)))
        return self._model_cache[1]

    # -- one frame ------------------------------------------------------------------------
    def _render(self, state):
        """The rendered left view of ``state`` and what :meth:`figures` needs to score it."""
        import mujoco

        from models.transforms import quat_from_euler_xyz

        from ...rig import camera_to_mujoco, render_camera_for

        live = self._live(state)
        rig = self._rig(live, state)
        m, d = live.scene.model, live.data
        for cid, cam in zip(live.scene.camera_ids, rig.cameras):
            mj = camera_to_mujoco(render_camera_for(cam))
            m.cam_pos[cid], m.cam_quat[cid] = mj["pos"], mj["quat"]
        q = joint_angles_rad(state, live.scene.hand.spec)
        d.qpos[live.palm_qadr:live.palm_qadr + 3] = _vec(state, "palm_position_m", 3)
        d.qpos[live.palm_qadr + 3:live.palm_qadr + 7] = quat_from_euler_xyz(_vec(state, "palm_euler_deg", 3))
        d.qpos[live.scene.hand.qpos_adr] = q
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)  # mj_kinematics alone leaves the cameras and lights where they were
        live.renderer.pose_changed()
        view = live.renderer.render(d, 0)
        return live, rig.cameras[0], q, view

    def frame(self, state) -> dict:
        """Render ``state``: the view (a JPEG, base64), the model's outline over it (visible and
        hidden samples), the 3D model view and the time each stage took. The figures come
        from :meth:`figures` (the page asks for them after the picture, so that dragging a
        slider redraws at the render's pace). Raises :class:`StateError` for a state it
        cannot use."""
        from trackers.hand.outline import hand_outline

        t0 = time.perf_counter()
        live, cam, q, view = self._render(state)
        t_render = time.perf_counter()
        model = self._model(state)
        W = world_from_hand(state)
        try:
            o = hand_outline(model, cam, q, world_from_hand=W)
            from models.hand.kinematics import forward_kinematics

            centre = forward_kinematics(model.spec, q, W)["points"].reshape(-1, 3).mean(0)
            orbit = orbit_camera(state, centre)
            oo = hand_outline(model, orbit, q, world_from_hand=W)
        except ValueError as e:  # the camera inside a quadric
            raise StateError(f"pose: {e}") from None
        uv, valid, vis = o.uv_px[0], o.valid[0], o.visible[0]
        ouv, ovalid, ovis = oo.uv_px[0], oo.valid[0], oo.visible[0]
        # the shown camera in the 3D view: its centre and the corners of its image at 8 cm
        w, h = cam.size_px
        corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], float)
        rays = np.linalg.solve(cam.K, np.c_[corners, np.ones(4)].T).T
        pts_cam = np.vstack([[0, 0, 0], 0.08 * rays / rays[:, 2:3]])
        pts_w = (cam.world_from_cam @ np.c_[pts_cam, np.ones(5)].T).T[:, :3]
        fr_uv, _ = orbit.project(pts_w)
        t_outline = time.perf_counter()
        image = encode_jpeg(view.rgb)
        t_end = time.perf_counter()
        self._last = (repr(state), live, cam, q, W, view)
        return {
            "width": int(view.rgb.shape[1]), "height": int(view.rgb.shape[0]), "image": image,
            "outline": {"visible": _points(uv, vis), "hidden": _points(uv, valid & ~vis)},
            "model3d": {"width": ORBIT_SIZE_PX[0], "height": ORBIT_SIZE_PX[1], "visible": _points(ouv, ovis),
                        "hidden": _points(ouv, ovalid & ~ovis),
                        "camera": np.round(np.nan_to_num(fr_uv, nan=-1e4), 1).tolist()},
            "rendered_participant": int(live.scenario["subject"]["participant"]),
            "appearance": live.scenario["subject"]["hand_appearance"],
            "joints_deg_applied": {n: float(np.degrees(v)) for n, v in zip(_joint_names(), q)},
            "timings_ms": {"render": 1000 * (t_render - t0), "outline": 1000 * (t_outline - t_render),
                           "encode": 1000 * (t_end - t_outline), "total": 1000 * (t_end - t0)},
            "_view": view,
        }

    def figures(self, state) -> dict:
        """validate-projection's figures for ``state`` (module docstring): the last
        :meth:`frame`'s render when it was of the same state, else a new one."""
        from ..projection import score_view, summarise

        t0 = time.perf_counter()
        if getattr(self, "_last", None) is not None and self._last[0] == repr(state):
            _, live, cam, q, W, view = self._last
        else:
            live, cam, q, view = self._render(state)
            W = world_from_hand(state)
        try:
            s = score_view(self._model(state), cam, q, world_from_hand=W, parts=view.parts, depth=view.depth_m,
                           body_part_ids=live.body_part_ids)
        except ValueError as e:
            raise StateError(f"pose: {e}") from None
        fig = summarise([s])
        return {"contour_mean_px": fig["contour_mean_px"], "contour_p95_px": fig["contour_p95_px"],
                "visibility_agreement": fig["visibility_agreement"], "iou": float(s.iou),
                "contour_samples": fig["contour_samples"], "ms": 1000 * (time.perf_counter() - t0)}

    # -- saving ---------------------------------------------------------------------------
    def save_png(self, state, path) -> Path:
        """The projection view (render plus outline, as the page draws it) as a PNG."""
        import cv2

        f = self.frame(state)
        img = f["_view"].rgb.copy()
        for key, colour in (("hidden", (255, 80, 80)), ("visible", (40, 230, 60))):
            for u, v in f["outline"][key]:
                cv2.circle(img, (int(round(u)), int(round(v))), 1, colour, -1, cv2.LINE_AA)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if not cv2.imwrite(str(path), img[:, :, ::-1]):
            raise OSError(f"{path}: cannot write the PNG")
        return path


def _joint_names():
    from models.hand.spec import JOINT_NAMES

    return JOINT_NAMES


def posture_yaml(state, name: str) -> str:
    """A scenario fragment holding the state's hand (participant, palm pose, every joint
    angle), to merge into a hand scenario's ``subject`` (``grasp-testbed generate --set`` or
    by hand). Angles are written clipped to the participant's limits, as the renderer used
    them."""
    from models.specfile import dump_yaml

    from ...hand.spec import participant_spec

    spec = participant_spec(int(state.get("participant", 1)))
    q = joint_angles_rad(state, spec)
    subject = {"type": "hand", "participant": int(state.get("participant", 1)),
               "hand_appearance": state.get("appearance", "realistic"),
               "position_m": [round(float(x), 5) for x in _vec(state, "palm_position_m", 3)],
               "euler_deg": [round(float(x), 3) for x in _vec(state, "palm_euler_deg", 3)],
               "posture": "open",
               "joints_deg": {n: round(float(np.degrees(v)), 3) for n, v in zip(_joint_names(), q)}}
    head = (f"# Hand posture {name!r}, saved by grasp-testbed inspect. Merge `subject` into a hand scenario;\n"
            "# joints_deg gives all 20 angles, so the named posture underneath does not matter.\n")
    return head + dump_yaml({"subject": subject})
