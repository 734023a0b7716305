"""Experiment grids: expansion, checks, and resuming where a stopped experiment left off."""

import json

import pytest

from marjam.cli import main
from marjam.experiments import ExperimentError, experiment_from_dict, run_experiment

TINY_TRAIN = {"envs": 4, "learning_starts": 32, "eval_every": 64, "eval_episodes": 1}


def test_a_grid_expands_to_every_combination_with_distinct_names():
    experiment = experiment_from_dict({"name": "g", "scenarios": ["approach", "extended"],
                                       "algorithms": ["sac", "ppo", "td3"], "jamming": [True, False],
                                       "weights": [None, [0.4, 0.6]], "budgets": [100, 200], "seeds": [0, 1, 2]})
    assert len(experiment.runs) == 2 * 3 * 2 * 2 * 2 * 3
    names = [run.name for run in experiment.runs]
    assert len(set(names)) == len(names)
    assert "extended-ppo-nojam-w0.4_0.6-n200-seed2" in names and "approach-sac-n100-seed0" in names


@pytest.mark.parametrize("data, message", [
    ({"scenarios": ["approach"]}, "name"),
    ({"name": "x", "algorithms": ["a2c"]}, "a2c"),
    ({"name": "x", "seeds": []}, "non-empty list"),
    ({"name": "x", "weights": [[0.5]]}, "w_secrecy"),
    ({"name": "x", "train": {"stepz": 3}}, "TrainConfig"),
    ({"name": "x", "algo_config": {"ppo": {"rollout": 3}}}, "ppo"),
    ({"name": "x", "grid": 1}, "unknown key"),
])
def test_a_bad_experiment_file_is_refused_with_the_key(data, message):
    with pytest.raises(ExperimentError, match=message):
        experiment_from_dict(data, source="exp.yaml")


@pytest.mark.slow
def test_a_finished_run_is_skipped_and_a_killed_one_continued(tmp_path):
    experiment = experiment_from_dict({"name": "tiny", "algorithms": ["sac", "ppo"], "budgets": [64], "predictor": [False],
                                       "train": TINY_TRAIN, "algo_config": {"ppo": {"rollout_steps": 32,
                                                                                   "batch_size": 16}}})
    status = run_experiment(experiment, tmp_path, workers=2, progress=False)
    sac, ppo = (tmp_path / folder for folder in experiment.folders)  # <readable name>-<identity>
    assert sac.name.startswith("approach-sac-n64-seed0-") and ppo.name.startswith("approach-ppo-n64-seed0-")
    assert status == {sac.name: "done", ppo.name: "done"}
    for folder in (sac, ppo):
        marker = json.loads((folder / "run.json").read_text())
        assert marker["eval"]["episodes"] == 1 and (folder / "checkpoint.pt").is_file()
    finished = (sac / "run.json").stat().st_mtime_ns
    (ppo / "run.json").unlink()  # as if the run had been killed before its end
    (ppo / "half-written").write_text("left by the killed run")
    status = run_experiment(experiment, tmp_path, workers=1, progress=False)
    assert status == {sac.name: "skipped", ppo.name: "done"}
    assert (sac / "run.json").stat().st_mtime_ns == finished
    # continued from its checkpoint (its last, at its end), the rest of its folder cleared
    assert json.loads((ppo / "run.json").read_text())["resumed_at"] == 64
    assert not (ppo / "half-written").exists()


@pytest.mark.slow
def test_the_experiment_command_reads_a_file_and_reports_every_run(tmp_path, capsys):
    path = tmp_path / "exp.yaml"
    path.write_text("name: cli\nalgorithms: [td3]\njamming: [true, false]\nbudgets: [64]\n"
                    "predictor: [false]\ntrain: {envs: 4, learning_starts: 32, eval_every: 64, eval_episodes: 1}\n")
    assert main(["experiment", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "approach-td3-n64-seed0" in out and "approach-td3-nojam-n64-seed0" in out and "bit/s/Hz" in out
    assert main(["experiment", str(tmp_path / "missing.yaml")]) == 2


def test_grids_extend_the_top_level_and_a_shared_point_runs_once():
    experiment = experiment_from_dict({
        "name": "g", "algorithms": ["sac-cvae", "greedy"], "budgets": [100, 200], "seeds": [0],
        "grids": [{}, {"algorithms": ["sac-cvae"], "weights": [None, [0.4, 0.6]], "budgets": [100]},
                  {"algorithms": ["sac"], "predictor": [True, False], "actors": ["per-agent", "joint"],
                   "budgets": [100]}]})
    names = [run.name for run in experiment.runs]
    assert names == [
        "approach-sac-cvae-n100-seed0", "approach-sac-cvae-n200-seed0", "approach-greedy-seed0",  # planner: once
        "approach-sac-cvae-w0.4_0.6-n100-seed0",  # the unweighted n100 point is the first grid's
        "approach-sac-lstm-n100-seed0", "approach-sac-lstm-joint-n100-seed0",  # a baseline with the LSTM: ablation
        "approach-sac-n100-seed0", "approach-sac-joint-n100-seed0"]
    greedy = experiment.runs[2]
    assert not greedy.trained and greedy.steps == 0
    with pytest.raises(ExperimentError, match=r"grids\[0\].*budget"):
        experiment_from_dict({"name": "x", "grids": [{"budget": [3]}]})


@pytest.mark.slow
def test_the_grid_runs_on_a_local_ray_and_planners_are_only_evaluated(tmp_path):
    pytest.importorskip("ray")
    experiment = experiment_from_dict({"name": "ray", "algorithms": ["ppo", "hover"], "budgets": [64], "predictor": [False],
                                       "train": TINY_TRAIN,
                                       "algo_config": {"ppo": {"rollout_steps": 32, "batch_size": 16}}})
    status = run_experiment(experiment, tmp_path, workers=2, progress=False, use_ray=True)
    ppo, hover = (tmp_path / folder for folder in experiment.folders)
    assert status == {ppo.name: "done", hover.name: "done"}
    assert not (hover / "checkpoint.pt").exists() and (hover / "episodes" / "episode_1000.npz").is_file()
    marker = json.loads((ppo / "run.json").read_text())
    assert marker["run"]["algo"] == "ppo" and marker["eval"]["episodes"] == 1
