"""Ant, Humanoid and HumanoidStandup against Gymnasium v5 and Gymnasium-Robotics ``mamujoco_v1``.

- ``state()``, team reward and terminated / truncated equal the v5 env over 1000 seeded random
  steps with several resets (short time limit; Ant and Humanoid also terminate), also with
  non-default task parameters; the infos equal v5's, with the same keys at reset and step.
- Per-agent observations equal ``mamujoco_v1`` for k = 0, 1, 2. Partitions the reference does
  not name (Ant ``8x1``, Humanoid ``17x1``) are compared through its ``agent_factorization``.
- The reference swaps the qpos / qvel addresses of Humanoid's ``abdomen_y`` and ``abdomen_z``
  nodes; ours observe their own joints (``test_joint_addresses``). The Humanoid comparisons
  therefore build the reference from its own nodes with the addresses of the joints they name.
"""

from __future__ import annotations

import types
import warnings

import gymnasium
import numpy as np
import pytest
from equivalence import (
    TOL,
    gymnasium_robotics_mamujoco,
    run_against_gymnasium,
    run_against_mamujoco_v1,
)

from mamujoco_pz import parallel_env
from mamujoco_pz.robots import get_robot
from mamujoco_pz.simulator import BatchSimulator

ROBOTS = ("Ant", "Humanoid", "HumanoidStandup")
MULTI_CONF = {"Ant": "4x2", "Humanoid": "9|8", "HumanoidStandup": "9|8"}


