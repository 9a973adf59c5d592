"""The generated robots: ManyAgentSwimmer, ManyAgentAnt (any ``NxM``) and CoupledHalfCheetah.

- Our generated models equal the ones Gymnasium-Robotics builds (every compiled array but names).
- ``state()``, reward and terminated / truncated equal ``Swimmer-v5`` / ``Ant-v5`` loaded with
  the reference's generated XML over 1000 seeded random steps with resets.
- Swimmer observations equal ``mamujoco_v1``'s for k = 0, 1, 2.
- ManyAgentAnt: ``mamujoco_v1`` reads the wrong qpos / qvel addresses for every segment but the
  last and its inter-segment hyper-edges are one-way. The tests state the correct behaviour, show
  that the reference fails it, compare with the reference exactly where its bugs do not reach
  (state, reward, globals, the last segment's agent at k = 0), and compare all observations with
  the reference's own machinery (``build_obs``) run on corrected nodes.
- CoupledHalfCheetah: the reference crashes on current MuJoCo (sparse ``ten_J``) and its agent 0
  observes cheetah 1; ours observes its own cheetah. Compared with the reference env patched to
  read the dense Jacobian and with corrected nodes; rewards are checked by hand.
"""

from __future__ import annotations

import os
import time
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
from equivalence import (
    TOL,
    gymnasium_robotics_mamujoco,
    run_against_gymnasium,
    run_against_mamujoco_v1,
)

from mamujoco_pz import parallel_env
from mamujoco_pz.graph import joints_at_distance, resolve
from mamujoco_pz.robots import (
    coupled_half_cheetah,
    generated_assets,
    get_robot,
    many_agent_ant,
    many_agent_swimmer,
)

SWIMMER_CONFS = ("2x1", "4x2", "10x2")
ANT_CONFS = ("2x1", "3x1")
ANT_CORRECTED_CONFS = ("2x1", "3x1", "2x2")
KS = (0, 1, 2)
ANT_GLOBALS = 11  # free root: qpos[2:7], qvel[0:6]


def _reference():
    ref = gymnasium_robotics_mamujoco()
    if ref is None:
        pytest.skip("gymnasium_robotics is not installed")
    return ref


def _segments(conf: str) -> int:
    n, m = conf.split("x")
    return int(n) * int(m)


def _reference_xml(kind: str, n_segs: int, directory) -> str:
    """The XML Gymnasium-Robotics generates for ``n_segs`` segments, written under ``directory``."""
    _reference()
    from gymnasium_robotics.envs.multiagent_mujoco import many_segment_ant, many_segment_swimmer

    gen = {"swimmer": many_segment_swimmer, "ant": many_segment_ant}[kind].gen_asset
    path = os.path.join(str(directory), f"{kind}_{n_segs}.xml")
    gen(n_segs=n_segs, asset_path=path)
    return path


def _model_differences(ours: mujoco.MjModel, ref: mujoco.MjModel) -> list[str]:
    """Names of the compiled fields that differ (names, and the buffer sizes they change, aside)."""
    skip = ("name_", "names", "paths", "text_data", "signature", "nnames", "npaths", "nbuffer")
    out = []
    for field in dir(ref):
        if field.startswith("_") or field.startswith(skip):
            continue
        a, b = getattr(ours, field), getattr(ref, field)
        if isinstance(b, np.ndarray):
            if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                out.append(field)
        elif isinstance(b, (int, float)) and a != b:
            out.append(field)
    for group in ("opt", "stat"):
        for field in dir(getattr(ref, group)):
            a, b = getattr(getattr(ours, group), field), getattr(getattr(ref, group), field)
            skipped = field.startswith("_") or callable(b)
            if not skipped and not np.array_equal(np.asarray(a), np.asarray(b)):
                out.append(f"{group}.{field}")
    return out


def _gym(scenario: str, xml_file: str, max_episode_steps: int):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gymnasium.make(scenario, xml_file=xml_file, max_episode_steps=max_episode_steps)


