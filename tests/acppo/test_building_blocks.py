"""Unit tests of the acppo building blocks: alpha, GAE, networks, value normalisation."""

import copy
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from acppo.coefficient import constraint_coefficient, subset_change  # noqa: E402
from acppo.gae import compute_gae  # noqa: E402
from acppo.networks import (  # noqa: E402
    AdvantageNet,
    AgentMLP,
    BatchedLinear,
    GaussianActor,
    ValueNet,
    append_agent_id,
    frozen_weights,
    make_mlp,
)
from acppo.normalization import ValueNorm  # noqa: E402
from acppo.policy import masked_log_prob_entropy  # noqa: E402

# --------------------------------------------------------------------------------------------
# constraint coefficient alpha (eq. 15, 19, 20)

DELTA = [1.0, -2.0, 0.5, 0.55]  # agent layout


def _t(x, dtype=torch.float64):
    return torch.tensor(x, dtype=dtype)


def test_alpha_identity_order_by_hand():
    # cumsum [1, -1, -0.5, 0.05]; ratios [1, 0.5, -1, 0.05 / 0.55]
    delta = _t(DELTA)
    hard = constraint_coefficient(delta, [0, 1, 2, 3], mode="hard")
    soft = constraint_coefficient(delta, [0, 1, 2, 3], mode="soft", eps=0.2)
    torch.testing.assert_close(hard, _t([1.0, 1.0, 0.0, 1.0]))
    torch.testing.assert_close(soft, _t([1.2, 1.2, 0.8, math.exp(0.05 / 0.55)]))
    torch.testing.assert_close(subset_change(delta, [0, 1, 2, 3]), _t([1.0, -1.0, -0.5, 0.05]))


def test_alpha_permuted_order_by_hand_in_agent_layout():
    # order [2, 0, 3, 1]: own [0.5, 1, 0.55, -2], cumsum [0.5, 1.5, 2.05, 0.05],
    # ratios by position [1, 1.5, 2.05 / 0.55, -0.025]; back in agent layout: agent 0 is
    # position 1, agent 1 position 3, agent 2 position 0, agent 3 position 2.
    delta = _t(DELTA)
    order = torch.tensor([2, 0, 3, 1])
    hard = constraint_coefficient(delta, order, mode="hard")
    soft = constraint_coefficient(delta, order, mode="soft", eps=0.2)
    torch.testing.assert_close(hard, _t([1.0, 0.0, 1.0, 1.0]))
    torch.testing.assert_close(soft, _t([1.2, math.exp(-0.025), 1.2, 1.2]))
    torch.testing.assert_close(subset_change(delta, order), _t([1.5, 0.05, 0.5, 2.05]))
    # A subset change of exactly 0 is eq. 15's "<= 0" branch (hard 0); soft exp(0) = 1.
    zero_subset = _t([1.0, -1.0])
    assert constraint_coefficient(zero_subset, [0, 1], mode="hard")[1].item() == 0.0
    assert constraint_coefficient(zero_subset, [0, 1], mode="soft")[1].item() == 1.0
    # The first agent of the order always has ratio 1.
    eps = 0.3
    assert constraint_coefficient(delta, order, eps=eps)[2].item() == pytest.approx(1 + eps)


def _reference_alpha(delta, order, mode, eps, tol=1e-8):
    """Plain loop over samples and positions, straight from eq. 15 / 19 / 20."""
    delta = np.asarray(delta, dtype=np.float64)
    out = np.empty_like(delta)
    for idx in np.ndindex(*delta.shape[:-1]):
        d = delta[idx]
        total = 0.0
        for i in order:
            total += d[i]
            if abs(d[i]) < tol:
                out[idx + (i,)] = 1.0
                continue
            r = total / d[i]
            if mode == "hard":
                out[idx + (i,)] = 1.0 if r > 0 else 0.0
            else:
                out[idx + (i,)] = min(max(math.exp(r), 1 - eps), 1 + eps)
    return out


