"""Rollouts on Ray actors (``--workers N``): the merged batch, a worker killed mid-run, resume,
and bad input (unreachable address, more workers than CPUs, Ray missing).

One local Ray instance (2 CPUs) serves the module; budgets are tiny (2 workers x 2 envs x 20
steps, episodes of 30), as in test_trainer.py. Needs Ray: ``nox -s ray``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
torch = pytest.importorskip("torch")
pytest.importorskip("mujoco")

from test_trainer import (  # noqa: E402
    MAY_BE_NAN,
    PYTHONPATH,
    ROOT,
    SCRIPT,
    read_metrics,
    reproducible,
)

from acppo import distributed  # noqa: E402
from acppo.acppo import ACPPOConfig  # noqa: E402
from acppo.distributed import RayRollouts, RolloutWorker, merge_batches  # noqa: E402
from acppo.registry import preset  # noqa: E402
from acppo.storage import Batch  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402

pytestmark = pytest.mark.filterwarnings(
    "ignore:Converting a tensor with requires_grad=True to a scalar:UserWarning"
)

WORKERS, NUM_ENVS, T = 2, 2, 20
BATCH = WORKERS * NUM_ENVS * T
ITERATIONS = 12


def tiny(iterations: int, **overrides) -> ACPPOConfig:
    fields = dict(
        env="HalfCheetah",
        agent_conf="6x1",
        seed=7,
        workers=WORKERS,
        total_steps=iterations * BATCH,
        num_envs=NUM_ENVS,
        num_threads=1,
        rollout_length=T,
        ppo_epochs=2,
        critic_epochs=1,
        num_minibatches=2,
        hidden_sizes=(16,),
        max_cycles=30,
        eval_episodes=2,
        checkpoint_every=1,
        progress=False,
    )
    fields.update(overrides)
    return ACPPOConfig(**fields)


def assert_same_batch(a: Batch, b: Batch) -> None:
    for field in dataclasses.fields(Batch):
        x, y = getattr(a, field.name), getattr(b, field.name)
        assert (x is None) == (y is None), field.name
        if x is not None:
            assert torch.equal(x, y), field.name


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (RayRollouts reuses it and leaves it running)."""
    started = not ray.is_initialized()
    if started:
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    if started:
        ray.shutdown()


@pytest.fixture(scope="module")
def reference_run(local_ray, tmp_path_factory):
    """An unfailed ``ITERATIONS``-iteration run with 2 workers: (trainer, run_dir, eval)."""
    run_dir = tmp_path_factory.mktemp("reference")
    trainer = Trainer(tiny(ITERATIONS), run_dir)
    result = trainer.train()
    return trainer, run_dir, result


# --------------------------------------------------------------------------------------------
# 1. the merged batch


def test_batch_is_the_workers_collects_in_worker_order(local_ray, tmp_path):
    cfg = tiny(2)
    trainer = Trainer(cfg, tmp_path)
    # The same workers, in this process (RolloutWorker is a plain class; Ray runs it as an actor).
    local = [RolloutWorker(cfg, w) for w in range(WORKERS)]
    weights = trainer.model.state_dict()
    rollouts = RayRollouts(trainer.cfg)
    try:
        assert rollouts.get_state()["workers"][1]["worker"] == 1
        for it in range(3):
            if it == 1:
                # Kill worker 1 between iterations: its next collect goes to a dead actor.
                old = rollouts.pids()
                os.kill(old[1], signal.SIGKILL)
                with pytest.warns(RuntimeWarning, match="rollout worker 1 died"):
                    batch, finished = rollouts.collect(trainer.model)
                assert rollouts.replacements == 1
                assert rollouts.pids()[0] == old[0] and rollouts.pids()[1] != old[1]
            else:
                batch, finished = rollouts.collect(trainer.model)
            expected = [worker.collect(weights) for worker in local]
            assert len(batch) == BATCH
            assert_same_batch(batch, merge_batches([e[0] for e in expected]))
            assert finished == [r for e in expected for r in e[1]]
    finally:
        rollouts.close()
    # Distinct seeds: the two workers' first observations differ.
    first = merge_batches([w.collect(weights)[0] for w in local]).obs
    assert not torch.equal(first[: NUM_ENVS * T], first[NUM_ENVS * T :])
    assert distributed.worker_seed(7, 0) != distributed.worker_seed(7, 1)


