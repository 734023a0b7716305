"""Episodes as arrays: what an evaluation produced, slot by slot, kept to be logged or replayed.

An `EpisodeRecorder` handed to `marjam.evaluation.evaluate` copies, after the
reset and after every slot, what each of the batch's episodes shows: true
positions, the vessel's pose, each Eve's estimate, the UAVs' powers and
budgets, and the slot's metrics.  `marjam.rerun_log` logs an `Episode` live
(slot by slot, as it is recorded) or afterwards (a replay), from the same
arrays.

**File format** (`save_episode` / `load_episode`): one NumPy ``.npz`` archive per
episode, ``episode_<seed>.npz``, holding the arrays below plus ``meta``, a JSON
string with ``format`` (1), ``scenario`` (the scenario as a dict, as
`marjam.scenario.scenario_from_dict` reads it), ``policy``, ``seed``,
``agents`` (UAV names in order) and ``eves``.  N is the number of slots, U of
UAVs, M of Eves; rows ``0 .. N`` of the ``[N + 1, ...]`` arrays are the state
after the reset and after each slot, rows ``0 .. N - 1`` of the ``[N, ...]``
arrays the metrics of slots 1 .. N.  Units: metres, radians, watts, joules,
bit/s/Hz.

======================= ============ =======================================================
array                   shape        what
======================= ============ =======================================================
``uav_pos``             [N+1, U, 3]  UAV positions, m
``eve_pos``             [N+1, M, 3]  true Eve positions, m
``mu_pos``              [N+1, 3]     the vessel (MU) position, m
``vessel_attitude``     [N+1, 3]     roll, pitch, yaw, rad
``eve_estimate``        [N+1, M, 3]  each Eve's estimate, m (NaN where there is none)
``eve_estimate_kind``   [N+1, M]     0 none, 1 observed this slot, 2 predicted (LSTM),
                                     3 last observation held (no predictor)
``uav_budget_w``        [N+1, U]     remaining power budget, W
``uav_power_w``         [N, U]       transmit power, W
``energy_j``            [N, U]       propulsion energy of the slot, J
``secrecy``             [N]          C_s = min_m [R_M - R_Em]^+, bit/s/Hz
``secrecy_unclipped``   [N]          min_m (R_M - R_Em), bit/s/Hz
``secrecy_per_eve``     [N, M]       [R_M - R_Em]^+, bit/s/Hz
``rate_mu``             [N]          R_M, bit/s/Hz
``rate_eve``            [N, M]       R_Em, bit/s/Hz
``interference_w``      [N]          jammer power received at the MU, W
``reward``              [N]          the team reward
======================= ============ =======================================================
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .layout import eve_names

FORMAT = 1
NO_ESTIMATE, OBSERVED, PREDICTED, HELD = 0, 1, 2, 3
ESTIMATE_KINDS = {NO_ESTIMATE: "none", OBSERVED: "observed", PREDICTED: "predicted", HELD: "last seen"}

_STATE_ARRAYS = ("uav_pos", "eve_pos", "mu_pos", "vessel_attitude", "eve_estimate", "eve_estimate_kind",
                 "uav_budget_w")
_SLOT_ARRAYS = ("uav_power_w", "energy_j", "secrecy", "secrecy_unclipped", "secrecy_per_eve", "rate_mu",
                "rate_eve", "interference_w", "reward")


@dataclass
class Episode:
    """One episode's arrays (see the module docstring) and what it was."""

    scenario: dict
    policy: str
    seed: int
    agents: list
    eves: list
    arrays: dict = field(default_factory=dict)

    @property
    def slots(self):
        """Slots simulated so far (N once the episode is over)."""
        return len(self.arrays["reward"])

    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r}")