@pytest.mark.parametrize("mode", ["hard", "soft"])
def test_alpha_batched_matches_loop_reference(mode):
    gen = torch.Generator().manual_seed(0)
    n_agents = 5
    delta = torch.randn(7, 3, n_agents, generator=gen, dtype=torch.float64)
    delta[0, 0, 2] = 0.0
    for seed in range(3):
        order = torch.randperm(n_agents, generator=torch.Generator().manual_seed(seed))
        alpha = constraint_coefficient(delta, order, mode=mode, eps=0.1)
        ref = _reference_alpha(delta.numpy(), order.tolist(), mode, eps=0.1)
        np.testing.assert_allclose(alpha.numpy(), ref, rtol=1e-12, atol=1e-12)
        assert alpha.shape == delta.shape and alpha.dtype == delta.dtype


@pytest.mark.parametrize("mode", ["hard", "soft"])
def test_alpha_zero_change_is_neutral(mode):
    # Agent 1 (second in order) has no change of its own: ratio 1 / 0 -> neutral alpha 1.
    # Agent 0 first in the order with a tiny change: also neutral. All-zero: all neutral.
    alpha = constraint_coefficient(_t([1.0, 0.0, -3.0]), [0, 1, 2], mode=mode)
    assert alpha[1].item() == 1.0
    alpha = constraint_coefficient(_t([1e-12, 2.0]), [0, 1], mode=mode)
    assert alpha[0].item() == 1.0
    assert torch.equal(
        constraint_coefficient(torch.zeros(4, 3), [2, 1, 0], mode=mode), torch.ones(4, 3)
    )
    # The tolerance is a parameter: 1e-6 is a real change under tol=1e-8 but not under tol=1e-5.
    d = _t([5.0, -1e-6])
    assert constraint_coefficient(d, [0, 1], mode=mode, tol=1e-5)[1].item() == 1.0
    expected = 0.0 if mode == "hard" else 0.8
    assert constraint_coefficient(d, [0, 1], mode=mode)[1].item() == pytest.approx(expected)


@pytest.mark.parametrize("mode", ["hard", "soft"])
def test_alpha_huge_ratios_finite_and_clipped(mode):
    f32 = torch.float32
    cases = {
        # ratio +1e37 / -1e37 (finite, but exp would overflow)
        "pos": (torch.tensor([1e30, 1e-7], dtype=f32), 1.2, 1.0),
        "neg": (torch.tensor([-1e30, 1e-7], dtype=f32), 0.8, 0.0),
        # cumsum overflows to inf, ratio inf
        "inf": (torch.tensor([3e38, 3e38], dtype=f32), 1.2, 1.0),
    }
    for delta, soft_expected, hard_expected in cases.values():
        alpha = constraint_coefficient(delta, [0, 1], mode=mode, eps=0.2)
        assert torch.isfinite(alpha).all()
        expected = soft_expected if mode == "soft" else hard_expected
        assert alpha[1].item() == pytest.approx(expected)
    # Random extreme magnitudes: never NaN, soft always inside [1 - eps, 1 + eps].
    gen = torch.Generator().manual_seed(1)
    delta = torch.randn(1000, 6, generator=gen) * 10.0 ** torch.randint(
        -12, 30, (1000, 6), generator=gen
    )
    alpha = constraint_coefficient(delta, torch.randperm(6, generator=gen), mode=mode, eps=0.2)
    assert not torch.isnan(alpha).any()
    if mode == "soft":
        assert ((alpha >= 0.8 - 1e-6) & (alpha <= 1.2 + 1e-6)).all()
    else:
        assert set(alpha.unique().tolist()) <= {0.0, 1.0}
    # Non-finite input still gives no NaN.
    nan_in = torch.tensor([float("nan"), 1.0, float("inf")])
    assert not torch.isnan(constraint_coefficient(nan_in, [0, 1, 2], mode=mode)).any()


