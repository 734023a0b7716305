"""Running an experiment: each planned run trained (or, for a planner, taken) into its run folder and
evaluated, the finished ones skipped, several at once on a process pool or Ray."""

import os
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from ..errors import InvalidInput
from ..files import check_output_dir
from ..runs.folder import EVAL_NAME, RUN_RECORD_NAME, TRAINER_STATE, write_eval
from ..runs.lock import clear_folder, folder_lock
from ..runs.methods import EXTERNAL
from ..validation import shown
from .pools import RayPool, process_pool, stop
from .schema import ExperimentError

RUN_MARKER = RUN_RECORD_NAME
EVAL_FILE = EVAL_NAME


def is_finished(folder):
    """Whether `folder` holds a finished run (its ``run.json``)."""
    return (Path(folder) / RUN_MARKER).is_file()


def read_run_record(folder, plan=None):
    """A finished run's ``run.json``, checksum verified (`marjam.files.read_json`); with `plan`, it
    must be that run's (its recorded identity, where it records one, the plan's)."""
    from ..errors import BadFile
    from ..files import read_json

    path = Path(folder) / RUN_MARKER
    record = read_json(path, "run record", required=("run", "eval"))
    metrics = record["eval"].get("metrics") if isinstance(record["eval"], dict) else None
    for metric in ("total_reward", "total_secrecy_rate", "total_energy_j"):
        entry = metrics.get(metric) if isinstance(metrics, dict) else None
        if not isinstance(entry, dict) or not isinstance(entry.get("mean"), (int, float)):
            raise BadFile(f"{path}: eval.metrics.{metric}: expected the metric's mean over the evaluation episodes "
                          "(not a complete run record)")
    if plan is not None and record.get("identity") not in (None, plan.identity):
        raise BadFile(f"{path}: identity: {shown(record.get('identity'))}: the run recorded is not the run "
                      f"{plan.folder} of the experiment (identity {plan.identity}): move the folder away")
    return record


def check_output(out):
    """Refuse (`InvalidInput`) a results folder that is a file, or that cannot be created or
    written; creates nothing."""
    check_output_dir(out, "the results folder (--out)")
    return Path(out)


def prepare_output(out):
    """`check_output`, then the folder created and a file written and removed in it."""
    out = check_output(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out, prefix=".marjam-write-check-"):
            pass
    except OSError as exc:
        raise ExperimentError(f"{out}: the results folder (--out) cannot be created or written: "
                              f"{exc.strerror or exc}") from None
    return out


def run_scenario(run):
    """The scenario `run` plays: its file or shipped name, with the run's weights and jamming."""
    from ..scenario import load_scenario

    return load_scenario(run.scenario).changed(run.weights, run.jamming)


def train_run(plan, folder, train):
    """Train (a learner) or take (a planner) one planned run's policy into `folder`, evaluate it
    with its episodes kept; returns its final evaluation.  A run of marjam's own learners that a
    stop left with a checkpoint continues from it where that resume is exact (`resumed_trainer`),
    the rest of its folder cleared; any other half-written folder is cleared whole first.  The
    folder is locked meanwhile (`marjam.runs.lock`)."""
    folder = Path(folder)
    with folder_lock(folder, "the run folder"):  # made, and cleared under the lock: nobody else writes it now
        resumed = resumed_trainer(plan, folder, train)
        clear_folder(folder, keep=TRAINER_STATE if resumed is not None else ())
        return _train_run(plan, folder, train, resumed)


def _train_fields(plan, train):
    """The `TrainConfig` fields a planned run trains with: the experiment's, then the grid point's."""
    run = plan.run
    return {**train, "algo": run.algo, "steps": max(run.steps, 1), "seed": run.seed, "predictor": run.predictor,
            "actor": run.actor, "budget_share": run.budget_share}


def resumed_trainer(plan, folder, train):
    """The `Trainer` that continues the planned run from the checkpoint a stop left in `folder`, or
    None where the run starts again: no checkpoint (a planner's run, TorchRL's, or one stopped
    before its first evaluation), one that is not this plan's (another configuration), one that
    cannot be read, or one whose resume would not be exact (its replay buffer not saved, or lost).
    An exact resume writes what an uninterrupted run does (`marjam.learning.trainer`), so a
    finished experiment does not depend on where it was stopped."""
    from ..learning.algorithms import algo_config_for
    from ..learning.checkpoint import CHECKPOINT_NAME
    from ..learning.trainer import Trainer
    from ..runs.settings import TrainConfig, resolve_train_config

    run = plan.run
    if not run.trained or run.algo in EXTERNAL or not (Path(folder) / CHECKPOINT_NAME).is_file():
        return None
    fields = _train_fields(plan, train)
    planned = asdict(resolve_train_config(TrainConfig(**fields), plan.scenario))  # its defaults by algorithm filled
    try:
        trainer = Trainer.resume(folder, steps=fields["steps"], progress=False,
                                 expect={**{k: planned[k] for k in fields}, "scenario": plan.scenario})
    except InvalidInput:  # another run's checkpoint, or a damaged one
        return None
    planned_algo = plan.algo_config or algo_config_for(run.algo, scenario=plan.scenario)
    if trainer.resume_note is not None or asdict(trainer.algo_config) != asdict(planned_algo):
        return None
    return trainer


