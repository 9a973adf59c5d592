"""ACPPO's options: what the critics see, the readings of eq. 14-21, the coefficient's
diagnostics and ACPPO-HA's sequential scheme (docs/algorithms/acppo.md)."""

from __future__ import annotations

import dataclasses

import pytest

torch = pytest.importorskip("torch")

from acppo.acppo import ACPPO, coefficient_diagnostics, explained_variance  # noqa: E402
from acppo.algorithm import EnvSpec  # noqa: E402
from acppo.registry import preset  # noqa: E402
from acppo.storage import Batch  # noqa: E402

N_AGENTS, OBS, ACT, STATE, B = 3, 5, 2, 7, 64


def spec() -> EnvSpec:
    mask = torch.ones((N_AGENTS, ACT), dtype=torch.bool)
    return EnvSpec(N_AGENTS, OBS, ACT, STATE, mask, -torch.ones(mask.shape), torch.ones(mask.shape))


def model(algo: str = "acppo-ps", **overrides) -> ACPPO:
    torch.manual_seed(0)
    cfg = preset("tuned", algo=algo, ppo_epochs=3, critic_epochs=2, **overrides).validate()
    return ACPPO(cfg, spec())


def random_batch(m: ACPPO, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn((B, N_AGENTS, OBS), generator=g)
    states = torch.randn((B, STATE), generator=g)
    actions, log_probs = m.act(obs, states, g)
    adv = torch.randn((B, N_AGENTS), generator=g)
    returns = torch.randn((B, 1), generator=g).expand(B, N_AGENTS).clone()
    return Batch(obs, actions, log_probs, adv, returns, m.value(obs, states), states)


def test_critics_see_the_state_by_default_and_the_observation_on_request():
    m = model()
    obs, states = torch.randn((4, N_AGENTS, OBS)), torch.randn((4, STATE))
    v = m.value(obs, states)
    assert v.shape == (4, N_AGENTS)
    torch.testing.assert_close(m.value(obs + 1.0, states), v)  # V_i(s): the obs do not enter
    assert not torch.allclose(m.value(obs, states + 1.0), v)
    assert not torch.allclose(v[:, 0], v[:, 1])  # the agent id tells shared critics apart
    legacy = model(critic_input="obs")
    torch.testing.assert_close(legacy.value(obs, states + 1.0), legacy.value(obs, states))
    assert m.advantage.in_dim == STATE and legacy.advantage.in_dim == OBS


def test_tuned_preset_has_the_baselines_critic_loss_and_the_paper_preset_eq_22():
    tuned, paper, mappo = preset("tuned"), preset("paper"), preset("tuned", algo="mappo")
    assert (tuned.value_loss, tuned.value_clip) == (mappo.value_loss, mappo.value_clip)
    assert (tuned.huber_delta, tuned.optimizer, mappo.optimizer) == (10.0, "rmsprop", "adam")
    assert (paper.value_loss, paper.value_clip, paper.critic_input) == ("squared", False, "state")


def test_coefficient_diagnostics_by_hand():
    cfg = preset("tuned")
    alpha = torch.tensor([[0.8, 1.2, 1.0], [1.2, 1.2, 1.2]])
    delta = torch.tensor([[1.0, -1.0, 2.0], [1.0, 3.0, 2.0]])
    d = coefficient_diagnostics(alpha, delta, cfg)
    assert d["charts/alpha_low_fraction"] == pytest.approx(1 / 6)
    assert d["charts/alpha_high_fraction"] == pytest.approx(4 / 6)
    assert d["charts/alpha_interior_fraction"] == pytest.approx(1 / 6)
    assert d["charts/delta_same_sign_fraction"] == pytest.approx(0.5)
    hard = dataclasses.replace(cfg, algo="acppo-d")
    d = coefficient_diagnostics(torch.tensor([[0.0, 1.0, 1.0]]), delta[:1], hard)
    assert (d["charts/alpha_low_fraction"], d["charts/alpha_interior_fraction"]) == (
        pytest.approx(1 / 3),
        0.0,
    )
    assert explained_variance(torch.tensor([1.0, 2.0]), torch.tensor([1.0, 2.0])) == 1.0


def test_update_logs_the_diagnostics():
    m = model()
    metrics = m.update(random_batch(m), torch.tensor([2, 0, 1]), torch.Generator().manual_seed(1))
    fractions = [metrics[f"charts/alpha_{k}_fraction"] for k in ("low", "high", "interior")]
    assert sum(fractions) == pytest.approx(1.0)
    for key in ("charts/delta_same_sign_fraction", "charts/advantage_explained_variance"):
        assert key in metrics


def test_alpha_one_is_the_control():
    m = model(coefficient="one")
    metrics = m.update(random_batch(m), torch.tensor([0, 1, 2]), torch.Generator().manual_seed(1))
    assert metrics["charts/alpha_mean"] == 1.0 and metrics["charts/alpha_interior_fraction"] == 1


def test_centred_delta_removes_a_common_shift():
    # A shared network whose output moved by the same amount for every agent: uncentred, every
    # ratio of eq. 14 is positive (alpha at the upper clip); centred, the shift is gone.
    m, c = model(), model(delta_centering=True)
    batch = random_batch(m)
    for net in (m, c):
        net.advantage_target.load_state_dict(net.advantage.state_dict())
        with torch.no_grad():
            net.advantage.body.net[-1].bias += 5.0  # the common shift
    metrics_m, metrics_c = {}, {}
    x = m.critic_in(batch.obs, batch.states)
    m.constrained_advantage(x, batch, torch.tensor([0, 1, 2]), metrics_m)
    c.constrained_advantage(x, batch, torch.tensor([0, 1, 2]), metrics_c)
    assert metrics_m["charts/alpha_high_fraction"] == 1.0
    assert metrics_m["charts/delta_same_sign_fraction"] == 1.0
    assert metrics_c["charts/delta_same_sign_fraction"] == 0.0  # all-zero deltas


class Shifted(torch.nn.Module):
    """A network's output plus a fixed change per sample and agent."""

    def __init__(self, base: torch.nn.Module, change: torch.Tensor):
        super().__init__()
        self.base, self.change = base, change

    def forward(self, x, actions):
        return self.base(x, actions) + self.change


def test_centring_over_the_agents_removes_a_per_sample_shift():
    # The shared network moved every agent's output of one state alike, by an amount that varies
    # from state to state, plus a small change of each agent's own: centring over the batch
    # keeps the common part, centring over the agents removes it.
    order = torch.tensor([2, 0, 1])
    shift = 10.0 * torch.randn((B, 1), generator=torch.Generator().manual_seed(3))
    own = 0.1 * torch.randn((B, N_AGENTS), generator=torch.Generator().manual_seed(4))
    same_sign, alpha = {}, {}
    for centring in (False, True, "agents"):
        net = model(delta_centering=centring, normalize_advantages=False)
        batch = random_batch(net)
        net.advantage = Shifted(net.advantage_target, shift + own)
        metrics = {}
        x = net.critic_in(batch.obs, batch.states)
        alpha[centring] = net.constrained_advantage(x, batch, order, metrics) / batch.advantages
        same_sign[centring] = metrics["charts/delta_same_sign_fraction"]
    assert same_sign[False] == 1.0 and same_sign[True] > 0.5
    assert same_sign["agents"] == 0.0  # centred over the agents, no sample is all one sign
    # The last agent of the order: its subset change is zero (up to float32 rounding of the
    # shift), so its soft coefficient is exp(0).
    torch.testing.assert_close(alpha["agents"][:, 1], torch.ones(B), atol=1e-3, rtol=0)
    assert (alpha["agents"][:, [2, 0]] < 1.0).any()  # and the others are told apart


def test_epoch_mode_recomputes_alpha_with_a_moving_advantage_network():
    m = model(coefficient_every="epoch")
    calls = []
    original = m.constrained_advantage

    def spy(x, batch, order, metrics):
        calls.append([p.detach().clone() for p in m.advantage.parameters()])
        return original(x, batch, order, metrics)

    m.constrained_advantage = spy
    m.update(random_batch(m), torch.tensor([0, 1, 2]), torch.Generator().manual_seed(1))
    assert len(calls) == m.cfg.ppo_epochs
    assert not all(torch.equal(a, b) for a, b in zip(calls[0], calls[1]))


def test_sequential_scheme_updates_agents_one_after_another():
    m = model("acppo-ha", update_scheme="sequential")
    assert len(m.actor_opts) == N_AGENTS
    batch = random_batch(m)
    before = [[p.detach().clone() for p in m.actor[i].parameters()] for i in range(N_AGENTS)]
    m.update(batch, torch.tensor([1, 2, 0]), torch.Generator().manual_seed(1))
    moved = [
        not all(torch.equal(a, b) for a, b in zip(before[i], m.actor[i].parameters()))
        for i in range(N_AGENTS)
    ]
    assert moved == [True, True, True]
    # One agent only: the others stay where they are (their own optimizers keep no momentum).
    before = [[p.detach().clone() for p in m.actor[i].parameters()] for i in range(N_AGENTS)]
    x = m.critic_in(batch.obs, batch.states)
    constrained = m.constrained_advantage(x, batch, torch.tensor([0, 1, 2]), {})
    m.policy_update(batch, constrained, torch.tensor([0]), torch.Generator())
    moved = [
        not all(torch.equal(a, b) for a, b in zip(before[i], m.actor[i].parameters()))
        for i in range(N_AGENTS)
    ]
    assert moved == [True, False, False]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"update_scheme": "sequential"}, "needs one network per agent"),
        ({"algo": "acppo-d", "delta_centering": "agents"}, "hard threshold"),
        (
            {"algo": "acppo-ha", "update_scheme": "sequential", "coefficient_every": "epoch"},
            "once per iteration",
        ),
    ],
)
def test_bad_combinations_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        preset("tuned", **overrides).validate()
