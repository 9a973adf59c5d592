"""Fast tests of the ACPPO trainer and of its job script ``examples/train_acppo.py``.

Budgets are tiny (2 envs x 20 steps, 2 policy epochs, one hidden layer of 16): the point is the
plumbing - exact resume (in process and after a SIGKILL), outputs of every variant on every kind
of task, the CLI's error handling, config validation and presets, and the non-finite-loss guard.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("mujoco")

from acppo.acppo import ACPPOConfig  # noqa: E402
from acppo.registry import preset  # noqa: E402
from acppo.runs import RunError  # noqa: E402
from acppo.trainer import TIMING_KEYS, Trainer  # noqa: E402

pytestmark = pytest.mark.filterwarnings(
    "ignore:Converting a tensor with requires_grad=True to a scalar:UserWarning"
)

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "train_acppo.py"
PYTHONPATH = os.pathsep.join(
    [str(ROOT / "packages" / "mamujoco_pz" / "src"), str(ROOT / "packages" / "acppo" / "src")]
)
CLEANRL_KEYS = (
    "charts/episodic_return",
    "charts/SPS",
    "losses/policy_loss",
    "losses/value_loss",
)
# Episode statistics are NaN in an iteration in which no episode ended; everything else is finite.
MAY_BE_NAN = ("charts/episodic_return", "charts/recent_return")
TASKS = {
    "matrix_game": ("matrix_game", None),
    "HalfCheetah-6x1": ("HalfCheetah", "6x1"),
    "Humanoid-17x1": ("Humanoid", "17x1"),
    "ManyAgentSwimmer-10x2": ("ManyAgentSwimmer", "10x2"),
}
ALGOS = ("acppo-ps", "acppo-d", "acppo-ha")
BATCH = 2 * 20


def tiny(iterations: int, **overrides) -> ACPPOConfig:
    """A config whose run is ``iterations`` iterations of 2 envs x 20 steps (episodes of 30)."""
    return ACPPOConfig(**tiny_fields(iterations, **overrides))


def tiny_fields(iterations: int, **overrides) -> dict:
    """The fields of :func:`tiny` (for the other on-policy algorithms' configs too)."""
    fields = dict(
        env="HalfCheetah",
        agent_conf="6x1",
        total_steps=iterations * BATCH,
        num_envs=2,
        num_threads=1,
        rollout_length=20,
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
    return fields


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def reproducible(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """The rows without the wall-time columns (compared as the exact strings written)."""
    return [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in rows]


def assert_same_state(a: dict, b: dict, what: str) -> None:
    """Nested state dicts with bit-identical tensors and equal everything else."""
    assert type(a) is type(b), what
    if isinstance(a, dict):
        assert a.keys() == b.keys(), what
        for key in a:
            assert_same_state(a[key], b[key], f"{what}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), what
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_state(x, y, f"{what}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), what
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        assert a == b, what


def script_env(*paths: Path) -> dict[str, str]:
    """The environment of a job-script subprocess: this tree's sources (and ``paths``)."""
    path = os.pathsep.join([*map(str, paths), PYTHONPATH])
    return {**os.environ, "PYTHONPATH": path, "MUJOCO_GL": "egl"}


def run_script(*args: str, timeout: float = 120, paths=()) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args],
        capture_output=True,
        text=True,
        env=script_env(*paths),
        cwd=ROOT,
        timeout=timeout,
    )


# --------------------------------------------------------------------------------------------
# 1. resume equivalence (in process)


@pytest.mark.parametrize("algo", ["acppo-ps", "acppo-ha"])
def test_resume_equals_uninterrupted_run(tmp_path, algo):
    # 4 iterations of 40 steps with episodes of 30: the stop after iteration 2 (step 40 of each
    # env) falls mid-episode, so the env state, last observation, RNGs, optimisers, value
    # normaliser and target network must all come back from the checkpoint.
    cfg = tiny(4, algo=algo, seed=3)
    full = Trainer(cfg, tmp_path / "full")
    full_eval = full.train()

    part_dir = tmp_path / "part"
    partial = Trainer(cfg, part_dir).train(max_iterations=2)
    assert partial == {"iteration": 2, "complete": False}
    assert [r["iteration"] for r in read_metrics(part_dir)] == ["1", "2"]
    assert torch.load(part_dir / "checkpoint.pt", weights_only=False)["iteration"] == 2
    assert not (part_dir / "eval.json").exists()

    resumed = Trainer.resume(part_dir)
    assert (resumed.iteration, resumed.global_step) == (2, 2 * BATCH)
    resumed_eval = resumed.train()

    full_rows, resumed_rows = read_metrics(tmp_path / "full"), read_metrics(part_dir)
    assert len(full_rows) == 4
    assert reproducible(resumed_rows) == reproducible(full_rows)
    assert resumed_eval == full_eval
    assert_same_state(resumed.model.state_dict(), full.model.state_dict(), "model")
    assert_same_state(resumed.model.optimizer_state(), full.model.optimizer_state(), "optim")
    # Sanity: the comparison can fail - another seed gives other metrics.
    other = Trainer(dataclasses.replace(cfg, seed=4), tmp_path / "other")
    other.train(max_iterations=1)
    assert reproducible(read_metrics(tmp_path / "other"))[0] != reproducible(full_rows)[0]


def test_resume_of_a_generic_parallel_env_run(tmp_path, monkeypatch):
    # The matrix game runs on the generic ParallelEnv adapter, whose checkpointed state is its
    # pickled instances: a resumed run equals the uninterrupted one.
    cfg = preset(
        "tuned", env="matrix_game", total_steps=6 * 50, num_envs=5, rollout_length=10,
        eval_episodes=2, checkpoint_every=1, progress=False, seed=2,
    )  # fmt: skip
    full_eval = Trainer(cfg, tmp_path / "full").train()
    Trainer(cfg, tmp_path / "part").train(max_iterations=3)
    resumed = Trainer.resume(tmp_path / "part")
    assert resumed.iteration == 3
    assert resumed.train() == full_eval
    assert reproducible(read_metrics(tmp_path / "part")) == reproducible(
        read_metrics(tmp_path / "full")
    )

    # An env that cannot save its state: the run warns at its start, the checkpoint says why,
    # and resume refuses it naming the file.
    import acppo.envs

    monkeypatch.setattr(acppo.envs, "env_state", lambda env: (None, "instances do not pickle"))
    with pytest.warns(UserWarning, match="instances do not pickle.*cannot be resumed") as seen:
        Trainer(cfg, tmp_path / "unsaved").train(max_iterations=2)
    assert len(seen) == 1
    with pytest.raises(RunError, match=r"checkpoint.pt holds no env state \(instances do not"):
        Trainer.resume(tmp_path / "unsaved")


THIRD_PARTY_ENV = """
import gymnasium
import numpy as np
from pettingzoo import ParallelEnv


class Reach(ParallelEnv):
    # Two agents move a point on a line; the team is paid for keeping it near 0.5. Episodes
    # are truncated after 7 steps, terminated early when the point leaves [-2, 2].
    metadata = {"name": "reach_v0"}

    def __init__(self):
        self.possible_agents = ["a", "b"]
        self.agents = []
        self._rng = np.random.default_rng()

    def observation_space(self, agent):
        return gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float32)

    def action_space(self, agent):
        return gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def _obs(self):
        return {a: np.array([self.x, self.t], np.float32) for a in self.agents}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents, self.t = list(self.possible_agents), 0
        self.x = float(self._rng.uniform(-1, 1))
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        self.x += 0.3 * sum(float(actions[a][0]) for a in self.agents)
        self.t += 1
        reward = -abs(self.x - 0.5)
        term, trunc = abs(self.x) > 2, self.t >= 7
        obs = self._obs()
        out = (obs, dict.fromkeys(self.agents, reward), dict.fromkeys(self.agents, term),
               dict.fromkeys(self.agents, trunc), {a: {} for a in self.agents})
        if term or trunc:
            self.agents = []
        return out


def parallel_env():
    return Reach()
"""


def test_third_party_parallel_env_by_entry_point(tmp_path, monkeypatch):
    """Any PettingZoo ParallelEnv with Box spaces trains through ``env="module:callable"`` on
    the generic adapter: multi-step episodes, terminations and truncations, exact resume."""
    (tmp_path / "reach_env.py").write_text(THIRD_PARTY_ENV)
    monkeypatch.syspath_prepend(str(tmp_path))
    cfg = dataclasses.replace(tiny(4, seed=5), env="reach_env:parallel_env")
    full_eval = Trainer(cfg, tmp_path / "full").train()
    rows = read_metrics(tmp_path / "full")
    assert len(rows) == 4 and math.isfinite(full_eval["mean_return"])
    assert any(r["charts/episodic_return"] not in ("", "nan") for r in rows)
    Trainer(cfg, tmp_path / "part").train(max_iterations=2)
    resumed = Trainer.resume(tmp_path / "part")
    assert resumed.train() == full_eval
    assert reproducible(read_metrics(tmp_path / "part")) == reproducible(rows)


def test_entry_point_is_the_same_env_as_its_name(tmp_path):
    named = preset("tuned", env="matrix_game", total_steps=3 * 500, eval_episodes=2, progress=False)
    entry = dataclasses.replace(named, env="mamujoco_pz.matrix_game_v0:parallel_env")
    assert Trainer(entry, tmp_path / "entry").train() == Trainer(named, tmp_path / "named").train()
    assert reproducible(read_metrics(tmp_path / "entry")) == reproducible(
        read_metrics(tmp_path / "named")
    )


@pytest.mark.parametrize(
    ("env", "match"),
    [
        ("no_such_module_xyz:parallel_env", "cannot import 'no_such_module_xyz'"),
        ("mamujoco_pz:no_such_env", "has no 'no_such_env'"),
        ("mamujoco_pz:__version__", "is not callable"),
        (":parallel_env", "must be 'module:callable'"),
    ],
)
def test_bad_entry_points_name_the_env(env, match):
    with pytest.raises(ValueError, match=match) as info:
        Trainer(dataclasses.replace(tiny(1), env=env))
    assert env in str(info.value)


def test_early_stop_checkpoints_between_checkpoint_intervals(tmp_path):
    partial = Trainer(tiny(4, checkpoint_every=10), tmp_path).train(max_iterations=3)
    assert partial == {"iteration": 3, "complete": False}
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=False)["iteration"] == 3
    Trainer.resume(tmp_path).train()
    assert [r["iteration"] for r in read_metrics(tmp_path)] == ["1", "2", "3", "4"]
    with pytest.raises(ValueError, match="max_iterations"):
        Trainer(tiny(1), tmp_path / "bad").train(max_iterations=1.5)


def test_resume_of_a_finished_run_only_evaluates(tmp_path):
    trainer = Trainer(tiny(2), tmp_path)
    first = trainer.train()
    rows = read_metrics(tmp_path)
    again = Trainer.resume(tmp_path)
    assert again.iteration == 2
    assert again.train() == first
    assert read_metrics(tmp_path) == rows


def test_resume_needs_config_and_checkpoint(tmp_path):
    with pytest.raises(RunError, match="does not exist: no run"):
        Trainer.resume(tmp_path / "missing")
    with pytest.raises(RunError, match="config.json does not exist"):
        Trainer.resume(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps(dataclasses.asdict(tiny(1))))
    with pytest.raises(RunError, match="checkpoint.pt does not exist"):
        Trainer.resume(tmp_path)


# --------------------------------------------------------------------------------------------
# 2. SIGKILL recovery of the job script


def _count_rows(path: Path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def test_sigkill_then_resume_equals_uninterrupted_run(tmp_path):
    run_dir = tmp_path / "killed"
    iterations = 25
    args = [
        "--env", "HalfCheetah", "--agent-conf", "6x1", "--algo", "acppo-ps", "--seed", "5",
        "--total-steps", str(iterations * BATCH), "--num-envs", "2", "--num-threads", "1",
        "--rollout-length", "20", "--ppo-epochs", "2", "--critic-epochs", "1",
        "--num-minibatches", "2", "--hidden-sizes", "16", "--max-cycles", "30",
        "--eval-episodes", "2", "--checkpoint-every", "1", "--no-progress",
        "--run-dir", str(run_dir),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": PYTHONPATH, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPT), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        cwd=ROOT,
    )
    try:
        deadline = time.monotonic() + 60
        while not (
            (run_dir / "checkpoint.pt").exists() and _count_rows(run_dir / "metrics.csv") >= 2
        ):
            assert proc.poll() is None, f"the run ended before the kill: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no checkpoint and 2 metrics rows within 60 s"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    killed_at = torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"]
    assert 1 <= killed_at < iterations
    assert not (run_dir / "eval.json").exists()

    # Torn writes a kill can leave behind: a half-written temp checkpoint and a metrics row cut
    # off mid-line. Neither may break the resume or leak into the final metrics.
    (run_dir / "checkpoint.pt.tmp").write_bytes(b"\x80\x02 torn pickle")
    with (run_dir / "metrics.csv").open("a", newline="") as f:
        f.write("0.5,1.2,0.0,-0.01")

    resumed = run_script("--resume", str(run_dir))
    assert resumed.returncode == 0, resumed.stderr
    assert f"run directory: {run_dir}" in resumed.stdout

    # The same config, uninterrupted, in process (the config the script recorded).
    fields = json.loads((run_dir / "config.json").read_text())
    fields["hidden_sizes"] = tuple(fields["hidden_sizes"])
    reference = Trainer(ACPPOConfig(**fields), tmp_path / "reference")
    reference_eval = reference.train()

    rows = read_metrics(run_dir)
    assert [int(r["iteration"]) for r in rows] == list(range(1, iterations + 1))
    assert reproducible(rows) == reproducible(read_metrics(tmp_path / "reference"))
    assert json.loads((run_dir / "eval.json").read_text()) == reference_eval
    final = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert final["iteration"] == iterations
    assert_same_state(final["model"], reference.model.state_dict(), "model")


def test_checkpoint_write_is_atomic(tmp_path, monkeypatch):
    # A write that dies half-way (as under SIGKILL) leaves the previous checkpoint intact.
    trainer = Trainer(tiny(3), tmp_path)
    real_save = torch.save
    calls = []

    def dying_save(obj, f, *args, **kwargs):
        calls.append(f)
        if len(calls) == 2:
            Path(f).write_bytes(b"\x80\x02 half a pickle")
            raise KeyboardInterrupt("killed mid-write")
        return real_save(obj, f, *args, **kwargs)

    monkeypatch.setattr(torch, "save", dying_save)
    with pytest.raises(KeyboardInterrupt):
        trainer.train()
    monkeypatch.setattr(torch, "save", real_save)
    assert Path(calls[1]) != tmp_path / "checkpoint.pt"
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=False)["iteration"] == 1
    resumed = Trainer.resume(tmp_path)
    assert resumed.iteration == 1
    resumed.train()
    assert [r["iteration"] for r in read_metrics(tmp_path)] == ["1", "2", "3"]


# --------------------------------------------------------------------------------------------
# 3. smoke: every variant on every kind of task


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("algo", ALGOS)
def test_smoke_outputs(tmp_path, task, algo):
    env, agent_conf = TASKS[task]
    cfg = tiny(2, env=env, agent_conf=agent_conf, algo=algo)
    result = Trainer(cfg, tmp_path).train()

    for name in ("config.json", "metrics.csv", "checkpoint.pt", "eval.json", "learning_curve.png"):
        assert (tmp_path / name).is_file(), name
        assert (tmp_path / name).stat().st_size > 0, name
    recorded = json.loads((tmp_path / "config.json").read_text())
    assert recorded == json.loads(json.dumps(dataclasses.asdict(cfg)))
    assert json.loads((tmp_path / "eval.json").read_text()) == result
    assert result["episodes"] == 2 and math.isfinite(result["mean_return"])
    assert (tmp_path / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    rows = read_metrics(tmp_path)
    assert [(r["iteration"], r["global_step"]) for r in rows] == [("1", "40"), ("2", "80")]
    for key in CLEANRL_KEYS:
        assert key in rows[0], key
    for row in rows:
        for key, value in row.items():
            if key not in MAY_BE_NAN:
                assert math.isfinite(float(value)), (key, value)
    # 80 steps per env with episodes of at most 30 steps: some episode ended by iteration 2.
    assert math.isfinite(float(rows[-1]["charts/episodic_return"]))
    assert float(rows[-1]["charts/SPS"]) > 0
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=False)["iteration"] == 2


# --------------------------------------------------------------------------------------------
# 4. the job script


def test_script_tiny_run_prints_run_dir_and_evaluation(tmp_path):
    run_dir = tmp_path / "run"
    out = run_script(
        "--env", "matrix_game", "--total-steps", "80", "--num-envs", "2", "--rollout-length",
        "20", "--ppo-epochs", "2", "--critic-epochs", "1", "--num-minibatches", "1",
        "--hidden-sizes", "16", "--eval-episodes", "2", "--no-progress", "--run-dir",
        str(run_dir),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    head, _, rest = out.stdout.partition("{")
    assert f"run directory: {run_dir}" in head
    printed = json.loads("{" + rest)
    assert printed == json.loads((run_dir / "eval.json").read_text())
    assert printed["episodes"] == 2 and math.isfinite(printed["mean_return"])
    assert len(read_metrics(run_dir)) == 2


def test_script_help_mentions_algo():
    out = run_script("--help")
    assert out.returncode == 0, out.stderr
    assert "--algo" in out.stdout
    assert "acppo-ha" in out.stdout
    assert "--resume" in out.stdout or "--preset" in out.stdout


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--ppo-epochs", "0"], "ppo_epochs"),
        (["--algo", "nope"], "algo"),
        (["--total-steps", "10"], "total_steps"),
        (["--env", "NoSuchRobot"], "NoSuchRobot"),
    ],
)
def test_script_rejects_bad_values(tmp_path, args, field):
    run_dir = tmp_path / "run"
    out = run_script(*args, "--no-progress", "--run-dir", str(run_dir))
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert field in text or field.replace("_", "-") in text, text
    # Rejected before any training: nothing was written.
    assert not run_dir.exists()
    if field == "NoSuchRobot":
        assert "valid scenarios" in text and "HalfCheetah" in text, text
        assert "run directory" not in out.stdout


# --------------------------------------------------------------------------------------------
# 5. config validation and presets


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"actor_lr": 0.0}, "actor_lr"),
        ({"actor_lr": -1e-4}, "actor_lr"),
        ({"critic_lr": 0.0}, "critic_lr"),
        ({"critic_lr": math.nan}, "critic_lr"),
        ({"ppo_epochs": 0}, "ppo_epochs"),
        ({"ppo_epochs": -3}, "ppo_epochs"),
        ({"critic_epochs": 0}, "critic_epochs"),
        ({"gamma": 1.01}, "gamma"),
        ({"gamma": -0.1}, "gamma"),
        ({"alpha_eps": 1.0}, "alpha_eps"),
        ({"alpha_eps": 1.5}, "alpha_eps"),
        ({"total_steps": 4 * 1000 - 1}, "total_steps"),
        ({"num_minibatches": 4 * 1000 + 1, "total_steps": 10**6}, "num_minibatches"),
        ({"num_envs": 0}, "num_envs"),
        ({"rollout_length": 0}, "rollout_length"),
        ({"update_threads": 0}, "update_threads"),
        ({"worker_timeout_s": 0.0}, "worker_timeout_s"),
        ({"worker_timeout_s": math.inf}, "worker_timeout_s"),
        # A value outside a Literal's (or a bool's) choices, set through the Python API or a
        # config.json: the CLI's choices do not guard these.
        ({"coefficient_every": "batch"}, "coefficient_every must be one of 'iteration', 'epoch'"),
        ({"optimizer": "sgd"}, "optimizer"),
        ({"delta_centering": "sample"}, "delta_centering must be one of False, True, 'agents'"),
        ({"value_clip": 1}, "value_clip must be one of False, True; got 1"),
        ({"agent_order": None}, "agent_order"),
    ],
)
def test_invalid_config_raises_naming_the_field(overrides, field):
    cfg = preset("paper", **overrides)
    with pytest.raises(ValueError, match=field):
        cfg.validate()
    with pytest.raises(ValueError, match=field):
        Trainer(cfg)


