"""The simulator core: a batch of N copies of one MuJoCo model, stepped and read as arrays.

The PettingZoo ``ParallelEnv`` is the ``num_envs == 1`` view of this core. Everything above the
physics (observations, rewards, terminations) is computed for the whole batch with numpy.
"""

from __future__ import annotations

from collections.abc import Collection

import mujoco
import numpy as np

# MuJoCo resets a copy whose qpos, qvel or qacc blows up and counts it in these warnings.
_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
# The three counters are adjacent, so one slice of MjData.warning is a live view of them.
assert (_BADQVEL, _BADQACC) == (_BADQPOS + 1, _BADQPOS + 2), "mjtWarning order changed"
_BAD = slice(_BADQPOS, _BADQACC + 1)


def _frozen(flags: list[bool]) -> np.ndarray:
    out = np.array(flags)
    out.flags.writeable = False
    return out


_STABLE, _UNSTABLE = _frozen([False]), _frozen([True])
"""What a one-copy :meth:`BatchSimulator.step` returns (shared, read-only)."""

_DERIVED_READ = (
    "qfrc_actuator",
    "cinert",
    "cvel",
    "xpos",
    "xipos",
    "ten_length",
    "ten_velocity",
    "ten_J",
)
"""The derived MjData fields the tasks read (the rewards read ``xpos`` and ``xipos``)."""
_OBSERVED_ONLY = frozenset({"qfrc_actuator", "cinert", "cvel"})
"""Of those, the fields only observations read."""


