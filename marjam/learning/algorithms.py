"""The algorithms the centralised trainer runs, by the names the command line uses.

=========== ================= ==========================================
name        agent (module)    what
=========== ================= ==========================================
sac-cvae    `SACCVAE` (sac)   the paper's method: SAC whose actor picks CVAE latents
sac         `SAC` (sac)       conventional SAC with its state-value net
ddpg        `DDPG` (ddpg)     deterministic actor, one critic
td3         `TD3` (ddpg)      DDPG + twin critics, target smoothing, delayed actor
ppo         `PPO` (ppo)       on-policy, clipped surrogate, GAE
=========== ================= ==========================================
"""

from dataclasses import dataclass

from ..errors import InvalidConfig
from ..runs.settings import discount_default
from ..validation import legacy_values, parse_config
from .ddpg import DDPG, TD3
from .ppo import PPO
from .sac import SAC, SACCVAE


@dataclass(frozen=True)
class Algorithm:
    name: str
    agent_class: type

    def config(self, source=None, **changes):
        """This algorithm's typed config (its class's `config_class`), with `changes` validated
        (types and bounds, `marjam.validation`); a refusal names `source` and the field."""
        return config_from_dict(self.agent_class.config_class, changes,
                                source or f"algorithm {self.name}")

    def build(self, state_dim, actor_specs, config=None, device="cpu"):
        return self.agent_class(state_dim, actor_specs, config or self.config(), device)


ALGORITHMS = {a.name: a for a in (
    Algorithm("sac-cvae", SACCVAE),
    Algorithm("sac", SAC),
    Algorithm("ddpg", DDPG),
    Algorithm("td3", TD3),
    Algorithm("ppo", PPO),
)}


def algorithm(name):
    if name not in ALGORITHMS:
        raise ValueError(f"algo must be one of {', '.join(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


def algo_config_for(algo, changes=None, gamma=None, scenario=None):
    """The algorithm's typed config as a run resolves it: its defaults, then `changes` (a preset's,
    an experiment file's or a config file's fields), then `gamma` (``--gamma``, a grid's ``gammas``).
    `scenario`, the one it trains on, may move the default discount where neither sets one
    (`marjam.runs.settings.discount_default`); None: the algorithm's own."""
    fields = dict(changes or {})
    if gamma is None and "gamma" not in fields and scenario is not None:
        gamma = discount_default(algo, scenario)
    if gamma is not None:
        fields["gamma"] = gamma
    return algorithm(algo).config(**fields)


def config_from_dict(config_class, data, source="<config>", saved=False):
    """A config dataclass validated from plain data: an experiment file's fields, or its `asdict`
    form (JSON and checkpoints keep tuples as lists).  Unknown fields, wrong types and values
    out of bounds raise `InvalidConfig` naming `source` and the field.  `saved`: `data` is a config
    a run wrote (a checkpoint's, a ``run.json``'s), so a field it lacks, added since, takes the
    value it had then (`marjam.validation.legacy_values`), not today's default."""
    if saved and isinstance(data, dict):
        data = {**legacy_values(config_class), **data}
    return parse_config(config_class, data, source, error=InvalidConfig)


__all__ = ["ALGORITHMS", "Algorithm", "algo_config_for", "algorithm", "config_from_dict"]