def test_update_runs_on_update_threads_and_restores_torch_threads(tmp_path, monkeypatch):
    trainer = Trainer(tiny(2, update_threads=2), run_dir=tmp_path / "run")
    seen = []
    update = trainer.model.update

    def recording(*args):
        seen.append(torch.get_num_threads())
        return update(*args)

    monkeypatch.setattr(trainer.model, "update", recording)
    trainer.train()
    assert seen == [2, 2]
    assert torch.get_num_threads() == 1  # torch_threads, for the rollouts and the evaluation


def test_valid_configs_pass():
    for name in ("paper", "tuned"):
        cfg = preset(name)
        assert cfg.validate() is cfg
    # Boundaries that are allowed: gamma 1, one batch of budget, one sample per mini-batch.
    preset("paper", gamma=1.0, total_steps=4000, num_minibatches=4000).validate()
    preset("paper", worker_timeout_s=None).validate()  # wait for workers indefinitely


def test_paper_preset_values():
    cfg = preset("paper")
    expected = dict(
        actor_lr=5e-6,
        critic_lr=5e-3,
        ppo_epochs=50,
        clip_eps=0.2,
        entropy_coef=0.01,
        max_grad_norm=10.0,
        num_minibatches=1,
        num_envs=4,
        rollout_length=1000,
        optimizer="rmsprop",
        hidden_sizes=(64,),
        activation="relu",
        std_x_coef=1.0,
        std_y_coef=0.5,
        gamma=0.99,
    )
    assert {k: getattr(cfg, k) for k in expected} == expected


