"""Scenario files: YAML in, a validated and fully resolved scenario out.

A scenario is a YAML mapping with ``schema_version: 1``. Every field is declared in
:data:`SCHEMA` below (type, default, bounds, one-line meaning); ``grasp-testbed scenarios``
and FORMAT.md describe them for users.

The schema engine (field types, validation, random draws, ``--set`` overrides, YAML
reading) is :mod:`sim.schema`; this module declares the testbed's schema, and each check
across fields stands next to the section it checks (``CHECKS``, run in order after the
fields are valid).

Randomness. A numeric field marked *random* may be given as a distribution instead of a
value (``{uniform: [lo, hi]}``, ``{normal: [mean, sd]}``, ``{choice: [...]}``, see
:mod:`sim.schema`); every draw is derived from the scenario's ``seed`` alone (seed 0 is a
seed like any other), one generator per field, so changing one field leaves every other
draw as it was (a sweep over one parameter holds the rest fixed). Everything else the
testbed draws (pixel noise, clutter and furniture layouts, the wall texture, sensor noise,
the grasp trial's variability) comes from the scenario's *named streams*
(:data:`STREAMS`, :meth:`Scenario.rng`), derived from the same seed. The resolved scenario,
with every field draw replaced by its value, is stored with the sequence, and the stream
table in its ``meta.json``.

Errors. Anything wrong raises :class:`ScenarioError` whose message names the file and the
dotted field (``objects[1].type``) and what was expected.

Overrides. ``--set rig.baseline_m=0.12`` (see :func:`apply_overrides`) changes the raw
document before validation; values are parsed as YAML, list items are addressed by index
(``objects.0.type=box``).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from models.objects import OBJECT_TYPES as SHIPPED_OBJECTS
from models.specfile import dump_yaml

from .schema import MISSING, REQUIRED, F, Resolver, ScenarioError, apply_overrides, read_yaml, vec

__all__ = ["SCHEMA", "STREAMS", "Scenario", "ScenarioError", "apply_overrides", "describe", "load", "read_yaml",
           "resolve"]

SCHEMA_VERSION = 1
OBJECT_TYPES = SHIPPED_OBJECTS + ("mjcf",)
#: Part and body names the scene itself uses; objects may not take them.
RESERVED_NAMES = ("none", "floor", "wall", "clutter", "table", "furniture", "world", "hand", "person", "person2", "person3",
                  "person4", "person5")


# -- the schema, each section with the checks across its fields ------------------------------------
MOTION = {
    "type": F("enum", REQUIRED, "stance, wave, reach, point, cross_arms, fold_arms, knee_bend, one_leg, turn, "
              "walk_on_spot, hands_face, hands_chest, or bvh (a BVH file)", choices=(
                  "stance", "wave", "reach", "point", "cross_arms", "fold_arms", "knee_bend", "one_leg", "turn",
                  "walk_on_spot", "hands_face", "hands_chest", "bvh")),
    "file": F("str", None, "bvh: the BVH file, relative to the scenario file (sim/humanoid/bvh.py)"),
    "duration_s": F("float", 3.0, "how long the motion lasts, s", 0.1, 600, random=True),
    "arm": F("enum", "right", "wave, reach, point: which arm (wave also takes both)", choices=("left", "right", "both")),
    "side": F("enum", "left", "one_leg: the leg that is lifted", choices=("left", "right")),
    "yaw_deg": F("float", 0.0, "reach, point: direction from straight ahead towards the arm's side; turn: the turn "
                 "(+: to the left), degrees", -360, 360, random=True),
    "pitch_deg": F("float", 0.0, "reach: above (+) or below shoulder height, degrees", -60, 60, random=True),
    "depth_deg": F("float", 60.0, "knee_bend: how deep, degrees of hip flexion x 1.25", 0, 80, random=True),
    "rate_hz": F("float", 1.0, "wave, knee_bend, walk_on_spot, hands_face, hands_chest: cycles per second", 0.05, 5,
                 random=True),
    "speed": F("float", 1.0, "multiplies every rate and shortens every ramp (fast motions: > 1)", 0.1, 10, random=True),
}

PERSON = {
    "person": F("int", 1, "humanoid: person 1..5 of models/humanoid/humanoid_spec.yaml", 1, 5),
    "position_m": vec(3, [0.0, 0.0, 0.0], "the point between the person's feet (z is ignored: the feet stand on "
                       "the floor), m", lo=-20, hi=20, random=True),
    "yaw_deg": F("float", 0.0, "humanoid: the way the person faces at the start (0: +x), degrees", -360, 360, random=True),
    "motions": F("list", [], "humanoid: motions played one after another (sim/humanoid/motions.py; at most 1000)", hi=1000, fields=MOTION),
    "blend_s": F("float", 0.3, "humanoid: each motion blends in from the previous one over this time, s", 0.0, 5.0),
    "top_rgb": vec(3, None, "humanoid: colour of the top, replacing the person's (0..1)", lo=0, hi=1, random=True),
    "bottom_rgb": vec(3, None, "humanoid: colour of the trousers, replacing the person's (0..1)", lo=0, hi=1, random=True),
    "appear_s": F("float", 0.0, "humanoid: the person enters at this time; earlier frames show the background only "
                  "(the ICRA paper initialises from a background frame), s", 0.0, 600),
}

MAX_OTHERS = 4  # their names in the scene are person2/ .. person5/


def _check_person(person: dict, where_p: str, base_dir: Path, fail):
    """A humanoid person's fields: the person exists, and every BVH motion's file resolves,
    parses and has the joints the importer maps."""
    from models.humanoid.spec import HumanoidSpecError
    from models.humanoid.spec import load_spec as load_humanoid

    try:
        n_persons = len(load_humanoid().persons)
    except HumanoidSpecError as e:
        fail(f"{where_p}.person", str(e))
    if person["person"] > n_persons:
        fail(f"{where_p}.person", f"person {person['person']} does not exist (1..{n_persons})")
    for i, m in enumerate(person["motions"]):
        where = f"{where_p}.motions[{i}].file"
        if m["type"] == "bvh":
            if not m["file"]:
                fail(where, "a bvh motion needs a file")
            p = base_dir / m["file"]
            if not p.is_file():
                fail(where, f"file not found: {p}")
            m["file"] = str(p.resolve())
            from .humanoid.bvh import DEFAULT_MAP, BvhError, read_bvh

            try:
                bvh = read_bvh(p)
                for name in DEFAULT_MAP.values():
                    bvh.index(name)
            except BvhError as e:
                fail(where, str(e))
        elif m["file"] is not None:
            fail(where, f"only bvh motions take a file (this one is {m['type']})")


RIG = {
    "preset": F("enum", REQUIRED, "camera preset: robot-head or grasp-lab", choices=("robot-head", "grasp-lab")),
    "size_px": F("vec", None, "image [width, height] (default: the preset's)", lo=16, hi=4096, length=2),
    "focal_px": F("float", None, "focal length in pixels (default: the preset's)", lo=1.0, hi=1e5, lo_open=True),
    "principal_offset_px": vec(2, None, "principal point offset from the image centre, px", lo=-1000, hi=1000),
    "distortion": vec(5, None, "k1 k2 p1 p2 k3 (default: the preset's)", lo=-5, hi=5),
    "baseline_m": F("float", None, "distance between the optical centres, m", 0.0, 2.0, lo_open=True, random=True),
    "toe_in_deg": F("float", None, "each camera turned inwards by this angle (default: the preset's; the grasp-lab "
                    "pair converges on look_at_m)", -30, 30, random=True),
    "position_m": vec(3, REQUIRED, "rig centre (midway between the cameras) in the world, m", lo=-20, hi=20, random=True),
    "look_at_m": vec(3, REQUIRED, "point the rig looks at, m", lo=-20, hi=20, random=True),
    "pan_start_s": F("float", 0.0, "camera motion: the rig (a robot's head) starts to pan at this time, s", 0, 600),
    "pan_rate_deg_s": F("float", 0.0, "camera motion: pan rate about the vertical through the rig centre, deg/s "
                        "(0: the rig stays still; + turns to the left as seen from the rig)", -180, 180, random=True),
    "pan_max_deg": F("float", 30.0, "camera motion: the pan stops after this angle, degrees", 0, 180, random=True),
}

def _check_rig(res: dict, source: str, base_dir: Path):
    """The rig: a preset fills what is not given; whole pixels; a viewing direction that defines the image's down; camera motion only where the backend supports it."""
    def fail(field, msg):
        raise ScenarioError(source, field, msg)

    rig = res["rig"]
    from models.camera import RIG_PRESETS

    preset = RIG_PRESETS[rig["preset"]]
    for key in ("size_px", "focal_px", "principal_offset_px", "distortion", "baseline_m", "toe_in_deg"):
        if rig[key] is None:
            rig[key] = list(preset[key]) if isinstance(preset[key], tuple) else preset[key]
    if rig["toe_in_deg"] == "converge":
        # both optical axes cross at the look-at point
        dist = float(np.linalg.norm(np.subtract(rig["look_at_m"], rig["position_m"])))
        rig["toe_in_deg"] = math.degrees(math.atan2(rig["baseline_m"] / 2, max(dist, 1e-9)))
    if any(float(v) != int(v) for v in rig["size_px"]):
        fail("rig.size_px", f"width and height must be whole pixels, got {rig['size_px']}")
    rig["size_px"] = [int(v) for v in rig["size_px"]]
    if np.linalg.norm(np.subtract(rig["look_at_m"], rig["position_m"])) < 1e-6:
        fail("rig.look_at_m", "the rig cannot look at its own position")
    d = np.subtract(rig["look_at_m"], rig["position_m"])
    if np.linalg.norm(d[:2]) < 1e-6 * np.linalg.norm(d):
        fail("rig.look_at_m", "the rig cannot look straight up or down (its image 'down' is undefined)")
    if rig["pan_rate_deg_s"] and res["render"]["backend"] != "mujoco":
        fail("rig.pan_rate_deg_s", "camera motion needs render.backend: mujoco (the pyrender backend keeps its cameras still)")


