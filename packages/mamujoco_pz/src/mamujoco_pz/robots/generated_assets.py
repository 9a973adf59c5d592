"""MuJoCo models generated in memory from Gymnasium's assets with :class:`mujoco.MjSpec`.

* :func:`many_segment_swimmer` - Gymnasium's Swimmer with ``n_segs`` actuated links, the model
  of FACMAC's ManyAgentSwimmer (Gymnasium-Robotics' ``ManySegmentSwimmer``).
* :func:`many_segment_ant` - ``n_segs`` rigidly chained two-legged Ant segments, the model of
  FACMAC's ManyAgentAnt (Gymnasium-Robotics' ``ManySegmentAnt``).
* :func:`coupled_half_cheetah` - two Gymnasium HalfCheetahs side by side, their torsos joined by
  an elastic spatial tendon (Gymnasium-Robotics' ``CoupledHalfCheetah``).

:func:`generated_robot` and :func:`generated_model` turn such a model into the robot table of a
scenario whose partition ``"NxM"`` decides its size.

Each model is physically identical to the one the reference builds (the compiled arrays are
equal), but starts from Gymnasium's own XML (options, defaults, textures, floor, camera) and adds
the generated bodies programmatically; nothing is written to disk. Compiled models are cached
per size and every caller gets its own copy, so an env that edits its model cannot affect others.
"""

from __future__ import annotations

import copy
import functools
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import mujoco

from mamujoco_pz.robots.base import Params, Robot, gymnasium_asset

_HINGE = mujoco.mjtJoint.mjJNT_HINGE
_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_TRUE = mujoco.mjtLimited.mjLIMITED_TRUE
_JOINT = mujoco.mjtTrn.mjTRN_JOINT


def parse_agent_conf(scenario: str, agent_conf: str | None) -> tuple[int, int]:
    """``"NxM"`` -> ``(N, M)``: N agents with M segments each (the model has ``N * M``).

    Raises:
        ValueError: ``agent_conf`` is None, malformed, or N or M is not a positive integer.
    """
    match = re.fullmatch(r"(\d+)x(\d+)", agent_conf) if isinstance(agent_conf, str) else None
    if match is None or int(match[1]) < 1 or int(match[2]) < 1:
        raise ValueError(
            f"{scenario}: agent_conf must be 'NxM' (N agents with M segments each), expected "
            f"'NxM' with integers N, M >= 1, got {agent_conf!r}"
        )
    return int(match[1]), int(match[2])


def generated_robot(
    scenario: str, build: Callable[[str, int, int], Robot]
) -> Callable[[str | None], Robot]:
    """``robot(agent_conf)`` of a generated scenario: ``build(agent_conf, N, M)`` for
    ``agent_conf = "NxM"`` (its only partition), built once per partition.

    The returned function raises ``ValueError`` when ``agent_conf`` is not ``"NxM"`` with
    integers N, M >= 1.
    """

    @functools.lru_cache(maxsize=64)
    def cached(agent_conf: str) -> Robot:
        return build(agent_conf, *parse_agent_conf(scenario, agent_conf))

    def robot(agent_conf: str | None) -> Robot:
        parse_agent_conf(scenario, agent_conf)  # before the cache: agent_conf may not hash
        return cached(agent_conf)

    return robot


def generated_model(
    scenario: str, build: Callable[[int], mujoco.MjModel], n_segs: int
) -> Callable[[Params], mujoco.MjModel]:
    """The ``Robot.model`` loader of a generated scenario: ``build(n_segs)``; ``xml_file`` is
    refused (the model is generated from ``agent_conf``)."""

    def load(p: Params) -> mujoco.MjModel:
        if p.get("xml_file"):
            raise ValueError(
                f"{scenario} generates its model from agent_conf; xml_file is not supported"
            )
        return build(n_segs)

    return load


def _check_segments(n_segs: int) -> None:
    if isinstance(n_segs, bool) or not isinstance(n_segs, int) or n_segs < 1:
        raise ValueError(f"the number of segments must be an int >= 1, got {n_segs!r}")


def _gymnasium_spec(asset: str) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(gymnasium_asset(asset))


# -- ManyAgentSwimmer ----------------------------------------------------------------------------


def swimmer_axis_sign(i: int, n_segs: int) -> int:
    """Direction (+1 / -1 along z) of the hinge ``rot{i}``.

    FACMAC's generator alternates the axis of the inner links (``(-1) ** (i + 1)``) while the
    first and last hinge point up; the sign flips the sign of that joint's angle, so we keep it
    to stay physically identical.
    """
    return 1 if i in (0, n_segs - 1) else (-1) ** (i + 1)


