"""The vector env against N independent ParallelEnvs, and its own contract.

- Copy ``i`` of ``MaMuJoCoVectorEnv(..., num_envs=N).reset(seed=s)`` follows exactly the
  ParallelEnv reset with ``seed=s + i`` and reset without a seed after each episode:
  observations, ``state()``, rewards, flags, infos and the final observations / state at
  auto-reset, over 2000 seeded random steps with many auto-resets, at 1 and 2 threads.
- The thread count does not change a single bit.
- SAME_STEP auto-reset: ``_final_obs``, ``final_obs``, ``final_state``, ``episode_return``,
  ``episode_length`` in the steps where a copy ended, and only there.
- Seeding, padded observations / actions, bad input, an unstable copy, every registered task.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import mamujoco_pz
from mamujoco_pz import MaMuJoCoVectorEnv, parallel_env

FINAL_KEYS = ("_final_obs", "final_obs", "final_state", "episode_return", "episode_length")

# Everything is compared exactly, rewards included: both views hand C-ordered rows to the same
# numpy reductions. (A column-major ctrl batch, as ``flat[:, ctrl_from_flat]`` makes, has
# ``np.vecdot`` sum each row with a strided loop instead of the contiguous one, and Ant 4x2's
# control cost then differed by 8.9e-16.)


def random_actions(env: MaMuJoCoVectorEnv, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """``{agent: [num_envs, act_dim]}`` uniform in the action spaces (one draw for all agents)."""
    spaces = [env.action_space(a) for a in env.possible_agents]
    low, high = (np.concatenate([getattr(s, b) for s in spaces]) for b in ("low", "high"))
    flat = rng.uniform(low, high, (env.num_envs, len(low)))
    return dict(zip(env.possible_agents, np.split(flat, np.cumsum(env.act_dims)[:-1], axis=1)))


def copy_obs(obs: dict[str, np.ndarray], i: int, agents: list[str]) -> np.ndarray:
    """Copy ``i``'s observations, concatenated in agent order."""
    return np.concatenate([obs[a][i] for a in agents])


def ref_obs(obs: dict[str, np.ndarray], agents: list[str]) -> np.ndarray:
    return np.concatenate([obs[a] for a in agents])


def assert_same(got: np.ndarray, want: np.ndarray, where: str) -> None:
    if not np.array_equal(got, want, equal_nan=True):
        diff = np.abs(np.asarray(got, float) - np.asarray(want, float))
        pytest.fail(f"{where}: differs (max abs diff {np.nanmax(diff):.3g})")


def assert_same_infos(infos: dict, want: list[dict], where: str) -> None:
    """The vector env's infos equal the ParallelEnvs' (``want[i]``: copy ``i``'s): same keys,
    same values (NaN where NaN)."""
    keys = set(infos) - set(FINAL_KEYS)
    for i, w in enumerate(want):
        assert keys == set(w), f"{where}, copy {i}: info keys {sorted(keys)} != {sorted(w)}"
    for k in keys:
        got, ref = infos[k], np.array([w[k] for w in want])
        assert got.shape == ref.shape, f"{where}: infos[{k!r}] shape"
        ok = got == ref
        if ref.dtype != bool:
            ok |= np.isnan(got) & np.isnan(ref)
        assert ok.all(), f"{where}, copies {np.flatnonzero(~ok)}: infos[{k!r}] {got} != {ref}"


def reset_and_compare(
    vec: MaMuJoCoVectorEnv, refs: list, seed: int
) -> tuple[dict[str, np.ndarray], dict]:
    """Reset the vector env with ``seed`` and copy ``i``'s ParallelEnv with ``seed + i``."""
    agents = vec.possible_agents
    obs, infos = vec.reset(seed=seed)
    state = vec.state()
    ref_infos = []
    for i, ref in enumerate(refs):
        r_obs, r_infos = ref.reset(seed=seed + i)
        assert_same(copy_obs(obs, i, agents), ref_obs(r_obs, agents), f"reset, copy {i}: obs")
        assert_same(state[i], ref.state(), f"reset, copy {i}: state")
        ref_infos.append(r_infos["agent_0"])
    assert_same_infos(infos, ref_infos, "reset")
    return obs, infos


