"""Hopper, Walker2d, Swimmer, Reacher and Pusher against Gymnasium v5 and ``mamujoco_v1``.

- ``state()``, the team reward, terminated / truncated and the infos equal the Gymnasium v5
  env's over seeded random actions and several resets (so the reset noise streams agree).
- Per-agent observations equal ``mamujoco_v1``'s for every partition it builds, for
  ``agent_obsk`` 0, 1 and 2; our own partitions (Walker2d ``3x2``, ``6x1``) are checked against
  the reference run on the same partition through a custom ``agent_factorization``.
"""

from __future__ import annotations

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

ROBOTS = ("Hopper", "Walker2d", "Swimmer", "Reacher", "Pusher")

# (scenario, conf, max_cycles): a short time limit forces truncation resets; Hopper and
# Walker2d also terminate on their own under random actions.
GYM_CASES = (
    ("Hopper", "3x1", 20),
    ("Walker2d", "2x3", 30),
    ("Walker2d", "6x1", 30),
    ("Swimmer", "2x1", 100),
    ("Reacher", "2x1", 50),
    ("Pusher", "3p", 100),
)

# Non-default task parameters, passed to both our env and the v5 env.
PARAM_CASES = (
    ("Hopper", "3x1", {"terminate_when_unhealthy": False, "healthy_z_range": (0.9, 5.0)}),
    ("Hopper", "3x1", {"healthy_state_range": (-5.0, 5.0), "healthy_reward": 2.0}),
    ("Walker2d", "3x2", {"healthy_angle_range": (-0.5, 0.5), "ctrl_cost_weight": 0.1}),
    # Only the height can end these episodes, from below or (just after reset) from above.
    ("Walker2d", "6x1", {"healthy_z_range": (1.0, 1.252), "healthy_angle_range": (-10.0, 10.0)}),
    # Random actions tip Walker2d backwards; an upper angle bound near the reset pose ends
    # about half of the episodes at once, the lower one the others.
    ("Walker2d", "2x3", {"healthy_z_range": (0.0, 10.0), "healthy_angle_range": (-0.5, 0.002)}),
    ("Swimmer", "2x1", {"ctrl_cost_weight": 1e-2, "reset_noise_scale": 0.3}),
    ("Reacher", "2x1", {"reward_dist_weight": 2.0, "reward_control_weight": 0.5}),
    ("Pusher", "3p", {"reward_near_weight": 1.0, "reward_dist_weight": 0.5}),
)

# Partitions mamujoco_v1 builds (with the same agents and action order as ours).
REFERENCE_CASES = (
    ("Hopper", "3x1"),
    ("Walker2d", "2x3"),
    ("Swimmer", "2x1"),
    ("Reacher", "2x1"),
)
DEPTHS = (0, 1, 2)


def reference():
    pytest.importorskip("gymnasium_robotics")
    return gymnasium_robotics_mamujoco()


def make_reference(scenario: str, conf: str | None, k: int | None, **kwargs):
    mamujoco_v1 = reference()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mamujoco_v1.parallel_env(scenario, conf, agent_obsk=k, **kwargs)


