"""marjam as a BenchMARL task (`marjam.torchrl.benchmarl_task.MarjamTask`): BenchMARL's MAPPO trains on
it at a tiny budget, and its policy plays under marjam's evaluation protocol."""

import pytest

pytest.importorskip("benchmarl")

import torch
from benchmarl.algorithms import MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models import MlpConfig

from marjam.evaluation import evaluate
from marjam.torchrl import TorchRLPolicy
from marjam.torchrl.benchmarl_task import MarjamTask


def test_the_task_reads_groups_observations_and_state_from_the_env():
    task = MarjamTask("extended")
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    assert task.group_map(env) == {"alice": ["alice"], "jammers": ["bob_0", "bob_1", "bob_2"]}
    assert set(task.observation_spec(env).keys()) == {"alice", "jammers"}
    assert list(task.state_spec(env).keys()) == ["state"] and task.max_steps(env) == 100
    assert task.action_spec(env)["jammers", "action"].shape == (3, 4)
    with pytest.raises(ValueError, match="continuous"):
        task.get_env_fun(num_envs=2, continuous_actions=False, seed=0, device="cpu")


def test_benchmarls_mappo_trains_on_marjam_and_plays_under_marjams_protocol(tmp_path):
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = 512
    config.on_policy_collected_frames_per_batch = 256
    config.on_policy_n_envs_per_worker = 4
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 128
    config.evaluation = False
    config.loggers = []
    config.checkpoint_interval = 0
    config.create_json = False
    config.render = False
    config.save_folder = str(tmp_path)
    config.train_device = config.sampling_device = "cpu"
    model = MlpConfig.get_from_yaml()
    model.num_cells = [32, 32]
    torch.manual_seed(0)
    experiment = Experiment(task=MarjamTask("approach"), algorithm_config=MappoConfig.get_from_yaml(),
                            model_config=model, critic_model_config=model, seed=0, config=config)
    experiment.run()
    assert experiment.total_frames == 512
    result = evaluate("approach", TorchRLPolicy(experiment.policy, name="benchmarl-mappo"), episodes=2, seed=1000,
                      progress=False)
    assert result["policy"] == "benchmarl-mappo" and result["episodes"] == 2
    assert result["metrics"]["total_energy_j"]["mean"] > 0