TABLE = {
    "enabled": F("bool", True, "put a table in the scene"),
    "top_size_m": vec(2, [1.2, 0.8], "table top length (x) and width (y), m", lo=0.1, hi=5),
    "height_m": F("float", 0.75, "height of the table top above the floor, m", 0.1, 2.0, random=True),
    "color_rgb": vec(3, [0.55, 0.42, 0.30], "table colour, 0..1", lo=0, hi=1, random=True),
}
BACKGROUND = {
    "type": F("enum", "plain", "plain wall, procedural texture, or texture plus clutter", choices=("plain", "texture", "clutter")),
    "color_rgb": vec(3, [0.85, 0.85, 0.82], "wall colour (first texture colour), 0..1", lo=0, hi=1, random=True),
    "color2_rgb": vec(3, [0.45, 0.5, 0.6], "second texture colour, 0..1", lo=0, hi=1, random=True),
    "distance_m": F("float", 1.5, "wall distance behind the look-at point, m", 0.2, 15, random=True),
    "clutter_count": F("int", 8, "number of static clutter objects (type clutter)", 0, 60),
    "clutter_height_m": F("vec", None, "[low, high]: each clutter item's height drawn uniformly in this range, so that "
                          "it can rise behind a hand at table height (default: small items, up to 0.5 m)",
                          lo=0.02, hi=3.0, length=2),
    "furniture": F("bool", False, "office furniture against the wall: a desk with a monitor and a chair, a bookshelf, "
                   "a picture (sim/furniture.py); with any type"),
}
LIGHTING = {
    "ambient": F("float", 0.25, "ambient light, 0..1", 0, 1, random=True),
    "diffuse": F("float", 0.6, "diffuse intensity of each light, 0..1", 0, 1, random=True),
    "count": F("int", 2, "number of overhead lights", 1, 4),
    "end_diffuse": F("float", None, "lighting that changes over time: the lights' diffuse intensity at the end "
                     "of the sequence, reached linearly from `diffuse` at t = 0 (default: no change)", 0, 1, random=True),
    "end_tint_rgb": vec(3, [1.0, 1.0, 1.0], "the lights' colour at the end of the sequence (white at t = 0, "
                        "linearly between; e.g. [1, 0.8, 0.6] warms it), 0..1", lo=0, hi=1, random=True),
}
OBJECT = {
    "type": F("enum", REQUIRED, "cup, cylinder, box, matchbox, or mjcf (a user's file)", choices=OBJECT_TYPES),
    "name": F("str", None, "unique object name (default: type and index)", pattern=r"[A-Za-z][A-Za-z0-9_]*"),
    "file": F("str", None, "MJCF file of a type: mjcf object, relative to the scenario file"),
    "position_m": vec(3, REQUIRED, "initial position of the object frame, m", lo=-20, hi=20, random=True),
    "euler_deg": vec(3, [0.0, 0.0, 0.0], "initial orientation, intrinsic x-y-z Euler angles, degrees", lo=-360, hi=360, random=True),
    "color_rgb": vec(3, None, "override the object's colour, 0..1", lo=0, hi=1, random=True),
}

