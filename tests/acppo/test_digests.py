"""Pinned results of short fixed runs of every algorithm: a refactor must not change a bit.

Each run is the ``tuned`` preset on HalfCheetah 2x3 (episodes of 100 steps), 2 envs x 100 steps,
4 iterations, seed 3 (MADDPG: 1200 env steps with 400 of warm-up), on one torch thread. The
digest is a SHA-256 of every parameter and buffer of the final model (in ``state_dict`` order,
float32 bytes); the evaluation is the deterministic return of 2 episodes. The committed results
in ``docs/results/`` stay reproducible from the code as long as these pass. The pins hold for
the versions in ``constraints.txt``: other versions of MuJoCo, numpy or torch round differently
(``nox -s lowest`` leaves this file out).

To re-pin after a deliberate change of behaviour, run this file as a script
(``python tests/acppo/test_digests.py``) and paste its output into ``PINNED``; say why in the
commit message.
"""

from __future__ import annotations

import hashlib
import sys

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("mujoco")

from acppo.registry import preset  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402

ALGOS = ("acppo-ps", "acppo-d", "acppo-ha", "ippo", "mappo", "happo", "hatrpo", "maddpg")

PINNED: dict[str, tuple[str, float]] = {
    "acppo-ps": (
        "a70cea4b48057e14b53894e502990c255dfeb325373b38e757453ed78eeeb05f",
        -0.32227552843286633,
    ),
    "acppo-d": (
        "ed9d7c82e329c90fb615214225de11ef24b4dc6782ff9f8112d84f04bf840534",
        -0.32649235374543795,
    ),
    "acppo-ha": (
        "134a39e61158472b0869979872e11965f493cb1f0d759168dcb64592b4b35686",
        0.004405185650377341,
    ),
    "ippo": (
        "c8d65b4298e90cc6e595132f54d283ec441d156cdaa5bd91f0fb3bdbbb2df54b",
        -0.02569080123958878,
    ),
    "mappo": (
        "9505e13947256c29c9a078782d14d93e8dfa45601b89b0267d13f4c7f4816d73",
        0.11047731286190507,
    ),
    "happo": (
        "8f68d445a90d013d7459d3a00e2c01df88dfa0051fe4ac7ada777e5e3799ef0d",
        0.037947730235944055,
    ),
    "hatrpo": (
        "0eb8d7db6e8dbaf51acd284ebf32765197f90696c6044a68f3c68586b6401b13",
        0.06361704047292507,
    ),
    "maddpg": (
        "d93baf0af813ce66958c655eb9e5f296539f55d7545ac1d2d8b8af20f8eb705c",
        -49.039587886741856,
    ),
}


def run(algo: str, tmp_path) -> tuple[str, float]:
    """The final model's digest and deterministic evaluation of ``algo``'s pinned run."""
    fields = dict(
        algo=algo,
        env="HalfCheetah",
        agent_conf="2x3",
        max_cycles=100,
        num_envs=2,
        num_threads=1,
        rollout_length=100,
        total_steps=4 * 2 * 100,
        seed=3,
        eval_episodes=2,
        checkpoint_every=100,
        progress=False,
        run_dir=str(tmp_path / algo),
    )
    if algo == "maddpg":
        fields.update(total_steps=1200, warmup_steps=400, batch_size=64, buffer_size=2000)
    trainer = Trainer(preset("tuned", **fields))
    result = trainer.train()
    digest = hashlib.sha256()
    for name, tensor in trainer.model.state_dict().items():
        digest.update(name.encode())
        digest.update(tensor.detach().to(torch.float32).contiguous().numpy().tobytes())
    return digest.hexdigest(), result["mean_return"]


@pytest.mark.parametrize("algo", ALGOS)
def test_pinned_run_is_bit_identical(algo, tmp_path):
    digest, mean_return = run(algo, tmp_path)
    want_digest, want_return = PINNED[algo]
    assert mean_return == want_return, f"{algo}: evaluation {mean_return!r} != {want_return!r}"
    assert digest == want_digest, f"{algo}: parameters changed"


if __name__ == "__main__":
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        print("PINNED: dict[str, tuple[str, float]] = {")
        for algo in sys.argv[1:] or ALGOS:
            digest, mean_return = run(algo, Path(tmp))
            print(f"    {algo!r}: ({digest!r}, {mean_return!r}),")
        print("}")
