"""The array API: ParallelEnvVectorAdapter against hand-stepped ParallelEnvs, and the two
implementations of VectorMultiAgentEnv (adapter, MaMuJoCoVectorEnv) against each other."""

from __future__ import annotations

import importlib
import pickle
from functools import partial

import gymnasium
import numpy as np
import pytest
from equivalence import gymnasium_robotics_mamujoco
from pettingzoo import ParallelEnv

from mamujoco_pz import MaMuJoCoEnv, MaMuJoCoVectorEnv, matrix_game_v0
from mamujoco_pz.array_api import ParallelEnvVectorAdapter, VectorMultiAgentEnv, vectorize

FINAL_KEYS = {"_final_obs", "final_obs", "final_state", "episode_return", "episode_length"}


class Relay(ParallelEnv):
    """Three agents with observation sizes 1, 2, 3 who leave one after the other.

    Episode of ``length`` steps: ``leavers[0]`` terminates in step 2, ``leavers[1]`` is removed
    from ``agents`` without a flag in step 3, and in step ``length`` the remaining agents end as
    ``mode`` says: ``"terminate"``, ``"truncate"``, ``"both"`` (the first remaining agent
    truncated, the others terminated) or ``"empty"`` (``agents`` becomes ``[]``, no flags).
    ``length``, ``mode`` and ``leavers`` are drawn from the reset seed's stream unless given.
    With ``keep_done`` flagged agents stay in ``agents`` (as some envs do) but must not act.
    Agent ``k`` observes ``100 * episode + t + its summed actions`` and gets reward ``(k + 1) *
    action``; an action for an agent that is not live raises. No ``state_space``.
    """

    metadata = {"name": "relay_v0"}
    MODES = ("terminate", "truncate", "both", "empty")

    def __init__(
        self,
        length: int | None = None,
        mode: str | None = None,
        leavers: tuple[str, str] | None = None,
        keep_done: bool = False,
        discrete: bool = False,
    ):
        self.possible_agents = ["agent_0", "agent_1", "agent_2"]
        self.agents: list[str] = []
        self.observation_spaces = {
            a: gymnasium.spaces.Box(-np.inf, np.inf, (k + 1,))
            for k, a in enumerate(self.possible_agents)
        }
        self.action_spaces = {
            a: gymnasium.spaces.Box(-1.0, 1.0, (1,)) for a in self.possible_agents
        }
        if discrete:
            self.action_spaces["agent_1"] = gymnasium.spaces.Discrete(3)
        self._fixed = (length, mode, leavers)
        self._keep_done = keep_done
        self._rng = np.random.default_rng()
        self._episode = -1

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def _obs(self, agents):
        return {
            a: np.full(k + 1, 100.0 * self._episode + self._t + self._sums[a], np.float32)
            for k, a in enumerate(self.possible_agents)
            if a in agents
        }

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        length, mode, leavers = self._fixed
        self.length = int(self._rng.integers(1, 6)) if length is None else length
        self.mode = self.MODES[int(self._rng.integers(4))] if mode is None else mode
        order = self._rng.permutation(self.possible_agents)
        self.leavers = tuple(order[:2]) if leavers is None else leavers
        self._episode += 1
        self._t = 0
        self._sums = dict.fromkeys(self.possible_agents, 0.0)
        self._done: set[str] = set()
        self.agents = self.possible_agents[:]
        return self._obs(self.agents), {a: {"t": 0, "label": "start"} for a in self.agents}

    def step(self, actions):
        acting = [a for a in self.agents if a not in self._done]
        if set(actions) != set(acting):
            raise ValueError(f"actions for {sorted(actions)}, live agents {acting}")
        self._t += 1
        t = self._t
        rewards, term, trunc = {}, {}, {}
        for a in acting:
            self._sums[a] += float(actions[a][0])
            rewards[a] = (self.possible_agents.index(a) + 1) * float(actions[a][0])
            term[a] = trunc[a] = False
        obs = self._obs(acting)
        infos = {
            a: {"t": t, "who": self.possible_agents.index(a), "late": t > 2, "label": "x"}
            for a in acting
        }
        for a in acting:
            infos[a]["vec"] = np.ones(2)
        if t == self.length:
            if self.mode == "empty":
                self.agents = []
            for j, a in enumerate(a for a in acting if a in self.agents):
                term[a] = self.mode == "terminate" or (self.mode == "both" and j > 0)
                trunc[a] = self.mode == "truncate" or (self.mode == "both" and j == 0)
        elif t == 2 and self.leavers[0] in acting:
            term[self.leavers[0]] = True
        elif t == 3 and self.leavers[1] in acting:
            self.agents = [a for a in self.agents if a != self.leavers[1]]
        self._done |= {a for a in acting if term[a] or trunc[a]}
        if not self._keep_done:
            self.agents = [a for a in self.agents if a not in self._done]
        return obs, rewards, term, trunc, infos


