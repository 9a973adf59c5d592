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

_BOUND = 1e300
_SMALL = 64
"""Feature vectors up to this size are checked on Python floats (:meth:`StepCore._bounded`)."""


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
    """MuJoCo reset the copy, or its features are not finite (may be read-only)."""
    infos: dict[str, np.ndarray]
    """Reward parts, then the robot's other infos (may be views: copy what must outlive the
    next step)."""


class OneStep(NamedTuple):
    """What one step of a one-copy batch produced (:meth:`StepCore.step_one`), as scalars."""

    features: np.ndarray
    """``[1, F]``, as :attr:`Step.features`."""
    reward: float
    terminated: bool
    truncated: bool
    unstable: bool
    infos: dict[str, Any]
    """A new dict: reward parts, then the robot's other infos."""


class StepCore:
    """The simulation state of a compiled task's copies and the one step rule over them.

    Attributes:
        task: The compiled task.
        sim: The simulator of the copies.
        features: ``[num_envs, F]``: the current feature vector of every copy (zeros before the
            first reset).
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
        self.before: Any = None
        # Steps are counted as (calls since construction) - (the call count at each copy's
        # episode start), so that a step updates one Python int instead of an array.
        self._calls = 0
        self._start = np.zeros(sim.num_envs, dtype=np.int64)
        self._first_deadline = task.max_cycles  # the first call at which a copy truncates
        self._small = sim.num_envs == 1 and task.layout.size <= _SMALL

    def _bounded(self, features: np.ndarray) -> bool:
        """Whether a small one-copy feature vector is finite with every entry within 1e300: then
        no order of summing it overflows, so the reduction that decides "unstable" is finite
        (checked on Python floats, cheaper than the reduction at this size)."""
        if self._small:
            row = features.tolist()[0]
            return math.isfinite(sum(row)) and min(row) >= -_BOUND and max(row) <= _BOUND
        return False

    @property
    def steps(self) -> np.ndarray:
        """``[num_envs]``: steps taken in each copy's episode (a new array)."""
        return self._calls - self._start

    @steps.setter
    def steps(self, value: np.ndarray) -> None:
        self._start = self._calls - np.asarray(value, dtype=np.int64)
        self._first_deadline = int(self._start.min()) + self._max_cycles

    def reset(self, ids: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Reset copies ``ids``, drawing copy ``i``'s initial state from ``rngs[i]`` as
        Gymnasium v5 does, then refresh ``features`` and ``before`` of the batch."""
        sim, p = self.sim, self._params
        states = [
            self._dynamics.reset_state(rngs[i], sim.init_qpos.copy(), sim.init_qvel.copy(), p)
            for i in ids
        ]
        sim.set_states(ids, np.stack([q for q, _ in states]), np.stack([v for _, v in states]))
        self._start[ids] = self._calls
        self._first_deadline = int(self._start.min()) + self._max_cycles
        self.features = self.build_features()
        self.before = self._dynamics.pre_step(sim, p)

    def reset_infos(self) -> dict[str, np.ndarray]:
        """The infos of a reset: reward parts zero, the other infos of the current state."""
        return self._dynamics.reset_infos(self.sim, self._params)

    def step_one(self, ctrl: np.ndarray) -> OneStep:
        """:meth:`step` of a one-copy batch, with the same rules on Python scalars (numpy's
        per-call overhead dominates at ``num_envs == 1``); the results are those of
        :meth:`step` to the last bit."""
        sim, dyn, p = self.sim, self._dynamics, self._params
        unstable = sim.step(ctrl).item()
        features = self.build_features()
        reward, infos, terminated, after = dyn.outcome_one(sim, self.before, ctrl, p)
        if not self._bounded(features) and not math.isfinite(np.add.reduce(features, axis=None)):
            unstable = unstable or not math.isfinite(np.add.reduce(features, axis=1).item())
            features = np.nan_to_num(features, nan=0.0, posinf=0.0, neginf=0.0)
        if not math.isfinite(reward):
            reward = 0.0
        self._calls += 1
        truncated = unstable or self._calls >= self._first_deadline
        terminated = bool(terminated)
        self.features = features
        if not (terminated or truncated):
            self.before = dyn.pre_step(sim, p) if after is None else after
        return OneStep(features, reward, terminated, truncated, unstable, infos)

    def step(self, ctrl: np.ndarray) -> Step:
        """Apply ``ctrl[num_envs, nu]``, advance every copy and apply the task's rules.

        ``before`` is refreshed only when no copy's episode ended: the caller resets the copies
        that ended (:meth:`reset` refreshes it) or stops stepping them.
        """
        sim, dyn, p = self.sim, self._dynamics, self._params
        unstable = sim.step(ctrl)
        features = self.build_features()
        reward, parts, extra, term, after = dyn.outcome(sim, self.before, ctrl, p)
        # One reduction each on the fast path: NaNs and overflow (or a MuJoCo reset) are
        # "unstable", a non-finite reward is 0.
        if not math.isfinite(np.add.reduce(features, axis=None)):
            unstable = unstable | ~np.isfinite(np.add.reduce(features, axis=1))
            features = np.nan_to_num(features, nan=0.0, posinf=0.0, neginf=0.0)
        if not math.isfinite(sum(reward.tolist())):
            reward = np.where(np.isfinite(reward), reward, 0.0)
        self._calls += 1
        if self._calls < self._first_deadline:  # no copy is at max_cycles yet
            truncated = unstable.copy()
        else:
            truncated = unstable | (self._start <= self._calls - self._max_cycles)
        if term is None:
            terminated = np.zeros(sim.num_envs, dtype=bool)
            done = truncated
        else:
            terminated = term  # a new array (the Outcome contract)
            done = terminated | truncated
        self.features = features
        if not np.count_nonzero(done):
            self.before = dyn.pre_step(sim, p) if after is None else after
        return Step(features, reward, terminated, truncated, unstable, {**parts, **extra})
