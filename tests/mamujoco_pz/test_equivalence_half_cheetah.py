"""HalfCheetah against Gymnasium ``HalfCheetah-v5`` and Gymnasium-Robotics ``mamujoco_v1``."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from equivalence import TOL, gymnasium_robotics_mamujoco, run_against_gymnasium

from mamujoco_pz import parallel_env


@pytest.mark.parametrize("conf", ["2x3", "3x2", "6x1", None])
def test_matches_gymnasium(conf):
    gym_env = gymnasium.make("HalfCheetah-v5", max_episode_steps=250)
    diff = run_against_gymnasium("HalfCheetah", conf, gym_env, steps=1000, seed=4, max_cycles=250)
    # v5 squares the float32 action in float32 for the control cost (~5e-8 off).
    assert diff["state"] <= TOL and diff["reward"] <= TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff
    assert diff["episodes"] == 5, diff


@pytest.mark.parametrize("params", [{"ctrl_cost_weight": 0.5}, {"reset_noise_scale": 0.3}])
def test_task_params_match_gymnasium(params):
    gym_env = gymnasium.make("HalfCheetah-v5", max_episode_steps=100, **params)
    diff = run_against_gymnasium(
        "HalfCheetah", "6x1", gym_env, steps=300, seed=1, max_cycles=100, **params
    )
    assert diff["state"] <= TOL and diff["reward"] <= TOL and diff["flags"] == 0, diff


@pytest.mark.parametrize("conf", ["2x3", "6x1"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_matches_mamujoco_v1(conf, k):
    pytest.importorskip("gymnasium_robotics")
    from equivalence import run_against_mamujoco_v1

    diff = run_against_mamujoco_v1("HalfCheetah", conf, k, steps=300, seed=2)
    assert diff["shape_mismatch"] == 0, diff
    assert max(diff["obs"], diff["state"], diff["reward"]) <= TOL, diff


@pytest.mark.parametrize("k", [0, 1])
def test_3x2_follows_the_reference_rules(k):
    """3x2 is not built into mamujoco_v1: compare against its factorization of the same joints."""
    mamujoco_v1 = gymnasium_robotics_mamujoco()
    if mamujoco_v1 is None:
        pytest.skip("gymnasium_robotics not installed")
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

    (parts,), edges, globals_ = get_parts_and_edges("HalfCheetah", None)
    nodes = {n.label: n for n in parts}
    ours = parallel_env("HalfCheetah", "3x2", agent_obsk=k)
    factorization = {
        "partition": [tuple(nodes[label] for label in agent) for agent in ours.partition],
        "edges": edges,
        "globals": globals_,
    }
    ref = mamujoco_v1.parallel_env(
        "HalfCheetah", "3x2", agent_obsk=k, agent_factorization=factorization
    )
    obs, _ = ours.reset(seed=0)
    ref_obs, _ = ref.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        for a in ours.possible_agents:
            np.testing.assert_allclose(obs[a], ref_obs[a], atol=TOL, rtol=0)
        actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in ours.possible_agents}
        obs, *_ = ours.step(actions)
        ref_obs, *_ = ref.step(actions)