def test_tuned_preset_values_and_overrides():
    paper, tuned = preset("paper"), preset("tuned")
    expected = dict(
        actor_lr=5e-4,
        critic_lr=5e-3,
        ppo_epochs=10,
        critic_epochs=5,
        num_minibatches=4,
        num_envs=8,
        rollout_length=250,
        activation="tanh",
        value_loss="huber",  # the baselines' critic loss (the paper's: eq. 22's squared error)
        value_clip=True,
    )
    assert {k: getattr(tuned, k) for k in expected} == expected
    # Everything else is the paper's.
    others = [f.name for f in dataclasses.fields(ACPPOConfig) if f.name not in expected]
    assert {k: getattr(tuned, k) for k in others} == {k: getattr(paper, k) for k in others}
    # Overrides return a copy and leave the preset alone.
    custom = preset("tuned", seed=7, algo="acppo-d")
    assert (custom.seed, custom.algo) == (7, "acppo-d")
    assert (custom.threshold, custom.shared) == ("hard", True)
    assert preset("tuned").seed == 1
    assert preset("paper", algo="acppo-ha").shared is False
    with pytest.raises(ValueError, match="unknown preset"):
        preset("nope")


# --------------------------------------------------------------------------------------------
# 6. non-finite loss


def test_nan_loss_stops_with_iteration_and_checkpoint(tmp_path):
    trainer = Trainer(tiny(5), tmp_path)
    step = trainer.env.step

    def poisoned_step(actions):
        obs, rewards, terminated, truncated, infos = step(actions)
        if trainer.iteration == 2:  # collecting iteration 3
            rewards = np.full_like(rewards, np.nan)
        return obs, rewards, terminated, truncated, infos

    trainer.env.step = poisoned_step
    with pytest.raises(FloatingPointError, match="iteration 3") as info:
        trainer.train()
    message = str(info.value)
    assert "non-finite loss" in message
    assert str(tmp_path / "checkpoint.pt") in message
    assert len(read_metrics(tmp_path)) == 2
    assert not (tmp_path / "eval.json").exists()

    # The last good checkpoint loads, and the run resumes from it (with the healthy env).
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert state["iteration"] == 2
    assert all(torch.isfinite(v).all() for v in state["model"].values() if v.is_floating_point())
    resumed = Trainer.resume(tmp_path)
    assert resumed.iteration == 2
    assert math.isfinite(resumed.train()["mean_return"])
    assert len(read_metrics(tmp_path)) == 5


