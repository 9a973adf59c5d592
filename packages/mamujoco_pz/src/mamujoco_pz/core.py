"""One step of every copy of a compiled task: the rules both env views share.

The PettingZoo ``ParallelEnv`` (one copy) and the vector env (N copies) drive the same
:class:`StepCore`; they differ only in how they validate actions and present the arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from mamujoco_pz.simulator import Simulator
from mamujoco_pz.task import CompiledTask


class Step(NamedTuple):
    """What one step of the batch produced (arrays ``[num_envs]`` unless stated)."""

    features: np.ndarray
    """``[num_envs, F]``: the feature vector after the step, non-finite values replaced by 0."""
    reward: np.ndarray
    """The team reward (0 where it is not finite)."""
    terminated: np.ndarray
    truncated: np.ndarray
    """``max_cycles`` reached, or the copy went unstable."""
    unstable: np.ndarray
    """MuJoCo reset the copy, or its features are not finite."""
    infos: dict[str, np.ndarray]
    """Reward parts, then the robot's other infos (may be views: copy what must outlive the
    next step)."""


class StepCore:
    """The simulation state of a compiled task's copies and the one step rule over them.

    Attributes:
        task: The compiled task.
        sim: The simulator of the copies.
        features: ``[num_envs, F]``: the current feature vector of every copy (zeros before the
            first reset).
        steps: ``[num_envs]``: steps taken in each copy's episode.
        before: What the next step's reward compares against (e.g. the x position), taken
            after the last reset or step that did not end an episode.
    """

    def __init__(self, task: CompiledTask, sim: Simulator) -> None:
        self.task = task
        self.sim = sim
        self._dynamics = task.robot.dynamics
        self._params = task.params
        self._max_cycles = task.max_cycles
        self.build_features = task.layout.builder(sim.field, stable=sim.views_stable)
        """``build_features() -> [num_envs, F]`` from the simulator's current fields."""
        self.features = np.zeros((sim.num_envs, task.layout.size))
        self.steps = np.zeros(sim.num_envs, dtype=np.int64)
        self.before: Any = None

    def reset(self, ids: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Reset copies ``ids``, drawing copy ``i``'s initial state from ``rngs[i]`` as
        Gymnasium v5 does, then refresh ``features`` and ``before`` of the batch."""
        sim, p = self.sim, self._params
        states = [
            self._dynamics.reset_state(rngs[i], sim.init_qpos.copy(), sim.init_qvel.copy(), p)
            for i in ids
        ]
        sim.set_states(ids, np.stack([q for q, _ in states]), np.stack([v for _, v in states]))
        self.steps[ids] = 0
        self.features = self.build_features()
        self.before = self._dynamics.pre_step(sim, p)

    def reset_infos(self) -> dict[str, np.ndarray]:
        """The infos of a reset: reward parts zero, the other infos of the current state."""
        return self._dynamics.reset_infos(self.sim, self._params)

    def step(self, ctrl: np.ndarray) -> Step:
        """Apply ``ctrl[num_envs, nu]``, advance every copy and apply the task's rules.

        ``before`` is refreshed only when no copy's episode ended: the caller resets the copies
        that ended (:meth:`reset` refreshes it) or stops stepping them.
        """
        sim, dyn, p = self.sim, self._dynamics, self._params
        unstable = sim.step(ctrl)
        features = self.build_features()
        # One reduction on the fast path; NaNs and overflow (or a MuJoCo reset) are "unstable".
        if not math.isfinite(np.add.reduce(features, axis=None)):
            unstable = unstable | ~np.isfinite(np.add.reduce(features, axis=1))
            features = np.nan_to_num(features, nan=0.0, posinf=0.0, neginf=0.0)
        reward, parts, extra = dyn.reward(sim, self.before, ctrl, p)
        reward = np.where(np.isfinite(reward), reward, 0.0)
        term = dyn.terminated(sim, p)
        terminated = np.zeros(sim.num_envs, dtype=bool) if term is None else term.copy()
        self.steps += 1
        truncated = unstable | (self.steps >= self._max_cycles)
        self.features = features
        if not (terminated.any() or truncated.any()):
            self.before = dyn.pre_step(sim, p)
        return Step(features, reward, terminated, truncated, unstable, {**parts, **extra})
