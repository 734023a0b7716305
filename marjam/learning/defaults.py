"""The training defaults that follow from the algorithm and the scenario, resolved in one place.

- **The LSTM predictor** is part of SAC-CVAE's contribution (paper V-C): it is on for
  ``sac-cvae`` and off for the baselines, which the paper compares as they are; a baseline with
  it is an ablation (labelled "SAC + LSTM" in reports).
- **Pacing a budget that binds.**  At the paper's power configuration N P_max = P_total, the
  budget cannot bind, and the paper's gamma = 0.9 is kept.  Where N P_max > P_total (the shipped
  `budget` scenario), a controller must spread its power over the episode; the levers below
  inform the learner, none caps the per-slot power or rewrites the power mapping:
  `PACED_GAMMA`, a discount that sees far enough ahead for a spend now to be weighed against
  a rate penalty many slots later, and `PACED_BUDGET_SHARE`, each UAV's fair share of its budget
  as an input (`marjam.learning.inputs`).  The values were chosen by the screen recorded in
  the README ("Pacing a budget that binds").
"""

import dataclasses

PAPER_GAMMA = 0.9
"""The paper's discount (Section VI), kept wherever the budget cannot bind."""
PACED_GAMMA = 0.99
"""Discount of every algorithm on scenarios whose budget binds, unless set."""
PACED_BUDGET_SHARE = True
"""The fair-share input on scenarios whose budget binds, unless set."""


def predictor_default(algo):
    """The LSTM predictor's default for `algo`: on for SAC-CVAE only."""
    return algo == "sac-cvae"


def algo_config_defaults(scenario):
    """Algorithm-config fields that `scenario` changes from the algorithm's own defaults."""
    return {"gamma": PACED_GAMMA} if scenario.budget_binds else {}


def resolve_train_config(config, scenario):
    """`config` with its scenario- and algorithm-dependent fields (None: the default) filled in."""
    changes = {}
    if config.predictor is None:
        changes["predictor"] = predictor_default(config.algo)
    if config.budget_share is None:
        changes["budget_share"] = PACED_BUDGET_SHARE and scenario.budget_binds
    return dataclasses.replace(config, **changes)


def algo_config_for(algo, scenario, changes=None, gamma=None):
    """The algorithm's typed config: its defaults, then `scenario`'s (`algo_config_defaults`),
    then `changes` (an experiment file's or a config file's fields), then `gamma` if given."""
    from .algorithms import algorithm

    fields = {**algo_config_defaults(scenario), **(changes or {})}
    if gamma is not None:
        fields["gamma"] = gamma
    return algorithm(algo).config(**fields)