def test_alpha_has_no_gradient():
    torch.manual_seed(0)
    n_agents, obs_dim, act_dim = 3, 4, 2
    adv = AdvantageNet(obs_dim, act_dim, n_agents=n_agents, sharing="heterogeneous")
    target = copy.deepcopy(adv)
    with torch.no_grad():
        for p in adv.parameters():
            p.add_(0.1 * torch.randn_like(p))
    obs, act = torch.randn(16, n_agents, obs_dim), torch.randn(16, n_agents, act_dim)
    current = adv(obs, act)
    delta = current - target(obs, act)
    assert delta.requires_grad
    for mode in ("hard", "soft"):
        alpha = constraint_coefficient(delta, [1, 2, 0], mode=mode)
        assert not alpha.requires_grad and alpha.grad_fn is None
        # Built from alpha and a constant advantage: nothing reaches the advantage net.
        assert (alpha * torch.randn(16, n_agents)).sum().grad_fn is None
        # alpha * A(o, a): the gradient is exactly that of a constant times A, i.e. alpha itself
        # contributes none.
        params = list(adv.parameters())
        grads = torch.autograd.grad((alpha * current).sum(), params, retain_graph=True)
        const = alpha.clone()
        grads_const = torch.autograd.grad((const * current).sum(), params, retain_graph=True)
        for g, gc in zip(grads, grads_const):
            torch.testing.assert_close(g, gc)


def test_alpha_rejects_bad_order_and_args():
    d = torch.zeros(3)
    for bad in ([0, 1], [0, 1, 1], [0, 1, 3], [[0, 1, 2]]):
        with pytest.raises(ValueError):
            constraint_coefficient(d, bad)
    with pytest.raises(ValueError):
        constraint_coefficient(d, [0, 1, 2], mode="median")
    with pytest.raises(ValueError):
        constraint_coefficient(d, [0, 1, 2], eps=1.0)


# --------------------------------------------------------------------------------------------
# GAE


def _reference_gae(rewards, values, term, trunc, final, next_value, gamma, lam):
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for n in range(N):
        last = 0.0
        for t in reversed(range(T)):
            if term[t, n]:
                v_next = 0.0
            elif trunc[t, n]:
                v_next = final[t, n]
            elif t == T - 1:
                v_next = next_value[n]
            else:
                v_next = values[t + 1, n]
            delta = rewards[t, n] + gamma * v_next - values[t, n]
            ended = term[t, n] or trunc[t, n]
            last = delta if ended else delta + gamma * lam * last
            adv[t, n] = last
    return adv


def _random_rollout(seed, T=64, N=5):
    rng = np.random.default_rng(seed)
    rewards = rng.normal(size=(T, N))
    values = rng.normal(size=(T, N))
    term = rng.random((T, N)) < 0.08
    trunc = rng.random((T, N)) < 0.08
    term[T - 1, 0], trunc[T - 1, 0] = False, True  # the rollout's last step truncated
    term[T - 1, 1], trunc[T - 1, 1] = True, False  # ... terminated
    term[3, 2] = trunc[3, 2] = True  # both at once: a termination
    final = rng.normal(size=(T, N)) * 10.0
    final[~(trunc & ~term)] = np.nan  # never read there
    next_value = rng.normal(size=N)
    return rewards, values, term, trunc, final, next_value


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gae_matches_reference_loop(seed):
    rewards, values, term, trunc, final, next_value = _random_rollout(seed)
    assert (trunc & ~term).sum() > 3 and term.sum() > 3
    gamma, lam = 0.99, 0.95
    adv, ret = compute_gae(
        torch.from_numpy(rewards),
        torch.from_numpy(values),
        torch.from_numpy(term),
        torch.from_numpy(trunc),
        torch.from_numpy(next_value),
        gamma,
        lam,
        final_values=torch.from_numpy(final),
    )
    ref = _reference_gae(rewards, values, term, trunc, final, next_value, gamma, lam)
    np.testing.assert_allclose(adv.numpy(), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ret.numpy(), ref + values, rtol=1e-12, atol=1e-12)
    assert not np.isnan(adv.numpy()).any()


