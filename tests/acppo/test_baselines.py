"""The PPO-family baselines (IPPO, MAPPO, HAPPO, HATRPO): update rules on small tensors, config
errors, smoke runs of 2 iterations on every kind of task, and resume equivalence."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("mujoco")

from test_trainer import TASKS, read_metrics, reproducible, tiny_fields  # noqa: E402

from acppo.algorithm import EnvSpec  # noqa: E402
from acppo.happo import HAPPO  # noqa: E402
from acppo.hatrpo import (  # noqa: E402
    HATRPO,
    conjugate_gradient,
    gaussian_kl,
    trust_region_step,
)
from acppo.mappo import MAPPO  # noqa: E402
from acppo.networks import GaussianActor  # noqa: E402
from acppo.policy import critic_loss  # noqa: E402
from acppo.registry import preset  # noqa: E402
from acppo.storage import Batch  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402

BASELINES = ("ippo", "mappo", "happo", "hatrpo")
N_AGENTS, OBS, ACT, STATE, B = 3, 5, 2, 7, 64


def spec(n_agents: int = N_AGENTS) -> EnvSpec:
    mask = torch.ones((n_agents, ACT), dtype=torch.bool)
    mask[-1, -1] = False  # a padded action entry
    return EnvSpec(
        n_agents, OBS, ACT, STATE, mask, -torch.ones((n_agents, ACT)), torch.ones((n_agents, ACT))
    )


def random_batch(model, seed: int = 0) -> Batch:
    """A batch of on-policy samples from ``model``'s current policy, with random advantages."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn((B, N_AGENTS, OBS), generator=g)
    states = torch.randn((B, STATE), generator=g)
    actions, log_probs = model.act(obs, states, g)
    adv = torch.randn((B, 1), generator=g).expand(B, N_AGENTS).clone()
    returns = torch.randn((B, 1), generator=g).expand(B, N_AGENTS).clone()
    return Batch(
        obs=obs,
        actions=actions,
        log_probs=log_probs,
        advantages=adv,
        returns=returns,
        values=model.value(obs, states),
        states=states,
    )


def tiny_baseline(algo: str, iterations: int, **overrides):
    fields = tiny_fields(iterations, algo=algo, **overrides)
    if algo == "hatrpo":
        del fields["ppo_epochs"]  # a trust-region step has no policy epochs
    return preset("tuned", **fields)


# --------------------------------------------------------------------------------------------
# 1. update rules


def test_happo_factor_is_product_of_earlier_agents_ratios_in_drawn_order():
    torch.manual_seed(0)
    cfg = preset("tuned", algo="happo", ppo_epochs=3, num_minibatches=2)
    model = HAPPO(cfg, spec())
    batch = random_batch(model)
    order = torch.tensor([2, 0, 1])
    generator = torch.Generator().manual_seed(1)
    _, factors = model.sequential_update(batch, model.advantages(batch), order, generator)
    # After the iteration each agent's ratio on the batch (agents are not touched again once
    # updated, so this is the ratio the later agents saw).
    with torch.no_grad():
        new, _ = model.log_prob_entropy(batch.obs, batch.actions)
    ratio = torch.exp(new - batch.log_probs)
    assert not torch.allclose(ratio, torch.ones_like(ratio))  # the update moved every agent
    torch.testing.assert_close(factors[0], torch.ones(B))
    torch.testing.assert_close(factors[1], ratio[:, 2])
    torch.testing.assert_close(factors[2], ratio[:, 2] * ratio[:, 0])
    # Not the product in index order: the drawn order matters.
    assert not torch.allclose(factors[2], ratio[:, 0] * ratio[:, 1])


def test_happo_agents_not_yet_updated_do_not_move():
    # Per-agent actors with their own optimizers: after a first iteration has given every
    # optimizer momentum, updating agent 0 alone leaves agents 1 and 2 exactly as they were
    # (with one stacked Adam, their momentum would keep moving them).
    torch.manual_seed(0)
    model = HAPPO(preset("tuned", algo="happo", ppo_epochs=2), spec())
    batch = random_batch(model)
    model.update(batch, torch.tensor([0, 1, 2]), torch.Generator().manual_seed(1))
    params = [[p.detach().clone() for p in model.actor[i].parameters()] for i in range(3)]
    batch = random_batch(model, 1)
    model.policy_update(batch, batch.advantages, torch.tensor([0]), torch.Generator())
    moved = [
        not all(torch.equal(x, y) for x, y in zip(params[i], model.actor[i].parameters()))
        for i in range(3)
    ]
    assert moved == [True, False, False]


