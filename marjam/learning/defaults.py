"""An algorithm's typed config as a run resolves it; the training settings' own defaults are
`marjam.runs.settings` (`resolve_train_config`, `pace`, `predictor_default`)."""

from ..runs.settings import pace, predictor_default, resolve_train_config
from .algorithms import algorithm

__all__ = ["algo_config_for", "pace", "predictor_default", "resolve_train_config"]


def algo_config_for(algo, changes=None, gamma=None):
    """The algorithm's typed config: its defaults, then `changes` (an experiment file's fields),
    then `gamma` (``--gamma``, a grid's ``gammas``) if given."""
    fields = dict(changes or {})
    if gamma is not None:
        fields["gamma"] = gamma
    return algorithm(algo).config(**fields)
