"""The array-level interface a trainer consumes, and a generic implementation of it.

:class:`VectorMultiAgentEnv` is the contract: ``num_envs`` copies of a multi-agent task, driven
with arrays, auto-reset in the same step. It has two implementations:

* :class:`~mamujoco_pz.vector.MaMuJoCoVectorEnv`: Multi-Agent MuJoCo on ``mujoco.batch``
  threads, all copies computed together;
* :class:`ParallelEnvVectorAdapter` (or :func:`vectorize`): any PettingZoo ``ParallelEnv``
  with ``Box`` spaces, ``num_envs`` independent instances stepped one after the other. The
  serial loop is what handles heterogeneous per-agent spaces and agents that leave early.

Over :class:`~mamujoco_pz.mamujoco.MaMuJoCoEnv` the two give identical arrays for the same seed
(``tests/mamujoco_pz/test_array_api.py`` pins this).

There is no SuperSuit backend: its vector wrappers cannot meet this contract (see
``docs/integrations.md``, "SuperSuit").
"""

from __future__ import annotations

import io
import pickle
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from mamujoco_pz.agent_spaces import AgentSpaces

__all__ = ["ParallelEnvVectorAdapter", "VectorMultiAgentEnv", "vectorize"]


@runtime_checkable
class VectorMultiAgentEnv(Protocol):
    """``num_envs`` copies of a cooperative multi-agent task, as arrays (the normative contract).

    Below, ``N = num_envs``, agents are in ``possible_agents`` order (the agent axis of every
    padded array), ``n_agents = len(possible_agents)``, ``max_obs_dim = max(obs_dims)`` and
    ``max_act_dim = max(act_dims)``.

    ## Spaces
    ``observation_spaces`` / ``action_spaces`` (and ``observation_space(agent)`` /
    ``action_space(agent)``) are the 1-D ``Box`` spaces of one copy of each agent;
    ``obs_dims[j]`` / ``act_dims[j]`` are their sizes. ``obs_mask`` (``[n_agents,
    max_obs_dim]``) and ``act_mask`` (``[n_agents, max_act_dim]``) are True on the entries of a
    padded observation / action that are real. ``state_space`` is the 1-D ``Box`` of one copy's
    global state.

    ## Arrays in and out
    | call | returns |
    |------|---------|
    | ``reset(seed=None, options=None)`` | ``(obs, infos)`` |
    | ``step(actions)`` | ``(obs, rewards, terminated, truncated, infos)`` |
    | ``state()`` | ``[N, state_dim]``: the current global state of every copy |
    | ``pad_observations(obs)`` | ``[N, n_agents, max_obs_dim]``, zero where ``obs_mask`` is False |
    | ``close()`` | releases the copies |

    - ``obs``: ``{agent: [N, obs_dim]}`` with an entry for every agent of ``possible_agents``.
    - ``actions``: ``{agent: [N, act_dim]}`` for every agent, or one ``[N, n_agents,
      max_act_dim]`` array whose entries past an agent's ``act_dim`` are ignored. A missing or
      unknown agent, a wrong shape (the message names the expected one), a non-real dtype or a
      NaN / inf raises ``ValueError`` before anything is stepped; so does ``step`` before the
      first ``reset``.
    - ``rewards``: ``[N]`` float64, the team reward; ``terminated``, ``truncated``: ``[N]``
      bool, the copy's episode-level flags (both may be True).
    - ``infos``: ``{name: [N]}`` arrays (some keys may hold a dict of arrays, as below);
      which keys besides the auto-reset keys exist is up to the implementation.
    - Every returned array is new: later calls do not write into it, so it may be stored.

    ## Auto-reset (Gymnasium's ``SAME_STEP`` convention)
    When a copy's episode ends in ``step`` (``terminated | truncated``), that copy is reset
    within the same call, without a seed: the returned ``obs`` (and ``state()``) of that copy
    are the first of its next episode, while its reward, flags and infos are those of the step
    that ended the episode (the infos of the reset are discarded). In a step where some copy
    ended, and only then, ``infos`` also holds:

    | key | shape | meaning |
    |-----|-------|---------|
    | ``_final_obs`` | ``[N]`` bool | the copy's episode ended in this step |
    | ``final_obs`` | ``{agent: [N, obs_dim]}`` | the last observations of the ended episode |
    | ``final_state`` | ``[N, state_dim]`` | the last global state of the ended episode |
    | ``episode_return`` | ``[N]`` float64 | the ended episode's summed team reward (0 elsewhere) |
    | ``episode_length`` | ``[N]`` int64 | the ended episode's number of steps (0 elsewhere) |

    ``final_obs`` and ``final_state`` are valid where ``_final_obs`` is True (both
    implementations give the step's pre-reset values in every row).

    ## Seeding
    ``reset(seed=s)`` seeds copy ``i`` with ``s + i``; ``reset()`` (``seed=None``) and every
    auto-reset continue each copy's random stream. A non-int seed raises ``ValueError``.

    Implementations also declare ``metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}`` (not checked by
    ``isinstance``, which only looks for the members below).
    """

    num_envs: int
    possible_agents: list[str]
    observation_spaces: Mapping[str, gymnasium.spaces.Box]
    action_spaces: Mapping[str, gymnasium.spaces.Box]
    state_space: gymnasium.spaces.Box
    obs_dims: list[int]
    act_dims: list[int]
    obs_mask: np.ndarray
    act_mask: np.ndarray

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The observation space of one copy of ``agent``."""
        ...

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The action space of one copy of ``agent``."""
        ...

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every copy: ``({agent: [N, obs_dim]}, {name: [N]})``."""
        ...

    def step(
        self, actions: Mapping[str, Any] | np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every copy: ``(obs, rewards[N], terminated[N], truncated[N], infos)``."""
        ...

    def state(self) -> np.ndarray:
        """``[N, state_dim]``: the global state of every copy."""
        ...

    def pad_observations(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        """Stack observations as ``[N, n_agents, max_obs_dim]``, zero past ``obs_mask``."""
        ...

    def close(self) -> None:
        """Release the copies."""
        ...


def _box_1d(space: Any, what: str) -> gymnasium.spaces.Box:
    if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
        raise ValueError(
            f"{what} must be a 1-D gymnasium.spaces.Box, got {space!r}; "
            "ParallelEnvVectorAdapter only vectorises envs with 1-D Box spaces"
        )
    return space


def _is_numeric_scalar(value: Any) -> bool:
    # bool, int, float, numpy scalars and 0-d arrays of them (not complex, str, ...)
    if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf"


def _restore_attributes(obj: object, attributes: dict[str, Any]) -> None:
    obj.__dict__.update(attributes)


def _render_only(obj: Any) -> bool:
    # pygame objects (surfaces, fonts, clocks: how PettingZoo's MPE, butterfly and sisl envs
    # draw) never pickle and never affect a step.
    return type(obj).__module__.partition(".")[0] == "pygame"


class _AttributePickler(pickle.Pickler):
    """Pickles ``EzPickle`` objects by their attributes, not by their constructor arguments,
    and leaves render-only objects out (they come back as None)."""

    def persistent_id(self, obj: Any) -> Any:
        return "render-only" if _render_only(obj) else None

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, gymnasium.utils.EzPickle) and not isinstance(obj, type):
            cls = type(obj)
            # (callable, args, state, listitems, dictitems, state_setter): the object is
            # memoised before its attributes are pickled, so reference cycles are kept.
            return (cls.__new__, (cls,), dict(obj.__dict__), None, None, _restore_attributes)
        return NotImplemented