def test_nan_loss_before_any_checkpoint_says_so(tmp_path):
    trainer = Trainer(tiny(4, checkpoint_every=3), tmp_path)
    step = trainer.env.step

    def poisoned_step(actions):
        obs, rewards, terminated, truncated, infos = step(actions)
        return obs, np.full_like(rewards, np.nan), terminated, truncated, infos

    trainer.env.step = poisoned_step
    with pytest.raises(FloatingPointError, match="iteration 1.*no checkpoint"):
        trainer.train()
    assert not (tmp_path / "checkpoint.pt").exists()


# --------------------------------------------------------------------------------------------
# 6. a run's life through the job script: signals, resume flags, errors, one process per run


def tiny_args(run_dir: Path, iterations: int, **overrides) -> list[str]:
    """The job script's flags for :func:`tiny_fields` (seed 5) writing to ``run_dir``."""
    fields = tiny_fields(iterations, seed=5, run_dir=str(run_dir), **overrides)
    args = []
    for name, value in fields.items():
        flag = "--" + name.replace("_", "-")
        if isinstance(value, bool):
            args.append(flag if value else "--no-" + name.replace("_", "-"))
        elif isinstance(value, tuple):
            args += [flag, *map(str, value)]
        else:
            args += [flag, str(value)]
    return args


