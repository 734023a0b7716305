"""The runner and the report against bad run folders: every file the report reads checked (exit 2,
the file and key named, nothing written or lost), a copied run folder counted once, the committed
records resumable under the new folder names, and the process pool's workers gone when the
experiment is killed (kill -9) or interrupted (Ctrl-C)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from dataclasses import asdict
from pathlib import Path

import psutil
import pytest

from marjam.analysis.results import LEGACY_UPDATE, load_results
from marjam.cli import main
from marjam.evaluation import METRICS
from marjam.experiments import (
    RUN_MARKER,
    Run,
    is_finished,
    load_experiment,
    read_run_record,
)
from marjam.files import UncheckedFile, write_json

ROOT = Path(__file__).resolve().parents[2]


def _files(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _evaluation(reward):
    metrics = {m: {"mean": float(reward if m == "total_reward" else 1.0), "std": 0.0, "min": 0.0, "max": 0.0}
               for m in METRICS}
    return {"episodes": 2, "seed": 1000, "metrics": metrics}


def _finished(root, run, reward=1.0, identity="auto", folder=None):
    """A finished run folder as `marjam experiment` writes it: run.json and eval.json checksummed,
    a one-line training curve."""
    folder = root / (folder or f"{run.name}-0000abcd")
    evaluation = _evaluation(reward)
    record = {"run": asdict(run), "name": folder.name, "train_s": 2.0, "eval": evaluation}
    if identity is not None:
        record["identity"] = f"{run.seed:08x}" + "0" * 56 if identity == "auto" else identity
    write_json(folder / "eval.json", evaluation)
    write_json(folder / RUN_MARKER, record)
    line = {"env_steps": 100, "eval": {"total_reward": {"mean": reward}}}
    (folder / "metrics.jsonl").write_text(json.dumps(line) + "\n")
    return folder


@pytest.fixture
def results(tmp_path):
    """A results folder of three finished runs (SAC-CVAE, seeds 0-2), every file checksummed."""
    root = tmp_path / "results"
    for seed in range(3):
        _finished(root, Run("approach", "sac-cvae", True, None, 100, seed), reward=10.0 + seed)
    return root


def _flip(path, at=b'"run"'):
    data = bytearray(path.read_bytes())
    data[data.index(at) + 2] ^= 0x20
    path.write_bytes(bytes(data))


def _truncate(path):
    path.write_bytes(path.read_bytes()[:40])


def _rewrite(path, change):
    data = json.loads(path.read_text())
    data.pop("sha256", None)
    change(data)
    write_json(path, data)  # a well-formed file whose content is wrong


SEED0 = "approach-sac-cvae-n100-seed0-0000abcd"
BAD_RUNS = [  # (what is done to the first run's folder, the file named, what else stderr must say)
    ("flipped byte", lambda f: _flip(f / "run.json"), "run.json", "checksum mismatch"),
    ("truncated", lambda f: _truncate(f / "run.json"), "run.json", "not valid JSON"),
    ("empty", lambda f: (f / "run.json").write_bytes(b""), "run.json", "empty"),
    ("a list", lambda f: (f / "run.json").write_text("[1, 2]"), "run.json", "expected a JSON mapping"),
    ("no eval", lambda f: _rewrite(f / "run.json", lambda d: d.pop("eval")), "run.json", "missing key(s) eval"),
    ("no run", lambda f: _rewrite(f / "run.json", lambda d: d.pop("run")), "run.json", "missing key(s) run"),
    ("a seed of text", lambda f: _rewrite(f / "run.json", lambda d: d["run"].update(seed="x")), "run.json",
     "run.seed: 'x'"),
    ("an unknown field", lambda f: _rewrite(f / "run.json", lambda d: d["run"].update(colour=1)), "run.json",
     "run.colour"),
    ("no metrics", lambda f: _rewrite(f / "run.json", lambda d: d["eval"].pop("metrics")), "run.json",
     "eval.metrics"),
    ("a metric without mean", lambda f: _rewrite(f / "run.json", lambda d: d["eval"]["metrics"]["total_reward"]
                                                 .pop("mean")), "run.json", "eval.metrics.total_reward"),
    ("a metric's mean of text", lambda f: _rewrite(f / "run.json", lambda d: d["eval"]["metrics"]
                                                   ["total_energy_j"].update(mean="high")), "run.json",
     "eval.metrics.total_energy_j"),
    ("train_s of text", lambda f: _rewrite(f / "run.json", lambda d: d.update(train_s="long")), "run.json",
     "train_s"),
    ("a bad scenario", lambda f: _rewrite(f / "run.json", lambda d: d.update(scenario={"time": {"slots": 0}})),
     "run.json", "time.slots"),
    ("eval.json corrupt", lambda f: _flip(f / "eval.json", b'"episodes"'), "eval.json", "checksum mismatch"),
    ("eval.json disagrees", lambda f: _rewrite(f / "eval.json", lambda d: d.update(episodes=3)), "eval.json",
     "disagrees"),
    ("metrics.jsonl garbage", lambda f: (f / "metrics.jsonl").write_text('{"env_steps": 1, "eval": {}}\n#!%\n'),
     "metrics.jsonl", "line 2: not valid JSON"),
    ("metrics.jsonl wrong shape", lambda f: (f / "metrics.jsonl").write_text('{"env_steps": 1}\n'),
     "metrics.jsonl", "line 1"),
    ("upper bound corrupt", lambda f: (write_json(f / "upper_bound.json", {"total_reward": 1.0, "gap": 0.0,
                                                                           "start": {"total_reward": 1.0}}),
                                       _flip(f / "upper_bound.json", b'"gap"')), "upper_bound.json", "checksum"),
    ("upper bound incomplete", lambda f: write_json(f / "upper_bound.json", {"total_reward": 1.0}),
     "upper_bound.json", "missing key(s) gap, start"),
]


@pytest.mark.parametrize("what, spoil, file, says", BAD_RUNS, ids=[b[0] for b in BAD_RUNS])
def test_a_bad_run_folder_stops_the_report_naming_the_file(results, capsys, what, spoil, file, says):
    spoil(results / SEED0)
    before = _files(results)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncheckedFile)
        assert main(["report", str(results), "--no-upper-bound"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"marjam: {results / SEED0 / file}") and says in err, err
    assert len(err) < 700 and "Traceback" not in err
    assert not (results / "report").exists() and _files(results) == before  # nothing written, nothing lost


def test_a_copied_run_folder_is_counted_once_and_said(results, capsys):
    shutil.copytree(results / SEED0, results / "approach-sac-cvae-n100-seed0-0000abcd copy")
    old = Run("approach", "sac-cvae", True, None, 100, 5)  # records from before identities: point + eval
    _finished(results, old, identity=None, folder="old-seed5")
    shutil.copytree(results / "old-seed5", results / "old-seed5-again")
    _finished(results, old, reward=99.0, identity=None, folder="old-seed5-rerun")  # another eval: not a copy
    copies = {}
    assert len(load_results(results, copies)) == 5
    assert {Path(c).name: Path(k).name for c, k in copies.items()} == {
        "approach-sac-cvae-n100-seed0-0000abcd copy": SEED0, "old-seed5-again": "old-seed5"}
    assert main(["report", str(results), "--no-upper-bound"]) == 0
    printed = capsys.readouterr()
    words = " ".join(printed.out.split())
    assert words.startswith(f"read 5 finished runs under {results}")
    assert "counted once: 2 run folders recording the same run as another (copies)" in words
    assert f"old-seed5-again: a copy of {results / 'old-seed5'}" in printed.err
    summary = (results / "report" / "summary.csv").read_text().splitlines()
    assert summary[1].split(",")[5] == "5"  # seeds 0, 1, 2 and 5 twice (two evaluations): 5, not 7


def test_records_written_before_checksums_still_read_with_a_warning(tmp_path):
    folder = tmp_path / "results" / "approach-hover-seed0"
    folder.mkdir(parents=True)
    run = Run("approach", "hover", True, None, 0, 0)
    (folder / RUN_MARKER).write_text(json.dumps({"run": asdict(run), "name": folder.name, "train_s": 1.0,
                                                 "eval": _evaluation(3.0)}))
    with pytest.warns(UncheckedFile, match="written before marjam kept checksums"):
        (result,) = load_results(tmp_path / "results")
    assert result.run == run and result.value("total_reward") == 3.0 and result.w_secrecy == 0.6


def test_the_committed_records_restore_and_their_runs_are_finished(tmp_path):
    """records.py restore lays out the migrated records under ./results/NAME; the experiment then
    counts every recorded run finished (87 of results.yaml's 99; all of claims.yaml's 276, whose
    SAC-CVAE runs trained at today's defaults; all of tuned.yaml's 5, which pin the update they ran
    at; all of weights.yaml's, budget.yaml's, budget-defaults.yaml's and its γ 0.9 forerunner's,
    the coordination files' and large.yaml's; of the runs of layer-normalised critics, under way,
    19 of claims-layer-norm.yaml's 60, budget-defaults-layer-norm.yaml's one and all 6 of
    weights-layer-norm.yaml's) and would train only the rest (not run here)."""
    for name, finished, total in (("results", 87, 99), ("budget", 13, 13), ("budget-defaults", 1, 1),
                                  ("budget-defaults-gamma-0.9", 1, 1),
                                  ("claims", 276, 276), ("tuned", 5, 5), ("weights", 18, 18),
                                  ("coordination", 5, 5), ("coordination-normalised", 5, 5), ("large", 50, 50),
                                  ("claims-layer-norm", 19, 60), ("budget-defaults-layer-norm", 1, 1),
                                  ("weights-layer-norm", 6, 6)):
        subprocess.run([sys.executable, str(ROOT / "experiments" / "records.py"), "restore", name], cwd=tmp_path,
                       check=True, capture_output=True)
        out = tmp_path / "results" / name
        experiment = load_experiment(ROOT / "experiments" / f"{name}.yaml")
        done = [plan for plan in experiment.plans if is_finished(out / plan.folder)]
        with warnings.catch_warnings():
            warnings.simplefilter("error", UncheckedFile)  # migrated: every record checksummed
            for plan in done:
                assert read_run_record(out / plan.folder, plan)["identity"] == plan.identity
        assert (len(done), len(experiment.plans)) == (finished, total)
        # the other records are SAC-CVAE's runs at an earlier update (its defaults when they
        # trained: 27b71ef's, or eeaa927's without the residual), which the report reads under
        # that name: today's defaults train anew
        older = {r.folder.name: r for r in load_results(out)}
        for folder in {p.name for p in out.iterdir()} - {plan.folder for plan in done}:
            assert older[folder].run.algo == "sac-cvae"
            assert older[folder].settings.get("update") in {LEGACY_UPDATE, "of eeaa927"}


# --- killing and interrupting a running experiment -----------------------------------

LONG = ("name: long\nscenarios: [{scenario}]\nalgorithms: [sac]\nbudgets: [100000]\npredictor: [false]\n"
        "seeds: [0, 1, 2, 3]\ntrain: {{envs: 2, eval_every: 100000, eval_episodes: 1, learning_starts: 50}}\n")


def _start(tmp_path):
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text("name: tiny\ntime: {slots: 12}\nvessel: {bank_size: 2}\n")
    (tmp_path / "exp.yaml").write_text(LONG.format(scenario=scenario))
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # A shell's background job ignores SIGINT, and an ignored signal stays ignored across exec, where
    # Python then installs no KeyboardInterrupt handler: give the experiment the default, as a terminal would.
    process = subprocess.Popen([sys.executable, "-m", "marjam.cli", "experiment", str(tmp_path / "exp.yaml"),
                                "--out", str(tmp_path / "out"), "--workers", "2"],
                               cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:  # both workers inside a run: their folders exist
        if (tmp_path / "out").is_dir() and len([f for f in (tmp_path / "out").iterdir() if f.is_dir()]) >= 2:
            break
        if process.poll() is not None:
            pytest.fail(f"the experiment ended early: {process.communicate()}")
        time.sleep(0.2)
    else:
        process.kill()
        pytest.fail("the runs did not start within 90 s")
    workers = [p for p in psutil.Process(process.pid).children(recursive=True)
               if "spawn_main" in " ".join(p.cmdline())]
    assert len(workers) == 2
    return process, workers


STOPPED_WITHIN_S = 60


def _process_tree(pid):
    """The process `pid` and its descendants, to name what is still alive when a test fails."""
    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _alive(processes):
    alive = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except psutil.NoSuchProcess:
            pass
    return alive


def _gone_within(processes, seconds):
    deadline = time.monotonic() + seconds
    while _alive(processes) and time.monotonic() < deadline:
        time.sleep(0.2)
    return _alive(processes)


def test_the_workers_die_when_the_experiment_is_killed(tmp_path):
    process, workers = _start(tmp_path)
    try:
        os.kill(process.pid, signal.SIGKILL)
        process.wait(10)
        assert _gone_within(workers, 15) == []
    finally:
        for p in _alive(workers):
            p.kill()
    assert not any((folder / RUN_MARKER).exists() for folder in (tmp_path / "out").iterdir())


def test_ctrl_c_cancels_the_queue_and_stops_the_running_runs(tmp_path):
    process, workers = _start(tmp_path)
    try:
        process.send_signal(signal.SIGINT)
        # each run would train for minutes: ending within a minute means they were stopped, not waited for
        try:
            _, err = process.communicate(timeout=STOPPED_WITHIN_S)
        except subprocess.TimeoutExpired:
            tree = [" ".join(p.cmdline()[-3:]) for p in _alive(_process_tree(process.pid))]
            pytest.fail(f"the experiment did not end within {STOPPED_WITHIN_S} s of Ctrl-C; alive: {tree}")
        assert process.returncode == 130 and "marjam: interrupted" in err.decode()
        assert _gone_within(workers, 5) == []
    finally:
        if process.poll() is None:
            process.kill()
        for p in _alive(workers):
            p.kill()
    folders = [f for f in (tmp_path / "out").iterdir() if f.is_dir()]  # not the results folder's lock file
    assert len(folders) == 2 and not any((f / RUN_MARKER).exists() for f in folders)  # the queued two never began