def step_and_compare(
    vec: MaMuJoCoVectorEnv, refs: list, actions: dict[str, np.ndarray], where: str
) -> tuple:
    """Step the vector env and every copy's ParallelEnv (reset without a seed when its episode
    ends), asserting every output equal; returns the vector env's outputs."""
    agents = vec.possible_agents
    out = vec.step(actions)
    obs, rewards, terminated, truncated, infos = out
    state = vec.state()
    ref_infos = []
    for i, ref in enumerate(refs):
        at = f"{where}, copy {i}"
        r_obs, r_rew, r_term, r_trunc, r_infos = ref.step({a: actions[a][i] for a in agents})
        term, trunc = r_term["agent_0"], r_trunc["agent_0"]
        assert (terminated[i], truncated[i]) == (term, trunc), f"{at}: flags"
        assert rewards[i] == r_rew["agent_0"], f"{at}: reward {rewards[i]} != {r_rew['agent_0']}"
        ref_infos.append(r_infos["agent_0"])
        if term or trunc:
            final = copy_obs(infos["final_obs"], i, agents)
            assert_same(final, ref_obs(r_obs, agents), f"{at}: final_obs")
            assert_same(infos["final_state"][i], ref.state(), f"{at}: final_state")
            r_obs, _ = ref.reset()
        assert_same(copy_obs(obs, i, agents), ref_obs(r_obs, agents), f"{at}: obs")
        assert_same(state[i], ref.state(), f"{at}: state")
    assert_same_infos(infos, ref_infos, where)
    return out


def run_against_parallel(
    scenario: str,
    agent_conf: str,
    *,
    num_envs: int,
    num_threads: int,
    max_cycles: int,
    steps: int,
    seed: int = 0,
) -> tuple[np.ndarray, int, int]:
    """Step a vector env and ``num_envs`` ParallelEnvs with the same random actions, asserting
    every output equal.

    Returns:
        Episodes ended per copy, and the number of terminations and of truncations.
    """
    vec = MaMuJoCoVectorEnv(
        scenario, agent_conf, num_envs=num_envs, num_threads=num_threads, max_cycles=max_cycles
    )
    refs = [parallel_env(scenario, agent_conf, max_cycles=max_cycles) for _ in range(num_envs)]
    reset_and_compare(vec, refs, seed)
    rng = np.random.default_rng(seed + 12345)
    ends = np.zeros(num_envs, dtype=int)
    n_term = n_trunc = 0
    for t in range(steps):
        _, _, terminated, truncated, _ = step_and_compare(
            vec, refs, random_actions(vec, rng), f"step {t}"
        )
        ends += terminated | truncated
        n_term += terminated.sum()
        n_trunc += truncated.sum()
    return ends, n_term, n_trunc


# (scenario, agent_conf, max_cycles, terminates): Hopper and Humanoid fall within ~25 random
# steps, so their time limit is short enough for truncations too.
EQUIVALENCE_TASKS = [
    ("HalfCheetah", "6x1", 150, False),
    ("Ant", "4x2", 150, True),
    ("Humanoid", "17x1", 30, True),
    ("Hopper", "3x1", 30, True),
    ("ManyAgentSwimmer", "10x2", 150, False),
]


@pytest.mark.parametrize("num_threads", [1, 2])
@pytest.mark.parametrize(
    ("scenario", "agent_conf", "max_cycles", "terminates"),
    EQUIVALENCE_TASKS,
    ids=[f"{s}-{c}" for s, c, _, _ in EQUIVALENCE_TASKS],
)
def test_equals_independent_parallel_envs(
    scenario, agent_conf, max_cycles, terminates, num_threads
):
    ends, n_term, n_trunc = run_against_parallel(
        scenario,
        agent_conf,
        num_envs=3,
        num_threads=num_threads,
        max_cycles=max_cycles,
        steps=2000,
        seed=7,
    )
    assert ends.min() >= 5, ends  # several auto-resets in every copy
    assert n_trunc > 0
    assert (n_term > 0) == terminates


@pytest.mark.parametrize("num_threads", [1, 2])
@pytest.mark.parametrize(("scenario", "agent_conf"), [("Ant", "4x2"), ("HalfCheetah", "6x1")])
def test_one_copy_equals_a_parallel_env(scenario, agent_conf, num_threads):
    ends, _, _ = run_against_parallel(
        scenario, agent_conf, num_envs=1, num_threads=num_threads, max_cycles=40, steps=200
    )
    assert ends[0] >= 3


