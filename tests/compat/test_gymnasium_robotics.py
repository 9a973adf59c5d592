"""Code written for Gymnasium-Robotics ``mamujoco_v1`` runs on ``mamujoco_v0`` after the import swap.

The per-robot equivalence tests (``tests/mamujoco_pz/test_equivalence_*.py``) compare
observations step by step. Here one piece of user code, written against the ``mamujoco_v1``
module, takes the module as a parameter and runs unchanged on both: the constructor's keyword
arguments (categories, a factorization of ``mamujoco_v1``'s own ``Node`` objects, v5 task
parameters), ``reset(seed=)``, the global-action mapping both ways, ``state()``, ``close()``.
The rest of ``mamujoco_v1``'s surface (``max_episode_steps``, ``agent_action_partitions``,
``single_agent_env``, the state / observation mappings) is compared at the end.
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


# -- the rest of mamujoco_v1's surface ----------------------------------------------------------


def episode_length(env) -> int:
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    return steps


def test_max_episode_steps_keyword():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env("HalfCheetah", "2x3", max_episode_steps=30)
    assert episode_length(ref) == 30
    ours = mamujoco_v0.parallel_env("HalfCheetah", "2x3", max_episode_steps=30)
    assert ours.max_cycles == 30
    assert episode_length(ours) == 30
    same = mamujoco_v0.parallel_env("HalfCheetah", "2x3", max_episode_steps=30, max_cycles=30)
    assert episode_length(same) == 30
    with pytest.raises(ValueError, match=r"max_cycles=20 and max_episode_steps=30 differ"):
        mamujoco_v0.parallel_env("HalfCheetah", "2x3", max_episode_steps=30, max_cycles=20)


def _labels(env):
    return [[node.label for node in part] for part in env.agent_action_partitions]


def _global_spaces(env):
    sa = env.single_agent_env
    return [
        (space.shape, space.dtype, space.low, space.high)
        for space in (sa.action_space, sa.observation_space)
    ]


def _unwrapped_sim(env):
    env.reset(seed=0)
    u = env.single_agent_env.unwrapped
    return u.model.nq, u.model.nu, u.data.qpos.shape, np.array_equal(u.data.qpos[1:3], 0)


def _local_from_state(env):
    obs, _ = env.reset(seed=0)
    local = env.map_global_state_to_local_observations(env.state())
    return [np.array_equal(local[a], obs[a]) for a in env.possible_agents]


def _state_from_local(env):
    obs, _ = env.reset(seed=0)
    state = env.map_local_observations_to_global_state(obs)
    return np.isnan(state) | np.isclose(state, env.state())


def _local_from_random_state(env):
    """The index mapping itself: a random vector in the place of the state."""
    state = np.random.default_rng(7).normal(size=env.state().shape)
    local = env.map_global_state_to_local_observations(state)
    return [local[a] for a in env.possible_agents]


# mamujoco_v1 attributes code may use, each with a use whose result must match mamujoco_v1's.
ATTRIBUTES = {
    "agent_action_partitions": _labels,
    "single_agent_env": _global_spaces,
    "single_agent_env.unwrapped": _unwrapped_sim,
    "map_global_state_to_local_observations": _local_from_state,
    "map_local_observations_to_global_state": _state_from_local,
    "observation_mapping": _local_from_random_state,
}


@pytest.mark.parametrize("attribute", list(ATTRIBUTES))
@pytest.mark.parametrize(
    ("scenario", "conf"),
    [("HalfCheetah", "2x3"), ("Ant", "4x2"), ("Hopper", "3x1"), ("Walker2d", "2x3")],
)
def test_mamujoco_v1_attribute(attribute, scenario, conf):
    use = ATTRIBUTES[attribute]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = use(mamujoco_v1.parallel_env(scenario, conf))
    got = use(mamujoco_v0.parallel_env(scenario, conf))
    np.testing.assert_equal(got, expected)


def test_humanoid_partitions_and_mapping():
    """Humanoid 9|8: the same labels; mamujoco_v1's ``abdomen_y`` / ``abdomen_z`` nodes read each
    other's joint (docs/envs.md), so its observations hold those two joints' entries swapped."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env("Humanoid", "9|8")
    ours = mamujoco_v0.parallel_env("Humanoid", "9|8")
    assert _labels(ours) == _labels(ref)
    np.testing.assert_equal(_global_spaces(ours), _global_spaces(ref))
    for use in (_local_from_state, _state_from_local):
        np.testing.assert_equal(use(ours), use(ref))
    # Swap the state entries of the two joints (qpos, qvel, qfrc_actuator): then equal.
    m = ours.model
    y, z = (m.joint(name) for name in ("abdomen_y", "abdomen_z"))
    skip, nq, nv = 2, m.nq, m.nv
    qfrc = nq - skip + nv + 10 * (m.nbody - 1) + 6 * (m.nbody - 1) - 6  # qfrc_actuator[6:]
    swap = np.arange(ours.state_space.shape[0])
    for a, b in (
        (y.qposadr[0] - skip, z.qposadr[0] - skip),
        (nq - skip + y.dofadr[0], nq - skip + z.dofadr[0]),
        (qfrc + y.dofadr[0], qfrc + z.dofadr[0]),
    ):
        swap[[a, b]] = swap[[b, a]]
    state = np.random.default_rng(7).normal(size=ours.state_space.shape)
    got = ours.map_global_state_to_local_observations(state)
    plain = ref.map_global_state_to_local_observations(state)
    swapped = ref.map_global_state_to_local_observations(state[swap])
    for a in ours.possible_agents:
        assert not np.array_equal(got[a], plain[a])
        np.testing.assert_array_equal(got[a], swapped[a])