def test_worker_state_round_trip_of_the_generic_adapter(monkeypatch):
    # The matrix game runs on the generic ParallelEnv adapter, whose state is its pickled
    # instances: a restored worker continues exactly.
    cfg = preset("tuned", env="matrix_game", num_envs=3, rollout_length=4, total_steps=24)
    cfg = dataclasses.replace(cfg, workers=2, progress=False)
    worker = RolloutWorker(cfg, 1)
    weights = worker.rollout.model.state_dict()
    worker.collect(weights)
    state = worker.get_state()
    assert state["env"] is not None
    after = worker.collect(weights)
    assert_same_batch(RolloutWorker(cfg, 1, state).collect(weights)[0], after[0])
    with pytest.raises(ValueError, match="worker 1 given to worker 0"):
        RolloutWorker(cfg, 0, state)

    # Instances that do not pickle: the worker is reset instead (exact for this stateless
    # one-step game), with a warning that says why, and the generator is restored.
    adapter = type(worker.rollout.env)

    def unpicklable(self):
        raise TypeError("SomeEnv cannot be checkpointed: its instances do not pickle")

    monkeypatch.setattr(adapter, "get_state", unpicklable)
    state = worker.get_state()
    assert state["env"] is None and "do not pickle" in state["env_unsaved"]
    after = worker.collect(weights)
    with pytest.warns(RuntimeWarning, match="do not pickle"):
        fresh = RolloutWorker(cfg, 1, state)
    assert_same_batch(fresh.collect(weights)[0], after[0])


# --------------------------------------------------------------------------------------------
# 2. a worker killed mid-run


def signal_worker_1(trainer: Trainer, sig: int, seen: dict, then=None) -> threading.Thread:
    """A thread that sends ``sig`` to worker 1's process once the run is in its second
    iteration, records ``rollouts``, ``pid`` and ``at`` (the iteration) in ``seen`` and then
    calls ``then(pid)``."""

    def run() -> None:
        deadline = time.monotonic() + 300
        while not (trainer.ray_rollouts is not None and trainer.iteration >= 1):
            if time.monotonic() > deadline:
                return
            time.sleep(0.005)
        rollouts = trainer.ray_rollouts
        seen["rollouts"] = rollouts
        pid = ray.get(rollouts.actors[1].pid.remote())
        os.kill(pid, sig)
        seen["pid"], seen["at"] = pid, trainer.iteration
        if then is not None:
            then(pid)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def assert_equals_reference(trainer, run_dir, result, reference_run, seen) -> None:
    """Worker 1 was replaced mid-run, and nothing was lost or changed: every metric, the
    evaluation and every weight equal the unfailed run's."""
    ref_trainer, ref_dir, ref_eval = reference_run
    assert "pid" in seen, "the signal was never sent: the run was not seen starting"
    assert seen["at"] < ITERATIONS and seen["rollouts"].replacements >= 1
    rows = read_metrics(run_dir)
    assert [int(r["iteration"]) for r in rows] == list(range(1, ITERATIONS + 1))
    for row in rows:
        for key, value in row.items():
            assert key in MAY_BE_NAN or math.isfinite(float(value)), key
    assert reproducible(rows) == reproducible(read_metrics(ref_dir))
    assert result == ref_eval
    for key, value in ref_trainer.model.state_dict().items():
        assert torch.equal(trainer.model.state_dict()[key], value), key