def third_party(name):
    """A PettingZoo env from another package with Box spaces, or skip."""
    if name == "gymnasium_robotics.mamujoco_v1":
        m = gymnasium_robotics_mamujoco()
        if m is None:
            pytest.skip("gymnasium-robotics is not installed")
        return partial(m.parallel_env, "HalfCheetah", "2x3", max_episode_steps=40)
    if name == "mpe2.simple_spread_v4":
        m = pytest.importorskip("mpe2.simple_spread_v4")
        return partial(m.parallel_env, N=3, max_cycles=25, continuous_actions=True)
    try:  # multiwalker needs Box2D (pettingzoo[sisl]); PettingZoo 1.28 ships v10
        m = importlib.import_module("pettingzoo.sisl.multiwalker_v10")
    except ImportError as err:
        pytest.skip(f"pettingzoo.sisl.multiwalker_v10 is not importable: {err}")
    return partial(m.parallel_env, n_walkers=3, max_cycles=60)


def random_actions(spaces, agents, n, steps, seed):
    """``steps`` dicts ``{agent: [n, act_dim]}`` of float32 actions within the spaces."""
    rng = np.random.default_rng(seed)
    return [
        {
            a: rng.uniform(spaces[a].low, spaces[a].high, (n, spaces[a].shape[0])).astype(
                np.float32
            )
            for a in agents
        }
        for _ in range(steps)
    ]


def numeric_infos(infos, agents):
    """The first info dict among ``agents``, reduced to its numeric scalars."""
    info = next((infos[a] for a in agents if a in infos), {})
    return {
        k: v
        for k, v in info.items()
        if isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating))
    }


def by_hand(env_fn, n, seed, actions):
    """Step ``n`` instances one at a time, each on its own, following the adapter's documented
    rules; returns per copy its reset record and one record per step."""
    copies = []
    for i in range(n):
        env = env_fn()
        agents = env.possible_agents
        space = {a: env.observation_space(a) for a in agents}
        has_state = getattr(env, "state_space", None) is not None

        def observe(o, live, env=env, agents=agents, space=space, has_state=has_state):
            obs = {a: np.zeros(space[a].shape, space[a].dtype) for a in agents}
            for a in live:
                if a in o:
                    obs[a] = np.asarray(o[a])
            state = env.state() if has_state else np.concatenate([obs[a] for a in agents])
            return obs, state

        o, info = env.reset(seed=seed + i)
        live = [a for a in agents if a in env.agents]
        obs, state = observe(o, live)
        first = {"obs": obs, "state": state, "info": numeric_infos(info, agents), "live": live}
        steps, ret, length = [], 0.0, 0
        for act in actions:
            o, r, te, tr, info = env.step({a: act[a][i] for a in live})
            rs = [float(r.get(a, 0.0)) for a in live]
            team = rs[0] if all(x == rs[0] for x in rs) else float(np.mean(rs))
            ret, length = ret + team, length + 1
            rec = {
                "reward": team,
                "agent_rewards": {a: float(r[a]) if a in live else 0.0 for a in agents},
                "info": numeric_infos(info, agents),
            }
            obs, state = observe(o, live)
            left = [a for a in live if a not in env.agents or te.get(a) or tr.get(a)]
            ending = live
            live = [a for a in live if a not in left]
            rec["terminated"] = not live and any(bool(te.get(a)) for a in ending)
            rec["truncated"] = not live and (
                any(bool(tr.get(a)) for a in ending) or not rec["terminated"]
            )
            if not live:
                rec.update(final_obs=obs, final_state=state, ret=ret, length=length)
                ret, length = 0.0, 0
                o, _ = env.reset()
                live = [a for a in agents if a in env.agents]
                obs, state = observe(o, live)
            rec.update(obs=obs, state=state, live=live)
            steps.append(rec)
        copies.append((first, steps))
    return copies


