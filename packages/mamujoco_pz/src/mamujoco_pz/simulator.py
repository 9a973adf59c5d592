"""The simulator core: a batch of N copies of one MuJoCo model, stepped and read as arrays.

The PettingZoo ``ParallelEnv`` is the ``num_envs == 1`` view of this core. Everything above the
physics (observations, rewards, terminations) is computed for the whole batch with numpy.
"""

from __future__ import annotations

import mujoco
import numpy as np

# MuJoCo resets a copy whose qpos, qvel or qacc blows up and counts it in these warnings.
_BADQPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_BADQVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


class BatchSimulator:
    """N independent copies of a MuJoCo model.

    Args:
        model: The compiled model (shared, read-only, by every copy).
        num_envs: Number of copies.
        frame_skip: MuJoCo steps per env step.
        rne_post_constraint: Run ``mj_rnePostConstraint`` after each env step so that
            ``cfrc_ext`` is valid (Gymnasium v5 always does; we do it only when it is read).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        frame_skip: int,
        rne_post_constraint: bool,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.model = model
        self.num_envs = num_envs
        self.frame_skip = frame_skip
        self.rne_post_constraint = rne_post_constraint
        self.datas = [mujoco.MjData(model) for _ in range(num_envs)]
        # Per copy: its data and live views of its ctrl and warning counters (MjData's buffers
        # never move, and fetching a view costs more than using it).
        self._copies = [(d, d.ctrl, d.warning.number) for d in self.datas]
        self._views: dict[str, np.ndarray] = {}
        self.init_qpos = self.datas[0].qpos.ravel().copy()
        self.init_qvel = self.datas[0].qvel.ravel().copy()
        self.dt = model.opt.timestep * frame_skip

    def field(self, name: str) -> np.ndarray:
        """A raw MjData field for the batch, ``[num_envs, size]`` (a live view when ``num_envs == 1``)."""
        if self.num_envs == 1:
            view = self._views.get(name)
            if view is None:
                # MjData's buffers never move, so a view made once stays valid.
                view = self._views[name] = getattr(self.datas[0], name).reshape(1, -1)
            return view
        return np.stack([getattr(d, name).reshape(-1) for d in self.datas])

    def body_field(self, name: str) -> np.ndarray:
        """A per-body field as ``[num_envs, nbody, width]``."""
        if self.num_envs == 1:
            return getattr(self.datas[0], name)[None]
        return np.stack([getattr(d, name) for d in self.datas])

    def step(self, ctrl: np.ndarray) -> np.ndarray:
        """Apply ``ctrl[num_envs, nu]`` and advance every copy by ``frame_skip`` MuJoCo steps.

        Returns:
            ``[num_envs]`` bools: copies that went unstable (MuJoCo reset them after a bad
            acceleration, or their state is no longer finite).
        """
        m, fs, rne = self.model, self.frame_skip, self.rne_post_constraint
        unstable = np.zeros(self.num_envs, dtype=bool)
        for i, (d, ctrl_view, w) in enumerate(self._copies):
            before = w[_BADQPOS] + w[_BADQVEL] + w[_BADQACC]
            ctrl_view[:] = ctrl[i]
            mujoco.mj_step(m, d, nstep=fs)
            if rne:
                mujoco.mj_rnePostConstraint(m, d)
            if w[_BADQPOS] + w[_BADQVEL] + w[_BADQACC] != before:
                unstable[i] = True
        return unstable

    def set_state(self, i: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Reset copy ``i`` (``mj_resetData``) and set its state, as Gymnasium's ``set_state``."""
        m, d = self.model, self.datas[i]
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
