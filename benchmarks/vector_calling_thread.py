"""The vector env's work on the calling thread between the batch's physics calls, on the CPU clock.

On a shared machine the T = 2 cells of ``env_throughput.py --vector`` cannot be judged (the
second core is taken). What a busy machine can still measure is the part of a step the physics
threads wait for: with ``num_threads=1`` everything runs on the calling thread, so the thread's
CPU time of ``env.step`` minus that of ``mujoco.batch.Batch.step`` is that work. Interleaved with
raw single-thread physics (``mj_step`` x frame_skip, + ``mj_rnePostConstraint`` where the task
reads ``cfrc_ext``) in each round; median [min-max] over the rounds.

    PYTHONPATH=packages/mamujoco_pz/src python benchmarks/vector_calling_thread.py HalfCheetah 6x1

The "T=2 projection" is ``raw / (calling-thread work + physics / 2)``: what two cores would give if
the physics halved exactly, an upper bound, not a measurement.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from mamujoco_pz.mamujoco import parallel_env
from mamujoco_pz.vector import MaMuJoCoVectorEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("agent_conf")
    parser.add_argument("--copies", type=int, default=64)
    parser.add_argument("--steps", type=int, default=20, help="vector steps per round")
    parser.add_argument("--rounds", type=int, default=12)
    args = parser.parse_args()
    n = args.copies
    env = MaMuJoCoVectorEnv(args.scenario, args.agent_conf, num_envs=n, num_threads=1)
    env.reset(seed=0)
    batch = env._sim._batch  # timing hook only
    physics = [0.0]
    step = batch.step

    def timed_step(**kwargs: int) -> None:
        t = time.thread_time()
        step(**kwargs)
        physics[0] += time.thread_time() - t

    batch.step = timed_step
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, (50, n, *env.act_mask.shape))
    one = parallel_env(args.scenario, args.agent_conf)
    model, data, frame_skip = one.model, mujoco.MjData(one.model), one.robot.frame_skip
    rne = one._sim.rne_post_constraint
    raw_pool = rng.uniform(-1, 1, (100, model.nu))

    def raw(k: int) -> None:
        for i in range(k):
            data.ctrl[:] = raw_pool[i % 100]
            mujoco.mj_step(model, data, nstep=frame_skip)
            if rne:
                mujoco.mj_rnePostConstraint(model, data)

    rows = []
    for _ in range(args.rounds):
        t = time.thread_time()
        raw(n * args.steps)
        t_raw = (time.thread_time() - t) / args.steps
        physics[0] = 0.0
        t = time.thread_time()
        for i in range(args.steps):
            env.step(pool[i % 50])
        t_env = (time.thread_time() - t) / args.steps
        t_phys = physics[0] / args.steps
        rest = t_env - t_phys
        rows.append((t_raw / t_env, rest * 1e6, rest / t_env, t_raw / (rest + t_phys / 2)))
    names = (
        "T=1 step, x raw single-thread physics",
        "calling-thread work outside the physics, us per step",
        "its share of a T=1 step",
        "T=2 projection, x raw (physics halved exactly: an upper bound)",
    )
    print(f"{args.scenario} {args.agent_conf}, N={n}, {args.rounds} rounds, CPU clock")
    for j, name in enumerate(names):
        v = [r[j] for r in rows]
        print(f"  {name}: {statistics.median(v):.2f} [{min(v):.2f}-{max(v):.2f}]")


if __name__ == "__main__":
    main()