def _gym(scenario: str, max_episode_steps: int, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gymnasium.make(f"{scenario}-v5", max_episode_steps=max_episode_steps, **kwargs)


def _reference():
    ref = gymnasium_robotics_mamujoco()
    if ref is None:
        pytest.skip("gymnasium_robotics is not installed")
    return ref


def _joint_name(scenario: str, label: str) -> str:
    # Ant's nodes are named as in mamujoco_v1 (hip1); the model's joints are hip_1.
    return f"{label[:-1]}_{label[-1]}" if scenario == "Ant" else label


# -- the joint table ------------------------------------------------------------------------------


@pytest.mark.parametrize("scenario", ROBOTS)
def test_joint_addresses(scenario):
    """Every node reads the qpos / qvel of the joint it names and drives that joint's actuator."""
    env = parallel_env(scenario, None)
    m = env.model
    for joint in get_robot(scenario).joints:
        jid = m.joint(_joint_name(scenario, joint.label)).id
        assert joint.qpos % m.nq == m.jnt_qposadr[jid], joint.label
        assert joint.qvel % m.nv == m.jnt_dofadr[jid], joint.label
        assert m.actuator_trnid[joint.act, 0] == jid, joint.label


@pytest.mark.parametrize(
    ("scenario", "conf", "agents"),
    [
        ("Ant", "8x1", ["hip1", "ankle1", "hip2", "ankle2", "hip3", "ankle3", "hip4", "ankle4"]),
        ("Humanoid", "17x1", None),
        ("HumanoidStandup", "17x1", None),
    ],
)
def test_one_joint_per_agent_order(scenario, conf, agents):
    """Ant 8x1 follows the reference's leg order; Humanoid 17x1 the actuator order."""
    env = parallel_env(scenario, conf)
    if agents is None:
        m = env.model
        agents = [m.joint(m.actuator_trnid[i, 0]).name for i in range(m.nu)]
    assert [p for (p,) in env.partition] == agents


@pytest.mark.parametrize("scenario", ROBOTS)
def test_batched_dynamics_equal_one_copy_each(scenario):
    """Reward, parts, infos and termination of a 3-copy batch equal those of each copy alone."""
    robot = get_robot(scenario)
    p = parallel_env(scenario, None).params
    model = robot.model(p)
    rng = np.random.default_rng(0)
    n = 3
    batch = BatchSimulator(model, n, robot.frame_skip, True)
    singles = [BatchSimulator(model, 1, robot.frame_skip, True) for _ in range(n)]
    dyn = robot.dynamics
    for i in range(n):
        qpos, qvel = dyn.reset_state(rng, batch.init_qpos.copy(), batch.init_qvel.copy(), p)
        batch.set_state(i, qpos, qvel)
        singles[i].set_state(0, qpos, qvel)
    for _ in range(30):
        ctrl = rng.uniform(*model.actuator_ctrlrange.T, size=(n, model.nu))
        before = dyn.pre_step(batch, p)
        batch.step(ctrl)
        reward, parts, infos = dyn.reward(batch, before, ctrl, p)
        term = dyn.terminated(batch, p)
        for i, sim in enumerate(singles):
            one_before = dyn.pre_step(sim, p)
            sim.step(ctrl[i : i + 1])
            r, one_parts, one_infos = dyn.reward(sim, one_before, ctrl[i : i + 1], p)
            assert reward[i] == r[0]
            assert {k: v[i] for k, v in parts.items()} == {k: v[0] for k, v in one_parts.items()}
            assert {k: v[i] for k, v in infos.items()} == {k: v[0] for k, v in one_infos.items()}
            one_term = dyn.terminated(sim, p)
            assert (term is None) == (one_term is None)
            assert term is None or term[i] == one_term[0]


# -- Gymnasium v5 ---------------------------------------------------------------------------------


@pytest.mark.parametrize("scenario", ROBOTS)
def test_matches_gymnasium(scenario):
    max_cycles = 100
    gym_env = _gym(scenario, max_cycles)
    diff = run_against_gymnasium(
        scenario, MULTI_CONF[scenario], gym_env, steps=1000, seed=3, max_cycles=max_cycles
    )
    # Gymnasium computes Ant's control cost on the float32 action in float32 (~1e-7 off).
    assert diff["state"] < TOL and diff["reward"] < TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff  # infos match v5
    assert diff["episodes"] >= 10, diff
    if scenario != "HumanoidStandup":  # it never terminates; the others must, here
        assert diff["episodes"] > 11, diff


@pytest.mark.parametrize(
    ("scenario", "kwargs"),
    [
        (
            "Ant",
            {
                "contact_force_range": (-0.5, 0.3),
                "main_body": "torso",
                "healthy_z_range": (0.3, 0.9),
            },
        ),
        ("Ant", {"terminate_when_unhealthy": False, "include_cfrc_ext_in_observation": False}),
        ("Humanoid", {"terminate_when_unhealthy": False, "contact_cost_range": (0.0, 1e-3)}),
        # The torso starts near z = 1.4: above this range at first, then below it.
        ("Humanoid", {"terminate_when_unhealthy": False, "healthy_z_range": (1.1, 1.38)}),
        ("Humanoid", {"include_cinert_in_observation": False, "forward_reward_weight": 2.0}),
        (
            "HumanoidStandup",
            {"impact_cost_range": (0.0, 1e-4), "include_cvel_in_observation": False},
        ),
    ],
)
def test_matches_gymnasium_with_params(scenario, kwargs):
    max_cycles = 60
    gym_env = _gym(scenario, max_cycles, **kwargs)
    diff = run_against_gymnasium(
        scenario, None, gym_env, steps=240, seed=5, max_cycles=max_cycles, **kwargs
    )
    assert diff["state"] < TOL and diff["reward"] < TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff  # infos match v5


@pytest.mark.parametrize("scenario", ROBOTS)
def test_infos_match_gymnasium(scenario):
    """Reward parts and scalar infos equal v5's; keys are the same at reset and at step."""
    ours = parallel_env(scenario, MULTI_CONF[scenario], max_cycles=40)
    gym_env = _gym(scenario, 40)
    rng = np.random.default_rng(11)
    _, infos = ours.reset(seed=2)
    _, ref_info = gym_env.reset(seed=2)
    keys, at_reset = set(infos["agent_0"]), True
    for step in range(60):
        info = infos["agent_0"]
        assert set(info) == keys
        # v5 has no velocities or reward parts at reset, and vector tendon infos we omit.
        common = [k for k in info if k in ref_info and np.ndim(ref_info[k]) == 0]
        assert len(common) >= (3 if at_reset else 6)
        for k in common:
            assert abs(info[k] - float(ref_info[k])) < TOL, (step, k)
        action = rng.uniform(gym_env.action_space.low, gym_env.action_space.high)
        *_, infos = ours.step(ours.map_global_action_to_local_actions(action))
        _, _, ref_term, ref_trunc, ref_info = gym_env.step(action)
        at_reset = bool(ref_term or ref_trunc)
        if at_reset:
            _, infos = ours.reset()
            _, ref_info = gym_env.reset()


# -- mamujoco_v1 ----------------------------------------------------------------------------------

ANT_CONFS = ("2x4", "2x4d", "4x2")


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("conf", ANT_CONFS)
def test_ant_matches_mamujoco_v1(conf, k):
    _reference()
    diff = run_against_mamujoco_v1("Ant", conf, k, steps=300)
    assert diff["shape_mismatch"] == 0, diff
    assert diff["obs"] < TOL and diff["state"] < TOL and diff["reward"] < TOL, diff


def _reference_nodes(scenario: str, conf: str):
    """The reference's nodes, edges and globals, each node reading the joint it names."""
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

    parts, edges, globals_ = get_parts_and_edges(scenario, conf)
    model = parallel_env(scenario, None).model
    for node in (n for part in parts for n in part):
        jid = model.joint(_joint_name(scenario, node.label)).id
        node.qpos_ids = int(model.jnt_qposadr[jid]) - model.nq
        node.qvel_ids = int(model.jnt_dofadr[jid]) - model.nv
    return parts, edges, globals_


def _factorized_reference(scenario: str, conf: str, k: int, ours):
    """``mamujoco_v1`` with the reference's (address-corrected) nodes grouped as our agents."""
    mamujoco_v1 = _reference()
    parts, edges, globals_ = _reference_nodes(scenario, "4x2" if scenario == "Ant" else "9|8")
    by_label = {n.label: n for part in parts for n in part}
    partition = [tuple(by_label[label] for label in agent) for agent in ours.partition]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # agent_conf must not be None, or the reference ignores the factorization.
        return mamujoco_v1.parallel_env(
            scenario,
            conf,
            agent_obsk=k,
            agent_factorization={"partition": partition, "edges": edges, "globals": globals_},
        )


def _compare(ours, ref, steps: int, seed: int) -> dict[str, float]:
    """Largest observation / state / reward differences over seeded random steps."""
    rng = np.random.default_rng(seed + 999)
    diff = {"obs": 0.0, "state": 0.0, "reward": 0.0}

    def compare(obs, ref_obs):
        for agent in ours.possible_agents:
            assert obs[agent].shape == ref_obs[agent].shape, agent
            diff["obs"] = max(diff["obs"], float(np.abs(obs[agent] - ref_obs[agent]).max()))
        diff["state"] = max(diff["state"], float(np.abs(ours.state() - ref.state()).max()))

    obs, _ = ours.reset(seed=seed)
    ref_obs, _ = ref.reset(seed=seed)
    compare(obs, ref_obs)
    for _ in range(steps):
        actions = {
            a: rng.uniform(ours.action_space(a).low, ours.action_space(a).high).astype(np.float32)
            for a in ours.possible_agents
        }
        obs, rewards, terms, truncs, _ = ours.step(actions)
        ref_obs, ref_rewards, ref_terms, ref_truncs, _ = ref.step(actions)
        compare(obs, ref_obs)
        diff["reward"] = max(diff["reward"], abs(rewards["agent_0"] - ref_rewards["agent_0"]))
        assert terms["agent_0"] == ref_terms["agent_0"]
        if terms["agent_0"] or truncs["agent_0"] or ref_truncs["agent_0"]:
            obs, _ = ours.reset()
            ref_obs, _ = ref.reset()
            compare(obs, ref_obs)
    return diff


FACTORIZED = [
    ("Ant", "8x1"),
    ("Humanoid", "9|8"),
    ("Humanoid", "17x1"),
    ("HumanoidStandup", "9|8"),
    ("HumanoidStandup", "17x1"),
]


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize(("scenario", "conf"), FACTORIZED)
def test_matches_factorized_mamujoco_v1(scenario, conf, k):
    ours = parallel_env(scenario, conf, agent_obsk=k)
    ref = _factorized_reference(scenario, conf, k, ours)
    diff = _compare(ours, ref, steps=300, seed=k)
    assert diff["obs"] < TOL and diff["state"] < TOL and diff["reward"] < TOL, diff


@pytest.mark.parametrize("k", [0, 1])
@pytest.mark.parametrize("scenario", ["Humanoid", "HumanoidStandup"])
def test_unmodified_mamujoco_v1_swaps_abdomen_y_and_z(scenario, k):
    """The unmodified reference's ``9|8`` observations are ours on data with abdomen y / z swapped.

    That is, ours differ from it only where it reads ``abdomen_z`` for ``abdomen_y`` and back.
    """
    mamujoco_v1 = _reference()
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import build_obs, get_parts_and_edges

    ours = parallel_env(scenario, "9|8", agent_obsk=k)
    m = ours.model
    y, z = (m.joint(name).id for name in ("abdomen_y", "abdomen_z"))
    nodes = {n.label: n for part in get_parts_and_edges(scenario, "9|8")[0] for n in part}
    if nodes["abdomen_y"].qpos_ids % m.nq == m.jnt_qposadr[y]:
        pytest.skip("this mamujoco_v1 reads abdomen_y's own address")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env(scenario, "9|8", agent_obsk=k)
    data = ref.single_agent_env.unwrapped.data

    def swapped(values: np.ndarray, a: int, b: int) -> np.ndarray:
        out = values.copy()
        out[[a, b]] = out[[b, a]]
        return out

    rng = np.random.default_rng(k)
    obs, _ = ours.reset(seed=4)
    ref.reset(seed=4)
    for _ in range(20):
        fake = types.SimpleNamespace(
            qpos=swapped(data.qpos, m.jnt_qposadr[y], m.jnt_qposadr[z]),
            qvel=swapped(data.qvel, m.jnt_dofadr[y], m.jnt_dofadr[z]),
            qfrc_actuator=swapped(data.qfrc_actuator, m.jnt_dofadr[y], m.jnt_dofadr[z]),
            cinert=data.cinert,
            cvel=data.cvel,
            cfrc_ext=data.cfrc_ext,
        )
        for i, agent in enumerate(ours.possible_agents):
            expected = build_obs(
                fake,
                ref.k_dicts[i],
                ref.local_categories,
                ref.mujoco_globals,
                ref.global_categories,
            )
            np.testing.assert_array_equal(obs[agent], expected)
        actions = {
            a: rng.uniform(ours.action_space(a).low, ours.action_space(a).high)
            for a in ours.possible_agents
        }
        obs, _, terms, truncs, _ = ours.step(actions)
        ref.step(actions)
        if terms["agent_0"] or truncs["agent_0"]:
            break