def _check_objects(res: dict, source: str, base_dir: Path):
    if len(res["objects"]) > MAX_OBJECTS:
        raise ScenarioError(source, "objects", f"{len(res['objects'])} objects; a scene holds at most {MAX_OBJECTS}")
    """Object names: unique, not the scene's own; a user's MJCF file exists (stored resolved, so the scenario reruns from anywhere)."""
    def fail(field, msg):
        raise ScenarioError(source, field, msg)

    names = set()
    for i, obj in enumerate(res["objects"]):
        if obj["name"] is None:
            obj["name"] = f"{obj['type']}{i}"
        if obj["name"] in names:
            fail(f"objects[{i}].name", f"{obj['name']!r} is already used")
        if obj["name"] in RESERVED_NAMES:
            fail(f"objects[{i}].name", f"{obj['name']!r} is reserved (the names {', '.join(RESERVED_NAMES)} are the scene's own parts)")
        names.add(obj["name"])
        if obj["type"] == "mjcf":
            if not obj["file"]:
                fail(f"objects[{i}].file", "a type: mjcf object needs a file")
            p = (base_dir / obj["file"])
            if not p.is_file():
                fail(f"objects[{i}].file", f"file not found: {p}")
            obj["file"] = str(p.resolve())  # resolved: the stored scenario reruns from anywhere
        elif obj["file"] is not None:
            fail(f"objects[{i}].file", f"only type: mjcf objects take a file (this one is {obj['type']})")


