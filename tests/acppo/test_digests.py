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

from acppo.acppo import LEGACY_FIELDS  # noqa: E402
from acppo.registry import preset  # noqa: E402
from acppo.trainer import Trainer  # noqa: E402

ALGOS = ("acppo-ps", "acppo-d", "acppo-ha", "ippo", "mappo", "happo", "hatrpo", "maddpg")
RUNS: dict[str, tuple[str, dict]] = {
    **{algo: (algo, {}) for algo in ALGOS},
    # ACPPO as earlier versions ran it (docs/results/ rows marked so).
    **{f"{a}/legacy": (a, dict(LEGACY_FIELDS)) for a in ALGOS[:3]},
    # The readings of eq. 14-21 and the sequential scheme (docs/algorithms/acppo.md).
    "acppo-ps/network": ("acppo-ps", {"advantage_source": "network"}),
    "acppo-ps/centred": ("acppo-ps", {"delta_centering": True}),
    "acppo-ps/epoch": ("acppo-ps", {"coefficient_every": "epoch"}),
    "acppo-ps/alpha-one": ("acppo-ps", {"coefficient": "one"}),
    "acppo-ha/sequential": ("acppo-ha", {"update_scheme": "sequential"}),
}

PINNED: dict[str, tuple[str, float]] = {
    "acppo-ps": (
        "8ab58bc529b3589e2a7efc7310d4a27bc247e6dafdafd1238a24d895c89f2a1f",
        -0.022778458919693156,
    ),
    "acppo-d": (
        "c6d8bdb23342eaea0b4ae21b3ed1fb1dfa9101639319c31618af50fff19d43dd",
        0.011359321236899034,
    ),
    "acppo-ha": (
        "7e65604ae10f6403f0985ad2e4deacba4756ee2493a1e251a5756f682269a39e",
        0.09616593724057895,
    ),
    "acppo-ps/network": (
        "d32861ee49373744234ee57f1da041c2d2134f6c6879c7f28cf3d0dcf2972579",
        -0.21746065082377064,
    ),
    "acppo-ps/centred": (
        "43f085783da21775afe7736a45736071c6a88879183d51d2c408cbd1e99242af",
        -0.040023705360017314,
    ),
    "acppo-ps/epoch": (
        "8c36342d40e1332cf9cf4ea504d407120c4781e7c824a8b9f40e56b8f86d2d6f",
        -0.0459745257888127,
    ),
    "acppo-ps/alpha-one": (
        "0533d3aab78d6e8beb59203f63cc6705f25afde82cd63ce634cc168ba75e0e3b",
        0.020013608921471138,
    ),
    "acppo-ha/sequential": (
        "25636a5866def1128015c0bef6cb0f67604e14b88b369f5f13fabcb48d9f423c",
        -0.030745734422346876,
    ),
    "acppo-ps/legacy": (
        "a70cea4b48057e14b53894e502990c255dfeb325373b38e757453ed78eeeb05f",
        -0.32227552843286633,
    ),
    "acppo-d/legacy": (
        "ed9d7c82e329c90fb615214225de11ef24b4dc6782ff9f8112d84f04bf840534",
        -0.32649235374543795,
    ),
    "acppo-ha/legacy": (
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


def run(name: str, tmp_path, num_threads: int = 1) -> tuple[str, float]:
    """The final model's digest and deterministic evaluation of the pinned run ``name``
    (``num_threads`` physics threads; with 2, the update runs its critic and policy side by
    side, :mod:`acppo.overlap`)."""
    algo, overrides = RUNS[name]
    fields = dict(
        algo=algo,
        env="HalfCheetah",
        agent_conf="2x3",
        max_cycles=100,
        num_envs=2,
        num_threads=num_threads,
        rollout_length=100,
        total_steps=4 * 2 * 100,
        seed=3,
        eval_episodes=2,
        checkpoint_every=100,
        progress=False,
        run_dir=str(tmp_path / name.replace("/", "-")),
        **overrides,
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


@pytest.mark.parametrize("num_threads", [1, 2], ids=["one-thread", "side-by-side"])
@pytest.mark.parametrize("name", RUNS)
def test_pinned_run_is_bit_identical(name, num_threads, tmp_path):
    digest, mean_return = run(name, tmp_path, num_threads)
    want_digest, want_return = PINNED[name]
    assert mean_return == want_return, f"{name}: evaluation {mean_return!r} != {want_return!r}"
    assert digest == want_digest, f"{name}: parameters changed"


if __name__ == "__main__":
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        print("PINNED: dict[str, tuple[str, float]] = {")
        for name in sys.argv[1:] or RUNS:
            digest, mean_return = run(name, Path(tmp))
            print(f"    {name!r}: ({digest!r}, {mean_return!r}),")
        print("}")
