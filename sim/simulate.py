"""Simulation on one clock, and the generation job (scenario -> sequence folder).

Clock. Physics advances with the scenario's fixed ``physics_dt_s``; the camera period is a
whole number of physics steps (the scenario checks it), so camera tick ``i`` is at exactly
``i * steps_per_frame`` steps, time ``i / camera_fps``. Frame 0 is the initial state.

Failure. MuJoCo's automatic reset on bad accelerations is disabled in the model; after
every step the warning counters and the state are checked, and a warning or a non-finite
value stops the job with :class:`SimulationError` naming the scenario file and the time.
Nothing already written is lost: the partial folder stays for inspection.

Image noise (scenario ``noise``): Gaussian blur first (optics), then additive Gaussian
pixel noise (sensor), both after the lens remap. Each frame and camera draws its noise from
its own generator derived from the seed (stream 1), so a resumed job draws the same noise.
"""

from __future__ import annotations

import functools
import json
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import mujoco
import numpy as np
import scipy.special

from models.objects import object_path

from . import groundtruth
from .dataset import SequenceWriter, sha256
from .hand import sensors
from .render import View, gl_backend, make_renderer
from .scenario import STREAMS
from .scene import Scene, build_scene
from .world import light_diffuse_at, lighting_changes

_WARNINGS = [w for w in mujoco.mjtWarning.__members__.values() if w.name != "mjNWARNING"]
_last_warning: list[str] = []


def _on_mujoco_warning(msg: str):
    # MuJoCo would print its warning to stderr; keep it for the one-line error instead
    _last_warning[:] = [" ".join(str(msg).split())]


#: A scene that starts with two things this far inside each other gets a warning when generated.
WARN_PENETRATION_M = 0.005


class SimulationError(RuntimeError):
    """The physics went wrong (a MuJoCo warning, NaN or divergence)."""