def trace(env: MaMuJoCoVectorEnv, steps: int, seed: int) -> list[np.ndarray]:
    """Every array the env returns over ``steps`` seeded random steps (auto-resets included)."""
    obs, infos = env.reset(seed=seed)
    out = [env.pad_observations(obs), env.state(), *infos.values()]
    rng = np.random.default_rng(seed + 1)
    for _ in range(steps):
        obs, rewards, terminated, truncated, infos = env.step(random_actions(env, rng))
        out += [env.pad_observations(obs), env.state(), rewards, terminated, truncated]
        for k, v in sorted(infos.items()):
            out += [env.pad_observations(v)] if k == "final_obs" else [v]
    return out


def assert_traces_equal(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b)):
        assert x.dtype == y.dtype and x.shape == y.shape, k
        assert np.array_equal(x, y), f"array {k} differs"


@pytest.mark.parametrize(
    ("scenario", "agent_conf"),
    [("HalfCheetah", "6x1"), ("Ant", "4x2"), ("Humanoid", "9|8")],  # Ant, Humanoid: cfrc_ext
)
def test_thread_count_does_not_change_results(scenario, agent_conf):
    def run(num_threads):
        env = MaMuJoCoVectorEnv(
            scenario, agent_conf, num_envs=5, num_threads=num_threads, max_cycles=40
        )
        return trace(env, 200, seed=3)

    one = run(1)
    assert any(a.dtype == bool and a.any() for a in one)  # episodes ended on the way
    for num_threads in (2, 3, 8):  # 3: the copies do not split evenly; 8: more than copies
        assert_traces_equal(run(num_threads), one)


@pytest.mark.parametrize(
    ("scenario", "agent_conf", "max_cycles"), [("Ant", "4x2", 50), ("HalfCheetah", "2x3", 20)]
)
def test_same_step_auto_reset(scenario, agent_conf, max_cycles):
    n = 4
    vec = MaMuJoCoVectorEnv(scenario, agent_conf, num_envs=n, max_cycles=max_cycles)
    refs = [parallel_env(scenario, agent_conf, max_cycles=max_cycles) for _ in range(n)]
    agents = vec.possible_agents
    _, infos = vec.reset(seed=11)
    assert not set(FINAL_KEYS) & set(infos)
    for i, ref in enumerate(refs):
        ref.reset(seed=11 + i)
    rng = np.random.default_rng(0)
    returns, lengths = np.zeros(n), np.zeros(n, dtype=int)
    ended_steps = partial_steps = 0
    for t in range(300):
        actions = random_actions(vec, rng)
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        returns += rewards
        lengths += 1
        done = terminated | truncated
        if not done.any():
            assert not set(FINAL_KEYS) & set(infos), f"step {t}: final keys without an end"
        else:
            ended_steps += 1
            partial_steps += not done.all()
            assert infos["_final_obs"].dtype == bool and infos["_final_obs"].shape == (n,)
            np.testing.assert_array_equal(infos["_final_obs"], done, err_msg=f"step {t}")
        for i, ref in enumerate(refs):
            r_obs, r_rew, r_term, r_trunc, _ = ref.step({a: actions[a][i] for a in agents})
            if not done[i]:
                assert_same(copy_obs(obs, i, agents), ref_obs(r_obs, agents), f"step {t}")
                continue
            where = f"step {t}, copy {i}"
            # The ended episode's last observation and state, its return and length ...
            final = copy_obs(infos["final_obs"], i, agents)
            assert_same(final, ref_obs(r_obs, agents), f"{where}: final_obs")
            assert_same(infos["final_state"][i], ref.state(), f"{where}: final_state")
            assert infos["episode_return"][i] == returns[i], where  # same sums, same order
            assert infos["episode_length"][i] == lengths[i], where
            # ... and, in the same step, the first observation of the next episode.
            r_obs, _ = ref.reset()
            assert_same(copy_obs(obs, i, agents), ref_obs(r_obs, agents), f"{where}: new obs")
            assert_same(vec.state()[i], ref.state(), f"{where}: new state")
            assert not np.array_equal(final, ref_obs(r_obs, agents))
            returns[i], lengths[i] = 0.0, 0
    assert ended_steps >= 5
    # Ant copies fall at different times and end alone; HalfCheetah's all truncate together.
    assert (partial_steps > 0) == (scenario == "Ant")