def test_conjugate_gradient_solves_spd_system():
    g = torch.Generator().manual_seed(0)
    m = torch.randn((6, 6), generator=g, dtype=torch.float64)
    h = m @ m.T + 0.5 * torch.eye(6, dtype=torch.float64)
    b = torch.randn(6, generator=g, dtype=torch.float64)
    x = conjugate_gradient(lambda v: h @ v, b, iters=20)
    torch.testing.assert_close(h @ x, b)


def test_gaussian_kl_matches_torch():
    g = torch.Generator().manual_seed(0)
    m0, m1 = torch.randn((10, 3), generator=g), torch.randn((10, 3), generator=g)
    s0, s1 = torch.rand(3, generator=g) + 0.1, torch.rand(3, generator=g) + 0.1
    mask = torch.tensor([1.0, 1.0, 0.0])
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(m0, s0.expand(10, 3)),
        torch.distributions.Normal(m1, s1.expand(10, 3)),
    )
    expected = (ref * mask).sum(-1).mean()
    torch.testing.assert_close(
        gaussian_kl(m0, s0.expand(10, 3), m1, s1.expand(10, 3), mask), expected
    )


def _actor_and_data(seed: int):
    torch.manual_seed(seed)
    actor = GaussianActor(OBS, ACT, None, hidden_sizes=(16,))
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn((256, OBS), generator=g)
    with torch.no_grad():
        dist = actor.distribution(obs)
        actions = dist.sample()
        log_prob = dist.log_prob(actions).sum(-1)
    # Weights that favour actions above the mean: a direction the policy can improve in.
    weights = (actions - dist.mean).sum(-1)
    return actor, obs, actions, log_prob, weights


def _kl_after(actor, old_actor, obs, mask):
    with torch.no_grad():
        return float(
            gaussian_kl(
                old_actor.mean(obs),
                old_actor.std().expand(len(obs), ACT),
                actor.mean(obs),
                actor.std().expand(len(obs), ACT),
                mask,
            )
        )


def test_hatrpo_accepted_step_satisfies_kl_bound():
    import copy

    actor, obs, actions, log_prob, weights = _actor_and_data(0)
    old_actor = copy.deepcopy(actor)
    cfg = preset("tuned", algo="hatrpo", kl_threshold=5e-3)
    mask = torch.ones(ACT)
    info = trust_region_step(actor, obs, actions, mask, weights, log_prob, cfg)
    assert info["accepted"] == 1.0
    kl = _kl_after(actor, old_actor, obs, mask)
    assert 0 < kl <= cfg.kl_threshold
    assert info["kl"] == pytest.approx(kl, rel=1e-5)
    assert info["improvement"] > 0
    # The step used the trust region, not a negligible move: KL is of the threshold's order.
    assert kl > 0.1 * cfg.kl_threshold


def test_hatrpo_rejected_step_leaves_parameters_unchanged(monkeypatch):
    import acppo.hatrpo

    actor, obs, actions, log_prob, weights = _actor_and_data(0)
    before = [p.detach().clone() for p in actor.parameters()]
    # Every line-search candidate (evaluated without grad) is made to break the KL bound; the
    # Fisher-vector products (with grad) see the real KL.
    real_kl = acppo.hatrpo.gaussian_kl

    def kl_too_large_in_line_search(*args):
        kl = real_kl(*args)
        return kl if torch.is_grad_enabled() else kl + 1.0

    monkeypatch.setattr(acppo.hatrpo, "gaussian_kl", kl_too_large_in_line_search)
    cfg = preset("tuned", algo="hatrpo")
    info = trust_region_step(actor, obs, actions, torch.ones(ACT), weights, log_prob, cfg)
    assert info == {"accepted": 0.0, "kl": 0.0, "improvement": 0.0, "steps": 10.0}
    assert all(torch.equal(x, y) for x, y in zip(before, actor.parameters()))
    # Unpatched, the same step is accepted: the rejection above came from the KL check.
    monkeypatch.setattr(acppo.hatrpo, "gaussian_kl", real_kl)
    assert trust_region_step(actor, obs, actions, torch.ones(ACT), weights, log_prob, cfg)[
        "accepted"
    ]


