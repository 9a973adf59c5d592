"""Rollouts on Ray actors: ``--workers N [--ray-address ADDR]``.

With ``cfg.workers > 1`` the trainer calls :meth:`RayRollouts.collect` once per iteration
instead of collecting itself. ``N`` Ray actors (:class:`RolloutWorker`) each hold a
:class:`~acppo.rollout.Rollout` of their own vector env of ``cfg.num_envs`` copies, so a worker's
rollout and GAE are exactly the in-process ones; the learner keeps the model, the optimisers and
the update. Per iteration the learner sends ``model.state_dict()`` (one ``ray.put`` shared by all
workers) and each worker returns its batch, its finished episodes' returns, the changes
collection made to integer buffers of the model (MADDPG's env-step counter) and its resume
state. The merged batch is the workers' batches in worker order.

Worker ``w`` resets its env with ``cfg.seed + w * cfg.num_envs`` and samples actions with a
generator seeded from ``(cfg.seed, w)`` (:func:`worker_seed`): a run is reproducible for a fixed
seed and worker count. A worker that dies, or sends nothing within ``cfg.worker_timeout_s``, is
replaced by a new actor restored to its last resume state, which collects the same share again
with the same weights: the run's result is unchanged. docs/scaling.md has the figures and the
failure handling in detail.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import threading
import time
import warnings

import numpy as np
import torch

from acppo.algorithm import EnvSpec
from acppo.config import TrainConfig
from acppo.envs import make_env
from acppo.registry import build_model
from acppo.rollout import Rollout
from acppo.storage import Batch

RAY_EXTRA = "pip install 'acppo[ray]'"
"""How to get Ray (the ``ray`` extra of the acppo package pins a tested version)."""

CONNECT_TIMEOUT_S = 5.0
"""TCP reachability check of ``--ray-address host:port`` before ``ray.init`` (which would retry
for minutes against a dead address)."""

INIT_TIMEOUT_S = 120.0
"""Upper bound on ``ray.init`` itself (a local instance takes ~10 s on 2 busy cores)."""

START_TIMEOUT_S = 300.0
"""Upper bound on the start of a replacement worker (the lost worker's CPU to be released, a
process to start, its env to be built); ``cfg.worker_timeout_s`` counts from its end."""

MAX_REPLACEMENTS = 3
"""Replacements of one worker within one iteration before the run gives up."""

STATE_VERSION = 1


def worker_seed(seed: int, worker: int) -> int:
    """Seed of worker ``worker``'s action-noise generator: a hash of ``(seed, worker)``."""
    return int(np.random.SeedSequence([int(seed), int(worker)]).generate_state(1, np.uint64)[0])