def test_killed_worker_is_replaced_and_run_equals_unfailed(reference_run, tmp_path):
    trainer = Trainer(tiny(ITERATIONS), tmp_path)
    seen: dict = {}
    killer = signal_worker_1(trainer, signal.SIGKILL, seen)
    with pytest.warns(RuntimeWarning, match="rollout worker 1 died"):
        result = trainer.train()
    killer.join(10)
    assert_equals_reference(trainer, tmp_path, result, reference_run, seen)


def test_hung_worker_is_replaced_after_the_timeout_and_run_equals_unfailed(reference_run, tmp_path):
    # SIGSTOP freezes worker 1 without closing its sockets: Ray sees nothing wrong and, without
    # worker_timeout_s, the learner would wait for its batch forever.
    trainer = Trainer(tiny(ITERATIONS, worker_timeout_s=3.0), tmp_path)
    seen: dict = {}
    finished = threading.Event()

    def wake_if_still_waiting(pid: int) -> None:
        # Without the timeout, wake the worker up, so that this test fails (no warning, no
        # replacement) instead of hanging.
        if not finished.wait(120):
            seen["woken"] = True
            os.kill(pid, signal.SIGCONT)

    stopper = signal_worker_1(trainer, signal.SIGSTOP, seen, then=wake_if_still_waiting)
    try:
        with pytest.warns(RuntimeWarning, match=r"rollout worker 1 hangs .*worker_timeout_s=3"):
            result = trainer.train()
    finally:
        finished.set()
        stopper.join(10)
        if "pid" in seen:  # never leave a stopped process behind
            with contextlib.suppress(ProcessLookupError):
                os.kill(seen["pid"], signal.SIGKILL)
    assert "woken" not in seen, "the learner waited for the stopped worker"
    assert_equals_reference(trainer, tmp_path, result, reference_run, seen)


def test_resume_with_workers_equals_uninterrupted_run(reference_run, tmp_path):
    _, ref_dir, ref_eval = reference_run
    partial = Trainer(tiny(ITERATIONS), tmp_path).train(max_iterations=2)
    assert partial == {"iteration": 2, "complete": False}
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert len(ckpt["rollouts"]["workers"]) == WORKERS
    resumed = Trainer.resume(tmp_path)
    assert resumed.train() == ref_eval
    assert reproducible(read_metrics(tmp_path)) == reproducible(read_metrics(ref_dir))