def start_script(*args: str, paths=()) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(SCRIPT), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=script_env(*paths),
        cwd=ROOT,
    )


def wait_for_rows(proc: subprocess.Popen, run_dir: Path, rows: int, timeout: float = 90) -> None:
    """Until ``run_dir`` has a checkpoint and ``rows`` metrics rows (the run still going)."""
    deadline = time.monotonic() + timeout
    while not (
        (run_dir / "checkpoint.pt").exists() and _count_rows(run_dir / "metrics.csv") >= rows
    ):
        assert proc.poll() is None, f"the run ended early: {proc.communicate()}"
        assert time.monotonic() < deadline, f"no checkpoint and {rows} rows within {timeout} s"
        time.sleep(0.005)


def recorded_config(run_dir: Path, **changes) -> ACPPOConfig:
    fields = json.loads((run_dir / "config.json").read_text())
    fields["hidden_sizes"] = tuple(fields["hidden_sizes"])
    return ACPPOConfig(**{**fields, **changes, "run_dir": None})


def snapshot(run_dir: Path) -> dict[str, bytes]:
    """Every file under ``run_dir`` with its bytes (what a refused command must not change)."""
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}


def stopped_line(stderr: str, name: str, iterations: int) -> tuple[int, list[str]]:
    """The iteration and resume command of the one line a stopped run ends with."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert f"{name}: stopping after this iteration; again to stop at once" in lines, stderr
    match = re.fullmatch(
        rf"{name}: stopped after iteration (\d+) of {iterations}, checkpoint written\. "
        r"Resume with: (.+)",
        lines[-1],
    )
    assert match, stderr
    return int(match[1]), shlex.split(match[2])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_with_a_checkpoint_and_the_resume_command(tmp_path, sig):
    """Ctrl-C (or a scheduler's SIGTERM) finishes the iteration, checkpoints and prints one
    line with the command that resumes; that command with a new --total-steps continues
    exactly: the result is the uninterrupted run of that budget."""
    run_dir, name = tmp_path / "run", signal.Signals(sig).name
    proc = start_script(*tiny_args(run_dir, 500))
    wait_for_rows(proc, run_dir, 2)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr
    stopped, command = stopped_line(stderr, name, 500)
    assert command[0] == sys.executable and command[1:] == [str(SCRIPT), "--resume", str(run_dir)]
    assert torch.load(run_dir / "checkpoint.pt", weights_only=False)["iteration"] == stopped
    assert [int(r["iteration"]) for r in read_metrics(run_dir)] == list(range(1, stopped + 1))
    assert not (run_dir / "eval.json").exists()

    total = (stopped + 3) * BATCH
    resumed = subprocess.run(
        [*command, "--total-steps", str(total)],
        capture_output=True, text=True, env=script_env(), cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    reference = Trainer(recorded_config(run_dir), tmp_path / "reference")
    assert reference.cfg.total_steps == total  # the new budget is recorded in config.json
    assert json.loads((run_dir / "eval.json").read_text()) == reference.train()
    rows = read_metrics(run_dir)
    assert reproducible(rows) == reproducible(read_metrics(tmp_path / "reference"))
    assert len(rows) == stopped + 3


def test_second_ctrl_c_stops_at_once_and_the_checkpoint_stays_valid(tmp_path):
    run_dir = tmp_path / "run"
    proc = start_script(*tiny_args(run_dir, 500, ppo_epochs=300))  # iterations of ~1 s
    wait_for_rows(proc, run_dir, 1)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGINT, stderr
    assert "Traceback" not in stderr
    last = stderr.strip().splitlines()[-1]
    match = re.fullmatch(
        r"stopped at once; the checkpoint of iteration (\d+) is intact\. Resume with: .+", last
    )
    assert match, stderr
    resumed = Trainer.resume(run_dir)
    assert resumed.iteration == int(match[1])
    assert resumed.train(max_iterations=resumed.iteration + 1)["iteration"] == int(match[1]) + 1


def test_extending_a_finished_run_equals_the_longer_run(tmp_path):
    Trainer(tiny(2), tmp_path / "short").train()
    extended = Trainer.resume(tmp_path / "short", total_steps=4 * BATCH, eval_episodes=3)
    assert (extended.iteration, extended.num_iterations) == (2, 4)
    longer = Trainer(tiny(4, eval_episodes=3), tmp_path / "long")
    assert extended.train() == longer.train()
    assert reproducible(read_metrics(tmp_path / "short")) == reproducible(
        read_metrics(tmp_path / "long")
    )
    assert_same_state(extended.model.state_dict(), longer.model.state_dict(), "model")
    with pytest.raises(ValueError, match="total_steps 40 is below the 160 steps"):
        Trainer.resume(tmp_path / "short", total_steps=BATCH)
    with pytest.raises(ValueError, match="lr, seed cannot change on resume"):
        Trainer.resume(tmp_path / "short", seed=2, lr=0.1)


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("finished")
    Trainer(tiny(2), run_dir).train()
    return run_dir


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--lr", "0.1"], "error: --lr cannot change on resume"),
        (["--algo", "mappo"], "error: --algo cannot change on resume"),
        (["--seed=3", "--total-steps", "200"], "error: --seed cannot change on resume"),
        (["--total-steps", "40"], "error: total_steps 40 is below the 80 steps"),
        (["--total-steps", "many"], "error: argument --total-steps: invalid int value"),
    ],
)
def test_resume_refuses_other_flags_in_one_line(finished, args, message):
    before = snapshot(finished)
    out = run_script("--resume", str(finished), *args)
    assert out.returncode != 0
    assert out.stderr.strip().startswith(message) and len(out.stderr.strip().splitlines()) == 1
    assert snapshot(finished) == before


def test_a_new_run_refuses_a_directory_holding_a_run(finished):
    """A new run in an earlier run's directory would append to its metrics.csv and replace its
    checkpoint: refused in one line that names the directory and the way to resume it, in
    training and from the script, and the run's files are left untouched (``.lock`` names the
    last process that took the lock)."""

    def files(run_dir):
        return {k: v for k, v in snapshot(run_dir).items() if k != ".lock"}

    before = files(finished)
    with pytest.raises(RunError, match="already holds a run .*--resume"):
        Trainer(tiny(2), finished).train()
    out = run_script(
        "--env", "matrix_game", "--total-steps", "80", "--num-envs", "2", "--rollout-length",
        "20", "--no-progress", "--run-dir", str(finished),
    )  # fmt: skip
    assert out.returncode != 0
    err = out.stderr.strip()
    assert err.startswith(f"error: {finished} already holds a run") and len(err.splitlines()) == 1
    assert files(finished) == before


def test_a_trainer_continues_its_own_run_in_process(tmp_path):
    trainer = Trainer(tiny(3), tmp_path)
    trainer.train(max_iterations=1)
    trainer.train()  # the same run, not a new one in its directory
    assert len(read_metrics(tmp_path)) == 3


def _damage(run_dir: Path, case: str) -> Path:
    """A copy of a run with one file damaged as ``case`` says; returns the file named."""
    ckpt = run_dir / "checkpoint.pt"
    if case == "missing directory":
        return run_dir / "nowhere"
    if case == "truncated checkpoint":
        ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    elif case == "empty checkpoint":
        ckpt.write_bytes(b"")
    elif case == "not a checkpoint":
        torch.save({"weights": 1}, ckpt)
    elif case == "bad config":
        (run_dir / "config.json").write_text('{"algo": "acppo-ps", "lr": ')
        return run_dir / "config.json"
    return ckpt


RUN_DAMAGE = ["missing directory", "truncated checkpoint", "empty checkpoint", "not a checkpoint"]


@pytest.mark.parametrize("case", [*RUN_DAMAGE, "bad config"])
@pytest.mark.parametrize("script", ["train_acppo.py --resume", "eval.py"])
def test_a_damaged_run_is_one_line_naming_the_file_and_stays_as_it_was(
    finished, tmp_path, case, script
):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    named = _damage(run_dir, case)
    before = snapshot(run_dir)
    path = SCRIPT if script.startswith("train") else ROOT / "examples" / "eval.py"
    flag = ["--resume"] if script.startswith("train") else []
    out = subprocess.run(
        [sys.executable, str(path), *flag, str(named.parent if named.suffix else named)],
        capture_output=True, text=True, env=script_env(), cwd=ROOT, timeout=120,
    )  # fmt: skip
    lines = out.stderr.strip().splitlines()
    assert out.returncode != 0 and len(lines) == 1, out.stderr
    assert lines[0].startswith(f"error: {named}"), lines[0]
    assert snapshot(run_dir) == before


def test_one_process_per_run_directory(tmp_path):
    """A resume (or a new run) on a directory another process trains in is refused, naming
    that process's PID, and changes nothing; once that process is killed, resume works."""
    run_dir = tmp_path / "run"
    proc = start_script(*tiny_args(run_dir, 2000))
    try:
        wait_for_rows(proc, run_dir, 2)
        for args in (["--resume", str(run_dir)], tiny_args(run_dir, 10)):
            out = run_script(*args)
            assert out.returncode != 0, out.stderr
            assert f"is in use by another process (PID {proc.pid})" in out.stderr
            assert "Traceback" not in out.stderr
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    rows = [int(r["iteration"]) for r in read_metrics(run_dir) if r["iteration"].isdigit()]
    assert rows == list(range(1, len(rows) + 1))  # nothing appended twice
    # The OS released the killed process's lock: its resume is not blocked.
    resumed = Trainer.resume(run_dir)
    assert resumed.train(max_iterations=resumed.iteration + 1)["complete"] is False


