"""BenchMARL's MAPPO trains on our envs through mamujoco_pz.benchmarl_task (nox -s benchmarl).

BenchMARL 1.5.2 needs torchrl < 0.12, so it has a session of its own, beside the compat
session's torchrl 0.14.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("benchmarl")
torch = pytest.importorskip("torch")

from benchmarl.algorithms import MappoConfig  # noqa: E402
from benchmarl.experiment import Callback, Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models import MlpConfig  # noqa: E402

from mamujoco_pz.benchmarl_task import MaMuJoCoTask, group_by_spaces, mamujoco_task  # noqa: E402

FRAMES_PER_BATCH, ITERS, EPISODE = 200, 3, 50


class Record(Callback):
    """Keeps every collected batch and every training step's losses."""

    def __init__(self):
        super().__init__()
        self.batches, self.losses = [], []

    def on_batch_collected(self, batch):
        self.batches.append(batch.detach().clone())

    def on_train_end(self, training_td, group):
        self.losses.append({k: float(v.mean()) for k, v in training_td.items() if "loss" in k})


def _config(tmp_path) -> ExperimentConfig:
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = ITERS
    cfg.max_n_frames = None
    cfg.on_policy_collected_frames_per_batch = FRAMES_PER_BATCH
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_n_minibatch_iters = 2
    cfg.on_policy_minibatch_size = 100
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.checkpoint_at_end = False
    cfg.save_folder = str(tmp_path)
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    return cfg


@pytest.mark.parametrize(
    ("conf", "groups"),
    [
        ("2x3", {"agent": ["agent_0", "agent_1"]}),
        (
            "6x1",  # observation sizes 9, 9, 8, 9, 9, 8: two groups TorchRL can stack
            {
                "obs9_act1": ["agent_0", "agent_1", "agent_3", "agent_4"],
                "obs8_act1": ["agent_2", "agent_5"],
            },
        ),
    ],
)
def test_mappo_trains_on_half_cheetah(conf, groups, tmp_path):
    record = Record()
    experiment = Experiment(
        task=mamujoco_task("HalfCheetah", conf, max_cycles=EPISODE),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=_config(tmp_path),
        callbacks=[record],
    )
    assert experiment.group_map == groups
    experiment.run()

    assert experiment.n_iters_performed == ITERS
    assert experiment.total_frames == ITERS * FRAMES_PER_BATCH
    assert len(record.batches) == ITERS
    for batch in record.batches:
        assert batch.numel() == FRAMES_PER_BATCH  # [2 envs, 100 steps]
        assert batch["state"].shape[-1] == 17
        for group, agents in groups.items():
            reward = batch["next", group, "reward"]
            assert reward.shape[-2] == len(agents) and torch.isfinite(reward).all()
    # episodes of 50 steps end in every 100-step slice of each env: finite episode returns,
    # the same for every agent (the team reward)
    last = record.batches[-1]
    for group in groups:
        done = last["next", group, "done"].squeeze(-1).all(-1)
        returns = last["next", group, "episode_reward"][done]
        assert returns.numel() > 0 and torch.isfinite(returns).all()
        assert torch.allclose(returns, returns[..., :1].expand_as(returns))
    assert record.losses and all(math.isfinite(v) for d in record.losses for v in d.values())


def test_task_enum_lists_every_registered_task():
    from mamujoco_pz import TASKS, parallel_env

    assert len(MaMuJoCoTask) == len(TASKS)
    task = MaMuJoCoTask.HUMANOID_9_8.get_task({"max_cycles": 10})
    assert task.config == {"scenario": "Humanoid", "agent_conf": "9|8", "max_cycles": 10}
    assert group_by_spaces(parallel_env("Humanoid", "9|8")) == {
        "obs242_act9": ["agent_0"],
        "obs170_act8": ["agent_1"],
    }
