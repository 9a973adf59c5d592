"""The whole PettingZoo test suite, and our own API checks, over every registered env."""

from __future__ import annotations

import pickle
import types
from functools import partial

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test

from mamujoco_pz import REGISTERED_IDS

IDS = REGISTERED_IDS


def make(task: str, **kwargs):
    return pettingzoo.make("parallel", task, **kwargs)


def random_actions(env, rng):
    return {
        a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
        for a in env.agents
    }


@pytest.mark.parametrize("task", IDS)
def test_parallel_api(task):
    parallel_api_test(make(task), num_cycles=50)


@pytest.mark.parametrize("task", IDS)
def test_parallel_seed(task):
    parallel_seed_test(partial(make, task), num_cycles=50)


@pytest.mark.parametrize("task", IDS)
def test_aec_api(task):
    api_test(pettingzoo.make("aec", task), num_cycles=20)


@pytest.mark.parametrize("task", [t for t in IDS if "matrix_game" not in t])
def test_max_cycles(task):
    mod = types.SimpleNamespace(
        parallel_env=partial(make, task), env=partial(pettingzoo.make, "aec", task)
    )
    max_cycles_test(mod)


@pytest.mark.parametrize("task", IDS)
def test_pickle_round_trip(task):
    env = make(task)
    env.reset(seed=3)
    clone = pickle.loads(pickle.dumps(env))
    obs_a, _ = env.reset(seed=7)
    obs_b, _ = clone.reset(seed=7)
    rng = np.random.default_rng(0)
    actions = random_actions(env, rng)
    step_a, step_b = env.step(actions), clone.step(actions)
    for a in env.possible_agents:
        np.testing.assert_array_equal(obs_a[a], obs_b[a])
        np.testing.assert_array_equal(step_a[0][a], step_b[0][a])
        assert step_a[1][a] == step_b[1][a]


@pytest.mark.parametrize("task", IDS)
def test_state_and_spaces(task):
    env = make(task)
    obs, infos = env.reset(seed=0)
    assert env.state().shape == env.state_space.shape
    assert env.state_space.contains(env.state().astype(env.state_space.dtype))
    for a in env.possible_agents:
        # The same space objects every call (SuperSuit and TorchRL cache them).
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
        assert obs[a].shape == env.observation_space(a).shape
        assert obs[a].dtype == env.observation_space(a).dtype
    assert {"name", "render_modes", "is_parallelizable", "render_fps"} <= set(env.metadata)
    assert hasattr(env, "render_mode")
    reset_keys = {a: set(infos[a]) for a in infos}
    _, _, _, _, step_infos = env.step(random_actions(env, np.random.default_rng(0)))
    assert {a: set(step_infos[a]) for a in step_infos} == reset_keys


@pytest.mark.parametrize("task", IDS)
def test_full_episode_determinism(task):
    """Two envs with one seed give identical episodes (parallel_seed_test checks one step)."""

    def episode(seed):
        env = make(task, max_cycles=150) if "matrix_game" not in task else make(task)
        rng = np.random.default_rng(seed)
        trace = []
        for s in (seed, None):  # a seeded episode, then one continuing the rng stream
            obs, _ = env.reset(seed=s)
            trace.append(np.concatenate([obs[a] for a in env.possible_agents]))
            while env.agents:
                obs, rew, term, trunc, _ = env.step(random_actions(env, rng))
                trace.append(np.concatenate([obs[a] for a in obs] + [[rew[a] for a in rew]]))
        return trace

    first, second = episode(11), episode(11)
    assert len(first) == len(second)
    for x, y in zip(first, second):
        np.testing.assert_array_equal(x, y)
    other = episode(12)
    assert any(x.shape != y.shape or not np.array_equal(x, y) for x, y in zip(first, other))


@pytest.mark.parametrize("task", IDS)
def test_supersuit_vec_env(task):
    ss = pytest.importorskip("supersuit")
    env = make(task)
    shapes = {env.observation_space(a).shape for a in env.possible_agents}
    acts = {env.action_space(a).shape for a in env.possible_agents}
    if len(shapes) > 1:
        env = ss.pad_observations_v0(env)
    if len(acts) > 1:
        env = ss.pad_action_space_v0(env)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="gymnasium")
    obs, _ = vec.reset(seed=0)
    assert obs.shape[0] == 2 * len(env.possible_agents)
    actions = np.stack([vec.action_space.sample() for _ in range(obs.shape[0])])
    obs, rew, term, trunc, _ = vec.step(actions)
    assert np.isfinite(obs).all() and rew.shape == (obs.shape[0],)