class EpisodeRecorder:
    """Records every episode of an evaluation; `listeners` are called with (episode, index, row)
    after each new row (row 0: the reset), e.g. a live rerun logger."""

    def __init__(self, listeners=()):
        self.listeners = list(listeners)
        self.episodes = []

    def begin(self, simulator, seed, policy="policy", estimate=None):
        """Called after the reset of the simulator's B copies (episode b seeded seed + b), by
        `marjam.evaluation.evaluate` or the environment.  `estimate(eve_hist [B, M, Z, 4])` gives
        [B, M, 3] predicted Eve positions (a learned policy's `eve_estimate`), or None."""
        self._sim, self._estimate = simulator, estimate
        s = simulator.scenario
        self._first = len(self.episodes)
        n, B = simulator.slots, simulator.num_envs
        U, M = len(simulator.agents), simulator.n_eves
        shapes = {"uav_pos": (n + 1, U, 3), "eve_pos": (n + 1, M, 3), "mu_pos": (n + 1, 3),
                  "vessel_attitude": (n + 1, 3), "eve_estimate": (n + 1, M, 3), "eve_estimate_kind": (n + 1, M),
                  "uav_budget_w": (n + 1, U), "uav_power_w": (n, U), "energy_j": (n, U), "secrecy": (n,),
                  "secrecy_unclipped": (n,), "secrecy_per_eve": (n, M), "rate_mu": (n,), "rate_eve": (n, M),
                  "interference_w": (n,), "reward": (n,)}
        self._buffers = {k: np.full((B, *shape), np.nan) for k, shape in shapes.items()}
        self._buffers["eve_estimate_kind"] = np.zeros((B, n + 1, M), dtype=np.int8)
        for b in range(B):
            self.episodes.append(Episode(s.to_dict(), policy, seed + b, list(simulator.agents), eve_names(s)))
        self._row = 0
        self._copy_state()
        self._publish()

    def record(self, simulator):
        """Called by `evaluate` after every step."""
        sim, t, buf = self._sim, self._row, self._buffers
        buf["uav_power_w"][:, t] = sim.uav_power
        buf["energy_j"][:, t] = sim.energy_j
        buf["secrecy"][:, t] = sim.secrecy
        buf["secrecy_unclipped"][:, t] = sim.secrecy_unclipped
        buf["secrecy_per_eve"][:, t] = np.maximum(sim.secrecy_eve, 0.0)
        buf["rate_mu"][:, t] = sim.rate_mu
        buf["rate_eve"][:, t] = sim.rate_eve
        buf["interference_w"][:, t] = sim.interference_w
        buf["reward"][:, t] = sim.reward
        self._row += 1
        self._copy_state()
        self._publish()

    def _copy_state(self):
        sim, t, buf = self._sim, self._row, self._buffers
        buf["uav_pos"][:, t] = sim.uav_pos
        buf["eve_pos"][:, t] = sim.eve_pos
        row = sim.vessel_row()
        buf["mu_pos"][:, t] = row[:, 0:3]
        buf["vessel_attitude"][:, t] = row[:, 3:6]
        buf["uav_budget_w"][:, t] = sim.uav_budget
        observed = sim.eve_hist[:, :, -1, 3] > 0.5  # the newest history entry's mask bit
        predicted = None if self._estimate is None else self._estimate(sim.eve_hist)
        if predicted is None:  # no predictor: the last observation, held
            estimate = np.where(sim.eve_estimate_valid[..., None], sim.eve_estimate, np.nan)
            kind = np.where(sim.eve_estimate_valid, HELD, NO_ESTIMATE)
        else:
            estimate, kind = predicted, np.full(observed.shape, PREDICTED)
        buf["eve_estimate"][:, t] = estimate
        buf["eve_estimate_kind"][:, t] = np.where(observed, OBSERVED, kind)

    def _publish(self):
        t = self._row
        for b in range(self._sim.num_envs):
            episode = self.episodes[self._first + b]
            episode.arrays = {k: (v[b, :t + 1] if k in _STATE_ARRAYS else v[b, :t]) for k, v in self._buffers.items()}
            for listener in self.listeners:
                listener(episode, self._first + b, t)


def episode_path(directory, episode):
    return Path(directory) / f"episode_{episode.seed}.npz"


def save_episode(episode, directory):
    """Write `episode` as ``DIR/episode_<seed>.npz``; returns the path."""
    path = episode_path(directory, episode)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"format": FORMAT, "scenario": episode.scenario, "policy": episode.policy, "seed": episode.seed,
            "agents": episode.agents, "eves": episode.eves}
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **episode.arrays)
    return path


def load_episode(path):
    """An `Episode` read back from a file `save_episode` wrote."""
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError):  # numpy's own words ("pickled (object) data") do not say what is wrong
        raise ValueError(f"{path}: not a NumPy .npz archive, as `save_episode` writes") from None
    if not hasattr(data, "files"):  # a single .npy array, not an archive
        raise ValueError(f"{path}: a single NumPy array, not an episode's .npz archive")
    with data:
        if "meta" not in data:
            raise ValueError(f"{path}: not a marjam episode file (no 'meta' entry)")
        meta = json.loads(str(data["meta"]))
        if meta.get("format") != FORMAT:
            raise ValueError(f"{path}: episode format {meta.get('format')}, this marjam reads {FORMAT}")
        missing = set(_STATE_ARRAYS + _SLOT_ARRAYS) - set(data.files)
        if missing:
            raise ValueError(f"{path}: missing arrays {', '.join(sorted(missing))}")
        arrays = {k: data[k] for k in _STATE_ARRAYS + _SLOT_ARRAYS}
    return Episode(meta["scenario"], meta["policy"], meta["seed"], meta["agents"], meta["eves"], arrays)


def load_episodes(path):
    """Every episode of a file or a folder of ``episode_*.npz`` (by seed)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("episode_*.npz"), key=lambda p: int(p.stem.split("_")[1]))
        if not files:
            raise FileNotFoundError(f"{path}: no episode_*.npz files there")
        return [load_episode(f) for f in files]
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such episode file or folder")
    return [load_episode(path)]