def _reject_all(monkeypatch):
    import acppo.hatrpo

    real_kl = acppo.hatrpo.gaussian_kl
    monkeypatch.setattr(
        acppo.hatrpo,
        "gaussian_kl",
        lambda *a: real_kl(*a) if torch.is_grad_enabled() else real_kl(*a) + 1.0,
    )


def test_hatrpo_update_logs_rejections_as_metrics_not_errors(caplog, monkeypatch):
    _reject_all(monkeypatch)
    torch.manual_seed(0)
    cfg = preset("tuned", algo="hatrpo")
    model = HATRPO(cfg, spec())
    batch = random_batch(model)
    with caplog.at_level("INFO", logger="acppo.hatrpo"):
        metrics = model.update(batch, torch.tensor([1, 0, 2]), torch.Generator().manual_seed(0))
    assert metrics["charts/linesearch_rejected"] == N_AGENTS
    assert metrics["charts/linesearch_accept_rate"] == 0.0
    assert "rejected" in caplog.text
    assert math.isfinite(metrics["losses/value_loss"])


def test_mappo_value_normaliser_round_trips_and_critic_targets_are_normalised():
    torch.manual_seed(0)
    model = MAPPO(preset("tuned", algo="mappo"), spec())
    assert model.centralised_critic and model.value_norm is not None
    x = 100 + 30 * torch.randn(500)
    model.value_norm.update(x)
    torch.testing.assert_close(model.value_norm.denormalize(model.value_norm.normalize(x)), x)
    assert abs(float(model.value_norm.normalize(x).mean())) < 1e-4
    # value() reads the centralised critic in return units, repeated over agents.
    obs, states = torch.randn((4, N_AGENTS, OBS)), torch.randn((4, STATE))
    v = model.value(obs, states)
    assert v.shape == (4, N_AGENTS)
    expected = model.value_norm.denormalize(model.critic(states)).detach()
    torch.testing.assert_close(v, expected[:, None].expand(4, N_AGENTS))


def test_value_loss_huber_and_clipping_by_hand():
    cfg = preset("tuned", algo="mappo", huber_delta=1.0, clip_eps=0.2)
    pred, old, target = torch.tensor([0.5, 3.0]), torch.tensor([0.0, 0.0]), torch.tensor([0.0, 0.0])
    # Unclipped Huber: 0.5 * 0.25 and 3 - 0.5; clipped preds 0.2, 0.2 -> 0.02, 0.02.
    assert float(critic_loss(cfg, pred, old, target)) == pytest.approx((0.125 + 2.5) / 2)
    cfg_mse = dataclasses.replace(cfg, value_loss="mse", value_clip=False)
    assert float(critic_loss(cfg_mse, pred, old, target)) == pytest.approx((0.125 + 4.5) / 2)
    cfg_squared = dataclasses.replace(cfg_mse, value_loss="squared")
    assert float(critic_loss(cfg_squared, pred, old, target)) == pytest.approx((0.25 + 9.0) / 2)
    # Clipping takes the larger error: a prediction moving towards the target past the clip.
    pred, old, target = torch.tensor([1.0]), torch.tensor([0.0]), torch.tensor([1.0])
    assert float(critic_loss(cfg, pred, old, target)) == pytest.approx(0.5 * 0.8**2)


# --------------------------------------------------------------------------------------------
# 2. config errors


@pytest.mark.parametrize(
    ("algo", "overrides", "field"),
    [
        ("happo", {"shared": True}, "shared"),
        ("hatrpo", {"kl_threshold": 0.0}, "kl_threshold"),
        ("hatrpo", {"accept_ratio": 1.0}, "accept_ratio"),
        ("hatrpo", {"cg_iters": 0}, "cg_iters"),
        ("hatrpo", {"backtrack_coef": 0.0}, "backtrack_coef"),
        ("mappo", {"huber_delta": -1.0}, "huber_delta"),
        ("mappo", {"actor_lr": 0.0}, "actor_lr"),
        ("ippo", {"ppo_epochs": 0}, "ppo_epochs"),
    ],
)
def test_bad_baseline_config_names_the_field(algo, overrides, field):
    with pytest.raises(ValueError, match=field):
        preset("tuned", algo=algo, **overrides).validate()


