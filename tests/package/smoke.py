"""Smoke test of the installed wheels (``nox -s package`` runs it from outside the source tree).

Checks that both packages import from site-packages (not from the sources), that every bundled
robot builds (Gymnasium's XML assets and the generated ManyAgent*/CoupledHalfCheetah models),
that the registry, the ``mamujoco-pz`` listing and ``python -m mamujoco_pz`` work, and that a
2-iteration training run writes a run directory that ``acppo-eval`` evaluates.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pettingzoo

import acppo
import mamujoco_pz

BIN = Path(sys.executable).parent  # the venv's console scripts


PASSED = []


def check(condition: bool, message: str) -> None:
    if not condition:
        print(f"FAILED: {message}")
        sys.exit(f"{len(PASSED)} passed, 1 failed")
    PASSED.append(message)
    print(f"ok: {message}")


def main() -> None:
    warnings.simplefilter("ignore")
    for module in (mamujoco_pz, acppo):
        where = Path(module.__file__).resolve()
        check("site-packages" in where.parts, f"{module.__name__} imported from {where}")

    env = mamujoco_pz.parallel_env("HalfCheetah", "6x1")
    obs, _ = env.reset(seed=0)
    obs, rewards, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    check(len(obs) == 6 and np.isfinite(list(rewards.values())).all(), "HalfCheetah 6x1 steps")
    for scenario, conf in mamujoco_pz.TASKS:  # every robot's model builds from the wheel
        env = mamujoco_pz.parallel_env(scenario, conf)
        env.reset(seed=0)
        env.step({a: env.action_space(a).sample() for a in env.agents})
    check(True, f"all {len(mamujoco_pz.TASKS)} registered tasks build and step")

    env = pettingzoo.make("parallel", "mamujoco_pz/Ant-4x2-v0")
    obs, _ = env.reset(seed=0)
    check(sorted(obs) == [f"agent_{i}" for i in range(4)], "pettingzoo.make mamujoco_pz/Ant-4x2-v0")

    for command in ([str(BIN / "mamujoco-pz")], [sys.executable, "-m", "mamujoco_pz"]):
        out = subprocess.run(command, capture_output=True, text=True, check=True).stdout
        ids = [line.split()[0] for line in out.splitlines()[1:]]
        check(ids == mamujoco_pz.REGISTERED_IDS, f"{' '.join(command[-2:])} lists every task")
    out = subprocess.run(
        [str(BIN / "mamujoco-pz"), "--help"], capture_output=True, text=True, check=True
    )
    check("usage: mamujoco-pz" in out.stdout, "mamujoco-pz --help")

    from acppo.acppo import ACPPOConfig
    from acppo.trainer import Trainer

    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        cfg = ACPPOConfig(
            env="HalfCheetah",
            agent_conf="6x1",
            total_steps=2 * 2 * 20,
            num_envs=2,
            num_threads=1,
            rollout_length=20,
            ppo_epochs=2,
            critic_epochs=1,
            hidden_sizes=(16,),
            max_cycles=30,
            eval_episodes=2,
            checkpoint_every=1,
            progress=False,
        )
        Trainer(cfg, run_dir).train(max_iterations=2)
        check((run_dir / "checkpoint.pt").exists(), "2-iteration ACPPO-PS run wrote a checkpoint")
        out = subprocess.run(
            [str(BIN / "acppo-eval"), str(run_dir), "--episodes", "2"],
            capture_output=True,
            text=True,
        )
        check(out.returncode == 0, f"acppo-eval exits 0 ({out.stderr[-300:]})")
        result = json.loads(out.stdout)
        check(
            result["iteration"] == 2 and np.isfinite(result["mean_return"]),
            f"acppo-eval: {result}",
        )
    print(f"{len(PASSED)} passed, 0 failed")


if __name__ == "__main__":
    main()
