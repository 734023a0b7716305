"""The training defaults that follow from the algorithm and the scenario, resolved in one place.

- **The LSTM predictor** is part of SAC-CVAE's contribution (paper V-C): it is on for
  ``sac-cvae`` and off for the baselines, which the paper compares as they are; a baseline with
  it is an ablation (labelled "SAC + LSTM" in reports).
- **Pacing a budget that binds.**  Where N P_max > P_total (the shipped `budget` scenario), a
  controller must spread its power over the episode.  The lever that paces it informs the
  learner and caps nothing: each UAV's fair share of its budget as an input
  (`marjam.learning.inputs`), on by default exactly where the budget binds.  A longer-sighted
  discount was screened beside it and lost (the README's "Pacing a budget that binds": at
  20,000 env steps, gamma 0.97 and 0.99 ended below the paper's 0.9 with the fair share, 0.99
  below hover), so every algorithm keeps the paper's gamma = 0.9 unless ``--gamma`` says otherwise.
- **The pace** (`PACE`): the copies stepped at once and the updates per env step.  The fast
  defaults (32 copies, 1/8 of an update of batch 256 per env step: 32 replay samples per env step)
  reach quality on approach in a fraction of the paper's time (``benchmarks/time_to_quality.py``),
  but where the budget binds they trained below hover in 50,000 env steps (3 seeds: mean -104.3
  total reward, 17.1 slots of violation), while the paper's pace (8 copies, 128 samples per env
  step) rose above it (57.4, 4.9 slots).  So where the budget binds the pace is the paper's: 8
  copies and one update per env step (of the default batch, 256).  Half an update of 256 (the
  paper's 128 samples per env step, half its gradient steps) was tried first and lost: seed 0
  was at -224.2 after 24,000 env steps, where the paper's settings had been at 70.3.  At the
  resolved pace SAC-CVAE ended at 32.0, 83.4 and 165.3 after 50,000 env steps (seeds 0-2: mean
  93.6, 4.9 slots of violation), above hover (README, "Pacing a budget that binds").
"""

import dataclasses

from .algorithms import algorithm


def predictor_default(algo):
    """The LSTM predictor's default for `algo`: on for SAC-CVAE only."""
    return algo == "sac-cvae"


PACE = {False: {"envs": 32, "updates_per_step": 0.125}, True: {"envs": 8, "updates_per_step": 1.0}}
"""{the scenario's budget binds: the copies and the updates per env step}: the defaults of
`TrainConfig.envs` and `TrainConfig.updates_per_step`."""


def pace(scenario):
    """The default copies and updates per env step on `scenario` (`PACE`)."""
    return PACE[bool(scenario.budget_binds)]


def resolve_train_config(config, scenario):
    """`config` with its scenario- and algorithm-dependent fields (None: the default) filled in."""
    changes = {key: value for key, value in pace(scenario).items() if getattr(config, key) is None}
    if config.predictor is None:
        changes["predictor"] = predictor_default(config.algo)
    if config.budget_share is None:
        changes["budget_share"] = scenario.budget_binds
    return dataclasses.replace(config, **changes)


def algo_config_for(algo, changes=None, gamma=None):
    """The algorithm's typed config: its defaults, then `changes` (an experiment file's fields),
    then `gamma` (``--gamma``, a grid's ``gammas``) if given."""
    fields = dict(changes or {})
    if gamma is not None:
        fields["gamma"] = gamma
    return algorithm(algo).config(**fields)
