"""Code written for Gymnasium-Robotics ``mamujoco_v1`` runs on ``mamujoco_v0`` after the import swap.

The per-robot equivalence tests (``tests/mamujoco_pz/test_equivalence_*.py``) compare
observations step by step. Here one piece of user code, written against the ``mamujoco_v1``
module, takes the module as a parameter and runs unchanged on both: the constructor's keyword
arguments (categories, a factorization of ``mamujoco_v1``'s own ``Node`` objects, v5 task
parameters), ``reset(seed=)``, the global-action mapping both ways, ``state()``, ``close()``.
The parts of ``mamujoco_v1``'s surface that ours lacks are strict xfails below.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from gymnasium_robotics import mamujoco_v1
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

from mamujoco_pz import mamujoco_v0  # noqa: E402

TOL = 1e-6


def user_code(mamujoco, scenario: str, conf: str | None, steps: int = 120, **kwargs) -> dict:
    """A random-action loop as a ``mamujoco_v1`` user writes it; returns what it saw."""
    env = mamujoco.parallel_env(scenario, conf, **kwargs)
    agents = list(env.possible_agents)
    seen = {
        "agents": agents,
        "obs_shapes": [env.observation_space(a).shape for a in agents],
        "act_bounds": [(env.action_space(a).low, env.action_space(a).high) for a in agents],
        "obs": [],
        "state": [],
        "rewards": [],
        "flags": [],
        "info_keys": None,
    }
    nu = sum(env.action_space(a).shape[0] for a in agents)
    rng = np.random.default_rng(1)
    obs, infos = env.reset(seed=3)
    for _ in range(steps):
        seen["obs"].append(np.concatenate([obs[a] for a in agents]))
        seen["state"].append(env.state())
        action = rng.uniform(-0.4, 0.4, nu).astype(np.float32)
        actions = env.map_global_action_to_local_actions(action)
        np.testing.assert_array_equal(env.map_local_actions_to_global_action(actions), action)
        obs, rewards, terms, truncs, infos = env.step(actions)
        seen["rewards"].append([rewards[a] for a in agents])
        seen["flags"].append([(terms[a], truncs[a]) for a in agents])
        seen["info_keys"] = sorted(infos[agents[0]])
        if any(terms.values()) or any(truncs.values()):
            obs, infos = env.reset()
    env.close()
    return seen


def assert_same_run(ours: dict, ref: dict) -> None:
    assert ours["agents"] == ref["agents"]
    assert ours["obs_shapes"] == ref["obs_shapes"]
    for (low, high), (ref_low, ref_high) in zip(ours["act_bounds"], ref["act_bounds"]):
        np.testing.assert_array_equal(low, ref_low)
        np.testing.assert_array_equal(high, ref_high)
    for key in ("obs", "state", "rewards"):
        np.testing.assert_allclose(ours[key], ref[key], atol=TOL, rtol=0, err_msg=key)
    assert ours["flags"] == ref["flags"]
    # ours has every info key of v1's step infos (plus "unstable")
    assert set(ref["info_keys"]) <= set(ours["info_keys"])


@pytest.mark.parametrize(
    ("scenario", "conf", "kwargs"),
    [
        ("HalfCheetah", "6x1", {"agent_obsk": 1}),
        ("Hopper", "3x1", {"agent_obsk": 2, "reset_noise_scale": 0.05}),  # terminates, resets
        (
            "Ant",
            "2x4",
            {
                "agent_obsk": 0,
                "local_categories": [["qpos", "qvel"]],
                "global_categories": ("qpos",),
                "ctrl_cost_weight": 0.3,
            },
        ),
        ("Walker2d", None, {"agent_obsk": None}),  # one agent, the full state
    ],
)
def test_user_code_runs_unchanged(scenario, conf, kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = user_code(mamujoco_v1, scenario, conf, **kwargs)
    ours = user_code(mamujoco_v0, scenario, conf, **kwargs)
    assert_same_run(ours, ref)
    if scenario == "Hopper":
        assert any(t for step in ours["flags"] for t, _ in step)  # a termination was exercised


def test_factorization_of_mamujoco_v1_nodes():
    """A custom partition built from ``mamujoco_v1``'s ``Node`` objects (front / back legs)."""
    (nodes,), edges, globals_ = get_parts_and_edges("HalfCheetah", None)
    by_label = {n.label: n for n in nodes}
    factorization = {
        "partition": [
            tuple(by_label[j] for j in ("bthigh", "fthigh")),
            tuple(by_label[j] for j in ("bshin", "bfoot", "fshin", "ffoot")),
        ],
        "edges": edges,
        "globals": globals_,
    }
    kwargs = {"agent_obsk": 1, "agent_factorization": factorization}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = user_code(mamujoco_v1, "HalfCheetah", "front-back", **kwargs)
    ours = user_code(mamujoco_v0, "HalfCheetah", "front-back", **kwargs)
    assert ours["obs_shapes"] != [(17,), (17,)]  # a real partition, not the full state
    assert_same_run(ours, ref)


# -- what mamujoco_v1 has and we do not --------------------------------------------------------


def episode_length(env) -> int:
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    return steps


@pytest.mark.xfail(
    strict=True,
    raises=ValueError,
    reason="mamujoco_v1 passes **kwargs to gymnasium.make, so max_episode_steps sets the episode "
    "length; mamujoco_v0 calls it max_cycles and rejects max_episode_steps as unknown",
)
def test_max_episode_steps_keyword():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env("HalfCheetah", "2x3", max_episode_steps=30)
    assert episode_length(ref) == 30
    ours = mamujoco_v0.parallel_env("HalfCheetah", "2x3", max_episode_steps=30)
    assert episode_length(ours) == 30


def _labels(env):
    return [[node.label for node in part] for part in env.agent_action_partitions]


def _global_space(env):
    return env.single_agent_env.action_space.shape


def _local_from_state(env):
    obs, _ = env.reset(seed=0)
    local = env.map_global_state_to_local_observations(env.state())
    return [np.array_equal(local[a], obs[a]) for a in env.possible_agents]


def _state_from_local(env):
    obs, _ = env.reset(seed=0)
    state = env.map_local_observations_to_global_state(obs)
    return np.isnan(state) | np.isclose(state, env.state())


# mamujoco_v1 attributes code may use, each with a use whose result must match mamujoco_v1's.
MISSING = {
    "agent_action_partitions": _labels,
    "single_agent_env": _global_space,
    "map_global_state_to_local_observations": _local_from_state,
    "map_local_observations_to_global_state": _state_from_local,
}


@pytest.mark.parametrize("attribute", list(MISSING))
@pytest.mark.xfail(strict=True, raises=AttributeError, reason="not in mamujoco_v0 (yet)")
def test_mamujoco_v1_attribute(attribute):
    use = MISSING[attribute]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = use(mamujoco_v1.parallel_env("HalfCheetah", "2x3"))
    got = use(mamujoco_v0.parallel_env("HalfCheetah", "2x3"))
    np.testing.assert_equal(got, expected)
