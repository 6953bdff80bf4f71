"""The subjects of a scene: the participant's 26-DOF hand (its palm welded to a mocap target,
driven by a grasp program or a rigid motion) or a person of ``models/humanoid/`` (or an
external MuJoCo humanoid through its keypoint mapping), and any bystanders.

Two steps, around the compile: :func:`add_hand` and :func:`add_people` attach the MJCF
(before), :func:`hand_state` and :func:`people_states` find the attached subjects in the
compiled model and set up their playback (after). Parts: one per hand segment
(``hand/<body>``) and one per body of each person (``person/<body>``, ``person2/...``).
Randomness: the grasp trial's variability comes from the scenario's ``grasp_trial`` stream.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from models.hand.kinematics import BODY_NAMES
from models.hand.spec import DIGITS, JOINT_NAMES, load_spec
from models.humanoid import spec as humanoid_spec
from models.humanoid.spec import CYLINDERS, SKIN_PARTS, person_body
from models.transforms import quat_from_euler_xyz

from .assembly import Assembly
from .hand.mjcf import hand_xml
from .hand.postures import posture_rad
from .hand.sensors import SENSOR_NAMES
from .hand.spec import participant_spec
from .humanoid.external import ExternalHumanoidState, Retargeter, cylinder_radii, external_mjspec, load_mapping
from .humanoid.mjcf import capsule_segments, humanoid_mjspec
from .humanoid.motions import MotionSequence, Segment
from .humanoid.playback import HumanoidState
from .motion.grasp import plan
from .motion.rigid import RigidMotion
from .scenario import Scenario


@dataclass(frozen=True, kw_only=True)
class HandState:
    """Where the hand lives in a compiled scene."""

    spec: object  # the participant's models.hand.spec.HandSpec (sim.hand.spec.participant_spec)
    initial_joints_rad: np.ndarray  # (20,) JOINT_NAMES order
    qpos_adr: np.ndarray  # (20,) qpos index of each joint
    actuator_ids: np.ndarray  # (20,) position actuator of each joint
    mocap_id: int  # the palm's drive target
    palm_body: int
    sensor_site_ids: np.ndarray  # (8,) sites of the tracker sensors, SENSOR_NAMES order
    program: object = None  # what drives the hand: sim.motion.grasp.GraspProgram or sim.motion.rigid.RigidMotion
    grasp_object_body: int = -1
    digit_bodies: dict = field(default_factory=dict)  # digit (and "palm") -> body ids


def hand_spec_for(scn: Scenario):
    """The simulated hand of a scenario: its participant's (the tracker keeps the nominal)."""
    return participant_spec(scn["subject"]["participant"])


def add_hand(a: Assembly, scn: Scenario):
    """Attach the participant's hand under ``hand/`` at the subject's pose; returns its
    HandSpec, or None when the subject is not a hand."""
    spec, world, parts = a.spec, a.world, a.parts
    subj = scn["subject"]
    hand = None
    if subj["type"] == "hand":
        hand = hand_spec_for(scn)
        child = mujoco.MjSpec.from_string(hand_xml(hand))
        frame = world.add_frame()
        frame.pos = list(subj["position_m"])
        frame.quat = list(quat_from_euler_xyz(subj["euler_deg"]))
        site_names = [s.name for s in child.sites]
        spec.attach(child, prefix="hand/", frame=frame)
        for body in BODY_NAMES:
            parts[f"hand/{body}"] = []
        for s_name in site_names:
            a.keypoint("hand/" + s_name, None)  # the part of the site's body, filled in after compiling
        if subj["hand_appearance"] == "realistic" and a.images:  # visual only: the physics is the same without it
            from .hand.appearance import attach_skin

            a.skin = attach_skin(spec, hand, parts, sleeve_rgb=subj["sleeve_rgb"])
            a.extras["hand_appearance"] = {"appearance": "realistic", "technique": "implicit surface meshed once, "
                                           "linear blend skinning (sim/hand/appearance.py)",
                                           "vertices": int(len(a.skin.hand.vertices)),
                                           "triangles": int(len(a.skin.hand.faces)),
                                           "sleeve_rgb": subj["sleeve_rgb"]}
        elif subj["hand_appearance"] == "realistic":
            a.extras["hand_appearance"] = {"appearance": "realistic", "skin": "left out: a scene without images"}
        else:
            a.extras["hand_appearance"] = {"appearance": "model"}
    return hand


def add_people(a: Assembly, scn: Scenario) -> tuple[list, object]:
    """Attach the humanoid subject (``person/``) and the bystanders (``person2/``...);
    returns ``(people, external)``: (prefix, body, config) per person, and the external
    model's mapping when the subject is one (else None)."""
    subj = scn["subject"]
    # the humanoid (a person of models/humanoid/, played kinematically) and any bystanders
    people = []  # (prefix, body, config)
    if subj["type"] == "humanoid":
        people.append(("person/", subj))
    for i, other in enumerate(subj["others"]):
        people.append((f"person{i + 2}/", other))
    people = [(prefix, _person_body(cfg), cfg) for prefix, cfg in people]
    external = load_mapping(subj["model"]) if subj["type"] == "humanoid" and subj["model"] else None
    for k, (prefix, body, _) in enumerate(people):
        if k == 0 and external is not None:
            _attach_external(a, prefix, external)
        else:
            _attach_person(a, prefix, body)
    return people, external