def test_gae_truncation_and_termination_by_hand():
    # One env, 3 steps; the episode ends at t=1, the next one starts at t=2 with V = 100.
    gamma, lam = 0.5, 0.5
    r = torch.tensor([[1.0], [2.0], [3.0]])
    v = torch.tensor([[4.0], [5.0], [100.0]])
    final = torch.tensor([[0.0], [10.0], [0.0]])
    nv = torch.tensor([7.0])
    no = torch.zeros(3, 1, dtype=torch.bool)
    ends = torch.tensor([[False], [True], [False]])
    a2 = 3.0 + 0.5 * 7.0 - 100.0  # -93.5, bootstraps from next_value
    # truncated at t=1: bootstrap from V(final obs) = 10, not from the next episode's 100
    a1 = 2.0 + 0.5 * 10.0 - 5.0  # 2.0
    a0 = 1.0 + 0.5 * 5.0 - 4.0 + 0.25 * a1  # -0.5 + 0.5
    adv, ret = compute_gae(r, v, no, ends, nv, gamma, lam, final_values=final)
    torch.testing.assert_close(adv[:, 0], torch.tensor([a0, a1, a2]))
    torch.testing.assert_close(ret, adv + v)
    # terminated at t=1: no bootstrap at all, and still no leak from t=2
    a1 = 2.0 - 5.0
    a0 = 1.0 + 0.5 * 5.0 - 4.0 + 0.25 * a1
    adv, _ = compute_gae(r, v, ends, no, nv, gamma, lam, final_values=final)
    torch.testing.assert_close(adv[:, 0], torch.tensor([a0, a1, a2]))
    # terminated AND truncated: a termination (so final values are not needed either)
    adv_both, _ = compute_gae(r, v, ends, ends, nv, gamma, lam, final_values=final)
    torch.testing.assert_close(adv_both, adv)
    adv_both, _ = compute_gae(r, v, ends, ends, nv, gamma, lam)
    torch.testing.assert_close(adv_both, adv)
    # no end: plain GAE across all three steps
    d = [1.0 + 0.5 * 5.0 - 4.0, 2.0 + 0.5 * 100.0 - 5.0, a2]
    adv, _ = compute_gae(r, v, no, no, nv, gamma, lam)
    expected = [d[0] + 0.25 * (d[1] + 0.25 * d[2]), d[1] + 0.25 * d[2], d[2]]
    torch.testing.assert_close(adv[:, 0], torch.tensor(expected))
    with pytest.raises(ValueError):
        compute_gae(r, v, no, ends, nv, gamma, lam)  # truncation without final values


def test_gae_per_agent_values_broadcast_rewards():
    rewards, values, term, trunc, final, next_value = _random_rollout(3, T=40, N=4)
    rng = np.random.default_rng(9)
    n_agents = 3
    values_a = values[:, :, None] + rng.normal(size=(40, 4, n_agents))
    final_a = final[:, :, None] + rng.normal(size=(40, 4, n_agents))
    next_a = rng.normal(size=(4, n_agents))
    adv, ret = compute_gae(
        rewards,
        torch.from_numpy(values_a),
        term,
        trunc,
        torch.from_numpy(next_a),
        0.9,
        0.8,
        final_values=torch.from_numpy(final_a),
    )
    assert adv.shape == (40, 4, n_agents)
    for k in range(n_agents):
        ref = _reference_gae(
            rewards, values_a[..., k], term, trunc, final_a[..., k], next_a[:, k], 0.9, 0.8
        )
        np.testing.assert_allclose(adv[..., k].numpy(), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ret.numpy(), adv.numpy() + values_a)


# --------------------------------------------------------------------------------------------
# networks