def test_single_agent_env_is_a_view_of_our_simulation():
    env = mamujoco_v0.parallel_env("Hopper", "3x1")
    sa = env.single_agent_env
    assert sa.unwrapped is sa and sa.model is env.model
    assert sa.observation_space == env.state_space
    env.reset(seed=0)
    env.step(env.map_global_action_to_local_actions(np.full(3, 0.5)))
    np.testing.assert_array_equal(sa.data.ctrl, np.full(3, 0.5))
    np.testing.assert_array_equal(sa.data.qvel[1:], env.state()[-5:].clip(-10, 10))
    assert sa.action_space.contains(
        env.map_local_actions_to_global_action(
            {a: env.action_space(a).sample() for a in env.possible_agents}
        ).astype(np.float32)
    )
    with pytest.raises(AttributeError):
        sa.model = None
    with pytest.raises(AttributeError):
        env.single_agent_env = None


def test_observations_outside_the_state():
    """qfrc_actuator is not in HalfCheetah-v5's observation: mamujoco_v1 gathers wrong entries
    (its index 0) and fails on the way back; ours refuses both ways, naming the agents."""
    kwargs = {"local_categories": [["qpos", "qvel", "qfrc_actuator"], ["qpos"]]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env("HalfCheetah", "2x3", **kwargs)
    assert _local_from_state(ref) == [False, False]
    obs, _ = ref.reset(seed=0)
    with pytest.raises(AssertionError, match="doubly defined"):
        ref.map_local_observations_to_global_state(obs)
    ours = mamujoco_v0.parallel_env("HalfCheetah", "2x3", **kwargs)
    obs, _ = ours.reset(seed=0)
    match = r"agent_0 \(3: qfrc_actuator.*agent_1 .*not part of the state"
    with pytest.raises(ValueError, match=match):
        ours.map_global_state_to_local_observations(ours.state())
    with pytest.raises(ValueError, match=match):
        ours.map_local_observations_to_global_state(obs)


def test_gym_env_argument():
    assert episode_length(mamujoco_v0.parallel_env("Hopper", "3x1", gym_env=None)) > 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_env = mamujoco_v1.parallel_env("Hopper", "3x1").single_agent_env
    with pytest.raises(ValueError, match=r"gym_env is not supported.*agent_factorization"):
        mamujoco_v0.parallel_env("Hopper", "3x1", gym_env=gym_env)


def test_clipped_state_entries():
    """Walker2d-v5 clips velocities to [-10, 10] in its observation (the state); the agents observe
    them unclipped (as in mamujoco_v1, which maps them onto the state's entries regardless)."""
    ours = mamujoco_v0.parallel_env("Walker2d", "2x3")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env("Walker2d", "2x3")
    results = []
    for env in (ours, ref):
        obs, _ = env.reset(seed=0)
        obs = {a: o.copy() for a, o in obs.items()}
        for o in obs.values():
            o[-3] = 50.0  # the torso's x velocity, which both agents observe
        state = env.map_local_observations_to_global_state(obs)
        local = env.map_global_state_to_local_observations(state)
        results.append((state, local))
    (state, local), (ref_state, ref_local) = results
    assert state[8] == 10.0 and ref_state[8] == 50.0  # ours is the v5 observation: clipped
    np.testing.assert_array_equal(np.delete(state, 8), np.delete(ref_state, 8))
    for a in ours.possible_agents:
        assert local[a][-3] == 10.0  # gathered from the state: the clipped value
        np.testing.assert_array_equal(np.delete(local[a], -3), np.delete(ref_local[a], -3))


def test_ant_contact_force_range():
    """Ant's agents observe contact forces clipped to [-1, 1] (as mamujoco_v1's), the state clips
    them to ``contact_force_range``: the same entries at the default range only."""
    env = mamujoco_v0.parallel_env("Ant", "4x2")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(env.map_local_observations_to_global_state(obs), env.state())
    env = mamujoco_v0.parallel_env("Ant", "4x2", contact_force_range=(-2.0, 2.0))
    with pytest.raises(ValueError, match=r"agent_0 \(24: cfrc_ext_clip1.*not part of the state"):
        env.map_global_state_to_local_observations(env.state())