def hand_state(model, scn: Scenario, hand, *, object_names, object_body_ids, extras: dict) -> "HandState | None":
    """The hand in the compiled ``model`` and what drives it (None without a hand); adds its
    summary, motion and grasp programme to ``extras``."""
    subj = scn["subject"]
    hand_state = None
    if hand is not None:
        q0 = posture_rad(subj["posture"], hand.limits_rad, subj["joints_deg"])
        qadr = np.array([model.jnt_qposadr[model.joint(f"hand/{n}").id] for n in JOINT_NAMES])
        act = np.array([model.actuator(f"hand/act_{n}").id for n in JOINT_NAMES])
        sensor_ids = np.array([model.site(f"hand/sensor_{n}").id for n in SENSOR_NAMES])
        hand_state = HandState(spec=hand, initial_joints_rad=q0, qpos_adr=qadr, actuator_ids=act,
                               mocap_id=model.body("hand/hand_target").mocapid[0], palm_body=model.body("hand/palm").id,
                               sensor_site_ids=sensor_ids)
        extras["hand"] = hand.summary() | {"nominal": load_spec().summary(), "initial_joints_rad": q0.tolist()}
        mo = subj["motion"]
        if mo["type"] == "rigid":
            program = RigidMotion(np.array(subj["position_m"], float), quat_from_euler_xyz(subj["euler_deg"]),
                                  np.array(mo["translation_m"]), np.radians(mo["rotation_deg"]), mo["period_s"], q0)
            hand_state = dataclasses.replace(hand_state, program=program)
            extras["hand_motion"] = program.summary()
        g = subj["grasp"]
        if g["type"] != "none":
            o = next(o for o in scn["objects"] if o["name"] == g["object"])
            program = plan(g["type"], o["type"], o["name"], object_pos=o["position_m"], object_yaw_rad=math.radians(o["euler_deg"][2]), hand_spec=hand,
                           rng=scn.rng("grasp_trial", g["trial"]), go_time_s=g["go_time_s"], lift_m=g["lift_m"], approach_deg=g["approach_deg"],
                           speed=g["speed"])
            oid = object_names.index(o["name"])
            hand_state = dataclasses.replace(hand_state, program=program, grasp_object_body=int(object_body_ids[oid]),
                                             digit_bodies={d: {model.body(f"hand/{d}_{k}").id for k in range(3)}
                                                           for d in DIGITS} | {"palm": {model.body("hand/palm").id}})
            extras["grasp"] = program.summary() | {"trial": g["trial"], "participant": subj["participant"]}
    return hand_state


def people_states(model, scn: Scenario, people, *, external, part_names, extras: dict) -> tuple:
    """``(humanoid, bystanders)``: the playback of the humanoid subject (None when the subject
    is not a humanoid) and of every bystander; adds their summaries to ``extras``."""
    subj = scn["subject"]
    states = [_external_state(model, prefix, external, body, cfg, part_names) if k == 0 and external is not None
              else _humanoid_state(model, prefix, body, cfg, part_names) for k, (prefix, body, cfg) in enumerate(people)]
    humanoid_state = states[0] if subj["type"] == "humanoid" else None
    bystanders = tuple(states[1:] if humanoid_state is not None else states)
    for key, st in ([("humanoid", humanoid_state)] if humanoid_state is not None else []) + [
            (f"bystander{i + 1}", b) for i, b in enumerate(bystanders)]:
        common = {"joint_names": list(st.joint_names), "cylinder_names": list(CYLINDERS),
                  "cylinder_radius_m": st.cylinder_radius_m.tolist(), "motions": [dict(m) for m in st.config["motions"]]}
        if isinstance(st, ExternalHumanoidState):
            extras[key] = {"person": 0, "model": st.ext.source, "mjcf": st.ext.mjcf,
                           "motion_source_person": st.config["person"]} | common
        else:
            b = st.body
            extras[key] = {"person": b.person, "height_m": b.height_m, "mass_kg": b.mass_kg,
                           "look": dataclasses.asdict(b.look)} | common
    return humanoid_state, bystanders


def _person_body(cfg):
    body = person_body(cfg["person"])
    look = {k: tuple(cfg[k]) for k in ("top_rgb", "bottom_rgb") if cfg.get(k) is not None}
    return dataclasses.replace(body, look=dataclasses.replace(body.look, **look)) if look else body


