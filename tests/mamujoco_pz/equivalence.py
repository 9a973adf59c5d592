"""Step our envs and the reference implementations side by side and report the largest difference.

Used by the per-robot equivalence tests. The references (Gymnasium v5, Gymnasium-Robotics
``mamujoco_v1``) are optional test dependencies; tests skip when they are missing.
"""

from __future__ import annotations

import warnings

import numpy as np

from mamujoco_pz import parallel_env

TOL = 1e-6


def gymnasium_robotics_mamujoco():
    """``gymnasium_robotics.mamujoco_v1`` (quietly), or None when not installed."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from gymnasium_robotics import mamujoco_v1
    except ImportError:
        return None
    return mamujoco_v1


def run_against_gymnasium(
    scenario: str,
    agent_conf: str | None,
    gym_env,
    steps: int = 1000,
    seed: int = 0,
    max_cycles: int | None = None,
    **kwargs,
) -> dict[str, float]:
    """Step our env and a Gymnasium single-agent env with the same seeded random actions.

    ``gym_env`` must be built with the same time limit as ``max_cycles``. Both are reset
    (without a new seed) whenever an episode ends, so the reset noise streams must agree too.

    Returns:
        The largest absolute difference of state, reward and of the infos both envs report
        (``info``, with ``info_keys`` the number of shared keys), the number of mismatched
        terminated / truncated flags, and the number of episodes seen.
    """
    ours = parallel_env(scenario, agent_conf, max_cycles=max_cycles, **kwargs)
    rng = np.random.default_rng(seed + 12345)
    ours.reset(seed=seed)
    ref_obs, _ = gym_env.reset(seed=seed)
    diff = {
        "state": float(np.abs(ours.state() - ref_obs).max()),
        "reward": 0.0,
        "info": 0.0,
        "info_keys": 0,
        "flags": 0,
    }
    episodes = 1
    low, high = gym_env.action_space.low, gym_env.action_space.high
    for _ in range(steps):
        action = rng.uniform(low, high).astype(np.float32)
        _, rewards, terms, truncs, infos = ours.step(
            ours.map_global_action_to_local_actions(action)
        )
        ref_obs, ref_r, ref_term, ref_trunc, ref_info = gym_env.step(action)
        shared = [k for k in infos["agent_0"] if k in ref_info and np.ndim(ref_info[k]) == 0]
        diff["info_keys"] = len(shared)
        for k in shared:
            diff["info"] = max(diff["info"], abs(float(infos["agent_0"][k]) - float(ref_info[k])))
        diff["state"] = max(diff["state"], float(np.abs(ours.state() - ref_obs).max()))
        diff["reward"] = max(diff["reward"], abs(rewards["agent_0"] - float(ref_r)))
        diff["flags"] += int(terms["agent_0"] != ref_term) + int(truncs["agent_0"] != ref_trunc)
        if ref_term or ref_trunc:
            episodes += 1
            ours.reset()
            ref_obs, _ = gym_env.reset()
            diff["state"] = max(diff["state"], float(np.abs(ours.state() - ref_obs).max()))
    diff["episodes"] = episodes
    return diff


def run_against_mamujoco_v1(
    scenario: str,
    agent_conf: str,
    agent_obsk: int,
    steps: int = 300,
    seed: int = 0,
    ref_scenario: str | None = None,
    **kwargs,
) -> dict[str, float]:
    """Step our env and ``mamujoco_v1`` with the same actions; compare per-agent observations.

    Returns:
        The largest absolute observation, state and reward differences, and the number of
        agents whose observation shapes differ.
    """
    mamujoco_v1 = gymnasium_robotics_mamujoco()
    ours = parallel_env(scenario, agent_conf, agent_obsk=agent_obsk, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = mamujoco_v1.parallel_env(ref_scenario or scenario, agent_conf, agent_obsk=agent_obsk)
    rng = np.random.default_rng(seed + 999)
    obs, _ = ours.reset(seed=seed)
    ref_obs, _ = ref.reset(seed=seed)
    diff = {"obs": 0.0, "state": 0.0, "reward": 0.0, "shape_mismatch": 0}

    def compare(o, ro):
        for agent in ours.possible_agents:
            if o[agent].shape != ro[agent].shape:
                diff["shape_mismatch"] += 1
            else:
                diff["obs"] = max(diff["obs"], float(np.abs(o[agent] - ro[agent]).max(initial=0)))
        diff["state"] = max(diff["state"], float(np.abs(ours.state() - ref.state()).max()))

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
        if terms["agent_0"] or truncs["agent_0"] or ref_terms["agent_0"] or ref_truncs["agent_0"]:
            obs, _ = ours.reset()
            ref_obs, _ = ref.reset()
            compare(obs, ref_obs)
        if diff["shape_mismatch"]:
            break
    return diff
