"""acppo.overlap: the side-by-side update is the sequential one, and a wrong count is refused."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from acppo.algorithm import minibatches  # noqa: E402
from acppo.overlap import advanced, side_by_side, use_side_by_side  # noqa: E402


def _draw(generator: torch.Generator, n: int) -> list[list[int]]:
    return [torch.cat(minibatches(10, 2, generator)).tolist() for _ in range(n)]


def test_side_by_side_draws_as_in_turn():
    in_turn = torch.Generator().manual_seed(5)
    want = (_draw(in_turn, 3), _draw(in_turn, 2))
    g = torch.Generator().manual_seed(5)
    got = side_by_side(g, 10, 3, lambda x: _draw(x, 3), lambda x: _draw(x, 2))
    assert got == want
    assert torch.equal(g.get_state(), in_turn.get_state())


def test_a_wrong_count_raises():
    g = torch.Generator().manual_seed(5)
    with pytest.raises(RuntimeError, match="another number of permutations"):
        side_by_side(g, 10, 2, lambda x: _draw(x, 3), lambda x: _draw(x, 2))


def test_advanced_leaves_the_generator_alone():
    g = torch.Generator().manual_seed(1)
    before = g.get_state()
    later = advanced(g, 10, 4)
    assert torch.equal(g.get_state(), before)
    _draw(g, 4)
    assert torch.equal(g.get_state(), later.get_state())


def test_only_with_a_second_core_and_one_torch_thread():
    class Cfg:
        num_threads = 2

    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        assert use_side_by_side(Cfg())
        Cfg.num_threads = 1
        assert not use_side_by_side(Cfg())
        Cfg.num_threads = 2
        torch.set_num_threads(2)
        assert not use_side_by_side(Cfg())
    finally:
        torch.set_num_threads(threads)