def _descendants(pid: int) -> dict[int, str]:
    """``{pid: start time}`` of every live descendant of ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    start: dict[int, str] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        children.setdefault(int(fields[1]), []).append(int(entry))
        start[int(entry)] = fields[19]
    found, todo = {}, [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found[child] = start[child]
            todo.append(child)
    return found


def _kill_leftovers(processes: dict[int, str]) -> None:
    """SIGKILL those of ``processes`` still alive (same pid and start time: not a reused pid)."""
    for pid, started in processes.items():
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[19] == started:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


def test_sigkill_of_the_job_then_resume_equals_uninterrupted_run(reference_run, tmp_path):
    # The whole job (learner and its local Ray instance) killed: --resume starts a new Ray and
    # restores every worker from the checkpoint.
    _, ref_dir, ref_eval = reference_run
    cfg = tiny(ITERATIONS, run_dir=str(tmp_path / "killed"))
    run_dir = Path(cfg.run_dir)
    args = ["--preset", "paper"]
    for field in dataclasses.fields(cfg):
        value = getattr(cfg, field.name)
        flag = "--" + field.name.replace("_", "-")
        if isinstance(value, bool) and field.type in (bool, "bool"):  # tyro's flag pair
            args += [flag if value else "--no-" + flag[2:]]
        elif isinstance(value, bool):  # a bool among other choices takes a value
            args += [flag, str(value)]
        elif isinstance(value, tuple):
            args += [flag, *map(str, value)]
        elif value is not None:
            args += [flag, str(value)]
    env = {**os.environ, "PYTHONPATH": PYTHONPATH, "RAY_USAGE_STATS_ENABLED": "0"}
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPT), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        cwd=ROOT,
    )
    spawned: dict[int, str] = {}
    try:
        deadline = time.monotonic() + 240
        while not (run_dir / "checkpoint.pt").exists():
            assert proc.poll() is None, f"the run ended before the kill: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no checkpoint within 240 s"
            time.sleep(0.005)
        spawned = _descendants(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        proc.stderr.close()
        _kill_leftovers(spawned)  # Ray's agents outlive a SIGKILLed driver for a minute
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    assert json.loads((run_dir / "config.json").read_text()) == dataclasses.asdict(cfg) | {
        "hidden_sizes": list(cfg.hidden_sizes)
    }
    killed_at = torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"]
    assert 1 <= killed_at < ITERATIONS

    resumed = Trainer.resume(run_dir)
    assert resumed.train() == ref_eval
    rows = read_metrics(run_dir)
    assert [int(r["iteration"]) for r in rows] == list(range(1, ITERATIONS + 1))
    assert reproducible(rows) == reproducible(read_metrics(ref_dir))


def test_maddpg_counter_advances_on_the_learner(local_ray, tmp_path):
    cfg = preset("tuned", algo="maddpg")
    cfg = dataclasses.replace(
        cfg,
        **{
            k: v
            for k, v in dataclasses.asdict(tiny(2)).items()
            if k in {f.name for f in dataclasses.fields(cfg)} and k != "algo"
        },
    )
    trainer = Trainer(cfg, tmp_path)
    rollouts = RayRollouts(trainer.cfg)
    try:
        batch, _ = rollouts.collect(trainer.model)
    finally:
        rollouts.close()
    assert batch.log_probs is None and len(batch) == BATCH
    assert int(trainer.model.env_steps) == BATCH


# --------------------------------------------------------------------------------------------
# 3. bad input


@pytest.mark.parametrize("scheme", ["", "ray://"])
def test_unreachable_address_fails_fast_naming_it(tmp_path, scheme):
    address = f"{scheme}127.0.0.1:{free_port()}"
    trainer = Trainer(tiny(2, ray_address=address), tmp_path)
    start = time.monotonic()
    with pytest.raises(ConnectionError, match=address):
        trainer.train()
    assert time.monotonic() - start < distributed.CONNECT_TIMEOUT_S + 2


def test_script_with_unreachable_address_exits_with_it(tmp_path):
    address = f"127.0.0.1:{free_port()}"
    args = ["--workers", "2", "--ray-address", address, "--num-envs", "2", "--rollout-length"]
    args += ["20", "--total-steps", "80", "--no-progress", "--run-dir", str(tmp_path / "run")]
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": PYTHONPATH},
        timeout=120,
    )
    assert proc.returncode != 0
    assert address in proc.stderr and "ray start --head" in proc.stderr


def test_more_workers_than_cpus_warns_and_continues(local_ray, tmp_path):
    cfg = tiny(2, workers=3, total_steps=2 * 3 * NUM_ENVS * T)
    with pytest.warns(RuntimeWarning, match="more than the 2 CPUs"):
        result = Trainer(cfg, tmp_path).train(max_iterations=1)
    assert result == {"iteration": 1, "complete": False}
    assert len(read_metrics(tmp_path)) == 1


def test_missing_ray_names_the_extra(tmp_path, monkeypatch):
    trainer = Trainer(tiny(2), tmp_path)
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r"acppo\[ray\]"):
        RayRollouts(trainer.cfg)


def test_resume_with_another_worker_count_is_refused(tmp_path):
    trainer = Trainer(tiny(2, workers=3, total_steps=3 * BATCH), tmp_path)
    state = {"version": 1, "workers": [None, None]}
    with pytest.raises(ValueError, match="--workers 3"):
        RayRollouts(trainer.cfg, state=state)