def step_both(ours, ref, steps: int, seed: int, bang_bang: bool = False, reorder=None) -> dict:
    """Step our env and a reference env with the same actions; the largest differences.

    Args:
        bang_bang: Actions at the ctrlrange bounds (drives the joints fast enough that
            velocity clipping matters) instead of uniform.
        reorder: ``{agent: index array}``: compare ``ref_obs[agent][index]`` with ours.

    Returns:
        Max observation / state / reward differences, mismatched flags and shapes, episodes,
        and the largest ``|qvel|`` seen (to show clipping at 10 was exercised).
    """
    reorder = reorder or {}
    rng = np.random.default_rng(seed + 7)
    out = {"obs": 0.0, "state": 0.0, "reward": 0.0, "flags": 0, "shape": 0, "episodes": 1}
    out["max_qvel"] = 0.0

    def compare(obs, ref_obs):
        for agent in ours.possible_agents:
            r = ref_obs[agent]
            r = r[reorder[agent]] if agent in reorder else r
            if obs[agent].shape != r.shape:
                out["shape"] += 1
                continue
            out["obs"] = max(out["obs"], float(np.abs(obs[agent] - r).max(initial=0.0)))
        out["state"] = max(out["state"], float(np.abs(ours.state() - ref.state()).max()))
        out["max_qvel"] = max(out["max_qvel"], float(np.abs(ours._sim.datas[0].qvel).max()))

    obs, _ = ours.reset(seed=seed)
    ref_obs, _ = ref.reset(seed=seed)
    compare(obs, ref_obs)
    for _ in range(steps):
        actions = {}
        for a in ours.possible_agents:
            space = ours.action_space(a)
            if bang_bang:
                actions[a] = np.where(rng.random(space.shape) < 0.5, space.low, space.high)
            else:
                actions[a] = rng.uniform(space.low, space.high).astype(np.float32)
        obs, rew, term, trunc, _ = ours.step(actions)
        ref_obs, ref_rew, ref_term, ref_trunc, _ = ref.step(actions)
        compare(obs, ref_obs)
        out["reward"] = max(out["reward"], abs(rew["agent_0"] - float(ref_rew["agent_0"])))
        out["flags"] += int(term["agent_0"] != ref_term["agent_0"])
        out["flags"] += int(trunc["agent_0"] != ref_trunc["agent_0"])
        if ref_term["agent_0"] or ref_trunc["agent_0"]:
            out["episodes"] += 1
            obs, _ = ours.reset()
            ref_obs, _ = ref.reset()
            compare(obs, ref_obs)
    return out


def assert_equal_runs(diff: dict, min_episodes: int = 1) -> None:
    assert diff["shape"] == 0, diff
    assert diff["flags"] == 0, diff
    assert diff["obs"] <= TOL and diff["state"] <= TOL and diff["reward"] <= TOL, diff
    assert diff["episodes"] >= min_episodes, diff


# -- the robot tables ---------------------------------------------------------------------


@pytest.mark.parametrize("scenario", ROBOTS)
def test_joint_table_matches_model(scenario):
    """Each node's actuator drives the joint at the node's qpos / qvel address."""
    robot = get_robot(scenario)
    model = robot.model(robot.params)
    assert sorted(j.act for j in robot.joints) == list(range(model.nu))
    for j in robot.joints:
        joint_id = model.actuator_trnid[j.act, 0]
        assert model.jnt_qposadr[joint_id] == j.qpos % model.nq, j
        assert model.jnt_dofadr[joint_id] == j.qvel % model.nv, j
        if scenario != "Swimmer":  # Swimmer keeps the reference's labels rot2 / rot3
            assert model.joint(joint_id).name == j.label


def test_walker2d_partitions_documented_order():
    """Walker2d's agents drive these joints, in this action order (docstring of walker2d.py)."""
    joints = {
        "2x3": [
            ("foot_joint", "leg_joint", "thigh_joint"),
            ("foot_left_joint", "leg_left_joint", "thigh_left_joint"),
        ],
        "3x2": [
            ("leg_joint", "foot_joint"),
            ("thigh_joint", "thigh_left_joint"),
            ("leg_left_joint", "foot_left_joint"),
        ],
        "6x1": [
            ("thigh_joint",),
            ("leg_joint",),
            ("foot_joint",),
            ("thigh_left_joint",),
            ("leg_left_joint",),
            ("foot_left_joint",),
        ],
    }
    for conf, expected in joints.items():
        assert parallel_env("Walker2d", conf).partition == expected


# -- against Gymnasium v5 -----------------------------------------------------------------


@pytest.mark.parametrize(("scenario", "conf", "max_cycles"), GYM_CASES)
def test_matches_gymnasium(scenario, conf, max_cycles):
    gym_env = gymnasium.make(f"{scenario}-v5", max_episode_steps=max_cycles)
    diff = run_against_gymnasium(scenario, conf, gym_env, steps=1000, seed=5, max_cycles=max_cycles)
    assert diff["state"] <= TOL and diff["reward"] <= TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff  # infos match v5
    assert diff["episodes"] >= 5, diff


@pytest.mark.parametrize(("scenario", "conf", "params"), PARAM_CASES)
def test_task_params_match_gymnasium(scenario, conf, params):
    assert set(params) <= set(get_robot(scenario).params)
    gym_env = gymnasium.make(f"{scenario}-v5", max_episode_steps=50, **params)
    diff = run_against_gymnasium(
        scenario, conf, gym_env, steps=300, seed=2, max_cycles=50, **params
    )
    assert diff["state"] <= TOL and diff["reward"] <= TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff  # infos match v5
    assert diff["episodes"] >= 3, diff


