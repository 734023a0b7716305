"""Experiment grids: scenarios x algorithms x jamming x reward weights x budgets x seeds (x LSTM
predictor x actor layout), one run folder each, on a local process pool or a Ray cluster.

An experiment file (YAML) names the grid; every key but ``name`` has a default:

.. code-block:: yaml

    name: smoke
    preset: null                         # null: the defaults; paper: the paper's settings (under train
                                         # and algo_config, which win), `marjam.runs.settings`
    config: null                         # or a training config file (`marjam tune` writes one): its
                                         # train and algo_config under the file's own; not with preset
    scenarios: [approach, extended]      # shipped names or scenario files
    algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy]   # learners, or planners (greedy, hover, random);
                                         # torchrl-mappo, torchrl-masac: TorchRL's (`marjam.torchrl`)
    jamming: [true, false]               # false: the non-jamming baseline (Alice trained alone)
    weights: [null, [0.4, 0.6]]          # null: the scenario's own; else [w_secrecy, w_energy]
    budgets: [2000]                      # env steps per run (planners are not trained: no budget)
    seeds: [0, 1]
    predictor: [null]                    # null: the algorithm's default (on for SAC-CVAE only); true or
                                         # false: an ablation (SAC + LSTM, SAC-CVAE without it)
    gammas: [null]                       # null: the algorithm's (0.9; sac-cvae 0.97 where the budget binds)
    budget_share: [null]                 # null: the fair-share input where the budget binds; true, false
    actors: [per-agent]                  # per-agent: decentralised execution; joint: one centralised actor;
                                         # shared-jammers: per-agent, one network for every jammer
    train: {envs: 8, eval_every: 1000, eval_episodes: 5}     # TrainConfig fields for every run
    algo_config: {ppo: {rollout_steps: 256}}                  # per-algorithm config fields
    grids:                               # optional: more grids, each a product of its own keys,
      - {algorithms: [sac-cvae], weights: [[0.4, 0.6], [0.8, 0.2]]}   # the rest from the top level

**Checked whole, at load.**  `load_experiment` validates the file with the one typed validator
(`marjam.validation.parse_config`): the top level as an `ExperimentFile`, each entry of
``grids`` as a `Grid` taking its missing keys from the top level, ``train`` against
`TrainConfig` (the fields that are grid keys, algo, steps, seed, predictor, actor and
budget_share, are refused there), each ``algo_config`` entry against its algorithm's config.
Then, still before anything runs, every scenario is loaded (a relative file path is read from
the working directory), the run's weights and jamming applied, and every run folder named.  Any
refusal is an `ExperimentError` (exit 2 from the command line) naming the file and the key.

**The runs** are the union of the top-level grid (unless ``grids`` is given, in which case each
entry of ``grids`` is a grid that takes its missing keys from the top level), in order.  A point
two overlapping grids both hold is the same run and runs once; but a value listed twice in one
list, and two *different* entries that come to the same run (``scenarios: [approach,
approach.yaml]``: two spellings of one scenario), are refused, the message naming both.

**A run folder** is named ``<readable name>-<identity>``: the readable name (`Run.name`, e.g.
``approach-sac-cvae-n10000-seed0``, made path-safe) and the first 8 hex digits of the run's
identity, the SHA-256 of its whole configuration (`run_identity`): its grid point but for the
scenario's spelling, the scenario's content after weights and jamming, the ``train`` fields the
file sets and the algorithm's resolved config.  Two scenario files of the same name but
different content so get different folders, and a changed config a new folder, never a stale one.

Each run trains with `marjam.learning.Trainer` into its folder (``config.json``,
``metrics.jsonl``, ``checkpoint.pt``), is evaluated (docs/MODEL.md, "Evaluation protocol") into ``eval.json`` with
every evaluation episode kept under ``episodes/`` (`marjam.episodes`), and, once finished,
writes ``run.json`` (the grid point, its identity and recorded configuration, its final
evaluation and its training time) last; both JSON files are checksummed and written atomically
(`marjam.files`).  A folder with ``run.json`` is a finished run, skipped when the experiment
runs again; a folder without it (a run killed mid-way) is cleared and run again, so no
half-finished run is ever reported.  A planner (greedy, heuristic, hover, random) is only
evaluated.

The results folder is checked (a folder, creatable, writable) before the first run starts.
The pool's workers die with the main process, even a ``kill -9`` of it, and ignore Ctrl-C:
Ctrl-C in the main process cancels the queued runs at once and stops the running ones, whose
folders (without ``run.json``) the next run of the experiment redoes.

The package, by job: `schema` (the file's keys), `config_files` (the ``preset``, ``train`` and
``algo_config`` keys, and training config files), `grid` (the runs planned), `estimate` (how long),
`pools` (workers that die with the main process), `runner` (the runs trained into their folders).
"""

from ..runs.grid import IDENTITY_DIGITS, Run, run_identity
from ..runs.methods import EXTERNAL as EXTERNAL_LEARNERS
from ..runs.methods import PLANNERS
from .config_files import (
    TRAINING_CONFIG_KEYS,
    load_training_config,
    settings_text,
    training_config_from_dict,
    write_training_config,
)
from .estimate import DEFAULT_SAMPLES_PER_STEP, FIT_S_PER_EVE, RATE_SHORTFALL, estimate_line, estimated_seconds
from .grid import Experiment, PlannedRun, experiment_from_dict, load_experiment
from .pools import RayPool, process_pool, worker_init
from .runner import (
    EVAL_FILE,
    RUN_MARKER,
    check_output,
    is_finished,
    prepare_output,
    read_run_record,
    run_experiment,
    run_record,
    run_scenario,
    train_run,
)
from .schema import GRID_KEYS, GRID_TRAIN_FIELDS, ExperimentError, ExperimentFile, Grid

__all__ = ["DEFAULT_SAMPLES_PER_STEP", "EVAL_FILE", "EXTERNAL_LEARNERS", "Experiment", "ExperimentError",
           "ExperimentFile", "FIT_S_PER_EVE", "GRID_KEYS", "GRID_TRAIN_FIELDS", "Grid", "IDENTITY_DIGITS", "PLANNERS",
           "PlannedRun", "RATE_SHORTFALL", "RUN_MARKER", "RayPool", "Run", "TRAINING_CONFIG_KEYS", "check_output",
           "estimate_line", "estimated_seconds", "experiment_from_dict", "is_finished", "load_experiment",
           "load_training_config", "prepare_output", "process_pool", "read_run_record", "run_experiment",
           "run_identity", "run_record", "run_scenario", "settings_text", "train_run", "training_config_from_dict",
           "worker_init", "write_training_config"]