SCHEMA = {
    "schema_version": F("int", REQUIRED, f"must be {SCHEMA_VERSION}", SCHEMA_VERSION, SCHEMA_VERSION),
    "name": F("str", REQUIRED, "scenario name", pattern=r"[A-Za-z0-9][A-Za-z0-9_.-]*"),
    "description": F("str", "", "one line shown by 'grasp-testbed scenarios'"),
    "seed": F("int", 0, "the only seed: every random value is drawn from it", 0, 2**63 - 1),
    "duration_s": F("float", REQUIRED, "simulated duration, s", 0, 3600, lo_open=True),
    "camera_fps": F("rate", 30, "camera frame rate, Hz", 0.1, 1000),
    "sensor_hz": F("rate", 240, "tracker sensor rate with a hand subject (the report's Polhemus: 240 Hz); the camera "
                   "period must be a whole number of sensor periods", 0.1, 10000),
    "physics_dt_s": F("rate", "1/960", "physics time step, s (a number or a fraction like 1/960)", 1e-5, 0.05),
    "rig": F("section", fields=RIG, doc="the stereo rig"),
    "scene": F("section", fields={
        "table": F("section", fields=TABLE),
        "background": F("section", fields=BACKGROUND),
        "lighting": F("section", fields=LIGHTING),
        "floor_color_rgb": vec(3, [0.5, 0.5, 0.5], "floor colour, 0..1", lo=0, hi=1, random=True),
    }, doc="table, background, lighting"),
    "objects": F("list", [], "objects placed in the scene (at most 64)", hi=64, fields=OBJECT),
    "subject": F("section", fields={
        "type": F("enum", "none", "who is in the scene: none, hand (the 26-DOF hand of models/hand/) or humanoid "
                  "(a person of models/humanoid/, played kinematically)", choices=("none", "hand", "humanoid")),
        **{k: v for k, v in PERSON.items() if k != "position_m"},
        "model": F("str", None, "humanoid: an external MuJoCo humanoid instead of ours, given by its keypoint-mapping "
                   "file (relative to the scenario file; sim/humanoid/external.py); the motions are retargeted onto it "
                   "from our person `person`"),
        "others": F("list", [], "more people in the scene (bystanders, a second person), each played like a "
                    "humanoid subject; with any subject type (at most 4)", hi=MAX_OTHERS, fields=PERSON),
        "participant": F("int", 1, "synthetic participant 1..5 (1 is the nominal hand, the tracker's model)", 1, 5),
        "hand_appearance": F("enum", "realistic", "hand: realistic (one skinned surface with palm flesh, thenar, webbing, "
                             "forearm and nails, sim/hand/appearance.py) or model (the tracker's quadric hand exactly, as "
                             "validate-projection needs); the physics is the same", choices=("realistic", "model")),
        "sleeve_rgb": F("vec", None, "hand, realistic: a sleeve of this colour over the forearm from 5 cm behind the "
                        "wrist (default: none, a bare forearm)", lo=0, hi=1, length=3),
        "position_m": vec(3, [0.0, 0.0, 1.0], "hand frame origin (wrist end of the palm) in the world; humanoid: the "
                           "point between its feet (z is ignored: the feet stand on the floor), m", lo=-20, hi=20, random=True),
        "euler_deg": vec(3, [0.0, 0.0, 0.0], "hand orientation, intrinsic x-y-z Euler angles, degrees "
                          "(hand frame: x to the fingers, y to the thumb, z out of the back)", lo=-360, hi=360, random=True),
        "posture": F("enum", "relaxed", "joint angles to start from: open, relaxed, fist or point (the index straight)",
                     choices=("open", "relaxed", "fist", "point")),
        "joints_deg": F("mapping", {}, "joint angles (degrees) that replace the posture's, by joint name"),
        "motion": F("section", fields={
            "type": F("enum", "none", "hand motion without a grasp: none, or rigid (the palm moves in 6 DOF about its start "
                      "pose by sinusoids, the digits hold their posture; sim/motion/rigid.py)", choices=("none", "rigid")),
            "translation_m": vec(3, [0.05, 0.04, 0.03], "rigid: translation amplitudes along the world x, y, z, m", lo=0, hi=1,
                                  random=True),
            "rotation_deg": vec(3, [20.0, 25.0, 15.0], "rigid: rotation amplitudes about the hand's x, y, z, degrees", lo=0,
                                 hi=90, random=True),
            "period_s": F("float", 4.0, "rigid: period of the x component (the others run at 1.31 and 0.77 times its "
                          "rate), s", 0.2, 600, random=True),
        }),
        "grasp": F("section", fields={
            "type": F("enum", "none", "grasp program: none (the hand holds its pose), cylindrical, spherical or pinch",
                      choices=("none", "cylindrical", "spherical", "pinch")),
            "object": F("str", None, "name of the object to grasp (default: the first object)"),
            "trial": F("int", 0, "trial number: selects the trial-to-trial variability (with the seed)", 0, 10**6),
            "go_time_s": F("float", 0.3, "time of the go signal", 0, 60, random=True),
            "lift_m": F("float", 0.05, "how far the palm lifts after closing", 0.0, 0.3),
            "approach_deg": F("float", 90.0, "horizontal direction the hand comes from (90: from +y)", -360, 360, random=True),
            "speed": F("float", 1.0, "the programme's speed: every phase (reach, pre-shape, close, lift) takes 1/speed "
                       "of its time (1: the report's protocol)", 0.2, 5.0, random=True),
        }),
    }),
    "noise": F("section", fields={
        "pixel_sigma": F("float", 0.0, "Gaussian pixel noise, sd in 8-bit grey levels", 0, 100),
        "blur_sigma_px": F("float", 0.0, "Gaussian blur sd, px (0: none)", 0, 20),
    }),
    "render": F("section", fields={
        "backend": F("enum", "mujoco", "renderer: mujoco or pyrender", choices=("mujoco", "pyrender")),
        "quality": F("enum", "fast", "fast: anti-aliased colour (2x2 supersampling with MuJoCo), no shadows; high: anti-aliasing and shadows; draft: "
                       "neither (MuJoCo's jagged edges, the fastest; pyrender anti-aliases always). Part ids and depth are "
                       "exact in all three", choices=("draft", "fast", "high")),
    }),
    "outputs": F("section", fields={
        "rgb": F("bool", True, "write colour images"),
        "depth": F("bool", True, "write depth images"),
        "segmentation": F("bool", True, "write part segmentation images"),
        "rgb_png": F("enum", "fast", "colour PNG encoder: fast (fpng, 5x faster to write, files about 40 % larger) or "
                     "compact (libpng); both lossless", choices=("fast", "compact")),
    }),
}