def _train_run(plan, folder, train, resumed=None):
    import torch

    from ..episodes import EpisodeRecorder, save_episode
    from ..evaluation import evaluate
    from ..files import write_json
    from ..learning.trainer import Trainer
    from ..policies import make_policy
    from ..runs.settings import TrainConfig

    run, scenario = plan.run, plan.scenario
    buffer_size = None  # the replay capacity an off-policy learner of marjam's ran with
    config = TrainConfig(**_train_fields(plan, train))
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    if run.algo in EXTERNAL:
        from ..torchrl.algorithms import train_external

        policy, policy_env_steps = train_external(run.algo, scenario, config, plan.algo_config, out=folder)
    elif run.trained:
        trainer = resumed or Trainer(scenario, config, algo_config=plan.algo_config, out=folder, progress=False)
        started -= trainer.resumed_s  # the training time before the stop counts, the time it lost does not
        trainer.train()
        policy, policy_env_steps = trainer.policy(), trainer.ends_with
        buffer_size = trainer.config.buffer_size
    else:
        policy, scenario = make_policy(run.algo, scenario, seed=run.seed)
        policy_env_steps = 0  # no training made it
    train_s = time.perf_counter() - started
    recorder = EpisodeRecorder()
    result = evaluate(scenario, policy, config.eval_episodes, config.test_seed, progress=False, recorder=recorder)
    for episode in recorder.episodes:
        save_episode(episode, folder / "episodes")
    result = write_eval(folder, result, policy_env_steps)  # the one eval.json shape, whoever trained
    resumed_at = None if resumed is None else resumed.resumed_at
    write_json(folder / RUN_MARKER, run_record(plan, train, round(train_s, 2), result, buffer_size,
                                               resumed_at))  # last: done
    return result


def run_record(plan, train, train_s, result, buffer_size=None, resumed_at=None):
    """What ``run.json`` holds: the grid point, the folder's name, the identity and the
    configuration it hashes, the training time (s), the final evaluation, for an off-policy
    learner the replay capacity it ran with (transitions: the default is sized to the memory),
    and for a run continued from a checkpoint the env step it continued from (``resumed_at``: its
    ``train_s`` adds the two parts' clocks, on what may have been different machines)."""
    record = {"run": asdict(plan.run), "name": plan.folder, "identity": plan.identity,
              "scenario": plan.scenario.to_dict(), "train": dict(train),
              "algo_config": None if plan.algo_config is None else asdict(plan.algo_config),
              "train_s": train_s, "eval": result}
    if buffer_size is not None:
        record["replay_buffer_transitions"] = buffer_size
    if resumed_at is not None:
        record["resumed_at"] = resumed_at
    return record


def run_experiment(experiment, out, workers=None, progress=True, ray_address=None, use_ray=False):
    """Run every unfinished run of `experiment` into `out`, `workers` at a time (default: one per
    CPU, at most the runs left), on a local process pool, or with `use_ray` on Ray (a local one
    when `ray_address` is None); returns {run folder name: 'skipped' | 'done'} in grid order.

    `out` is checked (a folder, creatable, writable) and every finished run's ``run.json`` read
    before the first run starts.  A failed run cancels the queued runs, lets the running ones
    end, and raises; Ctrl-C (KeyboardInterrupt) cancels the queued runs and stops the running
    ones at once, then is raised again (their folders, without ``run.json``, continue from their
    last checkpoint next time where that is exact, else are redone: `resumed_trainer`).

    `out` is locked while the experiment runs (`marjam.runs.lock.folder_lock`): a second experiment
    on it is refused (`InvalidInput`) before it touches any run folder.
    """
    out = prepare_output(out)
    with folder_lock(out, "the results folder (--out)"):
        return _run_experiment(experiment, out, workers, progress, ray_address, use_ray)


def _run_experiment(experiment, out, workers, progress, ray_address, use_ray):
    status = {}
    for plan in experiment.plans:
        if is_finished(out / plan.folder):
            read_run_record(out / plan.folder, plan)  # a corrupt or foreign record: refused, not redone
            status[plan.folder] = "skipped"
    todo = [plan for plan in experiment.plans if plan.folder not in status]
    known = set(experiment.folders)
    strays = [m.parent.name for m in sorted(out.glob(f"*/{RUN_MARKER}")) if m.parent.name not in known]
    if strays and progress:
        print(f"marjam: {len(strays)} finished run folder(s) in {out} are no run of {experiment.name} as it stands "
              f"(another configuration, or named before run folders carried their identity: `python "
              f"experiments/records.py migrate {out} {experiment.source}` renames those), e.g. {strays[0]}",
              file=sys.stderr)
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = tqdm(total=len(experiment.plans), initial=len(status), unit="run", desc=experiment.name,
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    try:
        if todo:
            pool = RayPool(ray_address, workers) if use_ray else process_pool(workers)
            try:
                pending = {}
                for plan in todo:
                    pending[pool.submit(train_run, plan, out / plan.folder, experiment.train)] = plan
                while pending:
                    bar.set_postfix(running=min(workers, len(pending)), left=len(pending), refresh=True)
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for future in finished:
                        plan = pending.pop(future)
                        future.result()  # a failed run fails the experiment, its folder left without run.json
                        status[plan.folder] = "done"
                        bar.update(1)
            except BaseException as exc:
                stop(pool, kill=isinstance(exc, KeyboardInterrupt))
                raise
            pool.shutdown(wait=True)
        bar.set_postfix(running=0, left=0, refresh=True)  # end on the final state, not the last one waited on
    finally:
        bar.close()
    return {plan.folder: status[plan.folder] for plan in experiment.plans}