def swimmer_spec(n_segs: int) -> mujoco.MjSpec:
    """Gymnasium's Swimmer with ``n_segs`` actuated links behind the head (torso).

    Gymnasium's ``mid`` link is the prototype of every link: the first one hangs where ``mid``
    does, the others where ``back`` does (one link length behind their parent). Joints are
    ``rot0 .. rot{n-1}`` (the root hinge is ``rot``), links ``mid0 .. mid{n-2}`` then ``back``,
    and one motor per hinge, in order, as in Gymnasium-Robotics' generated XML. ``n_segs = 2`` is
    exactly Gymnasium's Swimmer.
    """
    _check_segments(n_segs)
    spec = _gymnasium_spec("swimmer.xml")
    torso, mid, back = spec.body("torso"), spec.body("mid"), spec.body("back")
    proto_geom, proto_joint, proto_motor = mid.first_geom(), mid.first_joint(), spec.actuators[0]
    link = {
        "type": proto_geom.type,
        "fromto": proto_geom.fromto.copy(),
        "size": proto_geom.size.copy(),
        "density": proto_geom.density,
    }
    hinge = {"type": _HINGE, "range": proto_joint.range.copy(), "limited": proto_joint.limited}
    motor = {
        "trntype": _JOINT,
        "gear": proto_motor.gear.copy(),
        "ctrlrange": proto_motor.ctrlrange.copy(),
        "ctrllimited": proto_motor.ctrllimited,
    }
    first_pos, next_pos = mid.pos.copy(), back.pos.copy()
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    spec.delete(mid)
    spec.joint("free_body_rot").name = "rot"

    parent = torso
    for i in range(n_segs):
        name = "back" if i == n_segs - 1 else f"mid{i}"
        body = parent.add_body(name=name, pos=first_pos if i == 0 else next_pos)
        body.add_geom(**link)
        body.add_joint(name=f"rot{i}", axis=[0, 0, swimmer_axis_sign(i, n_segs)], **hinge)
        parent = body
    for i in range(n_segs):
        spec.add_actuator(target=f"rot{i}", **motor)
    return spec


# -- ManyAgentAnt --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Leg:
    """One Ant leg: a fixed hip link along ``aux``, a thigh along ``thigh`` (hinge about z at its
    root), and a shin along ``2 * thigh`` (hinged about ``ankle_axis`` at the knee)."""

    name: str
    aux: tuple[float, float]
    thigh: tuple[float, float]
    ankle_axis: tuple[float, float, float]
    ankle_range: tuple[float, float]


# Segment 0 carries Gymnasium Ant's front-left and back-right legs; every later segment a pair
# whose hip link points straight sideways and whose thigh points backwards (FACMAC's layout).
_FIRST_LEGS = (
    _Leg("front_left_leg", (0.2, 0.2), (0.2, 0.2), (-1, 1, 0), (30, 70)),
    _Leg("right_back_leg", (0.2, -0.2), (0.2, -0.2), (1, 1, 0), (30, 70)),
)
_NEXT_LEGS = (
    _Leg("front_right_leg", (0.0, 0.2), (-0.2, 0.2), (1, 1, 0), (-70, -30)),
    _Leg("back_leg", (0.0, -0.2), (-0.2, -0.2), (-1, 1, 0), (-70, -30)),
)
_LEG_RADIUS = 0.08
_HIP_RANGE = (-30, 30)  # degrees (the asset's compiler unit)
_TORSO_LINK = {"type": _CAPSULE, "fromto": [1, 0, 0, 0, 0, 0], "size": [0.1, 0, 0], "density": 100}
"""The torso capsule of segments 1.. (segment 0 has none), reaching forward to its parent."""
_ANT_GEAR = 150.0
_ANT_NCONMAX = 200  # the generated XML of the reference sets <size nconmax="200"/>


def ant_body_ids(segment: int) -> dict[str, int]:
    """Body ids of one segment: torso, then per leg its hip link, thigh and shin (7 per segment)."""
    base = 1 + 7 * segment
    names = ("torso", "leg1", "thigh1", "shin1", "leg2", "thigh2", "shin2")
    return {name: base + k for k, name in enumerate(names)}


def _add_leg(parent: mujoco.MjsBody, leg: _Leg, side: int, segment: int) -> None:
    ax, ay = leg.aux
    tx, ty = leg.thigh
    capsule = {"type": _CAPSULE, "size": [_LEG_RADIUS, 0, 0]}
    hip_link = parent.add_body(name=f"{leg.name}_{segment}", pos=[0, 0, 0])
    hip_link.add_geom(name=f"aux{side}_geom_{segment}", fromto=[0, 0, 0, ax, ay, 0], **capsule)
    thigh = hip_link.add_body(name=f"aux{side}_{segment}", pos=[ax, ay, 0])
    thigh.add_joint(
        name=f"hip{side}_{segment}", type=_HINGE, axis=[0, 0, 1], range=_HIP_RANGE, limited=_TRUE
    )
    thigh.add_geom(name=f"leg{side}_geom_{segment}", fromto=[0, 0, 0, tx, ty, 0], **capsule)
    shin = thigh.add_body(name=f"shin{side}_{segment}", pos=[tx, ty, 0])
    shin.add_joint(
        name=f"ankle{side}_{segment}",
        type=_HINGE,
        axis=leg.ankle_axis,
        range=leg.ankle_range,
        limited=_TRUE,
    )
    shin.add_geom(
        name=f"ankle{side}_geom_{segment}", fromto=[0, 0, 0, 2 * tx, 2 * ty, 0], **capsule
    )