def reset_obs(env: MaMuJoCoVectorEnv, **kwargs) -> np.ndarray:
    return env.pad_observations(env.reset(**kwargs)[0])


def test_seeding():
    def make():
        return MaMuJoCoVectorEnv("Hopper", "3x1", num_envs=3, max_cycles=10)

    # Same seed, same run (auto-resets included); different seeds, different runs.
    assert_traces_equal(trace(make(), 40, seed=5), trace(make(), 40, seed=5))
    env = make()
    a, b = reset_obs(env, seed=5), reset_obs(env, seed=50)
    assert all(not np.array_equal(a[i], b[i]) for i in range(3))
    # Copy i is seeded with seed + i: copies differ, and copy 1 of seed 5 is copy 0 of seed 6.
    assert not np.array_equal(a[0], a[1]) and not np.array_equal(a[1], a[2])
    np.testing.assert_array_equal(reset_obs(env, seed=6)[0], a[1])
    # reset(seed=s) again restarts the streams; reset() continues them (each auto-reset drew
    # from them too), exactly as a ParallelEnv's reset() after reset(seed=s + i).
    np.testing.assert_array_equal(reset_obs(env, seed=5), a)
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(25):  # 10 steps per episode: 2 auto-resets per copy
        env.step(random_actions(env, rng))
    again = reset_obs(env)
    for i in range(3):
        ref = parallel_env("Hopper", "3x1")
        first, _ = ref.reset(seed=5 + i)
        for _ in range(2):
            ref.reset()
        want = ref_obs(ref.reset()[0], env.possible_agents)
        assert_same(again[i][env.obs_mask], want, f"copy {i}")
        assert not np.array_equal(want, ref_obs(first, env.possible_agents))
    # Without a seed, every copy gets its own stream.
    unseeded = reset_obs(make())
    assert len({row.tobytes() for row in unseeded}) == 3


def assert_outputs_equal(env: MaMuJoCoVectorEnv, got: tuple, want: tuple, where: str) -> None:
    """Two ``step`` results are identical (observation dicts compared padded)."""
    assert len(got) == len(want)
    for k, (x, y) in enumerate(zip(got, want)):
        if k == 0:
            assert_same(env.pad_observations(x), env.pad_observations(y), f"{where}: obs")
        elif isinstance(y, dict):
            assert x.keys() == y.keys(), where
            for key in y:
                pad = env.pad_observations if key == "final_obs" else np.asarray
                assert_same(pad(x[key]), pad(y[key]), f"{where}: infos[{key!r}]")
        else:
            assert_same(x, y, f"{where}: output {k}")


# Agents of different observation and action sizes (Humanoid's also reorder ctrl).
PADDED_TASKS = [("Humanoid", "9|8"), ("Pusher", "3p")]


@pytest.mark.parametrize(("scenario", "agent_conf"), PADDED_TASKS)
def test_padded_observations_and_actions(scenario, agent_conf):
    n = 3
    by_dict = MaMuJoCoVectorEnv(scenario, agent_conf, num_envs=n, max_cycles=4)
    by_array = MaMuJoCoVectorEnv(scenario, agent_conf, num_envs=n, max_cycles=4)
    agents = by_dict.possible_agents
    n_agents, max_obs, max_act = len(agents), max(by_dict.obs_dims), max(by_dict.act_dims)
    assert len(set(by_dict.obs_dims)) > 1 and len(set(by_dict.act_dims)) > 1
    assert by_dict.obs_mask.shape == (n_agents, max_obs)
    assert by_dict.act_mask.shape == (n_agents, max_act)
    for mask, dims in ((by_dict.obs_mask, by_dict.obs_dims), (by_dict.act_mask, by_dict.act_dims)):
        for j, d in enumerate(dims):  # row j: the first dims[j] entries
            assert mask[j, :d].all() and not mask[j, d:].any()

    obs, _ = by_dict.reset(seed=1)
    by_array.reset(seed=1)
    rng = np.random.default_rng(2)
    ended = False
    for t in range(6):  # an auto-reset on the way
        pad = by_dict.pad_observations(obs)
        assert pad.shape == (n, n_agents, max_obs)
        for j, (a, d) in enumerate(zip(agents, by_dict.obs_dims)):
            np.testing.assert_array_equal(pad[:, j, :d], obs[a])
            assert not pad[:, j, d:].any()
        dtype = np.float32 if t % 2 else np.float64
        actions = {a: v.astype(dtype) for a, v in random_actions(by_dict, rng).items()}
        # Garbage (NaN, huge values) past each agent's act_dim must be ignored.
        array = np.where(rng.random((n, n_agents, max_act)) < 0.5, np.nan, 1e30).astype(dtype)
        for j, a in enumerate(agents):
            array[:, j, : by_dict.act_dims[j]] = actions[a]
        want = by_dict.step(actions)
        assert_outputs_equal(by_dict, by_array.step(array), want, f"step {t}")
        assert_same(by_array.state(), by_dict.state(), f"step {t}: state")
        obs = want[0]
        ended |= "_final_obs" in want[4]
    assert ended


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, r"num_envs must be an int >= 1, got 0"),
        ({"num_envs": -1}, r"num_envs must be an int >= 1, got -1"),
        ({"num_envs": 1.5}, r"num_envs must be an int >= 1, got 1.5"),
        ({"num_envs": True}, r"num_envs must be an int >= 1, got True"),
        ({"num_threads": 0}, r"num_threads must be an int >= 1, got 0"),
        ({"num_threads": True}, r"num_threads must be an int >= 1, got True"),
        ({"max_cycles": 0}, r"max_cycles must be an int >= 1"),
        ({"agent_conf": "7x1"}, r"unknown agent_conf '7x1' for HalfCheetah"),
    ],
)
def test_constructor_errors(kwargs, match):
    kwargs = {"agent_conf": "2x3", **kwargs}
    with pytest.raises(ValueError, match=match):
        MaMuJoCoVectorEnv("HalfCheetah", **kwargs)


