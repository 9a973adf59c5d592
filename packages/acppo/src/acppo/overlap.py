"""Two independent parts of an update on two threads, with the results of running them in turn.

The critic's regression and the policy's epochs of a PPO-family update touch different
networks and optimisers; they share only the generator that shuffles the mini-batches. Run one
after the other, the second part's shuffles are the generator's draws after the first part's.
:func:`side_by_side` runs the second part on a worker thread from a copy of the generator
advanced past the first part's draws (the draws do not depend on the data), and the first on
the calling thread: every operation sees the inputs it would see in turn, so the parameters,
the metrics and the generator's final state are the same to the last bit.

Only worth it where the run owns a second core that is idle during the update: the physics
threads' (``num_threads >= 2``) with one torch thread (:func:`use_side_by_side`). Each torch op
releases the GIL, so the two threads' tensor work runs in parallel.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import torch

__all__ = ["advanced", "side_by_side", "use_side_by_side"]

A = TypeVar("A")
B = TypeVar("B")


def use_side_by_side(cfg: Any) -> bool:
    """Whether an update of ``cfg`` should run its parts side by side: the run steps its
    physics on two or more threads (cores idle during the update) and updates on one torch
    thread (more intra-op threads would contend with the second part)."""
    return getattr(cfg, "num_threads", 1) >= 2 and torch.get_num_threads() == 1


def advanced(generator: torch.Generator, size: int, draws: int) -> torch.Generator:
    """A new generator in the state ``generator`` reaches after ``draws`` calls of
    ``torch.randperm(size, generator=...)`` (what :func:`acppo.algorithm.minibatches` draws);
    ``generator`` is not changed."""
    out = torch.Generator()
    out.set_state(generator.get_state())
    for _ in range(draws):
        torch.randperm(size, generator=out)
    return out


def side_by_side(
    generator: torch.Generator,
    size: int,
    first_draws: int,
    first: Callable[[torch.Generator], A],
    second: Callable[[torch.Generator], B],
) -> tuple[A, B]:
    """``(first(generator), second(generator))`` as if run in turn, with ``second`` on a worker
    thread meanwhile.

    ``first`` must draw exactly ``first_draws`` permutations of ``size`` from its generator and
    ``second`` must not depend on anything ``first`` changes. A ``first`` that draws another
    number raises RuntimeError (a bug in the caller's count: its results would not be those of
    the sequential update). ``generator`` ends where it would after both parts.
    """
    later = advanced(generator, size, first_draws)
    start = later.get_state()
    threads = torch.get_num_threads()  # torch's thread count is per thread: the worker's too
    with ThreadPoolExecutor(1, initializer=torch.set_num_threads, initargs=(threads,)) as pool:
        pending = pool.submit(second, later)
        a = first(generator)
        b = pending.result()
    if not torch.equal(generator.get_state(), start):
        raise RuntimeError(
            f"the update's first part drew another number of permutations than the "
            f"{first_draws} counted: the side-by-side update would differ from the sequential one"
        )
    generator.set_state(later.get_state())
    return a, b