def _import_ray():
    try:
        import ray
    except ImportError as err:
        raise ImportError(
            f"--workers > 1 runs rollouts on Ray, which is not installed: {RAY_EXTRA} "
            "(or run with --workers 1)"
        ) from err
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``host:port`` / ``ray://host:port`` / ``[v6]:port``; None for ``auto``,
    ``local`` or anything without a port (left to Ray)."""
    addr = address.strip()
    if "://" in addr:
        addr = addr.split("://", 1)[1]
    addr = addr.rstrip("/")
    host, sep, port = addr.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return None
    return host.strip("[]"), int(port)


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """ConnectionError naming ``address`` unless a TCP connection to it opens within
    ``timeout`` seconds (no-op for addresses without a port, such as ``auto``)."""
    hp = _host_port(address)
    if hp is None:
        return
    try:
        with socket.create_connection(hp, timeout=timeout):
            pass
    except OSError as err:
        raise ConnectionError(
            f"cannot reach the Ray cluster at --ray-address {address!r} "
            f"(TCP {hp[0]}:{hp[1]}: {err}); start it with `ray start --head` or fix the address"
        ) from None


def connect(address: str | None) -> bool:
    """Join Ray at ``address`` or start a local instance (None) unless this process already has
    Ray; returns whether this call initialised Ray (and so whether :meth:`RayRollouts.close`
    shuts it down).

    None starts a new local instance (``address="local"``: never a cluster that happens to run
    on this machine). Joining fails fast: an unreachable ``host:port`` raises ConnectionError
    within :data:`CONNECT_TIMEOUT_S` seconds, and a ``ray.init`` that has not connected after
    :data:`INIT_TIMEOUT_S` seconds is abandoned with a TimeoutError; both name the address.
    """
    ray = _import_ray()
    if address is not None:
        check_reachable(address)
    if ray.is_initialized():
        return False
    if address is None:
        # In this (usually the main) thread: Ray installs its SIGTERM handler there.
        ray.init(address="local", include_dashboard=False)
        return True
    outcome: dict[str, BaseException] = {}

    def init() -> None:
        try:
            ray.init(address=address)
        except BaseException as err:  # noqa: BLE001 - re-raised in the caller's thread
            outcome["error"] = err

    thread = threading.Thread(target=init, name="acppo-ray-init", daemon=True)
    thread.start()
    thread.join(INIT_TIMEOUT_S)
    if thread.is_alive():
        raise TimeoutError(
            f"ray.init did not connect to --ray-address {address!r} within {INIT_TIMEOUT_S:.0f} s"
        )
    if "error" in outcome:
        err = outcome["error"]
        raise ConnectionError(f"could not join Ray at --ray-address {address!r}: {err}") from err
    return True


# -- the worker --------------------------------------------------------------------------------


class RolloutWorker:
    """One rollout worker (run as a Ray actor): a :class:`~acppo.rollout.Rollout` of its own
    env and a copy of the model."""

    def __init__(self, cfg: TrainConfig, worker: int, state: dict | None = None) -> None:
        self.cfg, self.worker = cfg, worker
        torch.set_num_threads(cfg.torch_threads)
        env = make_env(cfg)
        spec = EnvSpec.from_env(env)
        generator = torch.Generator().manual_seed(worker_seed(cfg.seed, worker))
        self.rollout = Rollout(cfg, env, build_model(cfg, spec), spec, generator)
        if state is None:
            self.rollout.reset(self._seed())
        else:
            self.set_state(state)

    def _seed(self) -> int:
        return self.cfg.seed + self.worker * self.cfg.num_envs

    def pid(self) -> int:
        return os.getpid()

    def get_state(self) -> dict:
        """Where this worker is: enough for a fresh worker to continue bit-identically (for
        envs that can save their state: every mamujoco_pz vector env, and the generic adapter
        over instances that pickle)."""
        return {"worker": self.worker, **self.rollout.get_state()}

    def set_state(self, state: dict) -> None:
        if state["worker"] != self.worker:
            raise ValueError(f"state of worker {state['worker']} given to worker {self.worker}")
        if state["env"] is not None:
            self.rollout.set_state(
                {**state, "obs": state["obs"].clone(), "state": state["state"].clone()}
            )
            return
        self.rollout.generator.set_state(state["generator"])
        # An env that cannot save its state (no get_state, or instances that do not pickle)
        # can only start afresh: exact for stateless one-step games, not in general.
        reason = state.get("env_unsaved") or f"{type(self.rollout.env).__name__} has no get_state"
        warnings.warn(
            f"rollout worker {self.worker}: its env's state was not saved ({reason}), so it is "
            "reset instead of restored (exact only if its episodes do not carry state)",
            RuntimeWarning,
            stacklevel=2,
        )
        self.rollout.reset(self._seed())

    def collect(self, weights: dict[str, torch.Tensor]) -> tuple[Batch, list[float], dict, dict]:
        """One ``Rollout.collect`` with ``weights``: (batch, finished returns, integer-buffer
        changes, the resume state after it)."""
        model = self.rollout.model
        model.load_state_dict(weights)
        counters = {
            name: buf.clone()
            for name, buf in model.named_buffers()
            if not buf.is_floating_point() and not buf.is_complex() and buf.dtype != torch.bool
        }
        batch, finished = self.rollout.collect()
        buffers = dict(model.named_buffers())
        changes = {
            name: buffers[name] - before
            for name, before in counters.items()
            if not torch.equal(buffers[name], before)
        }
        return batch, finished, changes, self.get_state()


def merge_batches(batches: list[Batch]) -> Batch:
    """The batches concatenated along the batch axis, in list order (None fields stay None)."""
    fields = {}
    for field in dataclasses.fields(Batch):
        parts = [getattr(b, field.name) for b in batches]
        if all(p is None for p in parts):
            fields[field.name] = None
        elif any(p is None for p in parts):
            raise ValueError(f"batch field {field.name} is missing in some workers' batches")
        else:
            fields[field.name] = torch.cat(parts)
    return Batch(**fields)


def state_dict_bytes(model: torch.nn.Module) -> int:
    """Bytes of the tensors of ``model.state_dict()`` (what is sent to every worker)."""
    return sum(t.numel() * t.element_size() for t in model.state_dict().values())


def batch_bytes(batch: Batch) -> int:
    """Bytes of the tensors of ``batch`` (what one worker sends back, besides a few kB)."""
    return sum(
        t.numel() * t.element_size()
        for t in (getattr(batch, f.name) for f in dataclasses.fields(Batch))
        if t is not None
    )


# -- the learner side --------------------------------------------------------------------------


def _deadline(timeout: float | None) -> float | None:
    return None if timeout is None else time.monotonic() + timeout


def _remaining(deadline: float | None) -> float | None:
    """Seconds left until ``deadline`` for ``ray.get`` (None: wait indefinitely)."""
    return None if deadline is None else max(0.0, deadline - time.monotonic())


class RayRollouts:
    """``cfg.workers`` Ray actors collecting one iteration's batch together (see the module
    docstring); ``state`` a previous :meth:`get_state` (from a checkpoint) to continue from."""

    def __init__(self, cfg: TrainConfig, state: dict | None = None) -> None:
        self.cfg = cfg
        self.num_workers = cfg.workers
        if state is not None:
            self._check_state(state)
        self._owns_ray = connect(cfg.ray_address)
        self._ray = ray = _import_ray()
        try:
            cpus = float(ray.cluster_resources().get("CPU", 0.0))
            self.cpus_per_worker = 1.0
            if self.num_workers > cpus:
                warnings.warn(
                    f"--workers {self.num_workers} is more than the {cpus:g} CPUs Ray reports; "
                    "continuing with the workers sharing them",
                    RuntimeWarning,
                    stacklevel=2,
                )
                self.cpus_per_worker = (
                    max(0.01, float(np.floor(cpus / self.num_workers * 100) / 100)) if cpus else 0
                )
            self._actor_class = ray.remote(RolloutWorker).options(
                num_cpus=self.cpus_per_worker, max_restarts=0, max_task_retries=0
            )
            if state is not None:
                self._states: list[dict | None] = list(state["workers"])
            else:
                self._states = [None] * self.num_workers
            self.replacements = 0
            """Workers replaced after a failure, over this object's life."""
            self._actors = [self._start(w) for w in range(self.num_workers)]
            if state is None:  # the initial resume states (a replacement needs them)
                self._states = self._ray.get([a.get_state.remote() for a in self._actors])
            else:  # up before the first collect, which worker_timeout_s bounds
                self._ray.get([a.pid.remote() for a in self._actors])
        except BaseException:
            self.close()
            raise

    def _check_state(self, state: dict) -> None:
        if state.get("version") != STATE_VERSION or len(state["workers"]) != self.num_workers:
            raise ValueError(
                f"the checkpoint's rollout state is of {len(state.get('workers', []))} workers "
                f"(version {state.get('version')}); this run has --workers {self.num_workers}: "
                "resume with the worker count it was started with"
            )

    def _start(self, w: int):
        return self._actor_class.remote(self.cfg, w, self._states[w])

    @property
    def actors(self) -> list:
        """The current actor handles, in worker order (replacements included)."""
        return list(self._actors)

    def pids(self) -> list[int]:
        """Process ids of the workers (for tests and monitoring)."""
        return self._ray.get([a.pid.remote() for a in self._actors])

    def collect(self, model: torch.nn.Module) -> tuple[Batch, list[float]]:
        """One iteration's batch from every worker with ``model``'s current weights; a dead
        worker is replaced from its last resume state and its share collected again."""
        ray = self._ray
        lost = (ray.exceptions.RayActorError, ray.exceptions.ObjectLostError)
        timeout = self.cfg.worker_timeout_s
        weights = ray.put(model.state_dict())
        pending = [a.collect.remote(weights) for a in self._actors]
        # Every request has its own deadline, counted from when it was sent.
        deadlines = [_deadline(timeout)] * self.num_workers
        results = []
        for w in range(self.num_workers):
            attempts = 0
            while True:
                try:
                    results.append(ray.get(pending[w], timeout=_remaining(deadlines[w])))
                    break
                except (*lost, ray.exceptions.GetTimeoutError) as err:
                    hung = isinstance(err, ray.exceptions.GetTimeoutError)
                    if hung:
                        err = TimeoutError(
                            f"no batch within worker_timeout_s={timeout:g} s; set it higher "
                            "(or None) if a collect can legitimately take longer"
                        )
                    if getattr(err, "actor_init_failed", False) or attempts >= MAX_REPLACEMENTS:
                        raise RuntimeError(
                            f"rollout worker {w} failed {attempts + 1} time(s) this iteration; "
                            f"last error: {err}"
                        ) from err
                    attempts += 1
                    self._replace(w, err, hung=hung)
                    pending[w] = self._actors[w].collect.remote(weights)
                    deadlines[w] = _deadline(timeout)
        del weights
        buffers = dict(model.named_buffers())
        for _, _, changes, _ in results:
            for name, delta in changes.items():
                buffers[name] += delta
        self._states = [r[3] for r in results]
        finished = [ret for r in results for ret in r[1]]
        return merge_batches([r[0] for r in results]), finished

    def _replace(self, w: int, err: BaseException, hung: bool = False) -> None:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        what = "hangs" if hung else "died"
        warnings.warn(
            f"rollout worker {w} {what} ({type(err).__name__}: {first}); replacing it and "
            "collecting its share of this iteration again",
            RuntimeWarning,
            stacklevel=3,
        )
        with contextlib.suppress(Exception):  # it is most likely gone already (or hangs)
            self._ray.kill(self._actors[w])
        self._actors[w] = self._start(w)
        self.replacements += 1
        # Up before its collect is sent, so that worker_timeout_s bounds the collect alone.
        try:
            self._ray.get(self._actors[w].pid.remote(), timeout=START_TIMEOUT_S)
        except self._ray.exceptions.GetTimeoutError as err:
            raise RuntimeError(
                f"the replacement of rollout worker {w} did not start within "
                f"{START_TIMEOUT_S:g} s (is a CPU free on the cluster?)"
            ) from err
        except self._ray.exceptions.RayActorError:
            pass  # its constructor failed: the collect reports it (actor_init_failed)

    def get_state(self) -> dict:
        """The per-worker resume states at the start of the next iteration (checkpointed)."""
        return {"version": STATE_VERSION, "workers": list(self._states)}

    def set_state(self, state: dict) -> None:
        """Move every worker to ``state`` (a :meth:`get_state`)."""
        self._check_state(state)
        self._ray.get([a.set_state.remote(s) for a, s in zip(self._actors, state["workers"])])
        self._states = list(state["workers"])

    def close(self) -> None:
        """Stop the actors; shut Ray down if this object started it."""
        ray = getattr(self, "_ray", None)
        for actor in getattr(self, "_actors", []):
            with contextlib.suppress(Exception):
                ray.kill(actor)
        self._actors = []
        if getattr(self, "_owns_ray", False) and ray is not None and ray.is_initialized():
            ray.shutdown()
            self._owns_ray = False


__all__ = [
    "RAY_EXTRA",
    "RayRollouts",
    "RolloutWorker",
    "batch_bytes",
    "check_reachable",
    "connect",
    "merge_batches",
    "state_dict_bytes",
    "worker_seed",
]