SPREAD_ENV = """
from mpe2 import simple_spread_v4


def parallel_env():
    return simple_spread_v4.parallel_env(N=3, max_cycles=25, continuous_actions=True)
"""


def test_mpe2_run_interrupted_and_resumed_equals_the_uninterrupted_one(tmp_path, monkeypatch):
    """A third-party env (mpe2's simple_spread_v4, whose instances hold pygame objects) through
    the job script: no warning flood, Ctrl-C, resume exactly."""
    pytest.importorskip("mpe2")
    (tmp_path / "spread_env.py").write_text(SPREAD_ENV)
    monkeypatch.syspath_prepend(str(tmp_path))
    run_dir = tmp_path / "run"
    args = tiny_args(run_dir, 500, env="spread_env:parallel_env")
    proc = start_script(*args, paths=[tmp_path])
    wait_for_rows(proc, run_dir, 3)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGINT, stderr
    assert "WARNING" not in stderr and "Warning" not in stderr, stderr[:2000]
    stopped, command = stopped_line(stderr, "SIGINT", 500)
    total = (stopped + 4) * BATCH
    resumed = run_script("--resume", str(run_dir), "--total-steps", str(total), paths=[tmp_path])
    assert resumed.returncode == 0, resumed.stderr
    assert "WARNING" not in resumed.stderr

    reference = Trainer(recorded_config(run_dir), tmp_path / "reference")
    assert json.loads((run_dir / "eval.json").read_text()) == reference.train()
    rows = read_metrics(run_dir)
    assert len(rows) == stopped + 4
    assert reproducible(rows) == reproducible(read_metrics(tmp_path / "reference"))