def _random_actions(env, rng) -> dict[str, np.ndarray]:
    return {
        a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
        for a in env.possible_agents
    }


# -- agent_conf ------------------------------------------------------------------------------------


@pytest.mark.parametrize("module", [many_agent_swimmer, many_agent_ant])
@pytest.mark.parametrize("conf", ["1x1", "3x2", "10x2", "7x1"])
def test_partition_is_generated(module, conf):
    """Any NxM builds a robot whose partitions hold that conf: N agents of M segments each."""
    robot = module.robot(conf)
    n, m = (int(x) for x in conf.split("x"))
    agents = robot.partitions[conf]
    assert len(agents) == n
    per_segment = 1 if module is many_agent_swimmer else 4
    assert all(len(agent) == m * per_segment for agent in agents)
    assert sorted(label for agent in agents for label in agent) == sorted(
        j.label for j in robot.joints
    )
    env = parallel_env(robot.name, conf)
    assert env.model.nu == n * m * per_segment
    assert env.possible_agents == [f"agent_{i}" for i in range(n)]


@pytest.mark.parametrize("scenario", ["ManyAgentSwimmer", "ManyAgentAnt", "ManySegmentSwimmer"])
@pytest.mark.parametrize(
    "conf", ["10x", "x2", "0x3", "3x0", "2x2x2", "a x b", "2*3", "", "-1x2", None]
)
def test_malformed_conf_is_rejected(scenario, conf):
    with pytest.raises(ValueError, match=r"expected 'NxM' with integers N, M >= 1"):
        parallel_env(scenario, conf)


def test_models_are_generated_in_memory_and_quickly():
    """No files appear while models are generated, and a new size compiles fast."""
    package = os.path.dirname(generated_assets.__file__)
    before = {d: set(os.listdir(d)) for d in (package, os.path.dirname(package), os.getcwd())}
    generated_assets._compiled.cache_clear()
    start = time.perf_counter()
    env = parallel_env("ManyAgentSwimmer", "10x2")
    parallel_env("ManyAgentAnt", "3x1")
    elapsed = time.perf_counter() - start
    assert {d: set(os.listdir(d)) for d in before} == before
    assert elapsed < 1.0, f"building two generated envs took {elapsed:.2f} s"
    # Each env owns its model: editing one does not leak into the cache.
    env.model.body_mass[1] += 1.0
    assert parallel_env("ManyAgentSwimmer", "10x2").model.body_mass[1] != env.model.body_mass[1]


# -- models ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_segs", [2, 3, 8, 20])
def test_swimmer_model_equals_reference(n_segs, tmp_path):
    ref = mujoco.MjModel.from_xml_path(_reference_xml("swimmer", n_segs, tmp_path))
    ours = generated_assets.many_segment_swimmer(n_segs)
    assert _model_differences(ours, ref) == []
    assert ours.nu == n_segs


def test_two_segment_swimmer_is_gymnasium_swimmer():
    ref = gymnasium.make("Swimmer-v5").unwrapped.model
    assert _model_differences(generated_assets.many_segment_swimmer(2), ref) == []


def test_one_segment_swimmer():
    """1x1 (the reference's generator repeats the joint name rot0 and fails): one actuated link."""
    env = parallel_env("ManyAgentSwimmer", "1x1")
    assert (env.model.nu, env.model.njnt, env.model.nbody) == (1, 4, 3)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, rewards, *_ = env.step({"agent_0": np.ones(1, np.float32)})
    assert obs["agent_0"].shape == (2,) and np.isfinite(rewards["agent_0"])


@pytest.mark.parametrize("n_segs", [1, 2, 3, 6])
def test_ant_model_equals_reference(n_segs, tmp_path):
    ref = mujoco.MjModel.from_xml_path(_reference_xml("ant", n_segs, tmp_path))
    ours = generated_assets.many_segment_ant(n_segs)
    assert _model_differences(ours, ref) == []
    for s in range(n_segs):
        assert ours.body(generated_assets.ant_body_ids(s)["torso"]).name == f"torso_{s}"