def _check_scene(res: dict, source: str, base_dir: Path):
    """The scene: a clutter height range runs from low to high."""
    h = res["scene"]["background"]["clutter_height_m"]
    if h is not None and h[0] > h[1]:
        raise ScenarioError(source, "scene.background.clutter_height_m", f"expected [low, high] with low <= high, got {h}")


def _check_timing(res: dict, source: str, base_dir: Path):
    """The clocks: the camera period a whole number of physics steps and of sensor periods; at least one frame."""
    def fail(field, msg):
        raise ScenarioError(source, field, msg)

    ratio = 1.0 / (res["camera_fps"] * res["physics_dt_s"])
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        fail("physics_dt_s", f"the camera period 1/{res['camera_fps']:g} s must be a whole number of physics steps "
             f"(it is {ratio:.4g} steps of {res['physics_dt_s']:.6g} s)")
    per_sample = 1.0 / (res["sensor_hz"] * res["physics_dt_s"])
    per_frame = res["sensor_hz"] / res["camera_fps"]
    if abs(per_sample - round(per_sample)) > 1e-6 or round(per_sample) < 1:
        fail("sensor_hz", f"the sensor period 1/{res['sensor_hz']:g} s must be a whole number of physics steps "
             f"(it is {per_sample:.4g} steps of {res['physics_dt_s']:.6g} s)")
    if abs(per_frame - round(per_frame)) > 1e-6 or round(per_frame) < 1:
        fail("sensor_hz", f"the camera must trigger on a sensor sample: {res['sensor_hz']:g} Hz is not a whole "
             f"multiple of {res['camera_fps']:g} fps")
    if res["duration_s"] * res["camera_fps"] < 1 - 1e-9:
        fail("duration_s", "shorter than one camera frame")
    frames = math.floor(res["duration_s"] * res["camera_fps"] + 1e-9)
    if frames > MAX_FRAMES:
        fail("duration_s", f"{frames} camera frames; a sequence has at most {MAX_FRAMES} (split it, or lower camera_fps)")
    if frames * round(ratio) > MAX_PHYSICS_STEPS:
        fail("physics_dt_s", f"{frames * round(ratio):.3g} physics steps in all; at most {MAX_PHYSICS_STEPS:.0e} "
             "(a larger step or a shorter duration)")


