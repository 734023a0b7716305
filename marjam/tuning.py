"""Hyper-parameter tuning (``marjam tune``): an Optuna study over a learner's settings, in a real
study database, ending with the best settings as a training config file.

**What is searched.**  `SEARCH_SPACES` holds, per algorithm, the ranges of its config fields
(``algo_config``) and of the `TrainConfig` fields that pace its training (``train``);
docs/tuning.md lists them.  Every trial trains one run of `budget` env steps, seed `seed`, into its own folder
``trial-NNNN-STUDY`` under the tuning folder (the trial's number and the study's name, made
path-safe), which records whose it is (``trial.json``: the study, its token, the trial, the
algorithm): a trial continues only a folder its own study's trial started, and refuses any other.
The tuning folder is locked while ``marjam tune`` runs (`marjam.runs.lock`): one process at a
time writes it (machines sharing a study each give their own ``--out``).  Each process draws its settings from its own stream
(`sampler_seed`), so processes sharing a study do not repeat each other's points; a trial is
reproduced from its recorded settings, not from the sampler.

**What it is judged on.**  Each periodic evaluation (docs/MODEL.md's "Evaluation protocol" on
the validation seeds, 2000 on) is reported to the trial as an intermediate value at its env step, and Optuna's
`MedianPruner` stops a trial whose evaluation falls below the median of the earlier trials' at
the same step.  The trial's value is its best periodic evaluation, the one a run with
``final_policy: best`` ends with.  A trial's closing evaluation is moved onto those validation
seeds too (``test_seed = eval_seed``), so tuning never evaluates on the test seeds 1000-1009:
they are left to judge what tuning bought.

**The study database.**  The study lives in any SQLAlchemy URL (``--storage``): by default a
SQLite file, ``study.db``, in the tuning folder; a PostgreSQL URL
(``postgresql://user:password@host/db``, with ``pip install psycopg2-binary``) lets several
machines work on one study, each running ``marjam tune`` with the same ``--storage`` and
``--study``.  ``--trials N`` is the study's total of finished (complete or pruned) trials: a
second ``marjam tune`` with the same study runs only what is missing.

**A killed tuning run resumes.**  Each trial records its machine and process.  A trial left
running by a process of this machine that no longer exists (a killed ``marjam tune``) is marked
failed at the next start and queued again with the same settings, and its retry continues the
killed trial's run folder from its last checkpoint (`Trainer.resume`).  A trial of another
machine that stops sending its heartbeat is failed and retried the same way, by Optuna's own
heartbeat (`HEARTBEAT_S`, `GRACE_S`).

**The result.**  After every finished trial that is the best so far, ``best.yaml`` in the
tuning folder holds its settings as a training config file (`marjam.experiments.
write_training_config`): ``marjam train SCENARIO --config best.yaml`` trains with them, and an
experiment file takes them as ``config: best.yaml``.
"""

import os
import re
import socket
import uuid
import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
from tqdm import tqdm

from .errors import BadFile, InvalidInput
from .experiments import settings_text, write_training_config
from .files import path_safe, read_json, write_json
from .learning.algorithms import algo_config_for
from .learning.callbacks import Callback
from .learning.checkpoint import CHECKPOINT_NAME
from .learning.trainer import Trainer
from .runs.lock import LOCK_NAME, clear_folder, folder_lock
from .runs.settings import TrainConfig

HEARTBEAT_S = 30
"""Seconds between a running trial's heartbeats in the study database."""
GRACE_S = 120
"""A running trial without a heartbeat for this long is failed (and retried) by the next trial to start."""
BEST_NAME = "best.yaml"
STUDY_DB = "study.db"
TRIAL_RECORD = "trial.json"
"""In a trial's folder: whose it is (`Tuning._trial_owner`), checked before the folder is continued."""