@pytest.mark.parametrize(("scenario", "conf", "max_cycles"), GYM_CASES)
def test_infos_match_gymnasium(scenario, conf, max_cycles):
    """Same info keys at reset and step; the values of every v5 info key equal v5's."""
    ours = parallel_env(scenario, conf, max_cycles=max_cycles)
    gym_env = gymnasium.make(f"{scenario}-v5", max_episode_steps=max_cycles)
    robot = get_robot(scenario)
    keys = set(robot.dynamics.reward_keys) | set(robot.dynamics.info_keys)
    rng = np.random.default_rng(11)

    def check(info, ref_info):
        assert set(info) == keys | {"unstable"}
        for key, value in ref_info.items():
            assert abs(info[key] - float(value)) <= TOL, (key, info[key], value)

    _, infos = ours.reset(seed=4)
    _, ref_info = gym_env.reset(seed=4)
    check(infos["agent_0"], ref_info)
    step_keys = set()
    for _ in range(150):
        action = rng.uniform(gym_env.action_space.low, gym_env.action_space.high)
        action = action.astype(np.float32)
        _, _, term, trunc, infos = ours.step(ours.map_global_action_to_local_actions(action))
        _, _, ref_term, ref_trunc, ref_info = gym_env.step(action)
        step_keys |= set(ref_info)
        check(infos["agent_0"], ref_info)
        if ref_term or ref_trunc:
            _, infos = ours.reset()
            _, ref_info = gym_env.reset()
            check(infos["agent_0"], ref_info)
    assert step_keys == keys  # every v5 step info is reported, nothing more


# -- against mamujoco_v1 ------------------------------------------------------------------


@pytest.mark.parametrize("k", DEPTHS)
@pytest.mark.parametrize(("scenario", "conf"), REFERENCE_CASES)
def test_observations_match_mamujoco_v1(scenario, conf, k):
    reference()
    diff = run_against_mamujoco_v1(scenario, conf, k, steps=300, seed=k)
    assert diff["shape_mismatch"] == 0, diff
    assert diff["obs"] <= TOL and diff["state"] <= TOL and diff["reward"] <= TOL, diff


@pytest.mark.parametrize("scenario", ROBOTS)
def test_single_agent_matches_mamujoco_v1(scenario):
    """``agent_conf=None, agent_obsk=None``: one agent observing the full v5 observation.

    For Pusher this is the path on which the reference's graph code is broken: in
    ``get_parts_and_edges("Pusher", None)`` the ``partitioning is None`` branch is followed by
    ``if partitioning == "3p": ... else: raise``, so it raises "UNKNOWN partitioning config";
    ``"3p"`` itself builds the intended three agents. ``mamujoco_v1`` never calls it with None
    (no graph without ``agent_obsk``); ours builds the single agent.
    """
    ours = parallel_env(scenario, None, agent_obsk=None)
    ref = make_reference(scenario, None, None)
    assert_equal_runs(step_both(ours, ref, steps=100, seed=1))


@pytest.mark.parametrize("k", (0, 1))
def test_hopper_clipped_velocities_match_mamujoco_v1(k):
    """Hopper's agents observe qvel clipped to [-10, 10] (joints and root), as v5's state does.

    Random uniform actions do not reach |qvel| > 10 before the hopper falls, so this run keeps
    the fallen hopper going with bang-bang actions.
    """
    params = {"terminate_when_unhealthy": False}
    ours = parallel_env("Hopper", "3x1", agent_obsk=k, **params)
    ref = make_reference("Hopper", "3x1", k, **params)
    diff = step_both(ours, ref, steps=300, seed=3, bang_bang=True)
    assert_equal_runs(diff)
    assert diff["max_qvel"] > 10.0, diff


def walker2d_factorization(conf: str) -> dict:
    """Our Walker2d partition ``conf`` as a ``mamujoco_v1`` factorization of its own nodes."""
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

    parts, edges, globals_ = get_parts_and_edges("Walker2d", "2x3")
    nodes = {node.label: node for part in parts for node in part}
    partition = [
        tuple(nodes[label] for label in agent) for agent in get_robot("Walker2d").partitions[conf]
    ]
    return {"partition": partition, "edges": edges, "globals": globals_}


