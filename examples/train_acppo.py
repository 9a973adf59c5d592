"""The main job. Until the ACPPO trainer lands, a demo of the env suite.

Builds HalfCheetah 6x1 (six agents, one joint each), steps it for one episode with random
actions and prints the team return, the step rate and the agents' observation sizes.

    python examples/train_acppo.py [--scenario HalfCheetah] [--agent-conf 6x1] [--steps 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mamujoco_pz import parallel_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="HalfCheetah")
    parser.add_argument("--agent-conf", default="6x1")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = parallel_env(args.scenario, args.agent_conf, max_cycles=args.steps)
    observations, _ = env.reset(seed=args.seed)
    print(f"{env!r}: {len(env.possible_agents)} agents")
    for agent in env.possible_agents:
        print(
            f"  {agent}: joints {env.partition[env.possible_agents.index(agent)]}, "
            f"obs {env.observation_space(agent).shape}, action {env.action_space(agent).shape}"
        )
    rng = np.random.default_rng(args.seed)
    team_return, steps, start = 0.0, 0, time.perf_counter()
    while env.agents:
        actions = {
            a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents
        }
        observations, rewards, terminations, truncations, infos = env.step(actions)
        team_return += rewards[env.possible_agents[0]]
        steps += 1
    elapsed = time.perf_counter() - start
    print(
        f"episode of {steps} steps, team return {team_return:.2f}, {steps / elapsed:,.0f} steps/s"
    )
    env.close()


if __name__ == "__main__":
    main()
