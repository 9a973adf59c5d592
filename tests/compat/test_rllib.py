"""RLlib: ``ParallelPettingZooEnv`` + ``register_env``, one iteration of multi-agent PPO."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("ray.rllib")

import ray  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig  # noqa: E402
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv  # noqa: E402
from ray.tune.registry import register_env  # noqa: E402

from mamujoco_pz import parallel_env  # noqa: E402

AGENTS = [f"agent_{i}" for i in range(6)]
MAX_CYCLES = 50


def env_creator(config: dict) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(
        parallel_env("HalfCheetah", "6x1", max_cycles=config.get("max_cycles", 1000))
    )


@pytest.fixture(scope="module")
def ray_local():
    # a new local instance, never a cluster another process left running
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_wrapper_spaces_and_step():
    env = env_creator({"max_cycles": 3})
    assert sorted(env.possible_agents) == AGENTS
    assert [env.observation_space[a].shape[0] for a in AGENTS] == [9, 9, 8, 9, 9, 8]
    obs, infos = env.reset(seed=0)
    assert sorted(obs) == AGENTS and sorted(infos) == AGENTS
    for t in range(3):
        obs, rew, term, trunc, _ = env.step({a: env.action_space[a].sample() for a in AGENTS})
        assert len(set(rew.values())) == 1  # the team reward
        assert all(env.observation_space[a].contains(obs[a]) for a in AGENTS)
        assert term["__all__"] is False
        assert trunc["__all__"] is (t == 2)


def test_ppo_trains_one_iteration(ray_local):
    """One PPO iteration with a policy per agent (observation sizes differ: 9, 9, 8, ...)."""
    register_env("mamujoco_pz_half_cheetah_6x1", env_creator)
    config = (
        PPOConfig()
        .environment("mamujoco_pz_half_cheetah_6x1", env_config={"max_cycles": MAX_CYCLES})
        .multi_agent(policies=set(AGENTS), policy_mapping_fn=lambda agent_id, *_, **__: agent_id)
        .env_runners(num_env_runners=0, rollout_fragment_length=MAX_CYCLES)
        .training(train_batch_size_per_learner=4 * MAX_CYCLES, minibatch_size=100, num_epochs=1)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[16]))
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    runners = result["env_runners"]
    assert runners["num_env_steps_sampled"] == 4 * MAX_CYCLES
    assert runners["episode_len_mean"] == MAX_CYCLES  # episodes end at max_cycles
    returns = runners["agent_episode_returns_mean"]
    assert sorted(returns) == AGENTS
    # Every agent gets the team reward, so the episode return is six times an agent's.
    assert all(math.isclose(returns[a], returns["agent_0"], rel_tol=1e-9) for a in AGENTS)
    assert math.isclose(runners["episode_return_mean"], 6 * returns["agent_0"], rel_tol=1e-6)
    for agent in AGENTS:
        learner = result["learners"][agent]
        assert math.isfinite(learner["total_loss"]) and math.isfinite(learner["entropy"])
        assert learner["num_module_steps_trained"] > 0