def test_std_parameterisation():
    actor = GaussianActor(3, 2)
    # HARL's init: log_std = std_x_coef -> sigmoid(1) * 0.5
    torch.testing.assert_close(actor.std(), torch.full((2,), 0.5 / (1 + math.exp(-1.0))))
    with torch.no_grad():
        actor.log_std.zero_()
    torch.testing.assert_close(actor.std(), torch.full((2,), 0.25))
    a2 = GaussianActor(3, 2, std_x_coef=2.0, std_y_coef=1.0, log_std_init=2.0)
    torch.testing.assert_close(a2.std(), torch.full((2,), 1.0 / (1 + math.exp(-1.0))))
    with torch.no_grad():
        a2.log_std.fill_(-4.0)  # sigmoid(-2) * 1
    torch.testing.assert_close(a2.std(), torch.full((2,), 1.0 / (1 + math.exp(2.0))))


@pytest.mark.parametrize("sharing", ["shared", "heterogeneous"])
def test_gaussian_actor_distribution(sharing):
    torch.manual_seed(0)
    n_agents, obs_dim, act_dim = 3, 5, 2
    actor = GaussianActor(obs_dim, act_dim, n_agents=n_agents, sharing=sharing)
    with torch.no_grad():
        actor.log_std.copy_(torch.randn_like(actor.log_std))
    obs = torch.randn(4, 6, n_agents, obs_dim)
    act = torch.randn(4, 6, n_agents, act_dim)
    mean, std = actor.mean(obs), actor.std().expand(4, 6, n_agents, act_dim)
    assert mean.shape == (4, 6, n_agents, act_dim)
    manual = (-((act - mean) ** 2) / (2 * std**2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
    ent = (0.5 + 0.5 * math.log(2 * math.pi) + std.log()).sum(-1)
    # What training calls: the log-probability and entropy summed over the real action entries.
    lp, en = masked_log_prob_entropy(actor.distribution(obs), act, torch.ones(act_dim))
    torch.testing.assert_close(lp, manual)
    torch.testing.assert_close(en, ent)
    mask = torch.tensor([1.0, 0.0])  # a padded second entry counts for nothing
    lp1, en1 = masked_log_prob_entropy(actor.distribution(obs), act, mask)
    manual1 = -((act - mean) ** 2) / (2 * std**2) - std.log() - 0.5 * math.log(2 * math.pi)
    torch.testing.assert_close(lp1, manual1[..., 0])
    torch.testing.assert_close(en1, (0.5 + 0.5 * math.log(2 * math.pi) + std.log())[..., 0])
    dist = actor.distribution(obs)
    torch.testing.assert_close(dist.mean, mean)
    torch.testing.assert_close(actor(obs), mean)
    assert actor.log_std.shape == (
        (n_agents, act_dim) if sharing == "heterogeneous" else (act_dim,)
    )
    # log_std receives a gradient through the log-probability
    masked_log_prob_entropy(actor.distribution(obs), act, torch.ones(act_dim))[0].sum().backward()
    assert actor.log_std.grad is not None and actor.log_std.grad.abs().sum() > 0


def test_batched_linear_equals_separate_linears():
    torch.manual_seed(0)
    n_agents, fan_in, fan_out = 4, 6, 3
    layer = BatchedLinear(n_agents, fan_in, fan_out)
    with torch.no_grad():
        layer.bias.normal_()
    x = torch.randn(2, 5, n_agents, fan_in)
    y = layer(x)
    assert y.shape == (2, 5, n_agents, fan_out)
    for k in range(n_agents):
        lin = torch.nn.Linear(fan_in, fan_out)
        with torch.no_grad():
            lin.weight.copy_(layer.weight[k].T)
            lin.bias.copy_(layer.bias[k])
        torch.testing.assert_close(y[..., k, :], lin(x[..., k, :]))
    # agent k's output depends on agent k's weights only
    y[:, :, 1].sum().backward()
    assert layer.weight.grad[[0, 2, 3]].abs().sum() == 0 and layer.weight.grad[1].abs().sum() > 0


def agent_linear(layer: BatchedLinear, k: int) -> torch.nn.Linear:
    """A standalone ``nn.Linear`` copy of agent ``k``'s layer."""
    lin = torch.nn.Linear(layer.in_features, layer.out_features)
    with torch.no_grad():
        lin.weight.copy_(layer.weight[k].T)
        lin.bias.copy_(layer.bias[k])
    return lin


def test_orthogonal_init_and_heterogeneous_mlp_equals_per_agent_loop():
    torch.manual_seed(0)
    n_agents, obs_dim = 3, 7
    layer = BatchedLinear(n_agents, 8, 5, gain=2.0)
    for k in range(n_agents):
        w = layer.weight[k].detach()  # [in, out], columns orthonormal * gain
        torch.testing.assert_close(w.T @ w, 4.0 * torch.eye(5))
    assert not torch.allclose(layer.weight[0], layer.weight[1])
    lin = make_mlp(8, 3, (16,), "tanh", last_gain=0.5)
    w = lin[0].weight.detach()  # [16, 8], columns orthonormal * 5/3
    torch.testing.assert_close(w.T @ w, (5 / 3) ** 2 * torch.eye(8))
    assert isinstance(lin[1], torch.nn.Tanh) and torch.equal(lin[0].bias, torch.zeros(16))

    net = make_mlp(obs_dim, 2, (16, 16), "relu", n_agents=n_agents)
    x = torch.randn(10, n_agents, obs_dim)
    y = net(x)
    for k in range(n_agents):
        h = x[:, k]
        for m in net:
            h = agent_linear(m, k)(h) if isinstance(m, BatchedLinear) else m(h)
        torch.testing.assert_close(y[:, k], h)


def test_agent_id_and_sharing_modes():
    x = torch.zeros(2, 3, 4)
    ids = append_agent_id(x, 3)
    assert ids.shape == (2, 3, 7)
    torch.testing.assert_close(ids[1, :, 4:], torch.eye(3))
    with pytest.raises(ValueError):
        append_agent_id(x, 2)
    torch.manual_seed(0)
    shared = AgentMLP(4, 1, n_agents=3, sharing="shared")
    assert shared.net[0].in_features == 7
    # identical observations still give different outputs per agent through the id
    out = shared(torch.ones(5, 3, 4))
    assert not torch.allclose(out[:, 0], out[:, 1])
    assert AgentMLP(4, 1, n_agents=3, agent_id=False).net[0].in_features == 4
    hetero = AgentMLP(4, 1, n_agents=3, sharing="heterogeneous")
    assert isinstance(hetero.net[0], BatchedLinear) and hetero.net[0].in_features == 4
    plain = ValueNet(4)
    assert plain(torch.randn(9, 4)).shape == (9,)
    for sharing in ("shared", "heterogeneous"):
        v = ValueNet(4, n_agents=3, sharing=sharing)
        assert v(torch.randn(2, 9, 3, 4)).shape == (2, 9, 3)
        a = AdvantageNet(4, 2, n_agents=3, sharing=sharing)
        assert a(torch.randn(9, 3, 4), torch.randn(9, 3, 2)).shape == (9, 3)
    with pytest.raises(ValueError):
        AgentMLP(4, 1, n_agents=3, sharing="mixed")
    with pytest.raises(ValueError):
        make_mlp(4, 1, activation="gelu")


def test_shared_network_with_agent_id_is_the_mlp_on_the_concatenated_one_hot():
    torch.manual_seed(0)
    for hidden in ((8,), (8, 8)):
        net = AgentMLP(4, 3, n_agents=5, sharing="shared", hidden_sizes=hidden)
        x = torch.randn(7, 2, 5, 4)
        torch.testing.assert_close(net(x), net.net(append_agent_id(x, 5)))


def test_frozen_weights_reuses_derived_tensors_only_inside_the_block():
    """Inside frozen_weights the no-grad outputs (first layer with the agent id, std,
    value-norm stats) equal fresh ones and the derived tensors are computed once; outside it
    nothing is cached, so a weight change (here by a fused Adam step, which leaves the version
    counters alone) is seen at once; grad-enabled calls inside the block still carry gradients
    to every parameter."""
    torch.manual_seed(0)
    actor = GaussianActor(4, 2, n_agents=3, sharing="shared")
    norm = ValueNorm((3,))
    norm.update(torch.randn(50, 3) * 4 + 2)
    obs, v = torch.randn(5, 3, 4), torch.randn(5, 3)

    def outputs():
        with torch.no_grad():
            return actor.mean(obs), actor.std(), norm.denormalize(v)

    def fresh():
        std = torch.sigmoid(actor.log_std / actor.std_x_coef) * actor.std_y_coef
        return (
            actor.body.net(append_agent_id(obs, 3)),
            std,
            v * norm.std.float() + norm.mean.float(),
        )

    calls = []
    first_layer = actor.body._first_layer
    actor.body._first_layer = lambda: calls.append(1) or first_layer()
    with frozen_weights():
        for _ in range(3):
            for got, want in zip(outputs(), fresh()):
                torch.testing.assert_close(got, want)
        assert len(calls) == 1
        loss = actor.mean(obs).square().sum() + actor.std().sum()
        loss.backward()
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())
    opt = torch.optim.Adam(actor.parameters(), lr=0.5, fused=True)
    opt.step()
    norm.update(torch.randn(50, 3))
    before = len(calls)
    for got, want in zip(outputs(), fresh()):
        torch.testing.assert_close(got, want)
    assert len(calls) == before + 1  # not cached outside the block


def test_advantage_net_is_mlp_on_concat():
    torch.manual_seed(0)
    a = AdvantageNet(3, 2)
    obs, act = torch.randn(6, 3), torch.randn(6, 2)
    torch.testing.assert_close(a(obs, act), a.body.net(torch.cat([obs, act], -1)).squeeze(-1))
    assert a.body.net[0].in_features == 5


# --------------------------------------------------------------------------------------------
# value normalisation


@pytest.mark.parametrize("shape", [(), (3,)])
def test_value_norm_matches_numpy_and_round_trips(shape):
    rng = np.random.default_rng(0)
    norm = ValueNorm(shape)
    batches = [rng.normal(5.0, 3.0, size=(n, 2, *shape)) for n in (1, 7, 50, 3)]
    for b in batches:
        norm.update(torch.from_numpy(b))
    flat = np.concatenate([b.reshape(-1, *shape) for b in batches])
    np.testing.assert_allclose(norm.mean.numpy(), flat.mean(0), rtol=1e-12)
    np.testing.assert_allclose(norm.var.numpy(), flat.var(0), rtol=1e-12)
    assert norm.count.item() == flat.shape[0]

    x = torch.from_numpy(rng.normal(size=(11, *shape))).float()
    y = norm.normalize(x)
    assert y.dtype == torch.float32
    expected = (x.double() - torch.tensor(flat.mean(0))) / torch.tensor(flat.std(0))
    torch.testing.assert_close(y, expected.float())
    torch.testing.assert_close(norm.denormalize(y), x)

    restored = ValueNorm(shape)
    restored.load_state_dict(copy.deepcopy(norm.state_dict()))
    torch.testing.assert_close(restored.normalize(x), y)
    assert set(norm.state_dict()) == {"mean", "var", "count"}
    # splitting the same data differently gives the same statistics
    one_shot = ValueNorm(shape)
    one_shot.update(torch.from_numpy(flat))
    torch.testing.assert_close(one_shot.mean, norm.mean)
    torch.testing.assert_close(one_shot.var, norm.var)


def test_value_norm_initial_identity_and_variance_floor():
    norm = ValueNorm(min_var=1e-2)
    x = torch.randn(5)
    torch.testing.assert_close(norm.normalize(x), x)
    norm.update(torch.full((10,), 3.0))
    assert norm.mean.item() == 3.0 and norm.var.item() == 0.0
    torch.testing.assert_close(norm.normalize(torch.tensor([3.1])), torch.tensor([1.0]))
    torch.testing.assert_close(norm.denormalize(torch.tensor([1.0])), torch.tensor([3.1]))
    with pytest.raises(ValueError):
        ValueNorm((3,)).update(torch.zeros(4, 2))
