"""Slow learning tests of ACPPO: the targets of the issue, with the ``tuned`` preset.

- Continuous matrix game (optimum 2.8 at (1, 1), decoy 0 at (0, 0), one-step episodes):
  ACPPO-PS and ACPPO-D reach a mean greedy (deterministic) return >= 2.7 within 200k env steps
  for at least 4 of 5 seeds.
- HalfCheetah 6x1: ACPPO-PS's deterministic evaluation after 100k env steps is clearly above
  that of the initial policy, measured with the same evaluator (``Trainer.evaluate``).

Every run is a real training run from a fixed seed; nothing is special-cased. Run with
``pytest -m slow tests/acppo/test_learning.py``.
"""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from acppo.registry import preset  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402

MATRIX_SEEDS = (1, 2, 3, 4, 5)
MATRIX_BUDGET = 200_000
"""Env steps per matrix-game run (the issue's budget)."""
MATRIX_TARGET = 2.7
"""Greedy return a run must reach (the optimum is 2.8, the decoy 0)."""
MATRIX_MIN_SUCCESSES = 4

CHEETAH_SEED = 1
CHEETAH_BUDGET = 100_000
CHEETAH_EPISODES = 8
CHEETAH_MARGIN = 300.0
"""Required gain of the deterministic return over the initial policy's. Measured with the tuned
preset at 100k steps, seed 1: 416 at the final code (earlier builds of the same network, which
differed in float rounding, gave 1296 / 1168 / 637 for seeds 1 / 2 / 3); the initial policy
scores about -0.2."""

MATRIX_MEASURED = {
    "acppo-ps": "2.80 on seeds 1-5",
    "acppo-d": "2.80 on seeds 1-5 (and on seeds 6-10)",
}
"""Greedy returns after 200k steps with the tuned preset and TASK_DEFAULTS['matrix_game'] (Adam,
one policy epoch per batch), measured on 2026-12-13. With RMSprop and 5 epochs (the previous
task defaults) only 1-3 seeds of 5 got there; docs/results.md, experiment 1."""


def _train(tmp_path, **overrides) -> tuple[float, float]:
    """Deterministic return of the initial policy and after training, same evaluator."""
    cfg = preset("tuned", progress=False, checkpoint_every=10**6, **overrides)
    trainer = Trainer(cfg, tmp_path)
    before = trainer.evaluate(cfg.eval_episodes)["mean_return"]
    after = trainer.train()["mean_return"]
    return before, after


def _matrix_game(algo: str, tmp_path) -> None:
    results = {}
    for seed in MATRIX_SEEDS:
        results[seed] = _train(
            tmp_path / f"seed{seed}",
            env="matrix_game",
            algo=algo,
            seed=seed,
            total_steps=MATRIX_BUDGET,
            eval_episodes=8,
        )
    print(f"{algo} matrix game (initial, final) per seed: {results}")
    # The initial policy must not already score: the test would then check nothing.
    assert all(before < MATRIX_TARGET for before, _ in results.values()), results
    successes = sum(after >= MATRIX_TARGET for _, after in results.values())
    assert successes >= MATRIX_MIN_SUCCESSES, (
        f"{algo}: {successes}/{len(MATRIX_SEEDS)} seeds reached {MATRIX_TARGET} within "
        f"{MATRIX_BUDGET} steps; (initial, final) greedy returns per seed: {results}"
    )


@pytest.mark.slow
def test_matrix_game_acppo_ps(tmp_path) -> None:
    _matrix_game("acppo-ps", tmp_path)


@pytest.mark.slow
def test_matrix_game_acppo_d(tmp_path) -> None:
    _matrix_game("acppo-d", tmp_path)


@pytest.mark.slow
def test_halfcheetah_acppo_ps_improves(tmp_path) -> None:
    before, after = _train(
        tmp_path,
        env="HalfCheetah",
        agent_conf="6x1",
        algo="acppo-ps",
        seed=CHEETAH_SEED,
        total_steps=CHEETAH_BUDGET,
        eval_episodes=CHEETAH_EPISODES,
    )
    print(f"HalfCheetah 6x1 ACPPO-PS deterministic return: initial {before}, final {after}")
    assert after > before + CHEETAH_MARGIN, (before, after)


# --------------------------------------------------------------------------------------------
# The baselines (the baselines issue): each improves clearly on HalfCheetah 2x3 within 100k env
# steps; on the matrix game MAPPO and HAPPO show a learning signal (their figures go to the docs).

BASELINE_GAINS = {"ippo": 1241.0, "mappo": 1868.0, "happo": 1009.0, "hatrpo": 1355.0}
"""Measured deterministic returns after 100k steps on HalfCheetah 2x3, seed 1, tuned presets
(initial policy -0.2 for all); the test requires CHEETAH_MARGIN, under a third of the smallest."""


@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(BASELINE_GAINS))
def test_halfcheetah_2x3_baseline_improves(tmp_path, algo) -> None:
    before, after = _train(
        tmp_path,
        env="HalfCheetah",
        agent_conf="2x3",
        algo=algo,
        seed=CHEETAH_SEED,
        total_steps=CHEETAH_BUDGET,
        eval_episodes=CHEETAH_EPISODES,
    )
    print(f"HalfCheetah 2x3 {algo} deterministic return: initial {before}, final {after}")
    assert after > before + CHEETAH_MARGIN, (before, after)


MATRIX_BASELINE_SIGNAL = 0.2
"""Learning signal required of MAPPO and HAPPO on the matrix game: the mean greedy return over
the seeds rises by this much over the initial policies' (the figures go to docs/results.md)."""
MATRIX_BASELINE_MEASURED = {
    "mappo": "2.80 on seeds 1-5 (steps to a training return of 2.7: 30k-197k)",
    "happo": "2.80 on seeds 1-5 (21k-26k)",
}
"""Greedy returns after 200k steps, tuned preset + the matrix game task defaults (initial
policies about 0.0; docs/results.md, experiment 1). With the earlier defaults (RMSprop for ACPPO,
5 epochs) MAPPO stalled at 0.68-0.81 and HAPPO at 0.98-1.09."""


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["mappo", "happo"])
def test_matrix_game_baseline_learning_signal(tmp_path, algo) -> None:
    results = {
        seed: _train(
            tmp_path / f"seed{seed}",
            env="matrix_game",
            algo=algo,
            seed=seed,
            total_steps=MATRIX_BUDGET,
            eval_episodes=8,
        )
        for seed in MATRIX_SEEDS
    }
    print(f"{algo} matrix game (initial, final) per seed: {results}")
    before = sum(b for b, _ in results.values()) / len(results)
    after = sum(a for _, a in results.values()) / len(results)
    assert after > before + MATRIX_BASELINE_SIGNAL, results