@pytest.mark.parametrize("seed", [True, 1.5, "1", -1])
def test_bad_seed(seed):
    env = MaMuJoCoVectorEnv("HalfCheetah", "2x3", num_envs=2)
    with pytest.raises(ValueError, match=r"seed must be an int >= 0 or None"):
        env.reset(seed=seed)


def test_numpy_integer_sizes_are_accepted():
    env = MaMuJoCoVectorEnv("HalfCheetah", "2x3", num_envs=np.int64(3), num_threads=np.int32(2))
    obs, _ = env.reset(seed=np.int64(4))
    assert env.num_envs == 3 and obs["agent_0"].shape[0] == 3


def test_step_before_reset():
    env = MaMuJoCoVectorEnv("HalfCheetah", "2x3", num_envs=2)
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        env.step({a: np.zeros((2, 3)) for a in env.possible_agents})


def _with(**changes) -> dict[str, np.ndarray]:
    """Zero actions for both agents, with ``changes`` (None: drop that agent)."""
    out = {"agent_0": np.zeros((3, 3)), "agent_1": np.zeros((3, 3)), **changes}
    return {k: v for k, v in out.items() if v is not None}


def _nan_at(row: int, value: float = np.nan) -> dict[str, np.ndarray]:
    a = np.zeros((3, 3))
    a[row, 1] = value
    return _with(agent_1=a)


def _padded(shape=(3, 2, 3), dtype=np.float64, bad: float | None = None) -> np.ndarray:
    a = np.zeros(shape, dtype)
    if bad is not None:
        a[0, 0, 0] = bad  # agent_0's first action in copy 0
    return a


SHAPE = r"must have shape \(num_envs, act_dim\) = \(3, 3\), got "
PADDED = r"array of shape \(num_envs, n_agents, max_act_dim\) = \(3, 2, 3\), got "

