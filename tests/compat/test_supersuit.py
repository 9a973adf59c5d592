"""SuperSuit's vector wrappers over heterogeneous partitions, serial and multi-process.

``tests/mamujoco_pz/test_pettingzoo_api.py`` already runs every task through
``concat_vec_envs_v1(..., num_cpus=0)``; here the padded heterogeneous case is checked value by
value against the plain env, and through worker processes (``num_cpus > 0``).
"""

from __future__ import annotations

import numpy as np
import pytest

ss = pytest.importorskip("supersuit")

from mamujoco_pz import parallel_env  # noqa: E402

MAX_CYCLES = 30


def padded_vec_env(scenario: str, conf: str, num_envs: int, num_cpus: int):
    """The SuperSuit recipe from its docs: pad, convert to a vector env, concatenate copies."""
    env = parallel_env(scenario, conf, max_cycles=MAX_CYCLES)
    env = ss.pad_action_space_v0(ss.pad_observations_v0(env))
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    return ss.concat_vec_envs_v1(vec, num_envs, num_cpus=num_cpus, base_class="gymnasium")


@pytest.mark.parametrize(
    ("scenario", "conf", "num_cpus"),
    [
        ("Hopper", "3x1", 0),  # observations 8, 9, 8
        ("Hopper", "3x1", 2),
        ("Humanoid", "9|8", 2),  # observations 242, 170; actions 9, 8
        ("Ant", "2x4", 2),  # the same spaces: padding is the identity
    ],
)
def test_padded_vec_env_matches_the_plain_env(scenario, conf, num_cpus):
    """Row ``c * n_agents + i`` is agent i of copy c, equal to a plain env reset with seed c.

    Padding must add zeros after the agent's own observation, an agent must act on the first
    entries of the padded action only, and the auto-reset (at ``MAX_CYCLES`` or on termination)
    must continue each copy's seed stream as a plain ``reset()`` does.
    """
    num_envs, steps = 2, MAX_CYCLES + 10
    refs = [parallel_env(scenario, conf, max_cycles=MAX_CYCLES) for _ in range(num_envs)]
    agents = refs[0].possible_agents
    obs_dims = [refs[0].observation_space(a).shape[0] for a in agents]
    act_dims = [refs[0].action_space(a).shape[0] for a in agents]
    vec = padded_vec_env(scenario, conf, num_envs, num_cpus)
    try:
        assert vec.num_envs == num_envs * len(agents)
        assert vec.observation_space.shape == (max(obs_dims),)
        assert vec.action_space.shape == (max(act_dims),)
        obs, _ = vec.reset(seed=0)
        ref_obs = [ref.reset(seed=c)[0] for c, ref in enumerate(refs)]
        rng = np.random.default_rng(0)
        ends = 0
        for t in range(steps + 1):
            for c in range(num_envs):
                for i, a in enumerate(agents):
                    row = obs[c * len(agents) + i]
                    np.testing.assert_allclose(row[: obs_dims[i]], ref_obs[c][a], rtol=1e-12)
                    assert not row[obs_dims[i] :].any(), f"step {t}: padding of {a} is not zero"
            if t == steps:
                break
            low, high = vec.action_space.low, vec.action_space.high
            actions = rng.uniform(low, high, (vec.num_envs, *low.shape)).astype(np.float32)
            obs, rew, term, trunc, _ = vec.step(actions)
            assert np.isfinite(obs).all()
            for c, ref in enumerate(refs):
                rows = slice(c * len(agents), (c + 1) * len(agents))
                own = {a: actions[c * len(agents) + i, : act_dims[i]] for i, a in enumerate(agents)}
                ref_obs[c], ref_rew, ref_term, ref_trunc, _ = ref.step(own)
                np.testing.assert_allclose(rew[rows], [ref_rew[a] for a in agents], rtol=1e-6)
                assert list(term[rows]) == [ref_term[a] for a in agents]
                assert list(trunc[rows]) == [ref_trunc[a] for a in agents]
                if not ref.agents:  # SuperSuit reset this copy in the same step
                    ends += 1
                    ref_obs[c], _ = ref.reset()
        assert ends >= num_envs  # every copy went through at least one auto-reset
    finally:
        vec.close()


def test_padded_action_entries_are_ignored():
    """Humanoid 9|8: agent_1's ninth (padding) action entry changes nothing."""
    results = []
    for pad_value in (-0.4, 0.4):
        vec = padded_vec_env("Humanoid", "9|8", 1, 0)
        vec.reset(seed=3)
        actions = np.full((2, 9), 0.1, dtype=np.float32)
        actions[1, 8] = pad_value
        results.append(vec.step(actions)[0])
        vec.close()
    np.testing.assert_array_equal(results[0], results[1])