def _dump_instances(envs: list[ParallelEnv]) -> bytes:
    buffer = io.BytesIO()
    _AttributePickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(envs)
    return buffer.getvalue()


class _InstanceUnpickler(pickle.Unpickler):
    def persistent_load(self, pid: Any) -> Any:
        if pid != "render-only":
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")
        return None


def _load_instances(data: bytes) -> list[ParallelEnv]:
    return _InstanceUnpickler(io.BytesIO(data)).load()  # noqa: S301 - our own checkpoint


class ParallelEnvVectorAdapter(AgentSpaces):
    """``N`` independent instances of a PettingZoo ``ParallelEnv`` as a :class:`VectorMultiAgentEnv`.

    The instances (``envs``) are stepped one after the other in the calling thread. Every
    agent's observation and action space must be a 1-D ``Box`` (agents may differ), and all
    instances must have the same ``possible_agents`` and spaces.

    ## Rules (beyond the :class:`VectorMultiAgentEnv` contract)
    - **Live agents.** After ``reset`` a copy's live agents are its ``env.agents``. An agent
      leaves when a step flags it terminated or truncated or removes it from ``env.agents``;
      it stays out until the copy resets. Actions given for agents that are not live are
      validated but not passed to the env. The observation of an agent live at the start of
      the call is the one the env returned for it (in the step it leaves: its last one), in
      the dtype of its space; it is zeros for every other agent (every later step of that
      episode) and where the env returned none. ``infos["active"]`` (``{agent: [N] bool}``,
      in ``reset`` and ``step``) says which agents are live now, i.e. whose next action is
      used.
    - **Episode end.** A copy's episode ends in the step that leaves it no live agent (in
      particular when ``env.agents`` becomes ``[]``). ``terminated[i]`` is True if some agent
      was flagged terminated in that step; ``truncated[i]`` is True if some agent was flagged
      truncated in that step, or if the episode ended without any termination flag (e.g. the
      env emptied ``env.agents`` without flags). Both are False in every other step, also when
      single agents leave.
    - **Rewards.** The team reward is the mean of the rewards of the agents live at the start
      of the step (exactly their common value when they are all equal, as in cooperative envs);
      an agent without a reward entry counts 0. ``infos["agent_rewards"]`` (``{agent: [N]}``
      float64) holds each agent's reward, 0 where it was not live.
    - **State.** If the env has a ``state_space`` (not None), ``state()`` is ``env.state()``
      and ``state_space`` is the env's; otherwise ``state()`` is the concatenation of the
      agents' current observations (zeros for agents that left) and ``state_space`` the
      concatenation of their observation spaces.
    - **Infos.** For each copy the adapter reads the info dict of the first agent (in
      ``possible_agents`` order) that has one in that call (``agent_0`` while it is live).
      Every key whose value is a numeric scalar (bool, int, float, numpy scalar or 0-d array)
      in some copy becomes an ``[N]`` array (dtype from the values; 0 / False for copies
      without it). Other values (arrays, strings, ...) are dropped; read them from ``envs``.
      The adapter's keys (``active``, ``agent_rewards`` and the auto-reset keys) take
      precedence over env keys of the same name.
    - **Seeding and options.** ``reset(seed=s, options=o)`` calls ``envs[i].reset(seed=s + i,
      options=o)``; auto-resets call ``envs[i].reset()``.
    - **Actions.** Each live agent's row is passed to its env as a copy in the dtype of the
      agent's action space (float64 actions into a float32 ``Box`` are rounded to float32:
      ``Box.contains`` rejects another dtype, and wrappers such as PettingZoo's clipping one
      warn on every step for it).

    Args:
        env_fns: One callable per copy, each returning a new ``ParallelEnv`` (at least one).

    Raises:
        ValueError: no ``env_fns``, an entry that is not callable, a space that is not a 1-D
            ``Box`` (naming the agent and the space), or copies that disagree on
            ``possible_agents`` or spaces.
    """

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(self, env_fns: Sequence[Callable[[], ParallelEnv]]) -> None:
        env_fns = list(env_fns)
        if len(env_fns) < 1:
            raise ValueError("num_envs must be an int >= 1, got 0 (env_fns is empty)")
        for i, fn in enumerate(env_fns):
            if not callable(fn):
                raise ValueError(
                    f"env_fns[{i}] must be a callable returning a ParallelEnv, got {fn!r}"
                )
        self.envs: list[ParallelEnv] = [fn() for fn in env_fns]
        """The wrapped instances, copy ``i`` at index ``i``."""
        self.num_envs = len(self.envs)
        first = self.envs[0]
        self.possible_agents: list[str] = list(first.possible_agents)
        if not self.possible_agents:
            raise ValueError("the env has no possible_agents")
        self.observation_spaces = {
            a: _box_1d(first.observation_space(a), f"observation space of agent {a!r}")
            for a in self.possible_agents
        }
        self.action_spaces = {
            a: _box_1d(first.action_space(a), f"action space of agent {a!r}")
            for a in self.possible_agents
        }
        for i, env in enumerate(self.envs[1:], start=1):
            if list(env.possible_agents) != self.possible_agents:
                raise ValueError(
                    f"copy {i} has possible_agents {list(env.possible_agents)}, "
                    f"copy 0 has {self.possible_agents}; all copies must be the same task"
                )
            for a in self.possible_agents:
                if (
                    env.observation_space(a) != self.observation_spaces[a]
                    or env.action_space(a) != self.action_spaces[a]
                ):
                    raise ValueError(
                        f"copy {i} has other spaces for agent {a!r} than copy 0; "
                        "all copies must be the same task"
                    )

        env_state_space = getattr(first, "state_space", None)
        self._env_state = env_state_space is not None
        if self._env_state:
            self.state_space = _box_1d(env_state_space, "state_space of the env")
        else:
            spaces = [self.observation_spaces[a] for a in self.possible_agents]
            self.state_space = gymnasium.spaces.Box(
                np.concatenate([s.low for s in spaces]),
                np.concatenate([s.high for s in spaces]),
                dtype=np.result_type(*[s.dtype for s in spaces]),
            )

        self._act_dtypes = {a: space.dtype for a, space in self.action_spaces.items()}
        self.obs_dims = [self.observation_spaces[a].shape[0] for a in self.possible_agents]
        self.act_dims = [self.action_spaces[a].shape[0] for a in self.possible_agents]
        n, d_obs = len(self.possible_agents), max(self.obs_dims)
        self.obs_mask = padding_mask(self.obs_dims)
        """``[n_agents, max_obs_dim]``: which entries of a padded observation are real."""
        self.act_mask = padding_mask(self.act_dims)
        """``[n_agents, max_act_dim]``: which entries of a padded action are used."""
        self._padded_obs_index = np.flatnonzero(self.obs_mask.reshape(-1))
        self._obs_shape = (n, d_obs)
        self._obs_dtype = np.result_type(*[s.dtype for s in self.observation_spaces.values()])

        self._live: list[list[str]] = [[] for _ in range(self.num_envs)]
        self._obs = self._zero_obs()
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._returns = np.zeros(self.num_envs)
        self._needs_reset = True

    # -- API ------------------------------------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every copy; ``seed=s`` resets copy ``i`` with ``seed=s + i``."""
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise ValueError(f"seed must be an int or None, got {seed!r}")
        obs = self._zero_obs()
        env_infos = []
        for i, env in enumerate(self.envs):
            o, info = env.reset(seed=None if seed is None else int(seed) + i, options=options)
            self._after_reset(i, o, obs)
            env_infos.append(info)
        self._steps[:] = 0
        self._returns[:] = 0.0
        self._obs = obs
        self._needs_reset = False
        infos = self._reduce_infos(env_infos)
        infos["active"] = self._active()
        return {a: v.copy() for a, v in obs.items()}, infos

    def step(
        self, actions: Mapping[str, Any] | np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every copy; see the class docstring for the rules."""
        if self._needs_reset:
            raise ValueError("step() called before reset(); call reset() first")
        per_agent = self._actions(actions)
        n = self.num_envs
        obs = self._zero_obs()
        rewards = np.zeros(n)
        agent_rewards = {a: np.zeros(n) for a in self.possible_agents}
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        env_infos = []
        for i, env in enumerate(self.envs):
            live = self._live[i]
            o, r, term, trunc, info = env.step(
                {a: np.array(per_agent[a][i], dtype=self._act_dtypes[a]) for a in live}
            )
            for a in live:
                if a in o:
                    obs[a][i] = o[a]
            team = np.array([float(r.get(a, 0.0)) for a in live])
            for a, value in zip(live, team):
                agent_rewards[a][i] = value
            # the common value itself when all agree: a mean of equal floats may round
            rewards[i] = team[0] if (team == team[0]).all() else team.mean()
            still = set(env.agents)
            self._live[i] = [
                a
                for a in live
                if a in still and not (bool(term.get(a, False)) or bool(trunc.get(a, False)))
            ]
            if not self._live[i]:
                terminated[i] = any(bool(term.get(a, False)) for a in live)
                truncated[i] = any(bool(trunc.get(a, False)) for a in live) or not terminated[i]
            env_infos.append(info)
        self._steps += 1
        self._returns += rewards
        infos = self._reduce_infos(env_infos)
        infos["agent_rewards"] = agent_rewards
        done = terminated | truncated
        if done.any():
            self._obs = obs
            infos["_final_obs"] = done
            infos["final_obs"] = {a: v.copy() for a, v in obs.items()}
            infos["final_state"] = self.state()
            infos["episode_return"] = np.where(done, self._returns, 0.0)
            infos["episode_length"] = np.where(done, self._steps, 0)
            for i in np.flatnonzero(done):
                o, _ = self.envs[i].reset()
                self._after_reset(i, o, obs)
            self._steps[done] = 0
            self._returns[done] = 0.0
        self._obs = obs
        infos["active"] = self._active()
        return {a: v.copy() for a, v in obs.items()}, rewards, terminated, truncated, infos

    def state(self) -> np.ndarray:
        """``[num_envs, state_dim]``: ``env.state()`` of every copy, or the observations joined."""
        if self._env_state:
            states = np.stack([np.asarray(env.state()) for env in self.envs])
            if states.shape != (self.num_envs, *self.state_space.shape):
                raise ValueError(
                    f"env.state() must have the shape of state_space {self.state_space.shape}, "
                    f"got {states.shape[1:]}"
                )
            return states.astype(self.state_space.dtype, copy=False)
        return np.concatenate([self._obs[a] for a in self.possible_agents], axis=1).astype(
            self.state_space.dtype, copy=False
        )

    def pad_observations(self, observations: Mapping[str, np.ndarray]) -> np.ndarray:
        """Stack observations as ``[num_envs, n_agents, max_obs_dim]``, zero past ``obs_mask``."""
        out = np.zeros((self.num_envs, *self._obs_shape), dtype=self._obs_dtype)
        flat = np.concatenate([observations[a] for a in self.possible_agents], axis=1)
        out.reshape(self.num_envs, -1)[:, self._padded_obs_index] = flat
        return out

    def get_state(self) -> dict[str, Any]:
        """Everything needed to continue exactly from here (for checkpoints): the wrapped
        instances, pickled (their random streams included), and the adapter's own bookkeeping
        (live agents, last observations, step counters, returns). Picklable.

        Instances are pickled with their attributes as they are now: objects that pickle by
        constructor arguments (Gymnasium's and PettingZoo's ``EzPickle``, which would come back
        as new, un-reset envs) are saved attribute by attribute instead. Render-only objects
        (pygame's: MPE's screen and font) are left out and restored as None, so a restored
        instance steps exactly but does not render.

        Raises:
            TypeError: an instance does not pickle (the message names its type and the
                reason); such an env cannot be checkpointed mid-episode.
        """
        try:
            envs = _dump_instances(self.envs)
        except Exception as err:  # any pickling failure: the env holds something unpicklable
            raise TypeError(
                f"{type(self.envs[0]).__name__} cannot be checkpointed: its instances do not "
                f"pickle ({type(err).__name__}: {err})"
            ) from err
        return {
            "num_envs": self.num_envs,
            "envs": envs,
            "live": [list(live) for live in self._live],
            "obs": {a: v.copy() for a, v in self._obs.items()},
            "steps": self._steps.copy(),
            "returns": self._returns.copy(),
            "needs_reset": self._needs_reset,
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`get_state`'s result (same task and ``num_envs``): the wrapped
        instances are replaced by the saved ones."""
        if state["num_envs"] != self.num_envs:
            raise ValueError(
                f"state is of {state['num_envs']} copies, this env has {self.num_envs}"
            )
        envs = _load_instances(state["envs"])
        if [list(env.possible_agents) for env in envs] != [self.possible_agents] * self.num_envs:
            raise ValueError("state is of another task (its possible_agents differ)")
        self.close()
        self.envs = envs
        self._live = [list(live) for live in state["live"]]
        self._obs = {a: np.array(v, copy=True) for a, v in state["obs"].items()}
        self._steps = np.array(state["steps"], copy=True)
        self._returns = np.array(state["returns"], copy=True)
        self._needs_reset = bool(state["needs_reset"])

    def close(self) -> None:
        """Close every wrapped env."""
        for env in self.envs:
            env.close()

    # -- internals ------------------------------------------------------------------------------

    def _zero_obs(self) -> dict[str, np.ndarray]:
        return {
            a: np.zeros((self.num_envs, d), dtype=self.observation_spaces[a].dtype)
            for a, d in zip(self.possible_agents, self.obs_dims)
        }

    def _after_reset(self, i: int, o: Mapping[str, Any], obs: dict[str, np.ndarray]) -> None:
        """Record copy ``i``'s reset observations ``o`` in ``obs`` and its live agents."""
        live = set(self.envs[i].agents)
        self._live[i] = [a for a in self.possible_agents if a in live]
        if not self._live[i]:
            raise ValueError(f"copy {i} has no live agents after reset() (env.agents is empty)")
        for a in self._live[i]:
            if a in o:
                obs[a][i] = o[a]

    def _active(self) -> dict[str, np.ndarray]:
        return {
            a: np.array([a in live for live in self._live], dtype=bool)
            for a in self.possible_agents
        }

    def _reduce_infos(self, env_infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """Per-agent info dicts of every copy -> ``{key: [num_envs]}`` (see the class docs)."""
        rows: list[Mapping[str, Any]] = []
        for info in env_infos:
            ref = next((info[a] for a in self.possible_agents if a in info), None)
            rows.append(ref if isinstance(ref, Mapping) else {})
        keys: dict[str, None] = {}
        for row in rows:
            keys.update((k, None) for k, v in row.items() if _is_numeric_scalar(v))
        out: dict[str, Any] = {}
        for k in keys:
            present = [(i, row[k]) for i, row in enumerate(rows) if _is_numeric_scalar(row.get(k))]
            values = np.asarray([v for _, v in present])
            arr = np.zeros(self.num_envs, dtype=values.dtype)
            arr[[i for i, _ in present]] = values
            out[k] = arr
        return out

    def _actions(self, actions: Mapping[str, Any] | np.ndarray) -> dict[str, np.ndarray]:
        return split_actions(actions, self.possible_agents, self.act_dims, self.num_envs)

    def __repr__(self) -> str:
        return f"ParallelEnvVectorAdapter({self.envs[0]!r}, num_envs={self.num_envs})"


def padding_mask(dims: Sequence[int]) -> np.ndarray:
    """``[n_agents, max(dims)]`` bools: which entries of a padded per-agent vector are real."""
    return np.arange(max(dims))[None, :] < np.asarray(dims)[:, None]


def split_actions(
    actions: Mapping[str, Any] | np.ndarray,
    agents: Sequence[str],
    act_dims: Sequence[int],
    num_envs: int,
) -> dict[str, np.ndarray]:
    """Validate a batch of actions and return ``{agent: [num_envs, act_dim]}``.

    Accepts the two forms of the contract: a dict of ``[num_envs, act_dim]`` arrays, or one
    ``[num_envs, n_agents, max_act_dim]`` array (entries past an agent's ``act_dim`` ignored).

    Raises:
        ValueError: a missing or unknown agent, a wrong shape (naming the expected one), a
            non-numeric dtype, or NaN / inf (naming the copies).
    """
    n = num_envs
    if isinstance(actions, Mapping):
        missing = [a for a in agents if a not in actions]
        unknown = [a for a in actions if a not in agents]
        if missing or unknown:
            raise ValueError(
                f"actions must have one entry per agent {list(agents)}; "
                f"missing: {missing}, unknown: {unknown}"
            )
        out = {}
        for agent, dim in zip(agents, act_dims):
            a = np.asarray(actions[agent])
            if a.dtype.kind not in "fiu":
                raise ValueError(f"actions of {agent} must be real numbers, got dtype {a.dtype}")
            if a.shape != (n, dim):
                raise ValueError(
                    f"actions of {agent} must have shape (num_envs, act_dim) = ({n}, {dim}), "
                    f"got {a.shape}"
                )
            out[agent] = a
    else:
        a = np.asarray(actions)
        shape = (n, len(agents), max(act_dims))
        if a.dtype.kind not in "fiu" or a.shape != shape:
            raise ValueError(
                "actions must be a dict {agent: [num_envs, act_dim]} or an array of shape "
                f"(num_envs, n_agents, max_act_dim) = {shape}, got {a.dtype} {a.shape}"
            )
        out = {agent: a[:, j, :dim] for j, (agent, dim) in enumerate(zip(agents, act_dims))}
    finite = np.ones(n, dtype=bool)
    for a in out.values():
        if a.dtype.kind == "f":
            finite &= np.isfinite(a).all(axis=1)
    if not finite.all():
        rows = np.flatnonzero(~finite)
        raise ValueError(f"actions contain NaN or inf (copies {rows.tolist()[:10]})")
    return out


def vectorize(env_fn: Callable[[], ParallelEnv], num_envs: int) -> ParallelEnvVectorAdapter:
    """``num_envs`` instances of ``env_fn()`` as a :class:`ParallelEnvVectorAdapter`."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    return ParallelEnvVectorAdapter([env_fn] * num_envs)