@pytest.mark.parametrize("k", DEPTHS)
@pytest.mark.parametrize("conf", ("2x3", "3x2", "6x1"))
def test_walker2d_partitions_follow_mamujoco_v1_rules(conf, k):
    """Our Walker2d partitions observe what the reference's rules give for the same agents.

    The reference agents observe raw joint velocities while its (and our) state clips qvel;
    random actions drive Walker2d's joints past |qvel| = 10, so both are exercised.
    """
    reference()
    ours = parallel_env("Walker2d", conf, agent_obsk=k)
    ref = make_reference("Walker2d", conf, k, agent_factorization=walker2d_factorization(conf))
    diff = step_both(ours, ref, steps=250, seed=k)
    assert_equal_runs(diff, min_episodes=2)
    assert diff["max_qvel"] > 10.0, diff


# Pusher: qpos address -> the MuJoCo joint name (the reference's node labels are unreliable).
PUSHER_JOINTS = (
    "r_shoulder_pan_joint",
    "r_shoulder_lift_joint",
    "r_upper_arm_roll_joint",
    "r_elbow_flex_joint",
    "r_forearm_roll_joint",
    "r_wrist_flex_joint",
    "r_wrist_roll_joint",
)


def pusher_entry_names(ref, agent_id: int, by_name: bool) -> list[tuple]:
    """Name each scalar of a reference agent's observation (default categories).

    With ``by_name`` the nodes of each depth are ordered by their real joint names (our rule);
    otherwise in the order the reference actually used.
    """
    names = []
    k_dict = ref.k_dicts[agent_id]
    for depth in sorted(k_dict):
        nodes = [PUSHER_JOINTS[node.qpos_ids] for node in k_dict[depth]]
        for joint in sorted(nodes) if by_name else nodes:
            names.extend((depth, joint, cat) for cat in ref.local_categories[depth])
    for cat in ref.global_categories:
        for node in ref.mujoco_globals:
            # Globals are body positions (3 values) without velocities.
            names.extend((node.label, cat, j) for j in range(3 if cat == "qpos" else 0))
    return names


@pytest.mark.parametrize("k", DEPTHS)
def test_pusher_matches_mamujoco_v1_up_to_duplicate_labels(k):
    """Pusher 3p against the reference, with its label bug handled explicitly.

    ``mamujoco_v1`` labels both ``r_shoulder_pan_joint`` and ``r_shoulder_lift_joint``
    ``"r_wrist_roll_joint"`` (copy-paste). It sorts a depth's nodes by label, so (a) the
    shoulder agent's order of pan vs lift is that of Python's set iteration (unstable), and
    (b) where lift meets another joint at the same depth it sorts as "r_wrist_roll_joint"
    (the elbow agent at k=2). Ours gives every node its MuJoCo joint name and sorts by it.
    The test names each reference entry by the real joint of its node, reorders the
    reference's observation into our by-name order and compares exactly; agents whose order
    is unaffected (the wrist always, the elbow for k < 2) need no reordering.
    """
    ours = parallel_env("Pusher", "3p", agent_obsk=k)
    ref = make_reference("Pusher", "3p", k)
    assert [[n.qpos_ids for n in part] for part in ref.agent_action_partitions] == [
        [0, 1, 2],
        [3],
        [4, 5, 6],
    ]  # "3p" builds the intended shoulder / elbow / wrist agents
    reorder = {}
    for i, agent in enumerate(ours.possible_agents):
        actual = pusher_entry_names(ref, i, by_name=False)
        wanted = pusher_entry_names(ref, i, by_name=True)
        assert set(actual) == set(wanted) and len(set(actual)) == len(actual) == len(wanted)
        reorder[agent] = np.array([actual.index(name) for name in wanted])
    identity = {a for a, idx in reorder.items() if (idx == np.arange(idx.size)).all()}
    assert "agent_2" in identity
    assert ("agent_1" in identity) == (k < 2)
    diff = step_both(ours, ref, steps=250, seed=k, reorder=reorder)
    assert_equal_runs(diff, min_episodes=2)