def masked(url):
    """A database URL with its password hidden (``postgresql://user:***@host/db``): what marjam shows."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - not a URL SQLAlchemy parses: hide what would be a password
        return re.sub(r"(://[^:/@]*:)[^@/]*@", r"\1***@", str(url))


def _password(url):
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).password
    except Exception:  # noqa: BLE001
        found = re.search(r"://[^:/@]*:([^@/]*)@", str(url))
        return found.group(1) if found else None


def storage_error(storage, exc):
    """The `InvalidInput` for a study database (`storage`, a URL) that Optuna or SQLAlchemy cannot
    open or read (`exc`): one paragraph, its password masked."""
    text = str(exc).split("[SQL:")[0].split("(Background on this error")[0]
    text = " ".join(text.split()) or type(exc).__name__
    password = _password(storage)
    if password:
        text = text.replace(str(password), "***")
    name = type(exc).__name__
    if name == "ArgumentError":
        why = "not a database URL SQLAlchemy reads (e.g. sqlite:///path/study.db, postgresql://user:password@host/db)"
    elif isinstance(exc, ImportError):
        why = "the database's driver is not installed (PostgreSQL: pip install psycopg2-binary)"
    elif "not a database" in text or "malformed" in text:
        why = "the file is corrupt or not a study database: move it away, or give another --storage"
    else:
        why = "check the URL, that the database is reachable, and its credentials"
    return InvalidInput(f"--storage {masked(storage)}: the study database cannot be opened or read ({name}: "
                        f"{text}): {why}")


def _storage_errors():
    """The exception classes that mean the study database is bad (not marjam's bug)."""
    import sqlalchemy.exc

    optuna = _optuna()
    return (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError, ImportError)


@dataclass(frozen=True)
class Range:
    """One searched setting: a float range (log-uniform where `log`), or a choice of `choices`."""

    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple = ()
    train: bool = False
    """A `TrainConfig` field (else a field of the algorithm's config)."""

    def suggest(self, trial, name):
        if self.choices:
            return trial.suggest_categorical(name, list(self.choices))
        return trial.suggest_float(name, self.low, self.high, log=self.log)

    def shown(self):
        if self.choices:
            return "{" + ", ".join(f"{c:g}" if isinstance(c, float) else str(c) for c in self.choices) + "}"
        return f"[{self.low:g}, {self.high:g}]" + (" log" if self.log else "")


_PACE = {"updates_per_step": Range(1 / 32, 1.0, log=True, train=True),
         "envs": Range(choices=(8, 16, 32, 64), train=True)}
_OFF_POLICY = {"lr": Range(1e-4, 3e-3, log=True), "batch_size": Range(choices=(128, 256, 512)),
               "tau": Range(1e-3, 5e-2, log=True), **_PACE}
_SAC = {**_OFF_POLICY, "initial_alpha": Range(1e-2, 1.0, log=True)}

SEARCH_SPACES = {
    "sac-cvae": {**_SAC, "kl_weight": Range(1e-2, 1.0, log=True), "q_scale": Range(0.5, 5.0)},
    "sac": _SAC,
    "ddpg": {**_OFF_POLICY, "exploration_noise": Range(0.05, 0.5, log=True)},
    "td3": {**_OFF_POLICY, "exploration_noise": Range(0.05, 0.5, log=True), "policy_noise": Range(0.05, 0.5)},
    "ppo": {"lr": Range(3e-5, 3e-3, log=True), "rollout_steps": Range(choices=(256, 512, 1024, 2048)),
            "batch_size": Range(choices=(64, 128, 256)), "epochs": Range(choices=(3, 5, 10)),
            "clip_range": Range(0.1, 0.3), "entropy_coef": Range(1e-5, 1e-2, log=True),
            "gae_lambda": Range(0.8, 0.99), "envs": _PACE["envs"]},
}
"""{algorithm: {field: its `Range`}}: the algorithm's config fields and the `TrainConfig`
fields (``train``) that pace it, around the defaults."""


def sampler_seed(seed, trials_before):
    """The TPE sampler's seed for one process joining a study that holds `trials_before` trials:
    mixed from `seed`, that count, the host and the process, so that two processes sharing a study
    (or one run after another) never draw the same settings, as one shared seed made them do."""
    mixed = np.random.SeedSequence([seed, trials_before, zlib.crc32(socket.gethostname().encode()), os.getpid()])
    return int(mixed.generate_state(1)[0])


def _optuna():
    try:
        import optuna
    except ImportError:
        raise InvalidInput("marjam tune needs Optuna: pip install 'marjam[tune]'") from None
    return optuna


def suggested(trial, algo):
    """(train, algo_config) fields of `trial`'s point of `algo`'s search space."""
    train, fields = {}, {}
    for name, searched in SEARCH_SPACES[algo].items():
        (train if searched.train else fields)[name] = searched.suggest(trial, name)
    return train, fields


class _ReportEvaluations(Callback):
    """Reports each periodic evaluation to the trial and ends a run Optuna's pruner prunes."""

    def __init__(self, trial):
        self.trial, self.pruned_at = trial, None

    def on_start(self, run):
        for line in run.metrics:  # a resumed trial: its evaluations so far, as before
            self.on_evaluation(line)

    def on_step(self, step):
        return self.pruned_at is None

    def on_evaluation(self, line):
        self.trial.report(line["eval"]["total_reward"]["mean"], step=line["env_steps"])
        if self.pruned_at is None and self.trial.should_prune():
            self.pruned_at = line["env_steps"]
        return self.pruned_at is None


@dataclass
class Tuning:
    """One ``marjam tune``: `scenario` (a `Scenario`), `algo`, `trials` finished trials in all,
    `budget` env steps per trial, in the tuning folder `out`."""

    scenario: object
    algo: str
    trials: int
    budget: int
    out: Path
    storage: str | None = None
    study: str | None = None
    seed: int = 0
    eval_every: int = TrainConfig.eval_every
    progress: bool = True
    pruner: object = None
    """An Optuna pruner; None: `MedianPruner` after 5 trials, from a quarter of the budget on."""

    def __post_init__(self):
        if self.algo not in SEARCH_SPACES:
            raise InvalidInput(f"--algo {self.algo!r}: not a learner; tune takes {', '.join(SEARCH_SPACES)}")
        self.out = Path(self.out)
        self.storage = self.storage or f"sqlite:///{(self.out / STUDY_DB).resolve()}"
        self.study = self.study or f"{self.scenario.name}-{self.algo}"

    def run(self):
        """Run the study to `trials` finished trials, the tuning folder locked meanwhile; returns the
        Optuna study.  A study database that cannot be opened or read is refused (`InvalidInput`)."""
        optuna = _optuna()
        self.out.mkdir(parents=True, exist_ok=True)
        with folder_lock(self.out, "the tuning folder"):
            optuna.logging.set_verbosity(optuna.logging.WARNING)
            try:
                study, retry = self._open_study(optuna)
            except _storage_errors() as exc:
                raise storage_error(self.storage, exc) from None
            return self._run(study, retry)

    def _open_study(self, optuna):
        with warnings.catch_warnings():  # the heartbeat is 'experimental' in Optuna 5
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            retry = optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=3)
            storage = optuna.storages.RDBStorage(self.storage, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
                                                 heartbeat_stale_trial_callback=retry)
        study = optuna.create_study(
            study_name=self.study, storage=storage, direction="maximize", load_if_exists=True,
            pruner=self.pruner or optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=self.budget // 4))
        study.sampler = optuna.samplers.TPESampler(seed=sampler_seed(self.seed, len(study.trials)))
        self._check_same_task(study)
        self._retry_orphans(study, retry)
        return study, retry

    def _run(self, study, retry):
        optuna = _optuna()
        from optuna.trial import TrialState

        finished = (TrialState.COMPLETE, TrialState.PRUNED)
        done = len(study.get_trials(deepcopy=False, states=finished))
        bar = tqdm(total=self.trials, initial=min(done, self.trials), unit="trial", disable=not self.progress,
                   desc=f"tune {self.algo} on {self.scenario.name}", dynamic_ncols=True)
        try:
            if done < self.trials:
                study.optimize(self._objective, n_trials=self.trials - done, catch=(),
                               callbacks=[optuna.study.MaxTrialsCallback(self.trials, states=finished),
                                          lambda study, trial: self._after_trial(study, trial, bar)])
        finally:
            bar.close()
        if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
            raise InvalidInput(f"study {self.study!r}: no trial completed, so no best config")
        self._write_best(study)
        return study

    def _check_same_task(self, study):
        task = {"scenario": self.scenario.name, "algo": self.algo, "budget": self.budget, "seed": self.seed}
        known = {k: study.user_attrs[k] for k in task if k in study.user_attrs}
        if known and known != task:
            raise InvalidInput(f"study {self.study!r} in {masked(self.storage)} tunes {known}, not {task}: give "
                               "another --study (or --out)")
        for key, value in task.items():
            study.set_user_attr(key, value)
        if "token" not in study.user_attrs:  # this study's, not an earlier one's of the same name
            study.set_user_attr("token", uuid.uuid4().hex)
        self.token = study.user_attrs["token"]

    def _retry_orphans(self, study, retry):
        """Fail the trials a killed process of this machine left running, and queue them again
        (`retry`, as Optuna's heartbeat does for a silent machine)."""
        from optuna.trial import TrialState

        host = socket.gethostname()
        for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            pid = trial.user_attrs.get("pid")
            if trial.user_attrs.get("host") == host and pid is not None and not psutil.pid_exists(pid):
                # Optuna's own fail_stale_trials goes through the storage in the same way
                study._storage.set_trial_state_values(trial._trial_id, state=TrialState.FAIL)
                retry(study, study._storage.get_trial(trial._trial_id))

    def _objective(self, trial):
        optuna = _optuna()
        trial.set_user_attr("host", socket.gethostname())
        trial.set_user_attr("pid", os.getpid())
        # a retry keeps its folder; the study's name in it: studies sharing a tuning folder never share one
        folder = trial.user_attrs.get("folder") or f"trial-{trial.number:04d}-{path_safe(self.study)}"
        trial.set_user_attr("folder", folder)
        started_by = trial.user_attrs.get("started_by", trial.number)  # the trial that started the folder
        trial.set_user_attr("started_by", started_by)
        train, fields = suggested(trial, self.algo)
        trainer = self._trainer(self.out / folder, train, fields, started_by)
        report = _ReportEvaluations(trial)
        trainer.train(callbacks=[report])
        best = max(line["eval"]["total_reward"]["mean"] for line in trainer.metrics)
        trial.set_user_attr("best_env_steps", max(trainer.metrics, key=lambda line: line["eval"]["total_reward"]
                                                  ["mean"])["env_steps"])
        if report.pruned_at is not None:
            trial.set_user_attr("pruned_at", report.pruned_at)
            raise optuna.TrialPruned(f"pruned at {report.pruned_at:,} env steps (validation reward {best:.1f})")
        return best

    def _trial_owner(self, started_by):
        """What a trial's folder records (``trial.json``): the study (its name and token), the trial
        that started the folder, the algorithm, scenario, budget and seed."""
        return {"study": self.study, "token": self.token, "trial": int(started_by), "algo": self.algo,
                "scenario": self.scenario.name, "budget": self.budget, "seed": self.seed}

    def _trainer(self, folder, train, fields, started_by):
        """The trial's trainer: a fresh run, or the run a killed trial of this study left (its folder
        records it: `TRIAL_RECORD`), from its checkpoint.  A folder another study, trial or
        algorithm wrote is refused (`InvalidInput`), never continued nor cleared."""
        owner = self._trial_owner(started_by)
        contents = [p for p in folder.iterdir() if p.name != LOCK_NAME] if folder.is_dir() else []
        if contents:
            record = folder / TRIAL_RECORD
            try:
                found = read_json(record, "trial record") if record.is_file() else None
            except BadFile:
                found = None
            if found != owner:
                whose = "no trial record" if found is None else (
                    f"trial {found.get('trial')} of study {found.get('study')!r} ({found.get('algo')})")
                raise InvalidInput(f"{folder}: the folder of trial {started_by} of study {self.study!r} "
                                   f"({self.algo}) holds another's files ({whose}): it is not continued; move it "
                                   "away, or give another --out")
            if (folder / CHECKPOINT_NAME).is_file():
                return Trainer.resume(folder, progress=False)
            clear_folder(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_json(folder / TRIAL_RECORD, owner)
        config = TrainConfig(algo=self.algo, steps=self.budget, seed=self.seed, eval_every=self.eval_every,
                             test_seed=TrainConfig.eval_seed, **train)
        return Trainer(self.scenario, config, out=folder, progress=False,
                       algo_config=algo_config_for(self.algo, fields, scenario=self.scenario))

    def _after_trial(self, study, trial, bar):
        from optuna.trial import TrialState

        bar.update(trial.state in (TrialState.COMPLETE, TrialState.PRUNED))
        if trial.state == TrialState.COMPLETE:
            what = f"{trial.value:.1f}"
            if study.best_trial.number == trial.number:
                self._write_best(study)
                what += " (the best so far)"
        elif trial.state == TrialState.PRUNED:
            what = f"pruned at {trial.user_attrs.get('pruned_at', 0):,} env steps"
        else:
            what = trial.state.name.lower()
        bar.write(f"trial {trial.number}: {what}; {settings_text(trial.params)}")

    def _write_best(self, study):
        best = study.best_trial
        train = {k: v for k, v in best.params.items() if SEARCH_SPACES[self.algo][k].train}
        fields = {k: v for k, v in best.params.items() if not SEARCH_SPACES[self.algo][k].train}
        write_training_config(
            self.out / BEST_NAME, train, {self.algo: fields},
            f"marjam tune {self.algo} on {self.scenario.name}: study {self.study!r}, trial {best.number} of "
            f"{len(study.trials)},\nbest validation total reward {best.value:.2f} (seeds 2000 on, "
            f"{self.budget:,} env steps, seed {self.seed}).\nThe test seeds 1000-1009 were never evaluated.\n"
            f"Use: marjam train {self.scenario.name} --config {self.out / BEST_NAME} --steps {self.budget}")


def search_space_table():
    """The search spaces as Markdown table rows (docs/tuning.md's)."""
    rows = ["| algorithm | searched (train: a TrainConfig field) |", "|---|---|"]
    for algo, space in SEARCH_SPACES.items():
        rows.append(f"| {algo} | " + "; ".join(f"{'train.' if r.train else ''}{name} {r.shown()}"
                                              for name, r in space.items()) + " |")
    return "\n".join(rows)


__all__ = ["SEARCH_SPACES", "Range", "Tuning", "masked", "search_space_table", "suggested"]
