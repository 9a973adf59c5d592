"""Bad input gets a ValueError naming what was wrong and what is allowed, before any simulation."""

from __future__ import annotations

import numpy as np
import pytest

from mamujoco_pz import parallel_env


@pytest.fixture
def env():
    e = parallel_env("HalfCheetah", "2x3")
    e.reset(seed=0)
    return e


def zeros(env):
    return {a: np.zeros(env.action_space(a).shape, np.float32) for a in env.agents}


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (("Cheetah", "2x3"), {}, r"unknown scenario 'Cheetah'; valid scenarios: Ant, HalfCheetah"),
        (("HalfCheetah", "7x1"), {}, r"unknown agent_conf '7x1' for HalfCheetah; valid: \['2x3'"),
        (("HalfCheetah", "2x3"), {"agent_obsk": -1}, r"agent_obsk must be None or an int >= 0"),
        (("HalfCheetah", "2x3"), {"agent_obsk": 1.5}, r"agent_obsk must be None or an int >= 0"),
        (("HalfCheetah", "2x3"), {"render_mode": "video"}, r"render_mode must be None or one of"),
        (("HalfCheetah", "2x3"), {"max_cycles": 0}, r"max_cycles must be an int >= 1"),
        (("HalfCheetah", "2x3"), {"ctrl_cost": 1.0}, r"unknown argument\(s\) \['ctrl_cost'\]"),
        (
            ("HalfCheetah", "2x3"),
            {"local_categories": ["qpos", "qvel"]},
            r"local_categories must be a list of lists",
        ),
        (
            ("HalfCheetah", "2x3"),
            {"local_categories": [["qpos", "velocity"]]},
            r"unknown observation category 'velocity'",
        ),
    ],
)
def test_constructor_errors(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        parallel_env(*args, **kwargs)


@pytest.mark.parametrize(
    ("partition", "match"),
    [
        ([["bthigh", "bshin", "bfoot"], ["fthigh", "fshin"]], r"missing: \['ffoot'\]"),
        (
            [["bthigh", "bshin", "bfoot"], ["fthigh", "fshin", "ffoot", "bfoot"]],
            r"repeated: \['bfoot'\]",
        ),
        (
            [["bthigh", "bshin", "bfoot"], ["fthigh", "fshin", "tail"]],
            r"unknown joint\(s\) \['tail'\]",
        ),
        ([["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"], []], r"no agent may be empty"),
    ],
)
def test_bad_factorization(partition, match):
    with pytest.raises(ValueError, match=match):
        parallel_env("HalfCheetah", None, agent_factorization={"partition": partition})


def test_factorization_without_partition_key():
    with pytest.raises(ValueError, match=r'must be a dict with a "partition" key'):
        parallel_env("HalfCheetah", None, agent_factorization={"parts": []})


def test_custom_factorization_matches_built_in():
    custom = parallel_env(
        "HalfCheetah",
        "mine",
        agent_factorization={
            "partition": [["bthigh", "bshin", "bfoot"], ["fthigh", "fshin", "ffoot"]]
        },
    )
    built_in = parallel_env("HalfCheetah", "2x3")
    a, _ = custom.reset(seed=1)
    b, _ = built_in.reset(seed=1)
    for agent in built_in.possible_agents:
        np.testing.assert_array_equal(a[agent], b[agent])


def test_missing_and_unknown_agent(env):
    actions = zeros(env)
    del actions["agent_1"]
    with pytest.raises(ValueError, match=r"missing: \['agent_1'\]"):
        env.step(actions)
    actions = zeros(env)
    actions["agent_9"] = np.zeros(3, np.float32)
    with pytest.raises(ValueError, match=r"unknown: \['agent_9'\]"):
        env.step(actions)


def test_wrong_shape(env):
    actions = zeros(env)
    actions["agent_0"] = np.zeros(2, np.float32)
    with pytest.raises(ValueError, match=r"action of agent_0 must have shape \(3,\), got \(2,\)"):
        env.step(actions)


def test_wrong_dtype(env):
    actions = zeros(env)
    actions["agent_1"] = np.array(["a", "b", "c"])
    with pytest.raises(ValueError, match=r"action of agent_1 must be a real-valued array"):
        env.step(actions)


def test_bool_actions_are_rejected(env):
    actions = zeros(env)
    actions["agent_0"] = np.array([True, False, True])
    with pytest.raises(
        ValueError, match=r"action of agent_0 must be a real-valued array, got dtype bool"
    ):
        env.step(actions)


def test_lists_are_accepted(env):
    actions = {a: [0.1, -0.2, 0.3] for a in env.agents}
    ref = parallel_env("HalfCheetah", "2x3")
    ref.reset(seed=0)
    obs, *_ = env.step(actions)
    ref_obs, *_ = ref.step({a: np.array(v) for a, v in actions.items()})
    np.testing.assert_array_equal(obs["agent_0"], ref_obs["agent_0"])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite(env, bad):
    actions = zeros(env)
    actions["agent_1"] = np.array([0.0, bad, 0.0], np.float32)
    with pytest.raises(ValueError, match=r"action of agent_1 contains NaN or inf"):
        env.step(actions)


def test_error_does_not_advance_the_simulation(env):
    before = env.state().copy()
    actions = zeros(env)
    actions["agent_0"] = np.array([np.nan, 0, 0])
    with pytest.raises(ValueError):
        env.step(actions)
    np.testing.assert_array_equal(env.state(), before)


def test_step_after_end_and_before_reset():
    e = parallel_env("HalfCheetah", "2x3", max_cycles=2)
    with pytest.raises(ValueError, match=r"before reset\(\) or after the episode ended"):
        e.step({})
    e.reset(seed=0)
    e.step(zeros(e))
    _, _, _, trunc, _ = e.step(zeros(e))
    assert all(trunc.values()) and e.agents == []
    with pytest.raises(ValueError, match=r"call reset\(\) first"):
        e.step(zeros(e))


def test_out_of_range_actions_are_clamped_by_mujoco_but_cost_as_given():
    big, clamped = parallel_env("HalfCheetah", "2x3"), parallel_env("HalfCheetah", "2x3")
    big.reset(seed=0)
    clamped.reset(seed=0)
    _, r_big, *_ = big.step({a: np.full(3, 5.0, np.float32) for a in big.agents})
    _, r_one, *_ = clamped.step({a: np.ones(3, np.float32) for a in clamped.agents})
    np.testing.assert_allclose(big.state(), clamped.state())
    # The control cost (0.1 * sum a^2) is taken on the action as given, as Gymnasium v5 does.
    assert r_big["agent_0"] == pytest.approx(r_one["agent_0"] - 0.1 * 6 * (25 - 1))


def test_unstable_simulation_truncates_with_flag():
    e = parallel_env("HalfCheetah", "2x3")
    e.reset(seed=0)
    # Corrupt the state the way a diverging simulation would.
    e._sim.datas[0].qvel[:] = 1e300
    obs, rewards, term, trunc, infos = e.step(zeros(e))
    assert all(trunc.values())
    assert infos["agent_0"]["unstable"] is True
    assert all(np.isfinite(o).all() for o in obs.values())
    assert np.isfinite(rewards["agent_0"])


# -- mamujoco_v1 names: max_episode_steps, gym_env, the state / observation mappings -----------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_episode_steps": 30, "max_cycles": 20}, r"max_cycles=20 and max_episode_steps=30"),
        ({"max_episode_steps": 0}, r"max_episode_steps must be an int >= 1"),
        ({"max_episode_steps": 10, "max_cycles": 0}, r"max_cycles must be an int >= 1"),
        ({"gym_env": object()}, r"gym_env is not supported"),
    ],
)
def test_mamujoco_v1_constructor_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        parallel_env("HalfCheetah", "2x3", **kwargs)