def _attach_person(a: Assembly, prefix, body):
    """Attach ``body``'s humanoid under ``prefix``: its bodies become parts, its sites
    keypoints (except the cylinder ends, which are ground truth of their own)."""
    child = humanoid_mjspec(body)
    site_names = [s.name for s in child.sites]
    body_names = [b.name for b in child.bodies if b.name and b.name != "world"]
    has_hair = any(g.name == "hair" for g in child.geoms)
    a.spec.attach(child, prefix=prefix, frame=a.world.add_frame())
    for b in body_names:
        a.parts[prefix + b] = []
    if has_hair:  # hair is not skin: a part of its own
        a.parts[prefix + "hair"] = [prefix + "hair"]
    for s_name in site_names:
        if not s_name.startswith("cyl_"):
            a.keypoint(prefix + s_name, None)


def _attach_external(a: Assembly, prefix, ext):
    """Attach an external humanoid (sim/humanoid/external.py) under ``prefix``: its mapped
    parts, and its keypoints (each in the part of its body)."""
    child = external_mjspec(ext)
    body_part = {b: part for part, bodies in ext.parts.items() for b in bodies}
    geoms = [(g.name, body_part[g.parent.name]) for g in child.geoms]
    a.spec.attach(child, prefix=prefix, frame=a.world.add_frame())
    for part in ext.parts:
        a.parts[prefix + part] = []
    for gname, part in geoms:
        a.parts[prefix + part].append(prefix + gname)
    for name, (b, _) in ext.keypoints.items():
        a.keypoint(prefix + name, prefix + body_part[b])


def _segments(cfg) -> list:
    return [Segment(m["type"], m["duration_s"], {k: v for k, v in m.items() if k not in ("type", "duration_s")})
            for m in cfg["motions"]]


def _external_state(model, prefix, ext, body, cfg, part_names) -> ExternalHumanoidState:
    """Playback of an external subject: the motions of our person ``body`` retargeted."""
    rt = Retargeter(ext, humanoid_mjspec(body), MotionSequence(_segments(cfg), body.spec, cfg["blend_s"]),
                    yaw0_rad=math.radians(cfg["yaw_deg"]))
    jid = [model.joint(prefix + n).id for n in rt.hinge_names]
    root = int(model.body_jntadr[model.body(prefix + ext.root).id])
    foot_bodies = [model.body(prefix + b).id for p in ext.feet for b in ext.parts[p]]
    feet = np.flatnonzero(np.isin(model.geom_bodyid, foot_bodies))
    return ExternalHumanoidState(
        ext=ext, retargeter=rt, joint_names=rt.hinge_names, qpos_adr=model.jnt_qposadr[jid].copy(),
        dof_adr=model.jnt_dofadr[jid].copy(), root_qpos_adr=int(model.jnt_qposadr[root]),
        root_dof_adr=int(model.jnt_dofadr[root]), origin_m=np.array([*cfg["position_m"][:2], 0.0]),
        pelvis_site=model.site(prefix + "pelvis").id, foot_geoms=feet,
        cylinder_sites=np.array([[model.site(f"{prefix}cyl_{c}_{k}").id for k in (0, 1)] for c in CYLINDERS]),
        cylinder_radius_m=cylinder_radii(ext), skin_part_ids=tuple(part_names.index(prefix + p) for p in ext.skin),
        appear_s=cfg["appear_s"], prefix=prefix, config=cfg)


def _humanoid_state(model, prefix, body, cfg, part_names) -> "HumanoidState":
    names = humanoid_spec.JOINT_NAMES
    jid = [model.joint(f"{prefix}{n}").id for n in names]
    root = model.joint(f"{prefix}root").id
    segments = _segments(cfg)
    cyl = capsule_segments(body)
    skin = SKIN_PARTS + (("forearm_left", "forearm_right") if body.look.sleeves == "short" else ())
    return HumanoidState(
        body=body, motion=MotionSequence(segments, body.spec, cfg["blend_s"]), qpos_adr=model.jnt_qposadr[jid].copy(),
        dof_adr=model.jnt_dofadr[jid].copy(), root_qpos_adr=int(model.jnt_qposadr[root]),
        root_dof_adr=int(model.jnt_dofadr[root]), origin_m=np.array([*cfg["position_m"][:2], 0.0]),
        yaw0_rad=math.radians(cfg["yaw_deg"]), floor_z_m=0.0,  # on the floor (z = 0)
        foot_geoms=np.array([model.geom(f"{prefix}foot_{s}").id for s in ("left", "right")]),
        pelvis_body=model.body(f"{prefix}pelvis").id,
        cylinder_sites=np.array([[model.site(f"{prefix}cyl_{c}_{k}").id for k in (0, 1)] for c in CYLINDERS]),
        cylinder_radius_m=np.array([cyl[c][2] for c in CYLINDERS]),
        skin_part_ids=tuple(part_names.index(f"{prefix}{p}") for p in skin), appear_s=cfg["appear_s"], prefix=prefix,
        config=cfg)
