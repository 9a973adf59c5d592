"""CoupledHalfCheetah: two HalfCheetahs tied together by an elastic tendon, one agent each.

The model (see :func:`~mamujoco_pz.robots.generated_assets.coupled_half_cheetah_spec`) is two
copies of Gymnasium's ``half_cheetah.xml``; the task is Gymnasium-Robotics'
``CoupledHalfCheetahEnv`` (there is no Gymnasium v5 counterpart):

* reward: the mean of the two cheetahs' forward velocities (times ``forward_reward_weight``)
  minus the mean of their control costs; never terminates; 1000 steps;
* reset: HalfCheetah's noise (``U(-0.1, 0.1)`` on qpos, ``0.1 * N(0, 1)`` on qvel);
* ``state()``: ``qpos[1:9]``, ``qpos[10:18]`` (all but the x positions), all of qvel, the tendon's
  Jacobian entries for ``rootx0, rootz0, rootx1, rootz1``, its length and its velocity.

Partition ``"1p1"``: agent ``i`` drives cheetah ``i``'s six joints and observes them, plus, on its
back thigh, the tendon (Jacobian entries, length, velocity); globals are both roots.

Differences from ``mamujoco_v1``: its cheetah-0 nodes read qpos / qvel addresses ``-6 .. -1``
(counted from the end), the same as cheetah 1's, so both agents observe cheetah 1; ours observe
their own cheetah. It also crashes on MuJoCo >= 3.3, where ``data.ten_J`` holds only the non-zero
entries (``ten_J[0][:2]`` indexes a scalar); we read the dense Jacobian through the model's
sparsity pattern.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from mamujoco_pz.features import DerivedChannel
from mamujoco_pz.graph import Joint, Ref
from mamujoco_pz.robots import generated_assets
from mamujoco_pz.robots.base import (
    Dynamics,
    Params,
    Robot,
    chain_edges,
    ctrl_cost,
    uniform_normal_reset,
)

if TYPE_CHECKING:
    from mamujoco_pz.simulator import Simulator

_LEG = ("bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot")
_CHAIN = ("bfoot", "bshin", "bthigh", "fthigh", "fshin", "ffoot")
_NQ_CHEETAH = 9  # rootx, rootz, rooty, then the six leg joints
_NU_CHEETAH = 6
_NV = 2 * _NQ_CHEETAH

TENDON_J = "ten_J_dense"
"""Derived channel: the tendon Jacobian ``d length / d qvel`` as a dense ``[ntendon * nv]`` row."""
_TENDON_J_OBSERVED = (0, 1, 9, 10)
"""The Jacobian columns the reference observes: ``rootx0, rootz0, rootx1, rootz1`` (the entries
for the pitch hinges are zero: the tendon is anchored on the hinge axes)."""


def _tendon_jacobian(model: mujoco.MjModel) -> DerivedChannel:
    """``ten_J`` densified with ``mju_sparse2dense`` (MuJoCo >= 3.3 stores only its non-zeros)."""
    ntendon, nv = model.ntendon, model.nv
    sparsity = tuple(getattr(model, f"ten_J_{k}", None) for k in ("rownnz", "rowadr", "colind"))

    def dense(get) -> np.ndarray:
        values = get("ten_J")
        if values.shape[1] == ntendon * nv:  # dense layout (older MuJoCo)
            return np.array(values, dtype=np.float64)
        out = np.zeros((values.shape[0], ntendon * nv))
        for row_in, row_out in zip(values, out):
            mujoco.mju_sparse2dense(row_out.reshape(ntendon, nv), row_in, *sparsity)
        return out

    return DerivedChannel(size=ntendon * nv, reads=("ten_J",), fn=dense)


def _cheetah_joints(c: int) -> tuple[Joint, ...]:
    """Cheetah ``c``'s six leg joints at its own qpos / qvel addresses; the back thigh also carries
    the tendon observations."""
    tendon = {
        "ten_J": tuple((TENDON_J, i) for i in _TENDON_J_OBSERVED),
        "ten_length": (("ten_length", 0),),
        "ten_velocity": (("ten_velocity", 0),),
    }
    base = c * _NQ_CHEETAH + 3
    return tuple(
        Joint(
            f"{name}{c}",
            base + k,
            base + k,
            c * _NU_CHEETAH + k,
            extra=tendon if name == "bthigh" else {},
        )
        for k, name in enumerate(_LEG)
    )


def _root(c: int) -> tuple[Joint, ...]:
    """Cheetah ``c``'s root in the reference's order: x (velocity only), pitch, height."""
    base = c * _NQ_CHEETAH
    return (
        Joint(f"root_x{c}", base, base, None, extra={"qpos": ()}),
        Joint(f"root_y{c}", base + 2, base + 2, None),
        Joint(f"root_z{c}", base + 1, base + 1, None),
    )


def _state_refs(model: mujoco.MjModel, p: Params) -> list[Ref]:
    refs: list[Ref] = [("qpos", i) for i in range(1, _NQ_CHEETAH)]
    refs += [("qpos", i) for i in range(_NQ_CHEETAH + 1, 2 * _NQ_CHEETAH)]
    refs += [("qvel", i) for i in range(model.nv)]
    refs += [(TENDON_J, i) for i in _TENDON_J_OBSERVED]
    return refs + [("ten_length", 0), ("ten_velocity", 0)]


class CoupledRun(Dynamics):
    """The reference's reward: mean forward velocity of the two cheetahs minus their mean
    control cost. Infos use its keys; ``reward_ctrl1`` / ``reward_ctrl2`` are the (positive)
    control costs of cheetah 0 / 1, so ``reward = reward_run - (reward_ctrl1 + reward_ctrl2) / 2``.
    """

    reward_keys = ("reward_run", "reward_ctrl1", "reward_ctrl2")
    info_keys = ("x_position1", "x_position2", "x_velocity1", "x_velocity2")

    def pre_step(self, sim: Simulator, p: Params) -> Any:
        return _root_x(sim)

    def reward(self, sim: Simulator, before: Any, action: np.ndarray, p: Params):
        after = _root_x(sim)
        velocity = (after - before) / sim.dt
        forward = p["forward_reward_weight"] * (velocity[:, 0] + velocity[:, 1]) / 2.0
        cost1 = ctrl_cost(action[:, :_NU_CHEETAH], p["ctrl_cost_weight"])
        cost2 = ctrl_cost(action[:, _NU_CHEETAH:], p["ctrl_cost_weight"])
        reward = forward - (cost1 + cost2) / 2.0
        parts = {"reward_run": forward, "reward_ctrl1": cost1, "reward_ctrl2": cost2}
        infos = {
            "x_position1": after[:, 0],
            "x_position2": after[:, 1],
            "x_velocity1": velocity[:, 0],
            "x_velocity2": velocity[:, 1],
        }
        return reward, parts, infos

    def reset_state(self, rng, init_qpos, init_qvel, p):
        return uniform_normal_reset(rng, init_qpos, init_qvel, p["reset_noise_scale"])

    def reset_infos(self, sim: Simulator, p: Params) -> dict[str, np.ndarray]:
        out = super().reset_infos(sim, p)
        x = _root_x(sim)
        out.update(x_position1=x[:, 0], x_position2=x[:, 1])
        return out


def _root_x(sim: Simulator) -> np.ndarray:
    """``[N, 2]``: the x positions of cheetah 0 and cheetah 1 (``qpos[0]``, ``qpos[nq // 2]``)."""
    return sim.field("qpos")[:, [0, _NQ_CHEETAH]].copy()


def _model(p: Params) -> mujoco.MjModel:
    if p.get("xml_file"):
        raise ValueError("CoupledHalfCheetah's model is generated; xml_file is not supported")
    return generated_assets.coupled_half_cheetah()


JOINTS = _cheetah_joints(0) + _cheetah_joints(1)

ROBOT = Robot(
    name="CoupledHalfCheetah",
    gym_id=None,
    model=_model,
    frame_skip=5,
    joints=JOINTS,
    # Each cheetah is HalfCheetah's chain; the cheetahs only see each other through the tendon
    # and the globals.
    edges=chain_edges(tuple(f"{n}0" for n in _CHAIN)) + chain_edges(tuple(f"{n}1" for n in _CHAIN)),
    global_joints=_root(0) + _root(1),
    partitions={"1p1": tuple(tuple(f"{n}{c}" for n in _LEG) for c in (0, 1))},
    local_categories=(("qpos", "qvel", "ten_J", "ten_length", "ten_velocity"), ("qpos",)),
    state_refs=_state_refs,
    dynamics=CoupledRun(),
    params={
        "forward_reward_weight": 1.0,
        "ctrl_cost_weight": 0.1,
        "reset_noise_scale": 0.1,
    },
    derived={TENDON_J: _tendon_jacobian(generated_assets.coupled_half_cheetah())},
)
