"""Rollout throughput with 1 worker (in-process, no Ray) vs 2 Ray workers (``--workers 2``).

ACPPO-PS, tuned preset, HalfCheetah 6x1 (8 envs x 250 steps per worker and iteration). Prints,
in one run on one local Ray instance:

- what is sent per iteration: the ``model.state_dict()`` every worker receives (tensor bytes and
  pickled bytes) and what one worker sends back (its batch, its resume state);
- collection only: env steps/s of ``Trainer.collect`` (in-process) and of
  ``RayRollouts.collect`` (2 workers; weights out, batches back and merged);
- whole iterations: env steps/s of collect + ``model.update`` (what ``Trainer.train`` does per
  iteration, minus logging and checkpoints); the 2-worker update is on a batch twice as large;
- the ratios workers=2 / workers=1, and one Ray worker alone against in-process (the overhead
  of the round trip: weights out, batch back).

The two settings run side by side in interleaved rounds (one in-process, one on Ray, in turn,
after a warm-up of each) and medians are reported, so that load drifts of a shared machine hit
both alike. Ray start-up and actor start-up are printed, not included.

It asserts nothing (timings depend on the machine and its load).

    python benchmarks/distributed_throughput.py [--rounds 5] [--iterations 4] [--num-threads 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pickle
import statistics
import time

import torch


def _sps(steps: int, seconds: float) -> float:
    return steps / max(seconds, 1e-9)


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _iteration(trainer, collect):
    """What ``Trainer.train`` does per iteration, without logging and checkpoints."""
    batch, _ = collect()
    order = torch.as_tensor(trainer.order_rng.permutation(trainer.n_agents))
    trainer.model.update(batch, order, trainer.generator)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="timed collects per setting")
    parser.add_argument("--iterations", type=int, default=4, help="trained iterations per setting")
    parser.add_argument("--num-threads", type=int, default=1, help="physics threads per env")
    parser.add_argument("--workers", type=int, default=2, help="Ray workers of the second setting")
    args = parser.parse_args()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

    import ray

    from acppo.distributed import RayRollouts, batch_bytes, state_dict_bytes
    from acppo.registry import preset
    from acppo.trainer import Trainer

    cfg1 = preset(
        "tuned",
        env="HalfCheetah",
        agent_conf="6x1",
        num_threads=args.num_threads,
        total_steps=10_000_000,
        eval_episodes=0,
        checkpoint_every=1_000,
        progress=False,
    )
    cfgw = dataclasses.replace(cfg1, workers=args.workers)
    share = cfg1.num_envs * cfg1.rollout_length
    print(
        f"ACPPO-PS tuned, HalfCheetah 6x1: {cfg1.num_envs} envs x {cfg1.rollout_length} steps "
        f"= {share} env steps per worker and iteration; physics threads {args.num_threads}, "
        f"torch threads {cfg1.torch_threads}, {os.cpu_count()} CPUs"
    )

    # -- in-process (workers=1, today's path) and Ray workers, side by side -------------------
    trainer = Trainer(cfg1)
    trainer.rollout.reset(cfg1.seed)
    sd = trainer.model.state_dict()
    weights, weights_pickled = state_dict_bytes(trainer.model), len(pickle.dumps(sd))
    start = time.perf_counter()
    ray.init(address="local", include_dashboard=False, log_to_driver=False)
    ray_start = time.perf_counter() - start
    trainer_w = Trainer(cfgw)
    start = time.perf_counter()
    rollouts = RayRollouts(trainer_w.cfg)
    actors_start = time.perf_counter() - start
    resume_state = len(pickle.dumps(rollouts.get_state()["workers"][0]))
    load = os.getloadavg()[0]
    try:
        batch, _ = trainer.collect()  # warm-up of both
        rollouts.collect(trainer_w.model)
        # Interleaved rounds (in-process, then Ray, alternately): drifts of a shared machine's
        # load hit both alike. Medians are reported.
        times: dict[str, list[float]] = {"c1": [], "cw": [], "i1": [], "iw": [], "a1": []}
        actor, weights_ref = rollouts.actors[0], ray.put(trainer_w.model.state_dict())
        for _ in range(args.rounds):
            times["c1"].append(_timed(trainer.collect))
            times["cw"].append(_timed(lambda: rollouts.collect(trainer_w.model)))
            times["a1"].append(_timed(lambda: ray.get(actor.collect.remote(weights_ref))))
        for _ in range(args.iterations):
            times["i1"].append(_timed(lambda: _iteration(trainer, trainer.collect)))
            times["iw"].append(
                _timed(lambda: _iteration(trainer_w, lambda: rollouts.collect(trainer_w.model)))
            )
    finally:
        rollouts.close()
        ray.shutdown()
    med = {k: statistics.median(v) for k, v in times.items()}
    collect1, collectw = _sps(share, med["c1"]), _sps(args.workers * share, med["cw"])
    alone = _sps(share, med["a1"])
    train1, trainw = _sps(share, med["i1"]), _sps(args.workers * share, med["iw"])

    kb = 1 / 1000
    print()
    print("sent per iteration")
    print(
        f"  to every worker: state_dict {weights * kb:.1f} kB of tensors "
        f"({weights_pickled * kb:.1f} kB pickled; {sum(t.numel() for t in sd.values())} numbers "
        f"in {len(sd)} tensors), put once in the object store"
    )
    print(
        f"  from every worker: batch {batch_bytes(batch) * kb:.1f} kB ({len(batch)} samples) "
        f"+ resume state {resume_state * kb:.1f} kB pickled"
    )
    print()
    print(f"Ray start {ray_start:.1f} s, {args.workers} actors up {actors_start:.1f} s (not timed)")
    print(f"load average (1 min) at the start of the timed rounds: {load:.1f}")
    print(f"medians of {args.rounds} collects and {args.iterations} iterations per setting")
    print(f"{'':24}{'workers=1 (in-process)':>24}{f'workers={args.workers} (Ray)':>20}{'ratio':>8}")
    for name, one, many in (
        ("collect, env steps/s", collect1, collectw),
        ("iteration, env steps/s", train1, trainw),
    ):
        print(f"{name:24}{one:24.0f}{many:20.0f}{many / one:8.2f}")
    print(
        f"one Ray worker alone (the others idle): {alone:.0f} env steps/s, "
        f"{alone / collect1:.2f} x in-process (the cost of Ray's round trip)"
    )


if __name__ == "__main__":
    main()