def test_unknown_algo_and_mismatched_config_class():
    with pytest.raises(ValueError, match="unknown algo 'nope'.*mappo"):
        preset("tuned", algo="nope")
    cfg = dataclasses.replace(preset("tuned"), algo="mappo")  # an ACPPOConfig claiming MAPPO
    with pytest.raises(ValueError, match="algo 'mappo' is not configured by ACPPOConfig"):
        cfg.validate()


def test_paper_presets_follow_tables_1_and_2():
    for algo in BASELINES:
        cfg = preset("paper", algo=algo)
        if algo != "hatrpo":  # a trust-region step: no actor lr, epochs or entropy bonus
            assert (cfg.actor_lr, cfg.ppo_epochs, cfg.entropy_coef) == (5e-6, 5, 0.01), algo
        assert (cfg.critic_lr, cfg.optimizer, cfg.max_grad_norm) == (5e-3, "adam", 10.0)
        assert (cfg.num_envs, cfg.rollout_length, cfg.hidden_sizes) == (4, 1000, (64,))
        assert (cfg.activation, cfg.num_minibatches, cfg.clip_eps) == ("relu", 1, 0.2)
    hatrpo = preset("paper", algo="hatrpo")
    assert (hatrpo.kl_threshold, hatrpo.accept_ratio) == (5e-3, 0.5)
    # Fields HATRPO would ignore are not offered (so not in its --help either).
    for field in ("actor_lr", "ppo_epochs", "entropy_coef"):
        assert not hasattr(hatrpo, field)
    with pytest.raises(
        ValueError, match=r"HATRPOConfig \(hatrpo\) has no field\(s\) \['ppo_epochs'\]"
    ):
        preset("tuned", algo="hatrpo", ppo_epochs=3)


# --------------------------------------------------------------------------------------------
# 3. smoke and resume


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("algo", BASELINES)
def test_smoke_two_iterations(tmp_path, task, algo):
    env, agent_conf = TASKS[task]
    cfg = tiny_baseline(algo, 2, env=env, agent_conf=agent_conf)
    result = Trainer(cfg, tmp_path).train()
    assert result["episodes"] == 2 and math.isfinite(result["mean_return"])
    assert json.loads((tmp_path / "config.json").read_text())["algo"] == algo
    rows = read_metrics(tmp_path)
    assert len(rows) == 2
    for key in ("losses/value_loss", "charts/action_std"):
        assert math.isfinite(float(rows[-1][key])), key


@pytest.mark.parametrize("algo", BASELINES)
def test_resume_equals_uninterrupted_run(tmp_path, algo):
    cfg = tiny_baseline(algo, 3, seed=2)
    full = Trainer(cfg, tmp_path / "full")
    full_eval = full.train()
    part = tmp_path / "part"
    assert Trainer(cfg, part).train(max_iterations=1) == {"iteration": 1, "complete": False}
    resumed = Trainer.resume(part)
    assert type(resumed.model) is type(full.model)
    assert resumed.train() == full_eval
    assert reproducible(read_metrics(part)) == reproducible(read_metrics(tmp_path / "full"))


@pytest.mark.parametrize("algo", ["acppo-ps", "acppo-ha", "mappo", "happo"])
def test_act_log_prob_from_noise_equals_the_distributions(algo):
    # act() computes log-probabilities from the sampled noise (one actor pass); they must be
    # those of the distribution the update evaluates.
    from acppo.registry import algorithm

    torch.manual_seed(0)
    model = algorithm(algo).model_class()(preset("tuned", algo=algo), spec())
    obs, states = torch.randn((16, N_AGENTS, OBS)), torch.randn((16, STATE))
    actions, log_prob = model.act(obs, states, torch.Generator().manual_seed(3))
    assert (actions[:, -1, -1] == 0).all()  # the padded entry
    torch.testing.assert_close(log_prob, model.log_prob_entropy(obs, actions)[0])
    mean, _ = model.act(obs, states, deterministic=True)
    torch.testing.assert_close(mean, model.actor.mean(obs) * model.act_mask)


def test_every_ppo_baseline_takes_the_matrix_game_task_defaults():
    for algo in BASELINES:
        cfg = preset("tuned", algo=algo, env="matrix_game")
        assert (cfg.num_envs, cfg.rollout_length, cfg.std_y_coef) == (50, 10, 0.04), algo
        assert preset("tuned", algo=algo, env="matrix_game", num_envs=7).num_envs == 7