class Simulation:
    """Steps a scene's physics and stops on the first sign of trouble."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.model = scene.model
        self.data = mujoco.MjData(self.model)
        scene.initialize(self.data)
        mujoco.set_mju_user_warning(_on_mujoco_warning)
        mujoco.mj_forward(self.model, self.data)
        self.steps = 0
        self._t_step = 0.0

    def _fail(self, what: str):
        scn = self.scene.scenario
        raise SimulationError(f"{scn.source}: t={self._t_step:.4f} s (physics step {self.steps}): {what}")

    def step(self, n: int = 1):
        """Advance ``n`` physics steps; errors name the time at which the failing step began."""
        m, d = self.model, self.data
        for _ in range(n):
            self._t_step = d.time
            _last_warning.clear()
            self.scene.control(d)
            mujoco.mj_step(m, d)
            self.scene.after_step(d)
            self.steps += 1
            for w in _WARNINGS:
                if d.warning[w].number:
                    said = f" ({_last_warning[0]})" if _last_warning else ""
                    self._fail(f"MuJoCo warning {w.name}{said}; the physics is unstable")
            if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
                self._fail("the state became NaN or infinite")
            if np.abs(d.qvel).max(initial=0) > 1e4:
                self._fail(f"a velocity reached {np.abs(d.qvel).max():.3g}; the physics diverged")

    def frames(self, n_frames: int, steps_per_frame: int, steps_per_sample: int | None = None, *, on_sample=None):
        """Yield frame indices with ``self.data`` at each camera tick.

        With ``on_sample``, ``on_sample(k)`` is called at every sensor sample ``k`` (every
        ``steps_per_sample`` steps, sample 0 at t = 0, after ``mj_kinematics`` so positions
        match ``qpos``), before the frame whose tick it shares is yielded.

        ``mj_step`` leaves positions, contacts and forces computed for the state *before* its
        integration; ``mj_forward`` at each tick makes every derived quantity (body and site
        poses, contacts, contact forces, what the renderer draws) match ``qpos`` at
        ``data.time``."""
        per = steps_per_sample or steps_per_frame
        sample = 0
        if on_sample:
            on_sample(0)
        for i in range(n_frames):
            if i:
                for _ in range(steps_per_frame // per):
                    self.step(per)
                    sample += 1
                    if on_sample:
                        mujoco.mj_kinematics(self.model, self.data)
                        on_sample(sample)
                mujoco.mj_forward(self.model, self.data)
            yield i


@functools.lru_cache(maxsize=8)
def _rounded_gaussian_table(sigma: float) -> np.ndarray:
    """Inverse CDF of ``round(N(0, sigma))`` tabulated on 65536 equal-probability steps.

    Adding Gaussian noise to an 8-bit image and rounding gives ``x + round(n)`` for integer
    ``x``, so drawing ``round(n)`` directly is the same distribution (to 1/65536 in
    probability) at a fraction of the cost of 900,000 normal draws per view."""
    kmax = int(np.ceil(8 * sigma)) + 1
    k = np.arange(-kmax, kmax + 1)
    cdf = scipy.special.ndtr((k + 0.5) / sigma)  # P(round(n) <= k)
    u = (np.arange(65536) + 0.5) / 65536
    return k[np.searchsorted(cdf, u)].astype(np.int16)


#: Raised whenever the same scenario would render or record differently (2: anti-aliased RGB by
#: default, the realistic hand, faces, COCO visibility; 3: supersampled instead of multisampled
#: RGB, the skin texture, the floor drawn in 0.5 m cells, colour PNGs written by fpng: the same
#: pixels, other bytes; 4: the realistic hand's first web space; 5: the spherical grasps' pre-shape opened as a
#: person's, sim/motion/grasp.py; 6: the digits end at [B92]'s fingertip, their distal segments
#: shortened by the tip radius, models/hand/hand_spec.yaml, and the opposition grasps (pinch, box)
#: from a person's pinch posture, the hand leaning into them, sim/motion/grasp.py; 7: the
#: realistic hand's sleeve wound outwards, sim/hand/appearance.py: it had shown only its inside). generate-set reuses a finished sequence only if it was made by this
#: version (sim/studyset.py).
GENERATOR_VERSION = 7


def apply_noise(rgb: np.ndarray, noise: dict, *, rng: np.random.Generator) -> np.ndarray:
    """Blur, then additive Gaussian pixel noise rounded to grey levels (see module docstring);
    ``rng``: the frame's and camera's generator (stream ``pixel_noise``)."""
    if noise["blur_sigma_px"] > 0:
        rgb = cv2.GaussianBlur(rgb, (0, 0), noise["blur_sigma_px"])
    if noise["pixel_sigma"] > 0:
        table = _rounded_gaussian_table(float(noise["pixel_sigma"]))
        n = np.take(table, rng.integers(0, 65536, size=rgb.shape, dtype=np.uint16))  # take: twice as fast as []
        rgb = np.clip(rgb.astype(np.int16) + n, 0, 255).astype(np.uint8)
    return rgb


def _develop(renderer, caps, gt, scene, scn, i):
    """Worker-thread half of a frame: raw buffers -> views with noise, image-space truth."""
    views = []
    for c, cap in enumerate(caps):
        v = renderer.develop(cap)
        views.append(View(apply_noise(v.rgb, scn["noise"], rng=scn.rng("pixel_noise", i, c)), v.depth_m, v.parts))
    return views, groundtruth.image_truth(scene, gt, views)


def versions() -> dict:
    import importlib.metadata as md

    def v(pkg):
        try:
            return md.version(pkg)
        except md.PackageNotFoundError:
            return None

    return {"grasp-testbed": v("grasp-testbed"), "mujoco": mujoco.__version__, "numpy": np.__version__,
            "opencv": cv2.__version__, "python": sys.version.split()[0], "pyrender": v("pyrender-maintained"),
            "platform": platform.platform()}


class GraspTrack:
    """Object and palm poses at every camera frame of a grasp trial, and the verdict of
    :func:`sim.motion.grasp.judge` on them (inactive when the scene runs no grasp)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.active = scene.hand is not None and scene.hand.grasp_object_body >= 0  # a grasp, not a rigid motion
        self.t, self.obj, self.palm, self.palm_q = [], [], [], []

    def record(self, data):
        if self.active:
            h = self.scene.hand
            self.t.append(data.time)
            self.obj.append(data.xipos[h.grasp_object_body].copy())
            self.palm.append(data.xpos[h.palm_body].copy())
            self.palm_q.append(data.xquat[h.palm_body].copy())

    def verdict(self, data) -> dict:
        from .motion.grasp import digits_touching, judge

        h = self.scene.hand
        touching = digits_touching(self.scene.model, data, h.grasp_object_body, digit_bodies=h.digit_bodies)
        return judge(h.program, self.t, self.obj, palm_pos=self.palm, palm_quat=self.palm_q, touching_end=touching)