def ant_spec(n_segs: int) -> mujoco.MjSpec:
    """``n_segs`` two-legged segments chained rigidly behind Gymnasium Ant's (free) torso.

    Segment ``s`` has joints ``hip1_s, ankle1_s, hip2_s, ankle2_s`` (qpos ``7 + 4 s ..``) driven
    by motors ``4 s .. 4 s + 3`` in that order; segment 0's torso has no geom (its mass is its
    legs'), later torsos are capsules one unit behind their parent, welded to it.
    """
    _check_segments(n_segs)
    spec = _gymnasium_spec("ant.xml")
    spec.nconmax = _ANT_NCONMAX
    torso = spec.body("torso")
    torso.name = "torso_0"
    spec.delete(spec.geom("torso_geom"))
    for leg in ("front_left_leg", "front_right_leg", "back_leg", "right_back_leg"):
        spec.delete(spec.body(leg))
    for actuator in list(spec.actuators):
        spec.delete(actuator)

    segment_body = torso
    for s in range(n_segs):
        if s:
            segment_body = segment_body.add_body(name=f"torso_{s}", pos=[-1, 0, 0])
            segment_body.add_geom(**_TORSO_LINK)
        for side, leg in enumerate(_FIRST_LEGS if s == 0 else _NEXT_LEGS, start=1):
            _add_leg(segment_body, leg, side, s)
    for s in range(n_segs):
        for joint in ("hip1", "ankle1", "hip2", "ankle2"):
            spec.add_actuator(
                target=f"{joint}_{s}",
                trntype=_JOINT,
                gear=[_ANT_GEAR, 0, 0, 0, 0, 0],
                ctrlrange=[-1, 1],
                ctrllimited=_TRUE,
            )
    return spec


# -- CoupledHalfCheetah --------------------------------------------------------------------------

_CHEETAH_Y = (-1.0, 1.0)
"""Lateral offsets of cheetah 0 and cheetah 1."""
_TENDON = {
    "name": "tendon0",
    "width": 0.05,
    "rgba": [0.95, 0.3, 0.3, 1],
    "limited": _TRUE,
    "range": [1.5, 3.5],
    "stiffness": 0.1,
}
_SITE_SIZE = 0.1


def coupled_half_cheetah_spec() -> mujoco.MjSpec:
    """Two copies of Gymnasium's HalfCheetah, names suffixed ``0`` / ``1``, tied torso to torso.

    Cheetah ``i`` stands at ``y = -1`` / ``+1``; a site ``t{i}`` at its torso's origin anchors the
    spatial tendon ``tendon0`` (length 2 at rest, range [1.5, 3.5], stiffness 0.1). The asset's
    ``settotalmass=14`` now applies to the pair, so each cheetah weighs 7, as in the reference.
    Joints are ``rootx0 .. ffoot0, rootx1 .. ffoot1`` and motors ``bthigh0 .. ffoot1`` in order.
    """
    spec = _gymnasium_spec("half_cheetah.xml")
    spec.modelname = "coupled_cheetah"
    spec.copy_during_attach = True  # attach deep copies of the cheetah, motors included
    torso = spec.body("torso")
    height = float(torso.pos[2])
    for i, y in enumerate(_CHEETAH_Y):
        cheetah = spec.worldbody.add_frame().attach_body(torso, "", str(i))
        cheetah.pos = [0, y, height]
        cheetah.add_site(name=f"t{i}", size=[_SITE_SIZE, 0.005, 0.005])
    spec.delete(torso)
    tendon = spec.add_tendon(**_TENDON)
    for i in range(len(_CHEETAH_Y)):
        tendon.wrap_site(f"t{i}")
    return spec


# -- cached compiled models ----------------------------------------------------------------------


@functools.lru_cache(maxsize=64)
def _compiled(kind: str, n_segs: int) -> mujoco.MjModel:
    if kind == "swimmer":
        return swimmer_spec(n_segs).compile()
    if kind == "ant":
        return ant_spec(n_segs).compile()
    with warnings.catch_warnings():
        # Gymnasium's half_cheetah.xml uses the deprecated settotalmass (Gymnasium's own
        # HalfCheetah triggers the same notice); it is what makes the masses match the reference.
        warnings.filterwarnings("ignore", message=".*settotalmass.*deprecated")
        return coupled_half_cheetah_spec().compile()


def many_segment_swimmer(n_segs: int) -> mujoco.MjModel:
    """The compiled ManyAgentSwimmer model with ``n_segs`` actuated links (a fresh copy)."""
    _check_segments(n_segs)
    return copy.copy(_compiled("swimmer", n_segs))


def many_segment_ant(n_segs: int) -> mujoco.MjModel:
    """The compiled ManyAgentAnt model with ``n_segs`` segments (a fresh copy)."""
    _check_segments(n_segs)
    return copy.copy(_compiled("ant", n_segs))


def coupled_half_cheetah() -> mujoco.MjModel:
    """The compiled CoupledHalfCheetah model (a fresh copy)."""
    return copy.copy(_compiled("coupled", 0))