def _check_subject(res: dict, source: str, base_dir: Path):
    """The subject: hand joints within the participant's limits, people that exist, an external model's mapping, motions and grasps that fit the subject and the objects."""
    def fail(field, msg):
        raise ScenarioError(source, field, msg)

    subj = res["subject"]
    if subj["type"] == "hand":
        from models.hand.spec import JOINT_NAMES, HandSpecError

        from .hand.spec import participant_spec

        try:
            limits = participant_spec(subj["participant"]).limits_rad
        except HandSpecError as e:
            fail("subject.participant", str(e))
        for name, deg in subj["joints_deg"].items():
            if name not in JOINT_NAMES:
                fail(f"subject.joints_deg.{name}", "no such hand joint (joints are DIGIT_DOF with DIGIT one of "
                     "thumb, index, middle, ring, little and DOF one of abduction, flexion0, flexion1, flexion2)")
            lo, hi = np.degrees(limits[JOINT_NAMES.index(name)])
            if not lo - 1e-9 <= deg <= hi + 1e-9:
                fail(f"subject.joints_deg.{name}", f"{deg:g} is outside the joint's range [{lo:g}, {hi:g}] degrees")
        if subj["hand_appearance"] == "realistic" and res["render"]["backend"] != "mujoco":
            fail("subject.hand_appearance", f"realistic needs render.backend mujoco ({res['render']['backend']} draws "
                 "the model hand); set subject.hand_appearance: model")
        if subj["sleeve_rgb"] is not None and subj["hand_appearance"] != "realistic":
            fail("subject.sleeve_rgb", "a sleeve needs subject.hand_appearance: realistic")
    elif subj["joints_deg"]:
        fail("subject.joints_deg", "joint angles need a subject of type hand")
    people = ([("subject", subj)] if subj["type"] == "humanoid" else []) + [
        (f"subject.others[{i}]", o) for i, o in enumerate(subj["others"])]
    if len(subj["others"]) > MAX_OTHERS:
        fail("subject.others", f"at most {MAX_OTHERS} more people")
    for where_p, person in people:
        _check_person(person, where_p, base_dir, fail)
    if subj["model"] is not None:
        if subj["type"] != "humanoid":
            fail("subject.model", "an external model needs a subject of type humanoid")
        for key in ("top_rgb", "bottom_rgb"):
            if subj[key] is not None:
                fail(f"subject.{key}", "clothing colours apply to our persons, not to an external model")
        from .humanoid.external import ExternalModelError, load_mapping

        p = base_dir / subj["model"]
        if not p.is_file():
            fail("subject.model", f"keypoint-mapping file not found: {p}")
        subj["model"] = str(p.resolve())
        try:
            load_mapping(p)
        except ExternalModelError as e:
            fail("subject.model", str(e))
    if subj["type"] != "humanoid" and subj["motions"]:
        fail("subject.motions", "motions need a subject of type humanoid")
    if subj["motion"]["type"] != "none":
        if subj["type"] != "hand":
            fail("subject.motion.type", "a hand motion needs a subject of type hand")
        if subj["grasp"]["type"] != "none":
            fail("subject.motion.type", "a hand either grasps (subject.grasp) or moves rigidly, not both")
    g = subj["grasp"]
    if g["type"] != "none":
        from .motion.grasp import GRASPS

        if subj["type"] != "hand":
            fail("subject.grasp.type", "a grasp needs a subject of type hand")
        objs = {o["name"] if o["name"] else f"{o['type']}{i}": o for i, o in enumerate(res["objects"])}
        if not objs:
            fail("subject.grasp.object", "there is no object to grasp")
        if g["object"] is None:
            g["object"] = next(iter(objs))
        if g["object"] not in objs:
            fail("subject.grasp.object", f"no object named {g['object']!r} (objects: {', '.join(objs)})")
        otype = objs[g["object"]]["type"]
        if g["type"] not in GRASPS.get(otype, ()):
            fail("subject.grasp.type", f"a {g['type']} grasp does not apply to a {otype} "
                 f"(it takes: {', '.join(GRASPS.get(otype, ())) or 'none'})")