# HalfCheetah 2x3 with 3 copies: 2 agents of 3 actions.
BAD_ACTIONS = {
    "missing agent": (_with(agent_1=None), r"missing: \['agent_1'\], unknown: \[\]"),
    "unknown agent": (_with(agent_9=np.zeros((3, 3))), r"missing: \[\], unknown: \['agent_9'\]"),
    "too few rows": (_with(agent_1=np.zeros((2, 3))), rf"agent_1 {SHAPE}\(2, 3\)"),
    "too many rows": (_with(agent_0=np.zeros((4, 3))), rf"agent_0 {SHAPE}\(4, 3\)"),
    "wrong act_dim": (_with(agent_1=np.zeros((3, 2))), rf"agent_1 {SHAPE}\(3, 2\)"),
    "1-D": (_with(agent_0=np.zeros(3)), rf"agent_0 {SHAPE}\(3,\)"),
    "one action for all": (_with(agent_0=np.zeros((1, 3))), rf"agent_0 {SHAPE}\(1, 3\)"),
    "NaN": (_nan_at(1), r"actions contain NaN or inf \(copies \[1\]\)"),
    "inf": (_nan_at(2, np.inf), r"actions contain NaN or inf \(copies \[2\]\)"),
    "string dtype": (
        _with(agent_0=np.full((3, 3), "0.1")),
        r"actions of agent_0 must be real numbers, got dtype <U3",
    ),
    "bool dtype": (
        _with(agent_1=np.zeros((3, 3), bool)),
        r"actions of agent_1 must be real numbers, got dtype bool",
    ),
    "padded NaN": (_padded(bad=np.nan), r"actions contain NaN or inf \(copies \[0\]\)"),
    "padded -inf": (_padded(bad=-np.inf), r"actions contain NaN or inf \(copies \[0\]\)"),
    "padded too wide": (_padded((3, 2, 4)), rf"{PADDED}float64 \(3, 2, 4\)"),
    "padded too few agents": (_padded((3, 1, 3)), rf"{PADDED}float64 \(3, 1, 3\)"),
    "padded too few rows": (_padded((2, 2, 3)), rf"{PADDED}float64 \(2, 2, 3\)"),
    "padded 2-D": (_padded((3, 6)), rf"{PADDED}float64 \(3, 6\)"),
    "padded 1-D": (_padded((18,)), rf"{PADDED}float64 \(18,\)"),
    "padded string": (_padded(dtype="U3"), rf"{PADDED}<U3 \(3, 2, 3\)"),
}


@pytest.mark.parametrize(("actions", "match"), BAD_ACTIONS.values(), ids=BAD_ACTIONS.keys())
def test_bad_actions_raise_before_any_simulation(actions, match):
    def make():
        env = MaMuJoCoVectorEnv("HalfCheetah", "2x3", num_envs=3, max_cycles=2)
        env.reset(seed=0)
        return env

    env, twin = make(), make()
    qpos, qvel = env._sim._qpos.copy(), env._sim._qvel.copy()
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    # Nothing advanced: not the physics, not the step count (max_cycles=2 truncates both on
    # the second good step, not the first).
    np.testing.assert_array_equal(env._sim._qpos, qpos)
    np.testing.assert_array_equal(env._sim._qvel, qvel)
    good = {a: np.full((3, 3), 0.3) for a in env.possible_agents}
    for t in range(2):
        got = env.step(good)
        assert_outputs_equal(env, got, twin.step(good), f"good step {t}")
        assert got[3].all() == (t == 1)


# -- an unstable copy ----------------------------------------------------------------------------


@pytest.mark.parametrize(("field", "value"), [("qvel", 1e300), ("qpos", np.nan)])
@pytest.mark.parametrize(("scenario", "agent_conf"), [("Ant", "4x2"), ("HalfCheetah", "6x1")])
def test_unstable_copy_is_truncated_and_reset_alone(scenario, agent_conf, field, value):
    # HalfCheetah's forward reward reads qpos: NaN there makes the reward NaN, reported as 0.
    n = 3
    vec = MaMuJoCoVectorEnv(scenario, agent_conf, num_envs=n, max_cycles=100)
    refs = [parallel_env(scenario, agent_conf, max_cycles=100) for _ in range(n)]
    reset_and_compare(vec, refs, seed=2)
    rng = np.random.default_rng(3)
    for t in range(10):
        if t == 5:
            # Copy 1's state blows up: in the batch (the bound qpos / qvel views) and in copy
            # 1's ParallelEnv, so the ended step must match it; copies 0 and 2 stay untouched.
            getattr(vec._sim, f"_{field}")[1] = value
            getattr(refs[1]._sim.datas[0], field)[:] = value
        obs, rewards, terminated, truncated, infos = step_and_compare(
            vec, refs, random_actions(vec, rng), f"step {t}"
        )
        if t != 5:
            assert not infos["unstable"].any()
            continue
        np.testing.assert_array_equal(infos["unstable"], [False, True, False])
        np.testing.assert_array_equal(truncated, [False, True, False])
        np.testing.assert_array_equal(infos["_final_obs"], [False, True, False])
        assert not terminated[1]
        assert infos["episode_length"][1] == 6
        assert np.isfinite(rewards).all() and np.isfinite(infos["final_state"]).all()
        assert all(np.isfinite(v).all() for v in infos["final_obs"].values())
        # Auto-reset: copy 1 starts its next episode (from its own stream) with finite values.
        assert all(np.isfinite(v).all() for v in obs.values())
        assert np.isfinite(vec.state()).all()


