"""The GPU path end to end: training, evaluation, checkpoint and resume on CUDA, and the checkpoint
loaded on the CPU.  Skipped where torch sees no CUDA device (CI has none: the CPU path is the
tested one); run on a GPU machine with ``pytest tests/learning/test_gpu.py``."""

import json

import pytest
import torch

from marjam.learning.trained import load_trained
from marjam.learning.trainer import TrainConfig, Trainer

SHORT = {"time": {"slots": 12}}
RUN = dict(envs=2, eval_every=48, eval_episodes=2, learning_starts=24, predictor_episodes=2, predictor_epochs=1,
           predictor_finetune_every=48)
cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="torch sees no CUDA device")


def _lines(folder):
    lines = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in line.items() if k not in ("wall_s", "eval_s")} for line in lines]


@cuda
@pytest.mark.parametrize("algo", ["sac-cvae", "td3", "ppo"])
def test_a_cuda_run_resumes_exactly_and_its_checkpoint_loads_on_the_cpu(tmp_path, algo):
    def train(folder, steps):
        Trainer(SHORT, TrainConfig(algo=algo, steps=steps, device="cuda", **RUN), out=folder, progress=False).train()

    train(tmp_path / "whole", 144)
    train(tmp_path / "parts", 96)
    resumed = Trainer.resume(tmp_path / "parts", steps=144, progress=False)
    assert resumed.agent.device.type == "cuda" and resumed.resume_note is None
    resumed.train()
    assert _lines(tmp_path / "parts") == _lines(tmp_path / "whole")
    on_cpu = load_trained(tmp_path / "whole", device="cpu")
    assert all(p.device.type == "cpu" for p in on_cpu.agent.parameters())
    moved = Trainer.resume(tmp_path / "whole", steps=192, progress=False, device="cpu")
    assert moved.agent.device.type == "cpu"
    moved.train()