#: Bounds on what one scenario may ask for, so that a typo cannot make a job that never ends.
MAX_FRAMES = 100_000  # about 55 min at 30 fps
MAX_PHYSICS_STEPS = 50_000_000  # 14.5 h of simulated time at 960 Hz: hours of compute
MAX_OBJECTS = 64  # as SCHEMA["objects"].hi

#: The checks across fields, in the order they run (a grasp's object is checked before the
#: objects get their default names).
CHECKS = (_check_timing, _check_rig, _check_scene, _check_subject, _check_objects)

#: The named random streams of a scenario (:meth:`Scenario.rng`): name -> stream number. The
#: numbers are part of the format: a stream's draws are ``SeedSequence([seed, number, *more])``,
#: so they reproduce from the seed alone, frame by frame on resume.
STREAMS = {"pixel_noise": 1, "clutter": 2, "wall_texture": 3, "sensor_noise": 4, "grasp_trial": 5, "furniture": 6}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``resolved`` holds every field with defaults filled in and every
    random draw replaced by its value; ``source`` is the file it came from."""

    source: str
    resolved: dict
    base_dir: Path

    @property
    def name(self) -> str:
        return self.resolved["name"]

    @property
    def seed(self) -> int:
        return self.resolved["seed"]

    def __getitem__(self, key):
        return self.resolved[key]

    @property
    def frame_count(self) -> int:
        return int(math.floor(self["duration_s"] * self["camera_fps"] + 1e-9))

    @property
    def steps_per_frame(self) -> int:
        return int(round(1.0 / (self["camera_fps"] * self["physics_dt_s"])))

    @property
    def steps_per_sample(self) -> int:
        """Physics steps per tracker-sensor sample (the camera triggers every
        ``steps_per_frame // steps_per_sample``-th sample)."""
        return int(round(1.0 / (self["sensor_hz"] * self["physics_dt_s"])))

    def object_file(self, index: int) -> Path:
        return (self.base_dir / self["objects"][index]["file"]).resolve()

    def rng(self, stream: str, *more: int) -> np.random.Generator:
        """The generator of one named use of the seed (:data:`STREAMS`); ``more`` selects one
        of many draws of that use (a frame and a camera of pixel noise, a sensor sample, a
        grasp trial), so each can be reproduced without replaying the ones before."""
        if stream not in STREAMS:
            raise KeyError(f"unknown random stream {stream!r} (known: {', '.join(STREAMS)})")
        return rng_stream(self.seed, STREAMS[stream], *more)

    def to_yaml(self) -> str:
        return dump_yaml(self.resolved)  # reads back unchanged with the strict loader


def rng_stream(seed: int, stream: int, *more: int) -> np.random.Generator:
    """``np.random.default_rng(SeedSequence([seed, stream, *more]))``: the generator of stream
    number ``stream`` of ``seed`` (:data:`STREAMS`)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stream), *map(int, more)]))


def resolve(raw: Any, source: str = "<scenario>", base_dir: Path | str = ".", *, seed: int | None = None) -> Scenario:
    """Validate a parsed YAML document and resolve its random values.

    ``seed`` (the CLI's ``--seed``) replaces the document's seed before any draw.
    """
    if not isinstance(raw, dict):
        raise ScenarioError(source, "", f"a scenario is a YAML mapping, got {type(raw).__name__}")
    raw = copy.deepcopy(raw)
    if seed is not None:
        raw["seed"] = seed
    # the seed must be known before anything is drawn
    seed_value = Resolver(source, 0).field(SCHEMA["seed"], raw.get("seed", MISSING), "seed")
    if "schema_version" in raw and raw["schema_version"] != SCHEMA_VERSION:
        raise ScenarioError(source, "schema_version", f"this testbed reads schema version {SCHEMA_VERSION}, got {raw['schema_version']!r}")
    r = Resolver(source, seed_value)
    res = r.section(SCHEMA, raw, "")
    for check in CHECKS:
        check(res, source, Path(base_dir))
    return Scenario(source, res, Path(base_dir).resolve())


def load(path: str | Path, overrides: list[str] | None = None, seed: int | None = None) -> Scenario:
    """Read, override, validate and resolve a scenario file."""
    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if isinstance(raw, dict) and raw.get("kind") == "set":
        raise ScenarioError(source, "kind", "this is a set file of many scenarios: use 'grasp-testbed generate-set'")
    raw = apply_overrides(raw, overrides or [], source=f"{source} (--set)") if overrides else raw
    return resolve(raw, source, path.parent, seed=seed)


def describe(path: str | Path) -> str:
    """The one-line description of a scenario file (for ``grasp-testbed scenarios``)."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
        kind = "[set] " if raw.get("kind") == "set" else ""
        return kind + (str(raw.get("description", "")).strip().splitlines()[0] if raw.get("description") else "")
    except Exception as e:  # a listing must not die on one bad file
        return f"(unreadable: {e.__class__.__name__})"
