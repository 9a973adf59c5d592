"""Tests of MADDPG (``acppo.maddpg``): its building blocks, config validation, smoke runs on every
kind of task, exact resume, and (slow) learning on HalfCheetah.

Budgets of the fast tests are tiny (2 envs x 20 steps, a hidden layer of 16, a few gradient
steps per iteration); ``pytest -m slow tests/acppo/test_maddpg.py`` runs the learning test.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("mujoco")

from test_trainer import (  # noqa: E402
    MAY_BE_NAN,
    TASKS,
    assert_same_state,
    read_metrics,
    reproducible,
)

from acppo import maddpg  # noqa: E402
from acppo.algorithm import EnvSpec  # noqa: E402
from acppo.maddpg import (  # noqa: E402
    MADDPG,
    MADDPGConfig,
    ReplayBuffer,
    polyak_update,
    replay_bytes_per_transition,
)
from acppo.registry import preset  # noqa: E402
from acppo.storage import Batch  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402

BATCH = 2 * 20
METRICS = ("losses/qf_loss", "losses/actor_loss", "charts/q_mean", "charts/buffer_size")


def tiny(iterations: int, **overrides) -> MADDPGConfig:
    """``iterations`` iterations of 2 envs x 20 steps (episodes of 30); 15 vector steps of
    warm-up, then 4 gradient steps of 16 samples per iteration, from the first iteration on."""
    fields = dict(
        algo="maddpg",
        env="HalfCheetah",
        agent_conf="6x1",
        total_steps=iterations * BATCH,
        num_envs=2,
        num_threads=1,
        rollout_length=20,
        warmup_steps=30,
        batch_size=16,
        buffer_size=1000,
        updates_per_iteration=4,
        hidden_sizes=(16,),
        max_cycles=30,
        eval_episodes=2,
        checkpoint_every=1,
        progress=False,
    )
    fields.update(overrides)
    return preset("tuned", **fields)


def make_spec(n_agents=3, obs_dim=4, act_dim=2, state_dim=5, padded=True) -> EnvSpec:
    """A spec whose agent 1 has one real action entry of two (when ``padded``) and whose
    boxes differ per agent."""
    mask = torch.ones(n_agents, act_dim, dtype=torch.bool)
    if padded:
        mask[1, 1:] = False
    low = torch.tensor([[-1.0, -2.0], [-0.4, 0.0], [0.0, 1.0]])[:n_agents, :act_dim]
    high = torch.tensor([[1.0, 2.0], [0.4, 0.0], [3.0, 5.0]])[:n_agents, :act_dim]
    return EnvSpec(
        n_agents=n_agents,
        obs_dim=obs_dim,
        act_dim=act_dim,
        state_dim=state_dim,
        act_mask=mask,
        act_low=low * mask,
        act_high=high * mask,
    )


def fake_batch(spec: EnvSpec, n: int, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    a, o, s, d = spec.n_agents, spec.obs_dim, spec.state_dim, spec.act_dim
    return Batch(
        obs=torch.randn((n, a, o), generator=g),
        actions=torch.rand((n, a, d), generator=g) * spec.act_mask,
        log_probs=None,
        states=torch.randn((n, s), generator=g),
        rewards=torch.randn((n,), generator=g),
        terminated=torch.rand((n,), generator=g) < 0.1,
        next_obs=torch.randn((n, a, o), generator=g),
        next_states=torch.randn((n, s), generator=g),
    )


# --------------------------------------------------------------------------------------------
# 1. building blocks


def test_polyak_update_is_the_convex_combination_and_tau_one_copies():
    torch.manual_seed(0)
    source = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.ReLU(), torch.nn.Linear(4, 2))
    target = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.ReLU(), torch.nn.Linear(4, 2))
    before = [p.detach().clone() for p in target.parameters()]
    polyak_update(target, source, 0.3)
    for old, new, src in zip(before, target.parameters(), source.parameters()):
        torch.testing.assert_close(new, 0.3 * src + 0.7 * old, rtol=0, atol=1e-7)
    polyak_update(target, source, 1.0)
    for new, src in zip(target.parameters(), source.parameters()):
        assert torch.equal(new, src)


def _rows(start: int, n: int, spec: EnvSpec) -> dict:
    """Transitions whose every field holds its row number (as float; terminated: odd)."""
    a, o, s, d = spec.n_agents, spec.obs_dim, spec.state_dim, spec.act_dim
    r = torch.arange(start, start + n, dtype=torch.float32)
    return dict(
        obs=r[:, None, None].expand(n, a, o).clone(),
        states=r[:, None].expand(n, s).clone(),
        actions=r[:, None, None].expand(n, a, d).clone(),
        rewards=r.clone(),
        terminated=(torch.arange(start, start + n) % 2) == 1,
        next_obs=(r + 0.5)[:, None, None].expand(n, a, o).clone(),
        next_states=(r + 0.5)[:, None].expand(n, s).clone(),
    )


def test_replay_buffer_wraps_around_at_capacity():
    spec = make_spec()
    buf = ReplayBuffer(5, spec.n_agents, spec.obs_dim, spec.act_dim, spec.state_dim)
    buf.add(**_rows(0, 3, spec))
    assert (len(buf), buf.ptr) == (3, 3)
    buf.add(**_rows(3, 4, spec))  # rows 3, 4 fill the end, rows 5, 6 overwrite 0, 1
    assert (len(buf), buf.ptr) == (5, 2)
    assert buf.rewards.tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]
    assert buf.terminated.tolist() == [True, False, False, True, False]
    assert torch.equal(buf.obs[:, 0, 0], buf.rewards)
    assert torch.equal(buf.next_states[:, 0], buf.rewards + 0.5)
    # More rows than the capacity in one call: the last `capacity` survive, in ring order.
    buf.add(**_rows(100, 12, spec))  # ptr 2 + 12 = 14 -> 4
    assert (len(buf), buf.ptr) == (5, 4)
    assert buf.rewards.tolist() == [108.0, 109.0, 110.0, 111.0, 107.0]
    # Row ptr - 1 holds the newest, row ptr the oldest.
    assert buf.rewards[buf.ptr - 1] == 111.0 and buf.rewards[buf.ptr % 5] == 107.0


def test_replay_buffer_samples_only_filled_rows():
    spec = make_spec()
    buf = ReplayBuffer(100, spec.n_agents, spec.obs_dim, spec.act_dim, spec.state_dim)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(4)
    buf.obs.fill_(-1.0)  # what an unfilled row would hold if it were read
    buf.add(**_rows(0, 7, spec))
    sample = buf.sample(2000, torch.Generator().manual_seed(0))
    rows = sample["rewards"]
    assert set(rows.tolist()) == set(range(7))  # every filled row, nothing else
    assert sample["obs"].shape == (2000, spec.n_agents, spec.obs_dim)
    assert torch.equal(sample["obs"][:, 0, 0], rows) and torch.equal(sample["states"][:, 0], rows)
    assert torch.equal(sample["terminated"], rows.long() % 2 == 1)


def test_replay_buffer_round_trips_through_extra_state():
    spec = make_spec()
    cfg = MADDPGConfig(buffer_size=8, batch_size=4, hidden_sizes=(8,), warmup_steps=0)
    model = MADDPG(cfg, spec)
    model.update(fake_batch(spec, 11), torch.arange(3), torch.Generator().manual_seed(1))
    assert (len(model.buffer), model.buffer.ptr) == (8, 3)
    state = model.extra_state()
    # Only copies of the filled rows are saved (a view would pickle the whole storage).
    assert state["replay_buffer"]["obs"].shape[0] == 8
    fresh = MADDPG(cfg, spec)
    fresh.load_extra_state(state)
    assert (len(fresh.buffer), fresh.buffer.ptr) == (8, 3)
    for name in ReplayBuffer.FIELDS:
        assert torch.equal(getattr(fresh.buffer, name), getattr(model.buffer, name)), name
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    assert_same_state(model.buffer.sample(16, g1), fresh.buffer.sample(16, g2), "sample")
    # A partly filled buffer too.
    half = MADDPG(cfg, spec)
    half.buffer.add(**_rows(0, 3, spec))
    again = MADDPG(cfg, spec)
    again.load_extra_state(half.extra_state())
    assert (len(again.buffer), again.buffer.ptr) == (3, 3)
    assert torch.equal(again.buffer.rewards[:3], torch.tensor([0.0, 1.0, 2.0]))
    bigger = MADDPG(dataclasses.replace(cfg, buffer_size=9), spec)
    with pytest.raises(ValueError, match="capacity"):
        bigger.load_extra_state(state)


def test_act_warmup_noise_bounds_padding_and_step_counter():
    spec = make_spec()
    cfg = MADDPGConfig(warmup_steps=10, exploration_noise=0.5, hidden_sizes=(8,))
    model = MADDPG(cfg, spec)
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(5, spec.n_agents, spec.obs_dim)
    low, high, mask = spec.act_low, spec.act_high, spec.act_mask

    def in_box(a):
        return bool(((a >= low) & (a <= high)).all())

    greedy, logp = model.act(obs, None, deterministic=True)
    assert logp is None and int(model.env_steps) == 0  # evaluation counts nothing
    assert in_box(greedy) and torch.all(greedy[:, ~mask] == 0)
    # Warm-up: uniform in the boxes, not the actor's actions; 5 env steps per call.
    a1, _ = model.act(obs, None, g)
    a2, _ = model.act(obs, None, g)
    assert int(model.env_steps) == 10
    assert in_box(a1) and in_box(a2) and torch.all(a1[:, ~mask] == 0)
    assert not torch.allclose(a1, greedy, atol=0.05)
    # After warm-up: the actor plus noise, clipped into the boxes, padding still 0.
    model.env_steps.fill_(10)
    noisy = torch.cat([model.act(obs, None, g)[0] for _ in range(50)])
    assert int(model.env_steps) == 10 + 250
    assert in_box(noisy) and torch.all(noisy[:, ~mask] == 0)
    mean = noisy.reshape(50, *greedy.shape).mean(0)
    torch.testing.assert_close(mean[:, mask], greedy[:, mask], atol=0.4, rtol=0)
    # The tanh map covers the box: mid + half * tanh(.) with these boxes.
    torch.testing.assert_close(
        model.policy(obs)[:, 2, 0], 1.5 + 1.5 * torch.tanh(model.actor(obs)[:, 2, 0])
    )


def test_actor_loss_sees_own_action_and_the_others_from_the_buffer():
    # Q(s, a) = sum of the joint action's entries: each agent's term of the actor loss is then
    # -(sum of the others' buffer actions + its own policy action), for every agent at once.
    spec = make_spec(padded=False)
    model = MADDPG(MADDPGConfig(hidden_sizes=(8,), warmup_steps=0), spec)

    class SumQ(torch.nn.Module):
        def forward(self, state, actions):
            return actions.sum((-2, -1)) + 0 * state.sum(-1)

    model.critic = SumQ()
    b = {k: v for k, v in dataclasses.asdict(fake_batch(spec, 6)).items() if v is not None}
    own = model.policy(b["obs"])
    buffered = b["actions"].sum((-2, -1))
    expected = -sum(
        (buffered - b["actions"][:, i].sum(-1) + own[:, i].sum(-1)).mean()
        for i in range(spec.n_agents)
    )
    torch.testing.assert_close(model.actor_loss(b), expected)


def test_critic_target_bootstraps_unless_terminated():
    # Q = 0 and Q' = 5 everywhere: the loss is mean((r + gamma * (1 - term) * 5)^2), so a
    # truncated (not terminated) step bootstraps and a terminated one does not.
    spec = make_spec()
    model = MADDPG(MADDPGConfig(hidden_sizes=(8,), gamma=0.9), spec)

    class ConstQ(torch.nn.Module):
        def __init__(self, value):
            super().__init__()
            self.value = value

        def forward(self, state, actions):
            return torch.full(state.shape[:-1], self.value) + 0 * actions.sum((-2, -1))

    model.critic, model.critic_target = ConstQ(0.0), ConstQ(5.0)
    b = {k: v for k, v in dataclasses.asdict(fake_batch(spec, 4)).items() if v is not None}
    b["rewards"] = torch.tensor([1.0, 2.0, 3.0, 4.0])
    b["terminated"] = torch.tensor([False, True, False, True])
    loss, q = model.critic_loss(b)
    target = torch.tensor([1.0 + 4.5, 2.0, 3.0 + 4.5, 4.0])
    torch.testing.assert_close(loss, target.pow(2).mean())
    assert torch.equal(q, torch.zeros(4))


# --------------------------------------------------------------------------------------------
# 2. config


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"actor_lr": 0.0}, "actor_lr"),
        ({"actor_lr": -1e-3}, "actor_lr"),
        ({"critic_lr": 0.0}, "critic_lr"),
        ({"critic_lr": math.nan}, "critic_lr"),
        ({"tau": 0.0}, "tau"),
        ({"tau": 1.5}, "tau"),
        ({"tau": -0.1}, "tau"),
        ({"buffer_size": 0}, "buffer_size"),
        ({"batch_size": 0}, "batch_size"),
        ({"batch_size": 2000, "buffer_size": 1000}, "batch_size"),
        ({"warmup_steps": -1}, "warmup_steps"),
        ({"exploration_noise": -0.1}, "exploration_noise"),
        ({"exploration_noise": math.inf}, "exploration_noise"),
        ({"updates_per_iteration": 0}, "updates_per_iteration"),
        ({"policy_delay": 0}, "policy_delay"),
        ({"gamma": 1.5}, "gamma"),
        ({"num_envs": 0}, "num_envs"),
        ({"algo": "acppo-ps"}, "algo"),
    ],
)
def test_invalid_config_raises_naming_the_field(overrides, field):
    cfg = preset("paper", algo="maddpg")
    cfg = dataclasses.replace(cfg, **overrides)
    with pytest.raises(ValueError, match=field):
        cfg.validate()
    with pytest.raises(ValueError, match=field):
        Trainer(cfg)


def test_absurd_buffer_size_fails_with_the_memory_message_before_allocating(tmp_path):
    cfg = tiny(2, buffer_size=10**12)
    cfg.validate()  # the values themselves are fine; the memory is not
    start = time.perf_counter()
    with pytest.raises(ValueError, match="buffer_size=1000000000000") as info:
        Trainer(cfg, tmp_path / "run")
    assert time.perf_counter() - start < 30
    message = str(info.value)
    assert "bytes" in message and "available" in message
    assert not (tmp_path / "run").exists()
    # The figures in the message are the real ones.
    spec = make_spec()
    per = replay_bytes_per_transition(spec)
    assert per == 4 * (2 * 3 * 4 + 2 * 5 + 3 * 2 + 1) + 1
    with pytest.raises(ValueError, match=f"needs {10**12 * per} bytes"):
        MADDPG(dataclasses.replace(cfg, buffer_size=10**12), spec)


def test_memory_check_uses_available_memory(monkeypatch):
    available = maddpg.available_memory_bytes()
    assert available is None or available > 0
    spec = make_spec()
    per = replay_bytes_per_transition(spec)
    monkeypatch.setattr(maddpg, "available_memory_bytes", lambda: 100 * per)
    MADDPG(MADDPGConfig(buffer_size=100, batch_size=10, hidden_sizes=(8,)), spec)
    with pytest.raises(ValueError, match=r"buffer_size=101 needs .* only .* available"):
        MADDPG(MADDPGConfig(buffer_size=101, batch_size=10, hidden_sizes=(8,)), spec)


def test_presets():
    paper, tuned = preset("paper", algo="maddpg"), preset("tuned", algo="maddpg")
    assert isinstance(paper, MADDPGConfig) and isinstance(tuned, MADDPGConfig)
    assert paper.validate() is paper and tuned.validate() is tuned
    # The ACPPO paper's common values.
    assert (paper.hidden_sizes, paper.activation, paper.gamma, paper.num_envs) == (
        (64,),
        "relu",
        0.99,
        4,
    )
    assert paper.max_cycles is None  # the task's episode length (1000)
    assert paper.num_updates == paper.rollout_length
    custom = preset("tuned", algo="maddpg", seed=7, shared_actor=True)
    assert (custom.seed, custom.shared_actor) == (7, True)
    assert preset("tuned", algo="maddpg").seed == 1


# --------------------------------------------------------------------------------------------
# 3. smoke runs


@pytest.mark.parametrize("shared", [False, True], ids=["heterogeneous", "shared"])
@pytest.mark.parametrize("task", list(TASKS))
def test_smoke_outputs(tmp_path, task, shared):
    env, agent_conf = TASKS[task]
    cfg = tiny(2, env=env, agent_conf=agent_conf, shared_actor=shared)
    result = Trainer(cfg, tmp_path).train()
    assert json.loads((tmp_path / "eval.json").read_text()) == result
    assert result["episodes"] == 2 and math.isfinite(result["mean_return"])
    rows = read_metrics(tmp_path)
    assert [(r["iteration"], r["global_step"]) for r in rows] == [("1", "40"), ("2", "80")]
    for row in rows:
        for key in METRICS:
            assert key in row, key
        for key, value in row.items():
            if key not in MAY_BE_NAN:
                assert math.isfinite(float(value)), (key, value)
    assert [float(r["charts/buffer_size"]) for r in rows] == [40.0, 80.0]
    # 80 steps per env, episodes of at most 30 steps: some episode has ended by iteration 2.
    assert math.isfinite(float(rows[-1]["charts/recent_return"]))


def test_no_update_during_warmup(tmp_path):
    trainer = Trainer(tiny(2, warmup_steps=60), tmp_path)
    trainer.train()
    first, second = read_metrics(tmp_path)
    assert first["losses/qf_loss"] == "nan" and float(first["charts/gradient_steps"]) == 0
    assert math.isfinite(float(second["losses/qf_loss"]))
    assert int(trainer.model.env_steps) == 80


@pytest.mark.filterwarnings(
    "ignore:Converting a tensor with requires_grad=True to a scalar:UserWarning"
)
def test_nan_reward_stops_cleanly(tmp_path):
    trainer = Trainer(tiny(4), tmp_path)
    step = trainer.env.step

    def poisoned_step(actions):
        obs, rewards, terminated, truncated, infos = step(actions)
        if trainer.iteration == 2:  # collecting iteration 3
            rewards = np.full_like(rewards, np.nan)
        return obs, rewards, terminated, truncated, infos

    trainer.env.step = poisoned_step
    with pytest.raises(FloatingPointError, match="iteration 3"):
        trainer.train()
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=False)["iteration"] == 2


# --------------------------------------------------------------------------------------------
# 4. exact resume


@pytest.mark.parametrize("shared", [False, True], ids=["heterogeneous", "shared"])
def test_resume_equals_uninterrupted_run(tmp_path, shared):
    # 4 iterations of 40 steps, episodes of 30: the stop after iteration 2 falls mid-episode and
    # after the warm-up, so the env, RNGs, optimisers, targets, the step counter and the replay
    # buffer must all come back from the checkpoint. policy_delay 3 also needs the step count.
    cfg = tiny(4, seed=3, shared_actor=shared, policy_delay=3)
    full = Trainer(cfg, tmp_path / "full")
    full_eval = full.train()

    part_dir = tmp_path / "part"
    partial = Trainer(cfg, part_dir).train(max_iterations=2)
    assert partial == {"iteration": 2, "complete": False}
    resumed = Trainer.resume(part_dir)
    assert (resumed.iteration, resumed.global_step) == (2, 2 * BATCH)
    assert int(resumed.model.env_steps) == 2 * BATCH and len(resumed.model.buffer) == 2 * BATCH
    resumed_eval = resumed.train()

    full_rows, resumed_rows = read_metrics(tmp_path / "full"), read_metrics(part_dir)
    assert len(full_rows) == 4
    assert reproducible(resumed_rows) == reproducible(full_rows)
    assert resumed_eval == full_eval
    assert_same_state(resumed.model.state_dict(), full.model.state_dict(), "model")
    assert_same_state(resumed.model.optimizer_state(), full.model.optimizer_state(), "optim")
    assert_same_state(resumed.model.extra_state(), full.model.extra_state(), "extra")
    # Sanity: the comparison can fail - another seed gives other metrics.
    other = Trainer(dataclasses.replace(cfg, seed=4), tmp_path / "other")
    other.train(max_iterations=1)
    assert reproducible(read_metrics(tmp_path / "other"))[0] != reproducible(full_rows)[0]


# --------------------------------------------------------------------------------------------
# 5. learning (slow)

CHEETAH_CONF = "2x3"
CHEETAH_SEED = 1
CHEETAH_BUDGET = 100_000
CHEETAH_EPISODES = 8
CHEETAH_MARGIN = 300.0
"""Required gain of the deterministic return over the initial policy's. Measured with the tuned
preset at 100k steps (2 shared cores, 2026-12-13): 2x3 seed 1 -0.2 -> 966 (230-340 s wall),
2x3 seed 2 -0.2 -> 767, 6x1 seed 1 -0.2 -> 406; 300 is under half the smallest 2x3 gain."""


@pytest.mark.slow
def test_halfcheetah_maddpg_improves(tmp_path) -> None:
    """MADDPG, tuned preset, HalfCheetah 2x3, seed 1, 100k env steps: the deterministic return
    (``Trainer.evaluate``) is clearly above the initial policy's."""
    cfg = preset(
        "tuned",
        algo="maddpg",
        env="HalfCheetah",
        agent_conf=CHEETAH_CONF,
        seed=CHEETAH_SEED,
        total_steps=CHEETAH_BUDGET,
        eval_episodes=CHEETAH_EPISODES,
        checkpoint_every=10**6,
        progress=False,
    )
    trainer = Trainer(cfg, tmp_path)
    before = trainer.evaluate(CHEETAH_EPISODES)["mean_return"]
    start, cpu = time.perf_counter(), time.process_time()
    after = trainer.train()["mean_return"]
    print(
        f"HalfCheetah {CHEETAH_CONF} MADDPG deterministic return: initial {before:.1f}, "
        f"final {after:.1f} after {CHEETAH_BUDGET} steps; {time.perf_counter() - start:.0f} s "
        f"wall, {time.process_time() - cpu:.0f} s CPU"
    )
    assert after > before + CHEETAH_MARGIN, (before, after)
