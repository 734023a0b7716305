"""TorchRL's MAPPO and multi-agent SAC on marjam (`marjam.torchrl`), at tiny budgets: run folders in
marjam's formats, evaluation under marjam's protocol, experiment files and the report."""

import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torchrl")

from marjam.analysis.report import summary_rows, write_report
from marjam.cli import main
from marjam.analysis.results import load_results
from marjam.evaluation import evaluate
from marjam.experiments import ExperimentError, experiment_from_dict, train_run
from marjam.files import read_json
from marjam.runs.folder import EPISODE_MEANS
from marjam.runs.settings import TrainConfig
from marjam.torchrl import (
    MAPPOConfig,
    MASACConfig,
    TorchRLPolicy,
    load_torchrl_policy,
    train_mappo,
    train_masac,
)

ROOT = Path(__file__).resolve().parents[2]
TINY = TrainConfig(steps=256, envs=4, eval_every=128, eval_episodes=2, learning_starts=64)
TINY_MAPPO = MAPPOConfig(hidden=(32, 32), rollout_steps=128, epochs=1, minibatch_size=64)
TINY_MASAC = MASACConfig(hidden=(32, 32), collect_steps=64, batch_size=32)
LINE_KEYS = {"env_steps", "updates", "episodes", "wall_s", "eval_s", "train", "eval"}


def metrics_lines(folder):
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("train, config", [(train_mappo, TINY_MAPPO), (train_masac, TINY_MASAC)],
                         ids=["mappo", "masac"])
def test_a_tiny_run_writes_marjams_run_folder_and_evaluates_under_its_protocol(tmp_path, capsys, train, config):
    logging.getLogger("torchrl").setLevel(logging.INFO)
    policy, final = train("approach", config, TINY, out=tmp_path, progress=False)
    assert isinstance(policy, TorchRLPolicy)
    assert not logging.getLogger("torchrl").isEnabledFor(logging.INFO)  # no INFO lines among the bars
    lines = metrics_lines(tmp_path)
    assert [line["env_steps"] for line in lines] == [128, 256]  # every eval_every env steps
    assert all(set(line) == LINE_KEYS for line in lines)
    assert all(list(line["train"])[:2] == list(EPISODE_MEANS) for line in lines)  # as marjam's trainer's lines
    assert lines[-1]["updates"] > 0 and isinstance(lines[-1]["eval"]["total_reward"]["mean"], float)
    # the final evaluation: the test seeds 1000 ..., marjam's evaluation of the policy kept
    assert read_json(tmp_path / "eval.json", "evaluation") == final
    assert (final["seed"], final["episodes"]) == (1000, 2) and final["policy_env_steps"] in (128, 256)
    again = evaluate("approach", policy, episodes=2, seed=1000, progress=False)
    assert again["metrics"] == final["metrics"]
    # and the policy read back from the folder plays the same episodes
    loaded = load_torchrl_policy(tmp_path)
    assert evaluate("approach", loaded, episodes=2, seed=1000, progress=False)["metrics"] == final["metrics"]
    # and `marjam eval RUN` reads the folder too
    capsys.readouterr()
    assert main(["eval", str(tmp_path), "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"] == final["metrics"]
    assert json.loads((tmp_path / "config.json").read_text())["algorithm"]["name"].startswith("torchrl-")


def test_mappo_is_reproducible_from_its_seed(tmp_path):
    first = train_mappo("approach", TINY_MAPPO, TINY, progress=False)[1]
    second = train_mappo("approach", TINY_MAPPO, TINY, progress=False)[1]
    assert first["metrics"] == second["metrics"]


def test_the_settings_only_marjams_trainer_has_are_refused():
    with pytest.raises(ValueError, match="no LSTM predictor, joint actor or fair-share input"):
        train_mappo("approach", TINY_MAPPO, TrainConfig(steps=64, envs=4, predictor=True), progress=False)


def test_a_scenario_without_jammers_trains_alice_alone(tmp_path):
    from marjam.scenario import load_scenario

    nojam = load_scenario("approach").changed(jamming=False)
    _, final = train_mappo(nojam, TINY_MAPPO, TrainConfig(steps=128, envs=4, eval_every=128, eval_episodes=2),
                           progress=False)
    assert final["metrics"]["total_energy_j"]["mean"] > 0


EXPERIMENT = {
    "name": "torchrl-tiny", "scenarios": ["approach"], "algorithms": ["torchrl-mappo", "torchrl-masac", "hover"],
    "budgets": [256], "seeds": [0],
    "train": {"envs": 4, "eval_every": 128, "eval_episodes": 2, "learning_starts": 64},
    "algo_config": {"torchrl-mappo": {"hidden": [32, 32], "rollout_steps": 128, "epochs": 1, "minibatch_size": 64},
                    "torchrl-masac": {"hidden": [32, 32], "collect_steps": 64, "batch_size": 32}},
}


def test_an_experiment_trains_torchrl_learners_into_run_folders_the_report_reads(tmp_path):
    experiment = experiment_from_dict(EXPERIMENT, source="tiny.yaml")
    assert [plan.run.algo for plan in experiment.plans] == ["torchrl-mappo", "torchrl-masac", "hover"]
    assert experiment.plans[0].algo_config == TINY_MAPPO
    for plan in experiment.plans:  # what a pool worker of `marjam experiment` runs
        train_run(plan, tmp_path / plan.folder, experiment.train)
    for plan in experiment.plans[:2]:
        folder = tmp_path / plan.folder
        assert {"run.json", "eval.json", "metrics.jsonl", "config.json", "torchrl_policy.pt"} <= {
            p.name for p in folder.iterdir()}
        assert [line["env_steps"] for line in metrics_lines(folder)] == [128, 256]
    rows = {row["method"]: row for row in summary_rows(load_results(tmp_path))}
    assert set(rows) == {"TorchRL MAPPO", "TorchRL MASAC", "Hover"}
    assert rows["TorchRL MAPPO"]["steps"] == 256 and rows["Hover"]["steps"] == 0
    written, _ = write_report(tmp_path, upper_bounds=False, progress=False)
    assert "TorchRL MASAC" in written["summary.md"].read_text()


@pytest.mark.parametrize("grid, why", [({"predictor": [True]}, "predictor True"),
                                       ({"actors": ["joint"]}, "actors 'joint'"),
                                       ({"algo_config": {"torchrl-mappo": {"epochs": 0}}}, "epochs")])
def test_an_experiment_asking_a_torchrl_learner_for_what_it_lacks_is_refused_at_load(grid, why):
    data = {"name": "bad", "algorithms": ["torchrl-mappo"], "budgets": [64], **grid}
    with pytest.raises(ExperimentError, match=why):
        experiment_from_dict(data, source="bad.yaml")


def test_importing_marjam_torchrl_without_torchrl_names_the_extra_to_install():
    code = ("import sys; sys.modules['torchrl'] = None\n"
            "try:\n    import marjam.torchrl\nexcept ImportError as exc:\n    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert "pip install 'marjam[torchrl]'" in out


@pytest.mark.slow
def test_the_example_trains_and_prints_marjams_evaluation_beside_the_floors():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "train_torchrl_mappo.py"), "--steps", "256",
                          "--envs", "4", "--episodes", "2"], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert "scenario approach: 2 episodes (seeds 1000-1001)" in out
    assert "torchrl-mappo vs hover" in out