def test_max_episode_steps_alias_in_the_vector_env():
    from mamujoco_pz import vector_env

    assert vector_env("Hopper", "3x1", num_envs=1, max_episode_steps=7).max_cycles == 7
    with pytest.raises(ValueError, match=r"max_cycles=5 and max_episode_steps=7 differ"):
        vector_env("Hopper", "3x1", num_envs=1, max_cycles=5, max_episode_steps=7)


def test_state_mapping_errors(env):
    obs = env.map_global_state_to_local_observations(env.state())
    with pytest.raises(ValueError, match=r"state must have shape \(\.\.\., 17\)"):
        env.map_global_state_to_local_observations(np.zeros(16))
    with pytest.raises(ValueError, match=r"missing: \['agent_1'\], unknown: \[\]"):
        env.map_local_observations_to_global_state({"agent_0": obs["agent_0"]})
    with pytest.raises(ValueError, match=r"observation of agent_1 must have shape \(12,\)"):
        env.map_local_observations_to_global_state({**obs, "agent_1": obs["agent_1"][:5]})
    with pytest.raises(ValueError, match=r"must be a dict"):
        env.map_local_observations_to_global_state([obs["agent_0"], obs["agent_1"]])
    # Both agents observe the global coordinates: they must agree.
    bad = {**obs, "agent_1": obs["agent_1"].copy()}
    bad["agent_1"][-1] += 1.0
    with pytest.raises(ValueError, match=r"given different values by the observations of"):
        env.map_local_observations_to_global_state(bad)


def test_state_entries_no_agent_observes():
    env = parallel_env("ManyAgentSwimmer", "4x2")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"are in no agent's observation"):
        env.map_local_observations_to_global_state(obs)


def test_observation_entries_outside_the_state():
    env = parallel_env("Reacher", "2x1")  # agent_1 observes the fingertip's z distance
    obs, _ = env.reset(seed=0)
    match = r"agent_1 \(1: fingertip_dist\[2\]\) contain entries that are not part of the state"
    with pytest.raises(ValueError, match=match):
        env.map_global_state_to_local_observations(env.state())
    with pytest.raises(ValueError, match=match):
        env.map_local_observations_to_global_state(obs)


def test_vector_env_state_mapping():
    from mamujoco_pz import vector_env

    venv = vector_env("HalfCheetah", "2x3", num_envs=3)
    obs, _ = venv.reset(seed=0)
    np.testing.assert_array_equal(venv.map_local_observations_to_global_state(obs), venv.state())
    local = venv.map_global_state_to_local_observations(venv.state())
    for a in venv.possible_agents:
        np.testing.assert_array_equal(local[a], obs[a])
    with pytest.raises(ValueError, match=r"observation of agent_1 must have shape \(3, 12\)"):
        venv.map_local_observations_to_global_state({**obs, "agent_1": obs["agent_1"][:2]})
