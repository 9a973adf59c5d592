"""TorchRL's ``PettingZooWrapper`` and multi-process collectors over our envs, unpatched."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from torchrl.collectors import Collector, MultiSyncCollector  # noqa: E402
from torchrl.envs import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import MarlGroupMapType, check_env_specs  # noqa: E402

from mamujoco_pz import parallel_env  # noqa: E402

MAX_CYCLES = 40


def wrapped(scenario: str = "HalfCheetah", conf: str = "2x3", **kwargs) -> PettingZooWrapper:
    return PettingZooWrapper(
        parallel_env(scenario, conf, max_cycles=MAX_CYCLES), return_state=True, **kwargs
    )


def make_half_cheetah() -> PettingZooWrapper:  # module level: collectors pickle it
    return wrapped()


def test_homogeneous_partition():
    """HalfCheetah 2x3 (12 observations, 3 actions each): one group ``agent`` of two."""
    env = wrapped()
    assert env.group_map == {"agent": ["agent_0", "agent_1"]}
    check_env_specs(env, seed=0)
    td = env.rollout(100, break_when_any_done=False)
    assert td.batch_size == (100,)
    nxt = td["next"]
    assert nxt["agent", "observation"].shape == (100, 2, 12)
    assert td["agent", "action"].shape == (100, 2, 3)
    assert nxt["state"].shape == (100, 17)
    assert torch.isfinite(nxt["agent", "observation"]).all()
    assert torch.isfinite(nxt["state"]).all()
    reward = nxt["agent", "reward"]
    assert reward.shape == (100, 2, 1)
    torch.testing.assert_close(reward[:, 0], reward[:, 1])  # the team reward
    # The reward is the sum of its parts in the infos (HalfCheetah: forward + ctrl).
    info = nxt["agent", "info"]
    torch.testing.assert_close(
        reward[..., 0], info["reward_forward"] + info["reward_ctrl"], atol=1e-5, rtol=1e-5
    )
    # Truncation at MAX_CYCLES, twice in 100 steps, and an auto-reset after each.
    assert nxt["truncated"].squeeze(-1).nonzero().flatten().tolist() == [39, 79]
    assert not nxt["terminated"].any()


def test_state_is_the_envs_state():
    """``return_state=True`` puts ``env.state()`` (the v5 observation) in the tensordict."""
    base = parallel_env("HalfCheetah", "2x3", max_cycles=MAX_CYCLES)
    env = PettingZooWrapper(base, return_state=True)
    td = env.reset(seed=5)
    np.testing.assert_array_equal(td["state"].numpy(), base.state())
    obs, _ = parallel_env("HalfCheetah", "2x3").reset(seed=5)
    np.testing.assert_array_equal(td["agent", "observation"][1].numpy(), obs["agent_1"])
    td = env.rand_step(td)
    np.testing.assert_array_equal(td["next", "state"].numpy(), base.state())


def test_heterogeneous_partition_one_group_per_agent():
    """Hopper 3x1 (observations 8, 9, 8): one group per agent, as TorchRL documents."""
    env = wrapped("Hopper", "3x1", group_map=MarlGroupMapType.ONE_GROUP_PER_AGENT)
    assert env.group_map == {a: [a] for a in ("agent_0", "agent_1", "agent_2")}
    check_env_specs(env, seed=0)
    td = env.rollout(100, break_when_any_done=False)
    nxt = td["next"]
    for agent, dim in zip(("agent_0", "agent_1", "agent_2"), (8, 9, 8)):
        assert nxt[agent, "observation"].shape == (100, 1, dim)
        assert torch.isfinite(nxt[agent, "observation"]).all()
        torch.testing.assert_close(nxt[agent, "reward"], nxt["agent_0", "reward"])
    assert nxt["state"].shape == (100, 11)
    # Random actions topple the hopper: terminations come before the time limit.
    assert nxt["terminated"].any()


@pytest.mark.xfail(
    strict=True,
    raises=RuntimeError,
    reason="TorchRL 0.14.1 groups agent_0..agent_2 into one 'agent' group by name and then "
    "cannot write observations of different sizes (8, 9, 8) into its lazily stacked "
    "tensordict; pass group_map=MarlGroupMapType.ONE_GROUP_PER_AGENT",
)
def test_heterogeneous_partition_default_grouping():
    try:
        wrapped("Hopper", "3x1").reset(seed=0)
    except RuntimeError as err:
        assert "Failed to stack tensors" in str(err), err  # this limitation, not another
        raise


def test_single_process_collector():
    """``Collector`` (TorchRL 0.14's name for ``SyncDataCollector``) with a random policy."""
    collector = Collector(make_half_cheetah, policy=None, frames_per_batch=50, total_frames=100)
    try:
        batches = list(collector)
    finally:
        collector.shutdown()
    assert [b.batch_size for b in batches] == [(50,), (50,)]
    assert batches[0]["next", "agent", "observation"].shape == (50, 2, 12)
    assert torch.isfinite(batches[1]["next", "state"]).all()


def test_multi_process_collector():
    """Two worker processes with a random policy (``policy=None``), two batches."""
    collector = MultiSyncCollector(
        [make_half_cheetah, make_half_cheetah],
        policy=None,
        frames_per_batch=60,
        total_frames=120,
        cat_results="stack",
    )
    try:
        batches = list(collector)
    finally:
        collector.shutdown()
    assert len(batches) == 2
    for batch in batches:
        assert batch.batch_size == (2, 30)  # [workers, frames per worker]
        nxt = batch["next"]
        assert nxt["agent", "observation"].shape == (2, 30, 2, 12)
        assert nxt["state"].shape == (2, 30, 17)
        assert torch.isfinite(nxt["agent", "observation"]).all()
        reward = nxt["agent", "reward"]
        torch.testing.assert_close(reward[:, :, 0], reward[:, :, 1])
        assert reward.abs().sum() > 0
    # The second batch continues the first: the worker truncates at step 40 of its episode.
    assert batches[1]["next", "truncated"][:, 9].all()
    assert not batches[0]["next", "truncated"].any()