class Simulator:
    """N independent copies of one MuJoCo model, stepped together and read as arrays.

    The interface both env views use; :class:`BatchSimulator` (one ``MjData`` per copy, stepped
    in a loop) and :class:`ThreadedSimulator` (``mujoco.batch`` threads) implement it.

    Args:
        model: The compiled model (shared, read-only, by every copy).
        num_envs: Number of copies.
        frame_skip: MuJoCo steps per env step.
        rne_post_constraint: Make ``cfrc_ext`` valid after each env step, as
            ``mj_rnePostConstraint`` does (Gymnasium v5 always runs it; we do only when it is read).
    """

    views_stable = False
    """Whether :meth:`field` returns the same live view on every call (so a reader may fetch it
    once)."""

    def __init__(
        self, model: mujoco.MjModel, num_envs: int, frame_skip: int, rne_post_constraint: bool
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.model = model
        self.num_envs = num_envs
        self.frame_skip = frame_skip
        self.rne_post_constraint = rne_post_constraint
        self.dt = model.opt.timestep * frame_skip
        self.init_qpos: np.ndarray
        """Copy 0's ``qpos`` after a reset (Gymnasium's ``init_qpos``); ``init_qvel`` likewise."""
        self.init_qvel: np.ndarray

    def field(self, name: str) -> np.ndarray:
        """A raw MjData field for the batch, ``[num_envs, size]``."""
        raise NotImplementedError

    def body_field(self, name: str) -> np.ndarray:
        """A per-body field as ``[num_envs, nbody, width]``."""
        raise NotImplementedError

    def step(self, ctrl: np.ndarray) -> np.ndarray:
        """Apply ``ctrl[num_envs, nu]`` and advance every copy by ``frame_skip`` MuJoCo steps.

        Returns:
            ``[num_envs]`` bools: copies that went unstable (MuJoCo reset them after a bad
            acceleration, or their state is no longer finite).
        """
        raise NotImplementedError

    def set_states(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Reset copies ``ids`` (``mj_resetData``) and set copy ``ids[k]``'s state to
        ``qpos[k]``, ``qvel[k]`` (then ``mj_forward``), as Gymnasium's ``set_state``."""
        raise NotImplementedError

    def set_state(self, i: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """:meth:`set_states` for the one copy ``i``."""
        self.set_states(np.array([i]), qpos[None], qvel[None])

    def get_data(self, i: int) -> mujoco.MjData:
        """An MjData holding copy ``i`` (for rendering or inspection)."""
        raise NotImplementedError


class BatchSimulator(Simulator):
    """N copies of a MuJoCo model, one ``MjData`` each (``datas``), stepped in a loop on the
    calling thread: the simulator of the ParallelEnv (N = 1)."""

    def __init__(
        self, model: mujoco.MjModel, num_envs: int, frame_skip: int, rne_post_constraint: bool
    ) -> None:
        super().__init__(model, num_envs, frame_skip, rne_post_constraint)
        self.datas = [mujoco.MjData(model) for _ in range(num_envs)]
        # Per copy: its data and live views of its ctrl and of the counters of the warnings
        # that mean "unstable" (MjData's buffers never move, and fetching a view costs more than
        # using it).
        self._copies = [(d, d.ctrl, d.warning.number[_BAD]) for d in self.datas]
        self._views: dict[str, np.ndarray] = {}
        self.init_qpos = self.datas[0].qpos.ravel().copy()
        self.init_qvel = self.datas[0].qvel.ravel().copy()
        self.views_stable = num_envs == 1

    def get_data(self, i: int) -> mujoco.MjData:
        """Copy ``i``'s own MjData (live: writing to it changes the simulation)."""
        return self.datas[i]

    def field(self, name: str) -> np.ndarray:
        """A raw MjData field for the batch (a live view when ``num_envs == 1``)."""
        if self.num_envs == 1:
            view = self._views.get(name)
            if view is None:
                # MjData's buffers never move, so a view made once stays valid.
                view = self._views[name] = getattr(self.datas[0], name).reshape(1, -1)
            return view
        return np.stack([getattr(d, name).reshape(-1) for d in self.datas])

    def body_field(self, name: str) -> np.ndarray:
        if self.num_envs == 1:
            return getattr(self.datas[0], name)[None]
        return np.stack([getattr(d, name) for d in self.datas])

    def step(self, ctrl: np.ndarray) -> np.ndarray:
        """See :meth:`Simulator.step`; with one copy the result is a shared read-only array."""
        m, fs, rne = self.model, self.frame_skip, self.rne_post_constraint
        if self.num_envs == 1:
            d, ctrl_view, bad = self._copies[0]
            before = sum(bad.tolist())
            ctrl_view[:] = ctrl[0]
            mujoco.mj_step(m, d, nstep=fs)
            if rne:
                mujoco.mj_rnePostConstraint(m, d)
            return _STABLE if sum(bad.tolist()) == before else _UNSTABLE
        unstable = np.zeros(self.num_envs, dtype=bool)
        for i, (d, ctrl_view, bad) in enumerate(self._copies):
            before = sum(bad.tolist())
            ctrl_view[:] = ctrl[i]
            mujoco.mj_step(m, d, nstep=fs)
            if rne:
                mujoco.mj_rnePostConstraint(m, d)
            if sum(bad.tolist()) != before:
                unstable[i] = True
        return unstable

    def set_states(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        m = self.model
        for k, i in enumerate(ids):
            d = self.datas[int(i)]
            mujoco.mj_resetData(m, d)
            d.qpos[:] = qpos[k]
            d.qvel[:] = qvel[k]
            mujoco.mj_forward(m, d)


class ThreadedSimulator(Simulator):
    """N copies stepped on C threads by :class:`mujoco.batch.Batch`, bit-identical to the loop.

    ``mujoco.batch`` keeps each copy's full integration state (warm start included) and steps the
    copies on ``num_threads`` threads without the GIL; results do not depend on the thread count.
    Derived fields (``xpos``, ``cinert``, ...) are copied out after every call, exactly as
    ``mj_step`` leaves them. ``cfrc_ext``, which Gymnasium computes with ``mj_rnePostConstraint``
    after the step, is the one field the batch cannot produce for every integrator, so robots
    that read it run a persistent batch (one MjData per copy) and call
    ``mj_rnePostConstraint`` per copy on the calling thread.

    Args:
        model: The compiled model.
        num_envs: Number of copies.
        frame_skip: MuJoCo steps per env step.
        rne_post_constraint: Compute ``cfrc_ext`` after each step (see above).
        num_threads: Threads stepping the batch (the calling thread included).
        observed: The raw fields the task's features read (``FeatureLayout.raw_fields``);
            ``qfrc_actuator``, ``cinert`` and ``cvel``, which only observations read, are bound
            only if listed (None: always).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        frame_skip: int,
        rne_post_constraint: bool,
        num_threads: int = 1,
        observed: Collection[str] | None = None,
    ) -> None:
        try:
            from mujoco import batch as mj_batch
        except ImportError as exc:  # pragma: no cover - depends on the installed mujoco
            raise ImportError(
                f"the vector env needs mujoco >= 4.0 (mujoco.batch); installed: {mujoco.__version__}"
            ) from exc

        super().__init__(model, num_envs, frame_skip, rne_post_constraint)
        if num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads}")
        self.num_threads = num_threads
        self._batch = mj_batch.Batch(
            model, nsim=num_envs, nthread=num_threads, persistent=rne_post_constraint
        )
        self._batch.reset()
        self._simulation_error = mj_batch.SimulationError
        # Bind every field the task reads now: a field bound between calls reads zero until the
        # batch's next call. Each bound derived field is copied out after every call, so the
        # per-body fields only observations read are bound only when observed.
        self._bound: dict[str, np.ndarray] = {}
        for name in _DERIVED_READ:
            if name in _OBSERVED_ONLY and observed is not None and name not in observed:
                continue
            if name.startswith("ten_") and model.ntendon == 0:
                continue
            self._bound[name] = self._batch.bind(name)
        # The bound arrays (and cfrc_ext) are updated in place by every call.
        self.views_stable = True
        self._ctrl = self._batch.bind("ctrl")
        self._qpos = self._batch.bind("qpos")
        self._qvel = self._batch.bind("qvel")
        self.init_qpos = self._qpos[0].copy()
        self.init_qvel = self._qvel[0].copy()
        self._cfrc_ext = np.zeros((num_envs, model.nbody, 6))
        self._scratch = mujoco.MjData(model) if rne_post_constraint else None
        # Instability counters: a live view of the batch's per-copy warning numbers.
        self._unstable_warnings = self._batch.warning[:, _BAD, 1]

    def get_data(self, i: int) -> mujoco.MjData:
        """A fresh MjData holding copy ``i`` (a copy: writing to it does not change the batch)."""
        return self._batch.get_data(i)

    def _bind(self, name: str) -> np.ndarray:
        array = self._bound.get(name)
        if array is None:
            array = self._bound[name] = self._batch.bind(name)
        return array

    def field(self, name: str) -> np.ndarray:
        if name == "cfrc_ext":
            return self._cfrc_ext.reshape(self.num_envs, -1)
        return self._bind(name).reshape(self.num_envs, -1)

    def body_field(self, name: str) -> np.ndarray:
        if name == "cfrc_ext":
            return self._cfrc_ext
        return self._bind(name)

    def step(self, ctrl: np.ndarray) -> np.ndarray:
        before = np.add.reduce(self._unstable_warnings, axis=1)
        self._ctrl[:] = ctrl
        failed = None
        try:
            self._batch.step(nstep=self.frame_skip)
        except self._simulation_error as err:  # those copies kept their state: unstable
            failed = np.zeros(self.num_envs, dtype=bool)
            failed[err.ids] = True
        if self.rne_post_constraint:
            m, scratch = self.model, self._scratch
            for i in range(self.num_envs):
                self._batch.get_data(i, scratch)
                mujoco.mj_rnePostConstraint(m, scratch)
                self._cfrc_ext[i] = scratch.cfrc_ext
        unstable = np.add.reduce(self._unstable_warnings, axis=1) != before
        return unstable if failed is None else unstable | failed

    def save(self) -> dict[str, np.ndarray]:
        """A copy of every copy's state: its integration state row (``mjSTATE_INTEGRATION``,
        the warm start included) and its ``cfrc_ext`` (which the row does not hold)."""
        return {"rows": np.array(self._batch.state, copy=True), "cfrc_ext": self._cfrc_ext.copy()}

    def restore(self, saved: dict[str, np.ndarray]) -> None:
        """Restore :meth:`save`'s result; the next step continues exactly from there."""
        self._batch.state[:] = saved["rows"]
        self._cfrc_ext[:] = saved["cfrc_ext"]

    def set_states(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=np.intp)
        self._batch.reset(ids, stage=int(mujoco.mjtStage.mjSTAGE_NONE))
        self._qpos[ids] = qpos
        self._qvel[ids] = qvel
        self._batch.forward(ids)
        # mj_resetData zeroes cfrc_ext and mj_forward does not compute it.
        self._cfrc_ext[ids] = 0.0