def test_coupled_model_equals_reference_asset():
    _reference()
    from gymnasium_robotics.envs.multiagent_mujoco import coupled_half_cheetah as ref_module

    path = os.path.join(os.path.dirname(ref_module.__file__), "assets", "coupled_half_cheetah.xml")
    ref = mujoco.MjModel.from_xml_path(path)
    assert _model_differences(generated_assets.coupled_half_cheetah(), ref) == []


# -- against Gymnasium v5 --------------------------------------------------------------------------


@pytest.mark.parametrize("conf", SWIMMER_CONFS)
def test_swimmer_matches_gymnasium(conf, tmp_path):
    gym_env = _gym("Swimmer-v5", _reference_xml("swimmer", _segments(conf), tmp_path), 300)
    diff = run_against_gymnasium(
        "ManyAgentSwimmer", conf, gym_env, steps=1000, seed=3, max_cycles=300
    )
    assert diff["state"] <= TOL and diff["reward"] <= TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff  # infos match v5
    assert diff["episodes"] >= 4


@pytest.mark.parametrize("conf", ANT_CONFS)
def test_ant_matches_gymnasium(conf, tmp_path):
    gym_env = _gym("Ant-v5", _reference_xml("ant", _segments(conf), tmp_path), 200)
    diff = run_against_gymnasium("ManyAgentAnt", conf, gym_env, steps=1000, seed=5, max_cycles=200)
    # Gymnasium takes the control cost in float32 (the action's dtype): ~1e-7 off ours.
    assert diff["state"] <= TOL and diff["reward"] <= TOL and diff["flags"] == 0, diff
    assert diff["info"] <= TOL and diff["info_keys"] >= 2, diff  # infos match v5
    assert diff["episodes"] >= 5


@pytest.mark.parametrize("scenario", ["ManyAgentSwimmer", "ManyAgentAnt"])
def test_infos_have_the_same_keys_at_reset_and_step(scenario):
    env = parallel_env(scenario, "2x1")
    _, infos = env.reset(seed=0)
    _, _, _, _, step_infos = env.step(_random_actions(env, np.random.default_rng(0)))
    assert set(infos["agent_0"]) == set(step_infos["agent_0"])
    qpos = env._sim.datas[0].qpos
    assert step_infos["agent_0"]["x_position"] == qpos[0]
    assert step_infos["agent_0"]["distance_from_origin"] == pytest.approx(np.hypot(*qpos[:2]))


# -- ManyAgentSwimmer against mamujoco_v1 ----------------------------------------------------------


@pytest.mark.parametrize("k", KS)
@pytest.mark.parametrize("conf", SWIMMER_CONFS)
def test_swimmer_matches_mamujoco_v1(conf, k):
    _reference()
    diff = run_against_mamujoco_v1(
        "ManyAgentSwimmer", conf, k, steps=250, seed=k, ref_scenario="ManySegmentSwimmer"
    )
    assert diff["shape_mismatch"] == 0, diff
    assert max(diff["obs"], diff["state"], diff["reward"]) <= TOL, diff


# -- ManyAgentAnt against mamujoco_v1 --------------------------------------------------------------


