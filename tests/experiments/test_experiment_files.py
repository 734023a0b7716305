"""Experiment files checked whole at load: bad values refused with the file and the key (exit 2,
nothing written), every scenario resolved and every run folder named (readable name + identity)
before anything runs, duplicates refused, and the results folder checked before the first run."""

import os
import re
from dataclasses import asdict
from pathlib import Path

import pytest

from marjam.cli import main
from marjam.experiments import (
    ExperimentError,
    experiment_from_dict,
    load_experiment,
    load_training_config,
    run_identity,
    write_training_config,
)
from marjam.files import path_safe
from marjam.runs.lock import LOCK_NAME

TINY = ("train: {envs: 2, eval_every: 100, eval_episodes: 1, learning_starts: 50, predictor_episodes: 2, "
        "predictor_epochs: 1}\n")
SAFE_FOLDER = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*-[0-9a-f]{8}")


def _files(root):
    """{relative path: bytes} of every file under `root` (what a refusal must leave unchanged)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _bomb(depth=9, width=9):
    """A YAML billion-laughs value: `width ** depth` strings if expanded, a few lines as text."""
    levels = ["&l0 [" + ", ".join(["lol"] * width) + "]"]
    levels += [f"&l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]" for i in range(1, depth)]
    return "[" + ", ".join(levels) + "]"


BAD_FILES = [  # (file text, what stderr must name)
    ("name: x\ntrain: {envs: eight}\n", "train.envs"),
    ("name: x\ntrain: {envs: 0}\n", "train.envs"),
    ("name: x\ntrain: {eval_episodes: 1.5}\n", "train.eval_episodes"),
    ("name: x\ntrain: {steps: 100}\n", "train.steps: 100: a grid key"),
    ("name: x\ntrain: {seed: 3}\n", "train.seed: 3: a grid key"),
    ("name: x\ntrain: {stepz: 3}\n", "train.stepz"),
    ("name: x\ntrain: [envs, 2]\n", "train"),
    ("name: x\nalgo_config: {sac: {batch_size: fast}}\n", "algo_config.sac.batch_size"),
    ("name: x\nalgo_config: {sac: {gamma: 1.5}}\n", "algo_config.sac.gamma"),
    ("name: x\nalgo_config: {ppo: {rollout: 3}}\n", "algo_config.ppo.rollout"),
    ("name: x\nalgo_config: {a2c: {lr: 0.1}}\n", "algo_config.a2c"),
    ("name: x\nalgo_config: {greedy: {}}\n", "algo_config.greedy"),
    ("name: x\ngrid: [1]\n", "grid: [1]: unknown key"),
    ("name: x\nseeds: [1.5]\n", "seeds[0]: 1.5"),
    ("name: x\nseeds: [-1]\n", "seeds[0]: -1"),
    ("name: x\nseeds: [x]\n", "seeds[0]: 'x'"),
    ("name: x\nseeds: [true]\n", "seeds[0]: True"),
    ("name: x\nseeds: 3\n", "seeds: 3"),
    ("name: x\nseeds: [0, 0]\n", "seeds[1]: 0: listed twice"),
    ("name: x\nseeds: []\n", "seeds: []: must not be empty"),
    ("name: x\nalgorithms: []\n", "algorithms: []: must not be empty"),
    ("name: x\nalgorithms: [a2c]\n", "algorithms[0]: 'a2c'"),
    ("name: x\ngammas: [1.0]\n", "gammas[0]: 1.0: must be < 1"),
    ("name: x\ngammas: [0]\n", "gammas[0]"),
    ("name: x\ngammas: ['0.9']\n", "gammas[0]: '0.9'"),
    ("name: x\nweights: [[0.5]]\n", "weights[0]"),
    ("name: x\nweights: [[-0.5, 1]]\n", "weights[0][0]"),
    ("name: x\nbudgets: [0]\n", "budgets[0]: 0"),
    ("name: x\njamming: [yes please]\n", "jamming[0]"),
    ("name: x\nactors: [centralised]\n", "actors[0]: 'centralised'"),
    ("name: x\npredictor: [maybe]\n", "predictor[0]"),
    ("name: x\nscenarios: [no-such-scenario]\n", "scenarios[0]: no-such-scenario: no such file"),
    ("name: x\nscenarios: [approach, approach.yaml]\n",
     "scenarios[0] 'approach' and scenarios[1] 'approach.yaml' are the same scenario"),
    ("name: x\nalgorithms: [sac]\ngrids:\n  - {}\n  - {scenarios: [approach.yaml]}\n",
     "scenarios[0] 'approach' and grids[1].scenarios[0] 'approach.yaml' are the same scenario"),
    ("name: x\ngrids: []\n", "grids: []"),
    ("name: x\ngrids: [{budget: [3]}]\n", "grids[0].budget"),
    ("name: x\ngrids: [{seeds: [1.5]}]\n", "grids[0].seeds[0]: 1.5"),
    ("name: x\ngrids: [3]\n", "grids[0]: 3"),
    ("scenarios: [approach]\n", "name: None: missing required key"),
    ("name: ''\n", "name: '': must not be empty"),
    ("name: ../escape\n", "name: '../escape': must be a plain folder name"),
    (f"name: {_bomb()}\n", "name: [['lol'"),
    ("name: [unclosed\n", "not valid YAML"),
    ("- name: x\n", "expected a mapping"),
    ("", "an empty file"),
]


@pytest.mark.parametrize("text, named", BAD_FILES, ids=[f"bad{i}" for i in range(len(BAD_FILES))])
def test_a_bad_experiment_file_is_refused_whole_before_anything_is_written(tmp_path, capsys, monkeypatch, text, named):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "exp.yaml"
    path.write_text(text + (TINY if text.startswith("name: x\n") and "train:" not in text else ""))
    before = _files(tmp_path)
    out = tmp_path / "out"
    assert main(["experiment", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"marjam: {path}: ") and named in err, err
    assert len(err) < 700 and "Traceback" not in err  # one short paragraph, even for the alias bomb
    assert not out.exists() and not (tmp_path / "results").exists()
    assert _files(tmp_path) == before


def test_a_bad_scenario_file_is_named_with_the_experiment_entry(tmp_path, capsys):
    (tmp_path / "bad.yaml").write_text("name: bad\nreward: {w_secrecy: -1}\n")
    path = tmp_path / "exp.yaml"
    path.write_text(f"name: x\nscenarios: [approach, {tmp_path / 'bad.yaml'}]\n{TINY}")
    assert main(["experiment", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: scenarios[1]: {tmp_path / 'bad.yaml'}: reward.w_secrecy: -1" in err
    assert not (tmp_path / "out").exists()


def test_the_top_level_and_train_errors_name_what_is_allowed():
    with pytest.raises(ExperimentError, match="known keys: name, preset, config, scenarios"):
        experiment_from_dict({"name": "x", "seed": [0]}, "exp.yaml")
    with pytest.raises(ExperimentError, match=r"`budgets` list"):
        experiment_from_dict({"name": "x", "train": {"steps": 10}}, "exp.yaml")
    with pytest.raises(ExperimentError, match=r"train takes (\w+, )*envs, device"):
        experiment_from_dict({"name": "x", "train": {"stepz": 10}}, "exp.yaml")


def test_a_training_config_file_sits_under_the_experiments_own_settings(tmp_path):
    config = tmp_path / "tuned.yaml"
    write_training_config(config, {"envs": 16, "updates_per_step": 0.25},
                          {"sac": {"lr": 1e-3, "hidden": (64, 64)}}, "from a test")
    assert config.read_text().startswith("# from a test\n")
    assert load_training_config(config) == ({"envs": 16, "updates_per_step": 0.25},
                                            {"sac": {"lr": 1e-3, "hidden": (64, 64)}})
    base = {"name": "x", "algorithms": ["sac"], "config": str(config)}
    experiment = experiment_from_dict({**base, "train": {"envs": 4}, "algo_config": {"sac": {"tau": 0.01}}})
    assert experiment.train == {"envs": 4, "updates_per_step": 0.25}
    assert experiment.algo_config == {"sac": {"lr": 1e-3, "hidden": (64, 64), "tau": 0.01}}
    # a preset the config file names sits under the file's own fields
    config.write_text("preset: paper\ntrain: {envs: 2}\n")
    assert experiment_from_dict(base).train == {"envs": 2, "updates_per_step": 1.0, "final_policy": "last"}
    with pytest.raises(ExperimentError, match="a config file and a preset both"):
        experiment_from_dict({**base, "preset": "paper"})
    for text, why in (("train: {lr: 0.1}\n", "not a TrainConfig field"),
                      ("algo_config: {sac: {lr: -1}}\n", r"algo_config\.sac\.lr"),
                      ("algo_config: {greedy: {}}\n", "a planner"), ("seeds: [1]\n", "unknown key"),
                      ("- 1\n", "expected a mapping"), ("train: {envs: [1\n", "line 2, column 1: not valid YAML")):
        config.write_text(text)
        with pytest.raises(ExperimentError, match=why):
            load_training_config(config)
    with pytest.raises(ExperimentError, match="no such training config file"):
        load_training_config(tmp_path / "missing.yaml")


def _scenario_file(path, name, slots):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"name: {name}\ntime: {{slots: {slots}}}\n")
    return str(path)


def test_two_scenario_files_of_one_name_and_different_content_get_two_folders(tmp_path):
    a = _scenario_file(tmp_path / "a" / "sea.yaml", "sea", 12)
    b = _scenario_file(tmp_path / "b" / "sea.yaml", "sea", 13)
    experiment = experiment_from_dict({"name": "x", "scenarios": [a, b], "budgets": [100]}, "exp.yaml")
    first, second = experiment.folders
    assert experiment.runs[0].name == experiment.runs[1].name == "sea-sac-cvae-n100-seed0"  # the readable part
    assert first != second and first.startswith("sea-sac-cvae-n100-seed0-") and SAFE_FOLDER.fullmatch(second)
    same = _scenario_file(tmp_path / "c" / "sea.yaml", "sea", 12)  # a's content under another path
    with pytest.raises(ExperimentError, match=r"scenarios\[0\] .* and scenarios\[1\] .* are the same scenario"):
        experiment_from_dict({"name": "x", "scenarios": [a, same], "budgets": [100]}, "exp.yaml")


def test_overlapping_grids_share_a_point_once():
    experiment = experiment_from_dict({"name": "x", "algorithms": ["sac", "hover"], "budgets": [100],
                                       "grids": [{}, {"algorithms": ["sac"], "seeds": [0, 1]}]}, "exp.yaml")
    assert [run.name for run in experiment.runs] == ["approach-sac-n100-seed0", "approach-hover-seed0",
                                                     "approach-sac-n100-seed1"]
    assert len(set(experiment.folders)) == 3


def test_the_identity_hashes_the_whole_configuration_but_the_scenarios_spelling(tmp_path):
    base = {"name": "x", "algorithms": ["sac"], "budgets": [100], "train": {"envs": 2}}
    (plan,) = experiment_from_dict(base, "exp.yaml").plans
    assert plan.folder == f"approach-sac-n100-seed0-{plan.identity[:8]}"
    assert plan.identity == run_identity(plan.run, plan.scenario, {"envs": 2}, plan.algo_config)
    assert plan.algo_config is not None and asdict(plan.algo_config)["batch_size"] > 0
    spelled = experiment_from_dict({**base, "scenarios": ["approach.yaml"]}, "exp.yaml").plans[0]
    assert spelled.identity == plan.identity and spelled.folder == plan.folder  # the same run, same folder
    changed = [experiment_from_dict({**base, **change}, "exp.yaml").plans[0].identity for change in (
        {"train": {"envs": 3}}, {"algo_config": {"sac": {"batch_size": 17}}}, {"weights": [[0.5, 0.5]]},
        {"jamming": [False]}, {"seeds": [1]}, {"gammas": [0.95]})]
    assert len({plan.identity, *changed}) == 7
    planner = experiment_from_dict({"name": "x", "algorithms": ["hover"]}, "exp.yaml").plans[0]
    assert planner.algo_config is None and planner.folder.startswith("approach-hover-seed0-")


def test_where_the_budget_binds_sac_cvae_plans_its_own_discount_and_what_a_file_sets_wins():
    # the runs of one file on two scenarios: the default discount follows the scenario each plays
    plans = experiment_from_dict({"name": "x", "scenarios": ["approach", "budget"], "algorithms": ["sac-cvae", "sac"],
                                  "budgets": [100]}, "exp.yaml").plans
    assert {(p.run.scenario, p.run.algo): p.algo_config.gamma for p in plans} == {
        ("approach", "sac-cvae"): 0.9, ("approach", "sac"): 0.9, ("budget", "sac-cvae"): 0.97, ("budget", "sac"): 0.9}
    assert all("-g" not in p.folder for p in plans)  # a default, not a grid's discount
    pinned = {"name": "x", "scenarios": ["budget"], "algorithms": ["sac-cvae"], "budgets": [100]}
    for change, gamma in (({"algo_config": {"sac-cvae": {"gamma": 0.9}}}, 0.9), ({"gammas": [0.95]}, 0.95),
                          ({"preset": "paper"}, 0.9)):
        assert experiment_from_dict({**pinned, **change}, "exp.yaml").plans[0].algo_config.gamma == gamma


@pytest.mark.parametrize("stem", ["my scenario", "..hidden", "a;rm -rf", "ünïcode", "...", "x/../../y"])
def test_run_folders_are_path_safe_whatever_the_scenario_file_is_called(tmp_path, stem):
    path = tmp_path / f"{stem}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("name: odd\ntime: {slots: 12}\n")
    (plan,) = experiment_from_dict({"name": "x", "scenarios": [str(path)], "algorithms": ["hover"]}, "e.yaml").plans
    assert SAFE_FOLDER.fullmatch(plan.folder), plan.folder
    out = tmp_path / "out"
    assert (out / plan.folder).resolve().parent == out.resolve()
    assert path_safe("..") == "_" and path_safe("a b/c") == "a_b_c"


def test_every_shipped_experiment_file_loads_and_names_distinct_folders():
    from pathlib import Path

    for path in sorted((Path(__file__).resolve().parents[2] / "experiments").glob("*.yaml")):
        experiment = load_experiment(path)
        assert len(set(experiment.folders)) == len(experiment.plans) > 0
        assert all(SAFE_FOLDER.fullmatch(folder) for folder in experiment.folders)


def _tiny_experiment(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text(f"name: tiny\nalgorithms: [hover]\n{TINY}")
    return path


def test_an_out_that_is_a_file_is_refused_before_any_run(tmp_path, capsys):
    path = _tiny_experiment(tmp_path)
    target = tmp_path / "taken"
    target.write_text("a file, not a folder")
    assert main(["experiment", str(path), "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert f"the results folder (--out) {target}: a file, not a folder" in err
    assert target.read_text() == "a file, not a folder"
    assert main(["experiment", str(path), "--out", str(target / "sub")]) == 2
    assert f"{target} is a file" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp.yaml", "taken"]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_an_out_that_cannot_be_written_is_refused_before_any_run(tmp_path, capsys):
    path = _tiny_experiment(tmp_path)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert main(["experiment", str(path), "--out", str(locked / "out")]) == 2
        assert "cannot be created" in capsys.readouterr().err
        assert main(["experiment", str(path), "--out", str(locked)]) == 2
        assert "cannot be written" in capsys.readouterr().err
    finally:
        locked.chmod(0o700)
    assert list(locked.iterdir()) == []


def test_a_corrupt_finished_run_is_refused_not_redone(tmp_path, capsys):
    """A finished run's run.json that fails its checksum stops the experiment before any run
    (exit 2, the file named): the run is neither skipped on bad data nor silently redone."""
    from marjam.files import write_json

    path = _tiny_experiment(tmp_path)
    (plan,) = load_experiment(path).plans
    folder = tmp_path / "out" / plan.folder
    write_json(folder / "run.json", {"run": asdict(plan.run), "identity": plan.identity, "eval": {}})
    data = bytearray((folder / "run.json").read_bytes())
    data[data.index(b'"run"') + 2] ^= 0x01  # one flipped bit in a key
    (folder / "run.json").write_bytes(bytes(data))
    before = _files(tmp_path)
    assert main(["experiment", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{folder / 'run.json'}: corrupt: checksum mismatch" in err
    after = _files(tmp_path)
    assert after.pop(f"out/{LOCK_NAME}") == b""  # the results folder's lock, released empty: no run's file
    assert after == before


def test_the_estimate_scales_with_budget_replay_samples_and_scenario_size():
    from marjam.experiments import estimate_line, estimated_seconds

    def plans(preset=None, steps=40_000, scenarios=("approach",), algorithms=("sac-cvae",)):
        data = {"name": "x", "scenarios": list(scenarios), "algorithms": list(algorithms), "budgets": [steps]}
        experiment = experiment_from_dict({**data, "preset": preset} if preset else data)
        return experiment, [estimated_seconds(p, experiment.train) for p in experiment.plans]

    _, (base,) = plans()
    _, (double,) = plans(steps=80_000)
    _, (paper,) = plans(preset="paper")  # 128 replay samples per env step against 32
    _, (extended,) = plans(scenarios=("extended",))
    assert 1.9 < double / base < 2.1 and 3.5 < paper / base < 4.5 and extended > 1.5 * base
    _, (sac, ppo) = plans(algorithms=("sac", "ppo"))
    assert ppo < sac < base
    experiment, _ = plans(scenarios=("approach", "extended"), algorithms=("sac-cvae", "greedy"))
    line = estimate_line(experiment, experiment.plans, 2)
    assert line.startswith("estimate: about ") and "for the 4 runs left" in line and "on 2 workers" in line
    one = estimate_line(experiment, experiment.plans[:1], 1)
    assert "for the 1 run left" in one and "on 1 worker (" in one


def test_the_estimate_is_the_rates_time_times_what_runs_took_over_it(monkeypatch):
    import marjam.experiments.estimate as experiments
    from marjam.runs.methods import method

    experiment = experiment_from_dict({"name": "x", "scenarios": ["approach"], "algorithms": ["sac"],
                                       "budgets": [400_000], "train": {"eval_episodes": 1, "eval_every": 400_000}})
    (plan,) = experiment.plans
    assert experiments.estimated_seconds(plan, experiment.train) == pytest.approx(
        experiments.RATE_SHORTFALL * 400_000 / method("sac").train_rate + 0.04)
    monkeypatch.setattr(experiments, "RATE_SHORTFALL", 1.0)
    assert experiments.estimated_seconds(plan, experiment.train) == pytest.approx(400_000 / 712 + 0.04)


SHIPPED = Path(__file__).resolve().parents[2] / "experiments"


@pytest.mark.parametrize("path", sorted(SHIPPED.glob("*.yaml")) + sorted((SHIPPED / "screening").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_experiment_file_loads_and_screens_never_on_the_test_seeds(path):
    experiment = load_experiment(path)
    assert experiment.plans
    if path.parent.name == "screening":  # judged on the screening seeds 3000-3009, never the test seeds
        assert experiment.train.get("test_seed") == 3000


@pytest.mark.parametrize("path", sorted((SHIPPED / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_training_config_file_loads(path):
    train, algo_config = load_training_config(path)
    assert train or algo_config