def check_infos(infos, expected, i):
    for k, v in expected.items():
        assert infos[k][i] == v, (k, i, infos[k][i], v)


def assert_matches_by_hand(env_fns_or_fn, n, seed, steps, action_seed=0, actions=None):
    """The adapter's arrays over ``steps`` steps equal :func:`by_hand`'s, copy by copy."""
    venv = vectorize(env_fns_or_fn, n)
    if actions is None:
        actions = random_actions(venv.action_spaces, venv.possible_agents, n, steps, action_seed)
    ref = by_hand(env_fns_or_fn, n, seed, actions)
    agents = venv.possible_agents

    obs, infos = venv.reset(seed=seed)
    state = venv.state()
    for i, (first, _) in enumerate(ref):
        for a in agents:
            np.testing.assert_array_equal(obs[a][i], first["obs"][a])
            assert infos["active"][a][i] == (a in first["live"])
        np.testing.assert_array_equal(state[i], first["state"])
        check_infos(infos, first["info"], i)
    ends = 0
    for t, act in enumerate(actions):
        obs, rew, term, trunc, infos = venv.step(act)
        state = venv.state()
        assert rew.dtype == np.float64 and term.dtype == bool and trunc.dtype == bool
        for a in agents:
            assert obs[a].dtype == venv.observation_space(a).dtype
        recs = [steps[t] for _, steps in ref]
        done = np.array([r["terminated"] or r["truncated"] for r in recs])
        assert (infos.keys() >= FINAL_KEYS) == done.any(), t
        for i, r in enumerate(recs):
            assert rew[i] == r["reward"], (t, i)
            assert (term[i], trunc[i]) == (r["terminated"], r["truncated"]), (t, i)
            np.testing.assert_array_equal(state[i], r["state"])
            check_infos(infos, r["info"], i)
            for a in agents:
                np.testing.assert_array_equal(obs[a][i], r["obs"][a], err_msg=f"{t} {i} {a}")
                assert infos["active"][a][i] == (a in r["live"])
                assert infos["agent_rewards"][a][i] == r["agent_rewards"][a]
            if done.any():
                assert infos["_final_obs"][i] == done[i]
            if done[i]:
                ends += 1
                for a in agents:
                    np.testing.assert_array_equal(infos["final_obs"][a][i], r["final_obs"][a])
                np.testing.assert_array_equal(infos["final_state"][i], r["final_state"])
                assert infos["episode_return"][i] == r["ret"]
                assert infos["episode_length"][i] == r["length"]
    venv.close()
    return ends


MATRIX_ACTIONS = [
    # copy 0 on the strip (x == y > 0), copy 1 just off it, copy 2 random
    {
        "agent_0": np.array([[0.1 * (t % 10)], [0.5], [np.sin(t)]], np.float32),
        "agent_1": np.array([[0.1 * (t % 10)], [0.52], [np.cos(t)]], np.float32),
    }
    for t in range(12)
]