# -- every task --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("scenario", "agent_conf"), mamujoco_pz.TASKS, ids=[f"{s}-{c}" for s, c in mamujoco_pz.TASKS]
)
def test_every_registered_task(scenario, agent_conf):
    n = 2
    vec = MaMuJoCoVectorEnv(scenario, agent_conf, num_envs=n, max_cycles=2)
    refs = [parallel_env(scenario, agent_conf, max_cycles=2) for _ in range(n)]
    assert vec.possible_agents == refs[0].possible_agents

    def check_shapes(obs, infos):
        assert list(obs) == vec.possible_agents
        for a in vec.possible_agents:
            space = vec.observation_space(a)
            assert obs[a].shape == (n, *space.shape) and obs[a].dtype == space.dtype
            assert all(space.contains(o) for o in obs[a])
        assert vec.state().shape == (n, *vec.state_space.shape)
        assert vec.state().dtype == vec.state_space.dtype
        for k, v in infos.items():
            if k != "final_obs":
                assert np.shape(v)[0] == n, k

    check_shapes(*reset_and_compare(vec, refs, seed=0))
    rng = np.random.default_rng(0)
    for t in range(3):  # max_cycles=2: an auto-reset on the way
        actions = {
            a: rng.uniform(space.low, space.high, (n, *space.shape)).astype(np.float32)
            for a, space in vec.action_spaces.items()
        }
        obs, rewards, terminated, truncated, infos = step_and_compare(
            vec, refs, actions, f"step {t}"
        )
        check_shapes(obs, infos)
        assert rewards.shape == (n,) and rewards.dtype == np.float64
        assert terminated.shape == truncated.shape == (n,)
        assert terminated.dtype == truncated.dtype == bool
        assert truncated.all() == (t == 1)


def test_returned_arrays_are_not_overwritten_by_later_steps():
    vec = MaMuJoCoVectorEnv("Ant", "4x2", num_envs=2, max_cycles=3)
    rng = np.random.default_rng(0)
    outputs = [(vec.reset(seed=0), vec.state())]
    snapshots = [copy.deepcopy(outputs[-1])]
    for _ in range(5):
        outputs.append((vec.step(random_actions(vec, rng)), vec.state()))
        snapshots.append(copy.deepcopy(outputs[-1]))
    for t, (got, want) in enumerate(zip(outputs, snapshots)):
        assert_nested_equal(got, want, f"output of call {t}")


def assert_nested_equal(got, want, where: str) -> None:
    if isinstance(want, dict):
        assert got.keys() == want.keys(), where
        for k in want:
            assert_nested_equal(got[k], want[k], f"{where}[{k!r}]")
    elif isinstance(want, tuple):
        for k, (x, y) in enumerate(zip(got, want)):
            assert_nested_equal(x, y, f"{where}[{k}]")
    else:
        assert_same(got, want, where)


def test_gymnasium_asset_notice_is_not_printed_or_logged(tmp_path, monkeypatch, capfd):
    """Gymnasium's half_cheetah.xml makes MuJoCo print a deprecation notice and append it to
    MUJOCO_LOG.TXT in the working directory on every load; our loader drops that notice only,
    turns other MuJoCo warnings into Python warnings and restores the previous handler."""
    import mujoco

    from mamujoco_pz.robots import base

    monkeypatch.chdir(tmp_path)
    path = base.gymnasium_asset("half_cheetah.xml")
    model = base.load_xml(path)
    assert model.nu == 6
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    captured = capfd.readouterr()
    assert "settotalmass" not in captured.out + captured.err
    assert mujoco.get_mju_user_warning() is None
    # The same load without the filter entry: the notice comes back as a Python warning.
    monkeypatch.setattr(base, "_ASSET_NOTICES", ("no such notice",))
    with pytest.warns(RuntimeWarning, match="MuJoCo: compiler attribute 'settotalmass'"):
        base.load_xml(path)
    # The bare MuJoCo load does print and log it (so this test can tell the difference).
    mujoco.MjModel.from_xml_path(path)
    assert (tmp_path / "MUJOCO_LOG.TXT").exists()
