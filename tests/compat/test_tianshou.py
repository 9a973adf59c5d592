"""Tianshou: ``PettingZooEnv`` over ``parallel_to_aec`` of a homogeneous partition."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("tianshou")

from pettingzoo.utils.conversions import parallel_to_aec  # noqa: E402
from tianshou.algorithm.algorithm_base import RandomActionPolicy  # noqa: E402
from tianshou.algorithm.multiagent.marl import MultiAgentPolicy  # noqa: E402
from tianshou.data import Collector, VectorReplayBuffer  # noqa: E402
from tianshou.env import DummyVectorEnv, PettingZooEnv  # noqa: E402

from mamujoco_pz import parallel_env  # noqa: E402

MAX_CYCLES = 20
AGENTS = ["agent_0", "agent_1"]


def make_env() -> PettingZooEnv:
    # Tianshou needs identical spaces: HalfCheetah 2x3 gives both agents 12 observations, 3 actions.
    return PettingZooEnv(parallel_to_aec(parallel_env("HalfCheetah", "2x3", max_cycles=MAX_CYCLES)))


def test_reset_and_step_in_turns():
    """Agents act in turn; the parallel step (and the shared reward) comes after agent_1."""
    env = make_env()
    assert env.agents == AGENTS
    assert env.observation_space.shape == (12,) and env.action_space.shape == (3,)
    obs, info = env.reset(seed=0)
    ref_obs, _ = parallel_env("HalfCheetah", "2x3").reset(seed=0)
    assert obs["agent_id"] == "agent_0"
    np.testing.assert_array_equal(obs["obs"], ref_obs["agent_0"])
    assert "reward_forward" in info
    rng = np.random.default_rng(0)
    for t in range(2 * MAX_CYCLES):
        obs, rewards, term, trunc, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert obs["agent_id"] == AGENTS[(t + 1) % 2]
        assert obs["obs"].shape == (12,) and np.isfinite(obs["obs"]).all()
        if t % 2 == 0:  # agent_0 acted: nothing stepped yet
            assert rewards == [0, 0]
        else:
            assert rewards[0] == rewards[1] != 0
            assert rewards[0] == pytest.approx(info["reward_forward"] + info["reward_ctrl"])
        assert not term
        assert trunc is (t == 2 * MAX_CYCLES - 1)  # the time limit, at the last parallel step


def test_collector_with_a_shared_random_policy():
    """The documented ``DummyVectorEnv`` + ``Collector`` loop, one random policy for both agents."""
    venv = DummyVectorEnv([make_env, make_env])
    collector = Collector(
        RandomActionPolicy(make_env().action_space), venv, VectorReplayBuffer(400, 2)
    )
    collector.reset()
    stats = collector.collect(n_step=4 * MAX_CYCLES * 2)
    assert stats.n_collected_episodes == 4
    assert list(stats.lens) == [2 * MAX_CYCLES] * 4  # one AEC step per agent per cycle
    # returns are per agent: the team reward summed over the episode, equal for both
    np.testing.assert_allclose(stats.returns[:, 0], stats.returns[:, 1])
    batch, _ = collector.buffer.sample(0)  # everything collected
    assert len(batch) == 4 * 2 * MAX_CYCLES
    assert batch.obs.obs.shape == (len(batch), 12) and np.isfinite(batch.obs.obs).all()
    assert sorted(set(batch.obs.agent_id)) == AGENTS
    assert batch.act.shape == (len(batch), 3) and (np.abs(batch.act) <= 1).all()
    assert batch.truncated.sum() == 4 and not batch.terminated.any()


@pytest.mark.xfail(
    strict=True,
    raises=AttributeError,
    reason="Tianshou 2.0.1 MultiAgentPolicy.forward reads batch.obs_next, which the Collector "
    "does not pass, whenever observations carry no action mask (any Box-action env)",
)
def test_collector_with_multi_agent_policy():
    venv = DummyVectorEnv([make_env])
    env = make_env()
    policy = MultiAgentPolicy({a: RandomActionPolicy(env.action_space) for a in env.agents})
    collector = Collector(policy, venv, VectorReplayBuffer(100, 1))
    collector.reset()
    try:
        collector.collect(n_step=10)
    except AttributeError as err:
        assert "obs_next" in str(err), err  # this bug, not another
        raise