def grasp_trial(scn) -> dict:
    """The physics of a grasp scenario alone (no rendering, nothing written) and its verdict:
    the same one :func:`generate` stores, since rendering does not touch the physics. Adds
    ``penetration_m``, the deepest hand-object or digit-digit contact over the camera frames
    (where :func:`generate` records contacts), and the hand's 20 joint angles at every camera
    frame (``joints_rad`` (frames, 20), :data:`models.hand.spec.JOINT_NAMES` order; ``time_s``),
    the same as a sequence's ``hand_joints_rad``; and the tracker sensors' stream at
    ``sensor_hz`` (``sensor_time_s`` (S,), ``sensor_pos_m`` / ``sensor_quat_wxyz`` (S, 8, 3 / 4)
    true, ``sensor_measured_*`` through the noise model with the same draws as :func:`generate`,
    so the same bytes as a sequence's). The scene is built without images (no skin)."""
    scene = build_scene(scn, images=False)
    track = GraspTrack(scene)
    if not track.active:
        raise ValueError(f"{scn.source}: subject.grasp.type is none: there is no grasp to judge")
    sim = Simulation(scene)
    m, h = scene.model, scene.hand
    hand_bodies = set().union(*h.digit_bodies.values())
    deepest = 0.0
    joints = []
    samples: list = []

    def on_sample(k):
        pos, quat = sensors.read_sensors(sim.data, h.sensor_site_ids)
        mpos, mquat = sensors.measure(pos, quat, scn.rng("sensor_noise", k))
        samples.append((k, sim.data.time, pos, quat, mpos, mquat))

    for _ in sim.frames(scn.frame_count, scn.steps_per_frame, scn.steps_per_sample, on_sample=on_sample):
        track.record(sim.data)
        joints.append(sim.data.qpos[h.qpos_adr].copy())
        for c in sim.data.contact[:sim.data.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            if (b1 in hand_bodies and b2 in hand_bodies) or h.grasp_object_body in (b1, b2) and (b1 in hand_bodies or b2 in hand_bodies):
                deepest = max(deepest, -c.dist)
    stream = groundtruth.sensor_truth(samples, scn.frame_count - 1)
    return track.verdict(sim.data) | {"penetration_m": deepest, "joints_rad": np.array(joints),
                                      "time_s": np.arange(len(joints)) / scn["camera_fps"]} | {
        k: stream[k] for k in ("sensor_time_s", "sensor_pos_m", "sensor_quat_wxyz", "sensor_measured_pos_m",
                               "sensor_measured_quat_wxyz")}


def generate(scn, out_dir, progress=None, *, log=print, stats: dict | None = None) -> Path:
    """Generate (or resume) the sequence of resolved scenario ``scn`` into ``out_dir``.

    With the MuJoCo renderer the physics of frame i + 1 runs on a second thread while frame i
    is drawn: everything that reads the state of frame i (the renderer's
    :meth:`~sim.render.mujoco_backend.MujocoRenderer.prepare`, the geometric truth, contacts)
    is done before the physics moves on, and the drawing reads only what ``prepare`` kept.
    (MuJoCo releases the GIL in ``mj_step`` and in its OpenGL calls.)

    ``progress(done, total)`` is called after each frame. ``stats``, when given, receives
    per-stage seconds (main thread: physics (with the overlap: waiting for it), render (GL
    capture), groundtruth (geometric);
    writer threads, summed: encode_write (develop buffers, noise, image truth, PNG encode,
    write); write_wait, finish) and the frame counts. Returns the published folder.
    """
    out_dir = Path(out_dir)
    scene = build_scene(scn)
    n, spf = scn.frame_count, scn.steps_per_frame
    writer = SequenceWriter(out_dir, scn.to_yaml(), [c.name for c in scene.cameras], outputs=scn["outputs"])
    timing = {"physics_s": 0.0, "render_s": 0.0, "groundtruth_s": 0.0}
    resumed = sum(writer.frame_done(i) for i in range(n))
    if resumed:
        log(f"resuming {out_dir}: {resumed} of {n} frames already written")
    sim = Simulation(scene)
    track = GraspTrack(scene)
    pen = {"initial_m": 0.0, "initial_parts": ["", ""], "max_m": 0.0, "max_parts": ["", ""], "max_frame": -1}
    sensor_buf: list = []
    on_sample = None
    if scene.hand is not None:
        def on_sample(k):
            pos, quat = sensors.read_sensors(sim.data, scene.hand.sensor_site_ids)
            mpos, mquat = sensors.measure(pos, quat, scn.rng("sensor_noise", k))
            sensor_buf.append((k, sim.data.time, pos, quat, mpos, mquat))
    frames = sim.frames(n, spf, scn.steps_per_sample, on_sample=on_sample)
    lighting = scn["scene"]["lighting"]
    light_ids = [mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_LIGHT, f"light{k}") for k in range(lighting["count"])] \
        if lighting_changes(lighting) else []
    ahead = None  # the physics of the next frame, running while this frame is drawn
    physics = ThreadPoolExecutor(max_workers=1, thread_name_prefix="physics")
    try:
        with make_renderer(scene, scn["render"]["backend"], scn["render"]["quality"]) as renderer:
            overlap = hasattr(renderer, "prepare")
            while True:
                t0 = time.perf_counter()
                i = ahead.result() if ahead is not None else next(frames, None)
                ahead = None
                if i is None:
                    break
                t1 = time.perf_counter()
                timing["physics_s"] += t1 - t0
                todo = not writer.frame_done(i)
                cams = range(len(scene.cameras))
                if todo:  # everything that reads the state of frame i, before the physics moves on
                    for k in light_ids:  # a lighting that changes over time (scene.lighting.end_*)
                        scene.model.light_diffuse[k] = light_diffuse_at(lighting, i / scn["camera_fps"], scn["duration_s"])
                    preps = [renderer.prepare(sim.data, c) for c in cams] if overlap else None
                    caps = None if overlap else [renderer.capture(sim.data, c) for c in cams]
                    t2 = time.perf_counter()
                    gt = groundtruth.geometric_truth(scene, sim.data, i)
                    if scene.hand is not None:
                        gt.update(groundtruth.sensor_truth(sensor_buf, i))
                    timing["render_s"] += t2 - t1
                    timing["groundtruth_s"] += time.perf_counter() - t2
                sensor_buf.clear()
                track.record(sim.data)
                depth, part_a, part_b = groundtruth.deepest_penetration(scene, sim.data)
                if overlap:
                    ahead = physics.submit(next, frames, None)
                if todo:
                    t3 = time.perf_counter()
                    if overlap:
                        caps = [renderer.draw(p) for p in preps]
                    timing["render_s"] += time.perf_counter() - t3
                    writer.write_frame(i, functools.partial(_develop, renderer, caps, gt, scene, scn, i))
                if i == 0:
                    pen["initial_m"], pen["initial_parts"] = depth, [part_a, part_b]
                    if depth > WARN_PENETRATION_M:
                        log(f"warning: {scn.source}: the scene starts with {part_a} {1000 * depth:.1f} mm inside "
                            f"{part_b} (see meta.json penetration)")
                if depth > pen["max_m"]:
                    pen.update(max_m=depth, max_parts=[part_a, part_b], max_frame=i)
                if progress:
                    progress(i + 1, n)
        writer.flush()
    except BaseException:
        writer.release()  # a later run resumes the frames written so far
        raise
    finally:
        if ahead is not None:  # an error while the physics ran ahead: let it finish, keep the first error
            try:
                ahead.result()
            except Exception:
                pass
        physics.shutdown(wait=True)
        writer.close()
    static = groundtruth.static_truth(scene)
    if track.active:
        h = scene.hand
        verdict = track.verdict(sim.data)
        scene.extras["grasp"].update(verdict)
        static["grasp_success"] = np.bool_(verdict["success"])
        log(f"grasp {h.program.grasp} of {h.program.object_name}: "
            + ("success" if verdict["success"] else "failed: " + "; ".join(verdict["failure"])))
    meta = {
        "generator_version": GENERATOR_VERSION,
        "scenario": scn.resolved,
        "scenario_source": scn.source,
        "seed": scn.seed,
        "versions": versions(),
        "gl_backend": gl_backend(),
        "render_backend": scn["render"]["backend"],
        "render_quality": scn["render"]["quality"],
        "camera_fps": scn["camera_fps"],
        "physics_dt_s": scn["physics_dt_s"],
        "steps_per_frame": spf,
        "part_names": scene.part_names,
        "visibility_tol_m": groundtruth.VISIBILITY_TOL_M,
        "scene_extras": scene.extras,
        "penetration": pen,
        "rng_streams": {"derivation": "numpy SeedSequence([seed, stream, *indices])", "streams": dict(STREAMS)},
        "object_files": {o["name"]: {"path": str(p), "sha256": sha256(p)} for o, p in
                         ((o, Path(o["file"]) if o["type"] == "mjcf" else object_path(o["type"]))
                          for o in scn["objects"])},
        "resumed_frames": resumed,
    }
    json.dumps(meta)  # fail before publishing if anything is not serialisable
    t0 = time.perf_counter()
    out = writer.finish(n, static, meta, rig=scene.rig, stack=groundtruth.stack)
    if stats is not None:
        stats.update(timing, encode_write_s=writer.encode_s, write_wait_s=writer.wait_s,
                     finish_s=time.perf_counter() - t0, frames=n, rendered_frames=n - resumed)
    return out