@pytest.mark.parametrize(
    ("case", "env_fn", "n", "steps", "min_ends"),
    [
        ("matrix game", matrix_game_v0.parallel_env, 3, 12, 36),
        ("HalfCheetah 6x1", partial(MaMuJoCoEnv, "HalfCheetah", "6x1", max_cycles=50), 3, 120, 6),
        ("Relay", Relay, 4, 60, 40),
        ("Relay keeping done agents", partial(Relay, keep_done=True), 4, 60, 40),
    ],
)
def test_matches_hand_stepping(case, env_fn, n, steps, min_ends):
    actions = MATRIX_ACTIONS if case == "matrix game" else None
    assert assert_matches_by_hand(env_fn, n, 7, steps, actions=actions) >= min_ends


@pytest.mark.parametrize(
    "name",
    ["gymnasium_robotics.mamujoco_v1", "mpe2.simple_spread_v4", "pettingzoo.sisl.multiwalker_v10"],
)
def test_third_party_env_matches_hand_stepping(name):
    env_fn = third_party(name)
    assert assert_matches_by_hand(env_fn, 2, 3, 90) >= 2


def test_relay_rules_by_value():
    """The documented drop-out, flag, reward and state rules, on known numbers."""
    leavers = ("agent_2", "agent_1")
    venv = ParallelEnvVectorAdapter(
        [partial(Relay, 4, "terminate", leavers), partial(Relay, 5, "empty", leavers)]
    )
    assert venv.state_space.shape == (6,)  # no state_space: the observations joined
    obs, infos = venv.reset(seed=0)
    assert all(infos["active"][a].all() for a in venv.possible_agents)
    ones = {a: np.ones((2, 1)) for a in venv.possible_agents}
    seen = []
    for _ in range(5):
        seen.append((*venv.step(ones), venv.state()))
    # step 2: agent_2 terminates: its last observation is reported, then zeros
    obs, rew, term, trunc, infos, _ = seen[1]
    np.testing.assert_array_equal(obs["agent_2"], [[4.0] * 3, [4.0] * 3])  # t 2 + 2 actions
    assert not infos["active"]["agent_2"].any() and infos["active"]["agent_1"].all()
    assert not term.any() and not trunc.any()
    np.testing.assert_array_equal(rew, [2.0, 2.0])  # mean of 1, 2, 3
    # step 3: agent_1 removed without a flag; agent_2's action is ignored, observation zeros
    obs, rew, term, trunc, infos, state = seen[2]
    np.testing.assert_array_equal(obs["agent_2"], np.zeros((2, 3)))
    np.testing.assert_array_equal(obs["agent_1"], [[6.0] * 2, [6.0] * 2])
    np.testing.assert_array_equal(rew, [1.5, 1.5])
    np.testing.assert_array_equal(infos["agent_rewards"]["agent_2"], [0.0, 0.0])
    np.testing.assert_array_equal(state[:, 3:], np.zeros((2, 3)))
    assert not infos["active"]["agent_1"].any()
    # step 4: copy 0 ends by termination of its last agent and is reset
    obs, rew, term, trunc, infos, _ = seen[3]
    np.testing.assert_array_equal(term, [True, False])
    np.testing.assert_array_equal(trunc, [False, False])
    np.testing.assert_array_equal(infos["_final_obs"], [True, False])
    np.testing.assert_array_equal(infos["final_obs"]["agent_0"][0], [8.0])
    np.testing.assert_array_equal(infos["final_obs"]["agent_2"][0], np.zeros(3))
    np.testing.assert_array_equal(infos["final_state"][0], [8.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(obs["agent_2"][0], [100.0] * 3)  # episode 1, t 0
    assert infos["episode_return"][0] == 2.0 + 2.0 + 1.5 + 1.0
    assert infos["episode_length"][0] == 4
    assert [infos["active"][a][0] for a in venv.possible_agents] == [True] * 3
    np.testing.assert_array_equal(infos["t"], [4, 4])
    np.testing.assert_array_equal(infos["who"], [0, 0])
    np.testing.assert_array_equal(infos["late"], [True, True])
    assert infos["t"].dtype.kind == "i" and infos["late"].dtype == bool
    assert "label" not in infos and "vec" not in infos  # not numeric scalars: dropped
    # step 5: copy 1 ends with env.agents == [] and no flag: truncated
    obs, rew, term, trunc, infos, _ = seen[4]
    np.testing.assert_array_equal(term, [False, False])
    np.testing.assert_array_equal(trunc, [False, True])
    assert infos["episode_length"][1] == 5


def test_relay_other_endings():
    zeros = {a: np.zeros((2, 1)) for a in ("agent_0", "agent_1", "agent_2")}
    # the last agents end with both flags: both are reported
    venv = vectorize(partial(Relay, 1, "both"), 2)
    venv.reset(seed=0)
    _, _, term, trunc, infos = venv.step(zeros)
    assert term.all() and trunc.all() and infos["_final_obs"].all()
    # flagged agents that stay in env.agents: they leave, and the episode ends on the flags
    venv = vectorize(partial(Relay, 4, "terminate", ("agent_2", "agent_1"), keep_done=True), 2)
    venv.reset(seed=0)
    steps = [venv.step(zeros), venv.step(zeros)]
    assert "agent_2" in venv.envs[0].agents  # flagged, kept by the env ...
    assert not steps[1][4]["active"]["agent_2"].any()  # ... but no longer live
    steps += [venv.step(zeros), venv.step(zeros)]
    assert [s[2].all() for s in steps] == [False, False, False, True]
    np.testing.assert_array_equal(steps[3][4]["episode_length"], [4, 4])
    # agent_0 leaves first: the infos come from the first agent still live
    venv = vectorize(partial(Relay, 5, "truncate", ("agent_0", "agent_1")), 2)
    venv.reset(seed=0)
    who = [venv.step(zeros)[4]["who"].tolist() for _ in range(5)]
    assert who == [[0, 0], [0, 0], [1, 1], [2, 2], [2, 2]]


def test_seeds_are_seed_plus_index():
    venv = vectorize(Relay, 5)
    venv.reset(seed=10)
    draws = [(e.length, e.mode) for e in venv.envs]
    for i, draw in enumerate(draws):
        e = Relay()
        e.reset(seed=10 + i)
        assert (e.length, e.mode) == draw
    assert len(set(draws)) > 1


def test_state_is_env_state_when_it_has_a_state_space():
    venv = vectorize(matrix_game_v0.parallel_env, 2)
    assert venv.state_space == matrix_game_v0.parallel_env().state_space
    venv.reset(seed=0)
    np.testing.assert_array_equal(venv.state(), np.ones((2, 2), np.float32))
    assert venv.state().dtype == np.float32


# -- the two implementations of one contract ---------------------------------------------------


def vector_pair(scenario, conf, n, max_cycles):
    vec = MaMuJoCoVectorEnv(scenario, conf, max_cycles=max_cycles, num_envs=n, num_threads=2)
    ada = vectorize(partial(MaMuJoCoEnv, scenario, conf, max_cycles=max_cycles), n)
    return vec, ada


def assert_same(x, y, what):
    if isinstance(x, dict):
        assert x.keys() == y.keys(), what
        for k in x:
            assert_same(x[k], y[k], f"{what}[{k}]")
    else:
        assert x.dtype == y.dtype and x.shape == y.shape, (what, x.dtype, y.dtype)
        np.testing.assert_array_equal(x, y, err_msg=what)


@pytest.mark.parametrize(
    ("scenario", "conf", "max_cycles", "padded"),
    [
        ("HalfCheetah", "6x1", 50, False),
        ("Hopper", "3x1", 60, False),
        # Padded actions, and a robot whose actuator order is not the agents' (a permutation
        # into ctrl): both once gave an F-ordered ctrl whose cost rounded 1 ulp differently.
        ("HalfCheetah", "6x1", 50, True),
        ("Ant", "4x2", 40, False),
    ],
)
def test_vector_env_and_adapter_agree(scenario, conf, max_cycles, padded):
    vec, ada = vector_pair(scenario, conf, 3, max_cycles)
    for env in (vec, ada):
        assert isinstance(env, VectorMultiAgentEnv)
    for attr in ("num_envs", "possible_agents", "obs_dims", "act_dims"):
        assert getattr(vec, attr) == getattr(ada, attr), attr
    assert vec.observation_spaces == ada.observation_spaces
    assert vec.action_spaces == ada.action_spaces and vec.state_space == ada.state_space
    assert_same(vec.obs_mask, ada.obs_mask, "obs_mask")
    assert_same(vec.act_mask, ada.act_mask, "act_mask")

    o1, i1 = vec.reset(seed=5)
    o2, i2 = ada.reset(seed=5)
    assert_same(o1, o2, "reset obs")
    assert_same(i1, {k: i2[k] for k in i1}, "reset infos")
    assert i2.keys() - i1.keys() == {"active"}
    assert_same(vec.state(), ada.state(), "reset state")
    rng = np.random.default_rng(1)
    ends = terminations = 0
    for t in range(130):
        act = rng.uniform(-1, 1, (3, len(vec.possible_agents), max(vec.act_dims)))
        act = act.astype(np.float32)
        if not padded:
            act = {
                a: act[:, j, :d] for j, (a, d) in enumerate(zip(vec.possible_agents, vec.act_dims))
            }
        r1, r2 = vec.step(act), ada.step(act)
        for k, what in enumerate(("obs", "rewards", "terminated", "truncated")):
            assert_same(r1[k], r2[k], f"step {t} {what}")
        inf1, inf2 = r1[4], r2[4]
        assert inf2.keys() - inf1.keys() == {"active", "agent_rewards"}, t
        assert_same(inf1, {k: inf2[k] for k in inf1}, f"step {t} infos")
        assert_same(vec.state(), ada.state(), f"step {t} state")
        assert_same(vec.pad_observations(r1[0]), ada.pad_observations(r2[0]), "padded")
        ends += int(r1[2].sum() + r1[3].sum())
        terminations += int(r1[2].sum())
    assert ends >= 6
    if scenario == "Hopper":
        assert terminations >= 3  # the terminated flag is exercised, not just time limits


# -- protocol and bad input ---------------------------------------------------------------------


def test_protocol_is_checked_structurally():
    assert isinstance(vectorize(matrix_game_v0.parallel_env, 1), VectorMultiAgentEnv)
    assert isinstance(MaMuJoCoVectorEnv("Hopper", "3x1", num_envs=2), VectorMultiAgentEnv)
    assert not isinstance(matrix_game_v0.parallel_env(), VectorMultiAgentEnv)  # no num_envs ...


def test_pad_observations():
    venv = vectorize(Relay, 2)
    obs, _ = venv.reset(seed=0)
    padded = venv.pad_observations(obs)
    assert padded.shape == (2, 3, 3)
    np.testing.assert_array_equal(venv.obs_mask, [[1, 0, 0], [1, 1, 0], [1, 1, 1]])
    for j, a in enumerate(venv.possible_agents):
        np.testing.assert_array_equal(padded[:, j, : j + 1], obs[a])
        np.testing.assert_array_equal(padded[:, j, j + 1 :], 0.0)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: vectorize(Relay, 0), r"num_envs must be an int >= 1, got 0"),
        (lambda: vectorize(Relay, True), r"num_envs must be an int >= 1, got True"),
        (lambda: ParallelEnvVectorAdapter([]), r"num_envs must be an int >= 1"),
        (lambda: ParallelEnvVectorAdapter([Relay()]), r"env_fns\[0\] must be a callable"),
        (
            lambda: vectorize(partial(Relay, discrete=True), 2),
            r"action space of agent 'agent_1' must be a 1-D gymnasium.spaces.Box, "
            r"got Discrete\(3\)",
        ),
        (
            lambda: ParallelEnvVectorAdapter([Relay, partial(Relay, discrete=True)]),
            r"copy 1 has other spaces for agent 'agent_1'",
        ),
        (
            lambda: ParallelEnvVectorAdapter([Relay, matrix_game_v0.parallel_env]),
            r"copy 1 has possible_agents \['agent_0', 'agent_1'\]",
        ),
    ],
)
def test_construction_errors(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_step_before_reset_and_bad_seed():
    venv = vectorize(Relay, 2)
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        venv.step({a: np.zeros((2, 1)) for a in venv.possible_agents})
    with pytest.raises(ValueError, match=r"seed must be an int or None, got 1.5"):
        venv.reset(seed=1.5)


def good(venv):
    return {a: np.zeros((2, d)) for a, d in zip(venv.possible_agents, venv.act_dims)}


BAD_ACTIONS = [
    (lambda v: {k: x for k, x in good(v).items() if k != "agent_1"}, r"missing: \['agent_1'\]"),
    (lambda v: {**good(v), "agent_9": np.zeros((2, 1))}, r"unknown: \['agent_9'\]"),
    (
        lambda v: {**good(v), "agent_1": np.zeros((3, 1))},
        r"actions of agent_1 must have shape \(num_envs, act_dim\) = \(2, 1\), got \(3, 1\)",
    ),
    (
        lambda v: {**good(v), "agent_0": np.zeros(2)},
        r"= \(2, 1\), got \(2,\)",
    ),
    (
        lambda v: {**good(v), "agent_0": np.array([["a"], ["b"]])},
        r"actions of agent_0 must be real numbers",
    ),
    (
        lambda v: {**good(v), "agent_1": np.array([[0.0], [np.nan]])},
        r"actions contain NaN or inf \(copies \[1\]\)",
    ),
    (
        lambda v: np.zeros((2, len(v.possible_agents), 2)),
        r"array of shape \(num_envs, n_agents, max_act_dim\) = \(2, \d, 1\), got float64 "
        r"\(2, \d, 2\)",
    ),
    (
        lambda v: np.full((2, len(v.possible_agents), 1), np.inf),
        r"actions contain NaN or inf \(copies \[0, 1\]\)",
    ),
]


@pytest.mark.parametrize("impl", ["adapter", "vector"])
@pytest.mark.parametrize(("make", "match"), BAD_ACTIONS)
def test_bad_actions_raise_like_the_vector_env(impl, make, match):
    """Both implementations reject the same bad actions with the same message."""
    if impl == "adapter":
        venv = vectorize(partial(Relay, 50), 2)
    else:
        venv = MaMuJoCoVectorEnv("Hopper", "3x1", num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        venv.step(make(venv))
    venv.step(good(venv))  # nothing was stepped: the env still works


def _run(venv, actions):
    """Outputs of ``venv.step`` for each of ``actions`` (a list of padded action arrays)."""
    out = []
    for a in actions:
        obs, rew, term, trunc, infos = venv.step(a)
        out.append((obs, rew, term, trunc, infos, venv.state()))
    return out


def _assert_same_outputs(a, b):
    for step_a, step_b in zip(a, b, strict=True):
        for x, y in zip(step_a, step_b, strict=True):
            if isinstance(x, dict):
                assert x.keys() == y.keys()
                for k in x:
                    _assert_same_outputs([(x[k],)], [(y[k],)])
            else:
                np.testing.assert_array_equal(x, y)


class EzRelay(Relay, gymnasium.utils.EzPickle):
    """Relay that pickles by constructor arguments, as most PettingZoo envs do."""

    def __init__(self):
        Relay.__init__(self)
        gymnasium.utils.EzPickle.__init__(self)


class Unpicklable(Relay):
    def __init__(self):
        super().__init__()
        self.hook = lambda: None  # lambdas do not pickle


@pytest.mark.parametrize("env_fn", [Relay, EzRelay])
def test_adapter_state_round_trip_continues_exactly(env_fn):
    """get_state mid-episode (agents have left, episodes of random lengths auto-reset) and
    set_state on a fresh adapter: the next steps are identical, also where an episode ends,
    and also for an env whose pickling would otherwise rebuild it from its arguments."""
    rng = np.random.default_rng(0)
    venv = vectorize(env_fn, 3)
    venv.reset(seed=5)
    shape = (3, 3, 1)
    for _ in range(4):
        venv.step(rng.uniform(-1, 1, shape))
    state = venv.get_state()
    pickle.loads(pickle.dumps(state))  # checkpoints pickle it
    actions = [rng.uniform(-1, 1, shape) for _ in range(12)]
    expected = _run(venv, actions)
    assert any("_final_obs" in step[4] for step in expected)  # the test crosses episode ends

    fresh = vectorize(env_fn, 3)
    fresh.set_state(state)
    _assert_same_outputs(_run(fresh, actions), expected)
    # The state is a copy: stepping the source afterwards does not change it.
    again = vectorize(env_fn, 3)
    again.set_state(state)
    _assert_same_outputs(_run(again, actions), expected)
    # Sanity: without the state, the same actions give other outputs.
    other = vectorize(env_fn, 3)
    other.reset(seed=6)
    with pytest.raises(AssertionError):
        _assert_same_outputs(_run(other, actions), expected)

    with pytest.raises(ValueError, match="of 3 copies, this env has 2"):
        vectorize(Relay, 2).set_state(state)


def test_adapter_state_of_unpicklable_instances_is_refused_by_name():
    venv = vectorize(Unpicklable, 2)
    venv.reset(seed=0)
    with pytest.raises(TypeError, match="Unpicklable cannot be checkpointed"):
        venv.get_state()


def test_mpe2_state_round_trip_leaves_render_objects_out():
    """MPE2 instances hold pygame objects (screen, font) that do not pickle: the state leaves
    them out, and a restored adapter continues exactly (here across episode ends)."""
    env_fn = third_party("mpe2.simple_spread_v4")
    rng = np.random.default_rng(1)
    venv = ParallelEnvVectorAdapter([env_fn] * 2)
    venv.reset(seed=4)
    shape = (2, len(venv.possible_agents), max(venv.act_dims))
    for _ in range(10):
        venv.step(rng.uniform(0, 1, shape))
    state = pickle.loads(pickle.dumps(venv.get_state()))
    actions = [rng.uniform(0, 1, shape) for _ in range(40)]
    expected = _run(venv, actions)
    assert any("_final_obs" in step[4] for step in expected)  # episodes of 25 steps end
    fresh = ParallelEnvVectorAdapter([env_fn] * 2)
    fresh.set_state(state)
    _assert_same_outputs(_run(fresh, actions), expected)


def test_actions_are_cast_to_the_space_dtype():
    """float64 actions reach the env in the float32 of its Box: no out-of-space warning from
    PettingZoo's clipping wrapper (once one per agent per step)."""
    from pettingzoo.utils.env_logger import EnvLogger

    venv = ParallelEnvVectorAdapter([third_party("mpe2.simple_spread_v4")] * 2)
    venv.reset(seed=0)
    seen = []
    inner = venv.envs[0].step
    venv.envs[0].step = lambda actions: seen.append(actions) or inner(actions)
    EnvLogger.flush()
    for _ in range(3):
        venv.step({a: np.full((2, 5), 0.5) for a in venv.possible_agents})
    assert EnvLogger.mqueue == []
    assert all(a.dtype == np.float32 for step in seen for a in step.values())