def _ant_reference(conf: str, k: int, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _reference().parallel_env("ManySegmentAnt", conf, agent_obsk=k, **kwargs)


def _corrected_ant_factorization(conf: str) -> dict:
    """The reference's own nodes for ``conf`` with the two bugs fixed: each node reads its own
    joint, and segments share their hip nodes (two-way edges). Each agent lists its segments'
    nodes in the reference's action layout (``hip2, ankle2, hip1, ankle1``: see the module)."""
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import HyperEdge, Node

    n_agents, per_agent = generated_assets.parse_agent_conf("ManyAgentAnt", conf)
    n_segs = n_agents * per_agent

    def clip(_body, x):
        return np.clip(x, -1, 1).tolist()

    nodes, edges = [], []
    for s in range(n_segs):
        b = generated_assets.ant_body_ids(s)
        bodies = {
            "hip1": (b["torso"], b["leg1"]),
            "ankle1": (b["leg1"], b["thigh1"], b["shin1"]),
            "hip2": (b["torso"], b["leg2"]),
            "ankle2": (b["leg2"], b["thigh2"], b["shin2"]),
        }
        seg = {
            name: Node(
                f"{name}_{s}",
                7 + 4 * s + k,
                6 + 4 * s + k,
                4 * s + k,
                bodies=bodies[name],
                body_fn=clip,
            )
            for k, name in enumerate(("hip1", "ankle1", "hip2", "ankle2"))
        }
        edges += [
            HyperEdge(seg["ankle1"], seg["hip1"]),
            HyperEdge(seg["ankle2"], seg["hip2"]),
            HyperEdge(seg["hip1"], seg["hip2"]),
        ]
        if s:
            prev = nodes[-1]
            edges.append(HyperEdge(prev["hip1"], prev["hip2"], seg["hip1"], seg["hip2"]))
        nodes.append(seg)
    _, _, free = _ant_reference_graph(conf)
    partition = [
        tuple(
            nodes[s][name]
            for s in range(a * per_agent, (a + 1) * per_agent)
            for name in ("hip2", "ankle2", "hip1", "ankle1")
        )
        for a in range(n_agents)
    ]
    return {"partition": partition, "edges": edges, "globals": free}


def _ant_reference_graph(conf: str):
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

    return get_parts_and_edges("ManySegmentAnt", conf)


@pytest.mark.parametrize("k", KS)
@pytest.mark.parametrize("conf", ANT_CORRECTED_CONFS)
def test_ant_matches_corrected_reference(conf, k):
    """Every observation equals the reference's ``build_obs`` on its nodes with the bugs fixed."""
    _reference()
    # A short time limit, so that resets are covered whether or not the ant falls over.
    ours = parallel_env("ManyAgentAnt", conf, agent_obsk=k, max_cycles=100)
    factorization = _corrected_ant_factorization(conf)
    ref = _ant_reference(conf, k, agent_factorization=factorization, max_episode_steps=100)
    diff = _compare(ours, ref, steps=250, seed=10 + k)
    assert diff["shape_mismatch"] == 0, diff
    assert max(diff["obs"], diff["state"], diff["reward"]) <= TOL, diff
    assert diff["episodes"] >= 3


def _compare(ours, ref, steps: int, seed: int, agents=None, tail: int = 0) -> dict:
    """Step both with the same random actions; the largest differences of the observations of
    ``agents`` (all by default; only their last ``tail`` entries when ``tail``), state, reward."""
    agents = ours.possible_agents if agents is None else agents
    rng = np.random.default_rng(seed)
    diff = {"obs": 0.0, "state": 0.0, "reward": 0.0, "shape_mismatch": 0, "episodes": 1}

    def update(obs, ref_obs):
        for a in agents:
            o, r = (obs[a][-tail:], ref_obs[a][-tail:]) if tail else (obs[a], ref_obs[a])
            if o.shape != r.shape:
                diff["shape_mismatch"] += 1
            else:
                diff["obs"] = max(diff["obs"], float(np.abs(o - r).max()))
        diff["state"] = max(diff["state"], float(np.abs(ours.state() - ref.state()).max()))

    update(ours.reset(seed=seed)[0], ref.reset(seed=seed)[0])
    for _ in range(steps):
        actions = _random_actions(ours, rng)
        obs, rewards, terms, truncs, _ = ours.step(actions)
        ref_obs, ref_rewards, ref_terms, ref_truncs, _ = ref.step(actions)
        update(obs, ref_obs)
        diff["reward"] = max(diff["reward"], abs(rewards["agent_0"] - ref_rewards["agent_0"]))
        assert terms == ref_terms and truncs == ref_truncs
        if terms["agent_0"] or truncs["agent_0"]:
            diff["episodes"] += 1
            update(ours.reset()[0], ref.reset()[0])
    return diff


@pytest.mark.parametrize("conf", ANT_CONFS)
def test_ant_matches_reference_where_it_is_right(conf):
    """The unmodified reference: same state, rewards and flags, same globals for every agent, and
    the same whole observation for the agent of the last segment at k = 0 (the only segment whose
    nodes read their own joints)."""
    for k in (0, 1):
        ours = parallel_env("ManyAgentAnt", conf, agent_obsk=k)
        ref = _ant_reference(conf, k)
        diff = _compare(ours, ref, steps=150, seed=k, tail=ANT_GLOBALS)
        assert (
            diff["shape_mismatch"] == 0 and max(diff["obs"], diff["state"], diff["reward"]) <= TOL
        )
    last = parallel_env("ManyAgentAnt", conf, agent_obsk=0).possible_agents[-1:]
    ours, ref = parallel_env("ManyAgentAnt", conf, agent_obsk=0), _ant_reference(conf, 0)
    diff = _compare(ours, ref, steps=150, seed=7, agents=last)
    assert diff["shape_mismatch"] == 0 and diff["obs"] <= TOL, diff


@pytest.mark.parametrize("conf", ["2x1", "3x1", "4x1"])
def test_ant_inter_segment_edges_are_two_way(conf):
    """With agent_obsk=1 the agent of segment s-1 observes segment s's hips, and vice versa.

    The reference fails this: its hyper-edge joining segments s-1 and s holds deep copies of
    segment s-1's hip nodes, so only segment s sees its neighbour.
    """
    n_segs = _segments(conf)
    ours = get_robot("ManyAgentAnt", conf)
    joints = resolve(ours.joints)
    parts = [[joints[label] for label in agent] for agent in ours.partitions[conf]]

    def ours_sees(a: int, b: int) -> bool:
        near = {j.label for j in joints_at_distance(parts[a], ours.edges, 1, joints)[1]}
        return {f"hip1_{b}", f"hip2_{b}"} <= near

    _reference()
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_joints_at_kdist

    ref_parts, ref_edges, _ = _ant_reference_graph(conf)

    def reference_sees(a: int, b: int) -> bool:
        near = {n.label for n in get_joints_at_kdist(ref_parts[a], ref_edges, 1)[1]}
        return {f"hip1_{b}", f"hip2_{b}"} <= near

    for s in range(1, n_segs):
        assert ours_sees(s - 1, s) and ours_sees(s, s - 1)
    reference_is_symmetric = all(
        reference_sees(s - 1, s) and reference_sees(s, s - 1) for s in range(1, n_segs)
    )
    assert not reference_is_symmetric
    assert all(reference_sees(s, s - 1) and not reference_sees(s - 1, s) for s in range(1, n_segs))

    # The same in the observations: agent 0's depth-1 part holds segment 1's hip angles in ours;
    # in the reference agent 0's observation does not grow from k = 0 to k = 1.
    env = parallel_env("ManyAgentAnt", conf, agent_obsk=1)
    obs, _ = env.reset(seed=0)
    qpos = env._sim.datas[0].qpos
    hips_1 = [qpos[env.model.joint(f"hip{i}_1").qposadr[0]] for i in (1, 2)]
    np.testing.assert_array_equal(obs["agent_0"][-ANT_GLOBALS - 2 : -ANT_GLOBALS], hips_1)
    k0 = _ant_reference(conf, 0).observation_space("agent_0").shape
    assert _ant_reference(conf, 1).observation_space("agent_0").shape == k0


def test_ant_nodes_read_their_own_joints():
    """Every agent observes the qpos / qvel of the joints it names (looked up by model joint name).

    The reference's offset has the wrong sign: in 2x1 the segment-0 nodes read the free joint's
    x, y, z and quaternion w instead of the hip and ankle angles.
    """
    conf, cats = "2x1", [["qpos", "qvel"]]
    rng = np.random.default_rng(1)
    env = parallel_env("ManyAgentAnt", conf, agent_obsk=0, local_categories=cats)
    env.reset(seed=1)
    obs, *_ = env.step(_random_actions(env, rng))
    m, d = env.model, env._sim.datas[0]
    for agent, labels in zip(env.possible_agents, env.partition):
        joints = [m.joint(label) for label in sorted(labels)]
        np.testing.assert_array_equal(
            obs[agent][0:-ANT_GLOBALS:2], [d.qpos[j.qposadr[0]] for j in joints]
        )
        np.testing.assert_array_equal(
            obs[agent][1:-ANT_GLOBALS:2], [d.qvel[j.dofadr[0]] for j in joints]
        )

    ref = _ant_reference(conf, 0, local_categories=cats)
    ref_obs, _ = ref.reset(seed=1)
    data = ref.single_agent_env.unwrapped.data
    # Sorted labels ankle1_0, ankle2_0, hip1_0, hip2_0 read root y, quaternion w, root x, root z.
    np.testing.assert_array_equal(ref_obs["agent_0"][0:-ANT_GLOBALS:2], data.qpos[[1, 3, 0, 2]])
    np.testing.assert_array_equal(ref_obs["agent_1"][0:-ANT_GLOBALS:2], data.qpos[[12, 14, 11, 13]])


def test_ant_action_layout_matches_reference():
    """Action i of every agent drives the same motor as in mamujoco_v1, and our label names the
    joint that motor drives (the reference's label names the other joint of the leg pair)."""
    conf = "3x2"
    env = parallel_env("ManyAgentAnt", conf)
    m = env.model
    _reference()
    parts, _, _ = _ant_reference_graph(conf)
    for ours, ref in zip(env.partition, parts):
        motor_joints = [m.joint(m.actuator_trnid[node.act_ids, 0]).name for node in ref]
        assert motor_joints == list(ours)
        assert [node.label for node in ref] != list(ours)
    # Through the action mapping: agent 0's first action reaches hip2_0's motor.
    action = np.zeros(m.nu)
    action[m.joint("hip2_0").id - 1] = 0.5  # motor i drives joint i + 1 (joint 0 is the root)
    assert m.actuator_trnid[m.joint("hip2_0").id - 1, 0] == m.joint("hip2_0").id
    assert env.map_global_action_to_local_actions(action)["agent_0"][0] == 0.5


def test_ant_global_contact_force():
    """The free root's global cfrc_ext: the reference reads the world body in a nested shape and
    crashes; ours is the clipped external force on the free torso (body 1). That torso has no
    geom, so only a perturbation (``xfrc_applied``) shows there, never a contact."""
    cats = ("qpos", "qvel", "cfrc_ext")
    env = parallel_env("ManyAgentAnt", "2x1", global_categories=cats)
    env.reset(seed=0)
    d = env._sim.datas[0]
    d.xfrc_applied[1] = [0.3, 0.0, 0.5, 0.0, 2.0, 0.0]
    obs, *_ = env.step(_random_actions(env, np.random.default_rng(0)))
    assert np.abs(d.cfrc_ext[1]).max() > 0.1
    np.testing.assert_array_equal(obs["agent_0"][-6:], np.clip(d.cfrc_ext[1], -1, 1))
    np.testing.assert_array_equal(obs["agent_0"][-17:-6], np.concatenate([d.qpos[2:7], d.qvel[:6]]))
    with pytest.raises(ValueError, match="inhomogeneous"):
        _ant_reference("2x1", 1, global_categories=cats)


# -- CoupledHalfCheetah ----------------------------------------------------------------------------


def _dense_tendon_jacobian(model, data) -> np.ndarray:
    out = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(
        out, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind
    )
    return out[0]


def _patched_coupled_reference(k: int, corrected: bool):
    """The reference env with its observation reading the dense tendon Jacobian, and (when
    ``corrected``) its nodes reading each cheetah's own joints."""
    ref = _reference()
    from gymnasium.wrappers import TimeLimit
    from gymnasium_robotics.envs.multiagent_mujoco.coupled_half_cheetah import CoupledHalfCheetahEnv
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import HyperEdge, Node, get_parts_and_edges

    class DenseTendon(CoupledHalfCheetahEnv):
        def _get_obs(self):
            d, jac = self.data, _dense_tendon_jacobian(self.model, self.data)
            return np.concatenate(
                [
                    d.qpos[1:9],
                    d.qpos[10:18],
                    d.qvel,
                    jac[:2],
                    jac[9:11],
                    d.ten_length,
                    d.ten_velocity,
                ]
            )

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_env = TimeLimit(DenseTendon(), max_episode_steps=1000)
    model = gym_env.unwrapped.model

    def tendon_jacobian(data):
        jac = _dense_tendon_jacobian(model, data)
        return np.concatenate([jac[:2], jac[9:11]])

    parts, edges, globals_ = get_parts_and_edges("CoupledHalfCheetah", "1p1")
    tendon = {
        "ten_J": tendon_jacobian,
        "ten_length": lambda data: data.ten_length[0],
        "ten_velocity": lambda data: data.ten_velocity[0],
    }
    new = {}
    for c, part in enumerate(parts):
        for k_, node in enumerate(part):
            address = 9 * c + 3 + k_ if corrected else node.qpos_ids
            extra = tendon if node.label.startswith("bthigh") else {}
            new[node.label] = Node(node.label, address, address, node.act_ids, extra_obs=extra)
    factorization = {
        "partition": [tuple(new[n.label] for n in part) for part in parts],
        "edges": [HyperEdge(*(new[n.label] for n in e.nodes)) for e in edges],
        "globals": globals_,
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ref.parallel_env(
            "CoupledHalfCheetah",
            "1p1",
            agent_obsk=k,
            gym_env=gym_env,
            agent_factorization=factorization,
        )


def test_reference_coupled_crashes_and_observes_the_wrong_cheetah():
    """(a) The reference fails on current MuJoCo, and its agent 0 observes cheetah 1's joints;
    agent 0's observed joint positions are cheetah 0's in ours."""
    ref = _reference()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            env = ref.parallel_env("CoupledHalfCheetah", "1p1")
            env.reset(seed=0)
            crashed = False
        except IndexError:
            crashed = True
    if not crashed:
        pytest.skip("mamujoco_v1's CoupledHalfCheetah works with this MuJoCo (dense ten_J)")

    # Past the crash (dense Jacobian), the reference's agent 0 reads cheetah 1's joints.
    buggy = _patched_coupled_reference(k=0, corrected=False)
    obs, _ = buggy.reset(seed=0)
    obs, *_ = buggy.step(_random_actions(buggy, np.random.default_rng(0)))
    data = buggy.single_agent_env.unwrapped.data
    # k = 0 layout per joint (sorted by label): qpos, qvel (+ 6 tendon values after bthigh).
    positions = obs["agent_0"][[0, 2, 4, 12, 14, 16]]  # bfoot, bshin, bthigh, ffoot, fshin, fthigh
    cheetah_1 = data.qpos[[14, 13, 12, 17, 16, 15]]
    np.testing.assert_array_equal(positions, cheetah_1)
    assert not np.allclose(positions, data.qpos[[5, 4, 3, 8, 7, 6]])

    ours = parallel_env("CoupledHalfCheetah", "1p1", agent_obsk=0)
    obs, _ = ours.reset(seed=0)
    obs, *_ = ours.step(_random_actions(ours, np.random.default_rng(0)))
    qpos = ours._sim.datas[0].qpos
    for c, agent in enumerate(ours.possible_agents):
        own = [
            ours.model.joint(f"{name}{c}").qposadr[0]
            for name in ("bfoot", "bshin", "bthigh", "ffoot", "fshin", "fthigh")
        ]
        np.testing.assert_array_equal(obs[agent][[0, 2, 4, 12, 14, 16]], qpos[own])


@pytest.mark.parametrize("k", KS)
def test_coupled_matches_corrected_reference(k):
    """Against the reference with the dense Jacobian and own-cheetah nodes: every observation,
    state, reward, info and flag equal, through a time-limit truncation at step 1000."""
    ref = _patched_coupled_reference(k, corrected=True)
    ours = parallel_env("CoupledHalfCheetah", "1p1", agent_obsk=k)
    steps = 1010 if k == 1 else 200
    rng = np.random.default_rng(k)
    obs, _ = ours.reset(seed=k)
    ref_obs, _ = ref.reset(seed=k)
    worst, truncations = 0.0, 0
    for _ in range(steps):
        worst = max(worst, *(float(np.abs(obs[a] - ref_obs[a]).max()) for a in obs))
        worst = max(worst, float(np.abs(ours.state() - ref.state()).max()))
        actions = _random_actions(ours, rng)
        obs, rewards, terms, truncs, infos = ours.step(actions)
        ref_obs, ref_rewards, ref_terms, ref_truncs, ref_infos = ref.step(actions)
        worst = max(worst, abs(rewards["agent_0"] - ref_rewards["agent_0"]))
        for key, value in ref_infos["agent_0"].items():
            worst = max(worst, abs(infos["agent_0"][key] - value))
        assert terms == ref_terms and truncs == ref_truncs
        if truncs["agent_0"]:
            truncations += 1
            obs, _ = ours.reset()
            ref_obs, _ = ref.reset()
    assert worst <= TOL
    assert truncations == (1 if k == 1 else 0)


def test_coupled_reward_by_hand():
    """(b) reward = mean forward velocity of the two roots - mean control cost (weights 1, 0.1)."""
    env = parallel_env("CoupledHalfCheetah", "1p1")
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    qpos = env._sim.datas[0].qpos
    dt = env.model.opt.timestep * 5
    for _ in range(100):
        before = qpos[[0, 9]].copy()
        actions = _random_actions(env, rng)
        _, rewards, _, _, infos = env.step(actions)
        velocity = (qpos[[0, 9]] - before) / dt
        a0, a1 = (actions[a].astype(np.float64) for a in env.possible_agents)
        costs = 0.1 * np.sum(a0**2), 0.1 * np.sum(a1**2)
        expected = velocity.mean() - (costs[0] + costs[1]) / 2
        assert rewards["agent_0"] == pytest.approx(expected, abs=1e-12)
        assert rewards["agent_1"] == rewards["agent_0"]
        assert infos["agent_0"]["reward_ctrl1"] == pytest.approx(costs[0], abs=1e-12)
        assert infos["agent_0"]["x_velocity2"] == pytest.approx(velocity[1], abs=1e-12)


def test_coupled_runs_1000_steps():
    """(c) 1000 steps without error, finite values, the tendon observed, truncation at 1000."""
    env = parallel_env("CoupledHalfCheetah", "1p1")
    obs, infos = env.reset(seed=0)
    rng = np.random.default_rng(0)
    jac_seen = 0.0
    for step in range(1000):
        assert env.agents, f"the episode ended early at step {step}"
        obs, rewards, terms, truncs, step_infos = env.step(_random_actions(env, rng))
        state = env.state()
        assert all(np.isfinite(o).all() for o in obs.values()) and np.isfinite(state).all()
        assert np.isfinite(rewards["agent_0"]) and not step_infos["agent_0"]["unstable"]
        assert not terms["agent_0"]
        # The tendon: Jacobian entries, length in its range (with a little give), velocity.
        jac_seen = max(jac_seen, float(np.abs(state[34:38]).max()))
        assert 1.0 < state[38] < 4.0
    assert truncs["agent_0"] and not env.agents
    assert jac_seen > 1e-3
    assert set(infos["agent_0"]) == set(step_infos["agent_0"])
    assert env.state_space.shape == (40,)
    assert {a: o.shape for a, o in obs.items()} == {"agent_0": (28,), "agent_1": (28,)}
    assert coupled_half_cheetah.ROBOT.partitions["1p1"][0][0] == "bthigh0"
