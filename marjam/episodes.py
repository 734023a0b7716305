"""Episodes as arrays: what an evaluation produced, slot by slot, kept to be logged or replayed.

An `EpisodeRecorder` handed to `marjam.evaluation.evaluate` copies, after the
reset and after every slot, what each of the batch's episodes shows: true
positions, the vessel's pose, each Eve's estimate, the UAVs' powers and
budgets, and the slot's metrics.  `marjam.viz.rerun` logs an `Episode` live
(slot by slot, as it is recorded) or afterwards (a replay), from the same
arrays.

**File format** (`save_episode` / `load_episode`): one NumPy ``.npz`` archive per
episode, ``episode_<seed>.npz``, holding the arrays below plus ``meta``, a JSON
string with ``format`` (1), ``scenario`` (the scenario as a dict, as
`marjam.scenario.scenario_from_dict` reads it), ``policy``, ``seed``,
``agents`` (UAV names in order) and ``eves``, and ``sha256``, the checksum
(`marjam.files.array_digest`) of the meta string and the arrays.  N is the
number of slots (the scenario's ``time.slots``), U of UAVs (``agents``), M of
Eves (``eves``); rows ``0 .. N`` of the ``[N + 1, ...]`` arrays are the state
after the reset and after each slot, rows ``0 .. N - 1`` of the ``[N, ...]``
arrays the metrics of slots 1 .. N.  Units: metres, radians, watts, joules,
bit/s/Hz.

A file is written atomically (`marjam.files.atomic_write`) and read without
unpickling anything: `load_episode` checks each entry's header (a numeric
dtype, the shape below for the meta's N, U and M) before it reads the entry's
data, then the checksum; a file written before checksums is read with an
`marjam.files.UncheckedFile` warning.  Whatever is wrong (missing, empty,
truncated, corrupt, another kind of file, arrays that disagree with the meta)
raises `marjam.errors.BadFile` naming the file and the entry or key.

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

import io
import json
import math
import struct
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.lib import format as npy_format

from .errors import BadFile
from .files import (
    CHECKSUM_KEY,
    array_digest,
    atomic_write,
    checksum_mismatch,
    read_bytes,
    warn_unchecked,
)
from .physics.vessel import ROW_ATTITUDE, ROW_POSITION
from .sim.layout import eve_names

FORMAT = 1
NO_ESTIMATE, OBSERVED, PREDICTED, HELD = 0, 1, 2, 3
ESTIMATE_KINDS = {NO_ESTIMATE: "none", OBSERVED: "observed", PREDICTED: "predicted", HELD: "last seen"}

_STATE_ARRAYS = ("uav_pos", "eve_pos", "mu_pos", "vessel_attitude", "eve_estimate", "eve_estimate_kind",
                 "uav_budget_w")
_SLOT_ARRAYS = ("uav_power_w", "energy_j", "secrecy", "secrecy_unclipped", "secrecy_per_eve", "rate_mu",
                "rate_eve", "interference_w", "reward")
_ARRAYS = _STATE_ARRAYS + _SLOT_ARRAYS
# Each array's shape in (rows, then per-row axes): "N1" is N + 1, "N" is N, "U" and "M" the counts.
_SHAPES = {"uav_pos": ("N1", "U", 3), "eve_pos": ("N1", "M", 3), "mu_pos": ("N1", 3),
           "vessel_attitude": ("N1", 3), "eve_estimate": ("N1", "M", 3), "eve_estimate_kind": ("N1", "M"),
           "uav_budget_w": ("N1", "U"), "uav_power_w": ("N", "U"), "energy_j": ("N", "U"), "secrecy": ("N",),
           "secrecy_unclipped": ("N",), "secrecy_per_eve": ("N", "M"), "rate_mu": ("N",), "rate_eve": ("N", "M"),
           "interference_w": ("N",), "reward": ("N",)}
_META_KEYS = {"format": int, "seed": int, "agents": list, "eves": list, "scenario": dict, "policy": str}
DEFAULT_SLOTS = 100  # a meta scenario without time.slots has the scenario default
_MAX_SLOTS, _MAX_NAMES = 10_000, 65  # the scenario bounds: N, and U (64 jammers + alice), M (64 Eves)
_MAX_META_CHARS = 1 << 24
_MAX_LABEL = 200  # characters of the policy's and the scenario's names, which figures show
# What reading a damaged archive or entry raises, from zipfile, zlib, numpy's header parser or a short read.
_UNREADABLE = (ValueError, OSError, EOFError, KeyError, TypeError, SyntaxError, zipfile.BadZipFile, zlib.error,
               struct.error, UnicodeDecodeError, NotImplementedError)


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


def estimates_and_kinds(block, observed):
    """An estimator's block [B, M * 4] (each Eve's x, y, z, seen, as
    `marjam.learning.predictor.EveEstimateTransform.estimates` gives it) and where each Eve is
    seen this slot, observed [B, M] -> (estimate [B, M, 3] float64, kind [B, M]: `OBSERVED` where
    seen, `PREDICTED` elsewhere).  The recorder's and `marjam.learning.predictor.EveEstimateWrapper`'s."""
    observed = np.asarray(observed, dtype=bool)
    estimate = np.asarray(block).reshape(*observed.shape, 4)[..., :3].astype(np.float64)
    return estimate, np.where(observed, OBSERVED, PREDICTED)


class EpisodeRecorder:
    """Records every episode of an evaluation; `listeners` are called with (episode, index, row)
    after each new row (row 0: the reset), e.g. a live rerun logger."""

    def __init__(self, listeners=()):
        self.listeners = list(listeners)
        self.episodes = []

    def begin(self, simulator, seed, policy="policy", estimator=None):
        """Called after the reset of the simulator's B copies (episode b seeded seed + b), by
        `marjam.evaluation.evaluate` or the environment.  `estimator`: where each Eve's estimate
        comes from, an object whose ``estimates(eve_hist [B, M, Z, 4])`` gives the block
        [B, M * 4] of each Eve's (x, y, z, seen), as the LSTM's
        `marjam.learning.predictor.EveEstimateTransform` does (see `estimates_and_kinds`); None:
        the last observation, held."""
        self._sim, self._estimator = simulator, estimator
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
        buf["mu_pos"][:, t] = row[:, ROW_POSITION:ROW_POSITION + 3]
        buf["vessel_attitude"][:, t] = row[:, ROW_ATTITUDE:ROW_ATTITUDE + 3]
        buf["uav_budget_w"][:, t] = sim.uav_budget
        observed = sim.eve_hist[:, :, -1, 3] > 0.5  # the newest history entry's mask bit
        if self._estimator is None:  # no predictor: the last observation, held
            estimate = np.where(sim.eve_estimate_valid[..., None], sim.eve_estimate, np.nan)
            kind = np.where(observed, OBSERVED, np.where(sim.eve_estimate_valid, HELD, NO_ESTIMATE))
        else:
            estimate, kind = estimates_and_kinds(self._estimator.estimates(sim.eve_hist), observed)
        buf["eve_estimate"][:, t] = estimate
        buf["eve_estimate_kind"][:, t] = kind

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
    """Write `episode` as ``DIR/episode_<seed>.npz``, with its checksum, atomically; returns the path."""
    path = episode_path(directory, episode)
    meta = json.dumps({"format": FORMAT, "scenario": episode.scenario, "policy": episode.policy,
                       "seed": episode.seed, "agents": episode.agents, "eves": episode.eves})
    arrays = {k: np.asarray(episode.arrays[k]) for k in _ARRAYS}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, meta=np.array(meta), **{CHECKSUM_KEY: np.array(array_digest(meta, arrays))},
                        **arrays)
    atomic_write(path, buffer.getvalue())
    return path


def _entry(archive, name, path, expect, why):
    """Entry `name` of the open .npz `archive`, refused (`BadFile`) unless its header says a numeric
    array of shape `expect` (a tuple, or a predicate on the dtype and shape for the strings); the
    header is read and checked before any data, so nothing is unpickled or allocated on its word."""
    try:
        with archive.open(f"{name}.npy") as fp:
            version = npy_format.read_magic(fp)
            if version not in ((1, 0), (2, 0)):
                raise BadFile(f"{path}: {name}: .npy format version {version}, not one `save_episode` writes")
            read_header = npy_format.read_array_header_1_0 if version == (1, 0) else npy_format.read_array_header_2_0
            shape, fortran, dtype = read_header(fp)
            if callable(expect):
                problem = expect(dtype, shape)
                if problem:
                    raise BadFile(f"{path}: {name}: {problem}")
            elif dtype.kind not in "biuf":
                kind = "object (pickled)" if dtype.hasobject else str(dtype)
                raise BadFile(f"{path}: {name}: has dtype {kind}, expected a numeric array")
            elif tuple(shape) != expect:
                raise BadFile(f"{path}: {name} has shape {tuple(shape)}, expected {expect} {why}")
            count = math.prod(shape)
            size = count * dtype.itemsize
            data = fp.read(size + 1)  # to its end: zipfile then checks the entry's CRC
    except BadFile:
        raise
    except _UNREADABLE as exc:
        raise BadFile(f"{path}: {name}: corrupt, cannot be read ({_words(exc)}; truncated or damaged)") from None
    if len(data) != size:
        raise BadFile(f"{path}: {name}: holds {len(data)}{'+' if len(data) > size else ''} bytes of data, "
                      f"its header says {size} (truncated or corrupt)")
    return np.frombuffer(bytearray(data), dtype=dtype, count=count).reshape(shape, order="F" if fortran else "C")


def _words(exc):
    return " ".join(str(exc).split())[:120] or type(exc).__name__


def _text(dtype, shape):
    """The problem with a string entry's header, or None: a 0-d unicode string of bounded length."""
    if dtype.kind != "U" or tuple(shape) != () or dtype.itemsize == 0:
        return f"expected a string (a 0-d unicode array), got dtype {dtype} and shape {tuple(shape)}"
    if dtype.itemsize > 4 * _MAX_META_CHARS:
        return f"a string of {dtype.itemsize // 4} characters, longer than any episode's"
    return None


def _meta(text, path):
    """The meta mapping of an episode file, its keys and types checked; (meta, N, U, M)."""
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadFile(f"{path}: meta: not valid JSON at line {exc.lineno}, column {exc.colno} "
                      "(not an episode `save_episode` wrote, or damaged)") from None
    except RecursionError:  # nested deeper than Python's stack: no scenario is
        raise BadFile(f"{path}: meta: JSON nested too deeply to read (not an episode `save_episode` wrote)") from None
    if not isinstance(meta, dict):
        raise BadFile(f"{path}: meta: expected a JSON mapping, got {type(meta).__name__}")
    version = meta.get("format")
    if isinstance(version, int) and not isinstance(version, bool) and version != FORMAT:
        raise BadFile(f"{path}: episode format {version}, this marjam reads {FORMAT}")
    for key, kind in _META_KEYS.items():
        if key not in meta:
            raise BadFile(f"{path}: meta: no {key!r} key (not a complete episode file)")
        value = meta[key]
        if not isinstance(value, kind) or isinstance(value, bool):
            raise BadFile(f"{path}: meta: {key!r} is {type(value).__name__}, expected {kind.__name__}")
    for key in ("agents", "eves"):
        names = meta[key]
        if not 1 <= len(names) <= _MAX_NAMES or not all(isinstance(n, str) for n in names):
            raise BadFile(f"{path}: meta: {key!r} must be a list of 1 to {_MAX_NAMES} names (strings)")
    time = meta["scenario"].get("time", {})
    slots = time.get("slots", DEFAULT_SLOTS) if isinstance(time, dict) else None
    if not isinstance(slots, int) or isinstance(slots, bool) or not 1 <= slots <= _MAX_SLOTS:
        raise BadFile(f"{path}: meta: scenario time.slots is {repr(slots)[:20]}, expected an integer "
                      f"from 1 to {_MAX_SLOTS}")
    u, m = len(meta["agents"]), len(meta["eves"])
    if meta["agents"] != ["alice"] + [f"bob_{j}" for j in range(u - 1)]:
        raise BadFile(f"{path}: meta: 'agents' is {_shown(meta['agents'])}, expected alice, bob_0, ... "
                      "(the simulator's UAV names, in order)")
    if meta["eves"] != [f"eve_{k}" for k in range(m)]:
        raise BadFile(f"{path}: meta: 'eves' is {_shown(meta['eves'])}, expected eve_0, eve_1, ... "
                      "(the simulator's Eve names, in order)")
    for key, value in (("policy", meta["policy"]), ("scenario.name", meta["scenario"].get("name", "scenario"))):
        if not isinstance(value, str) or not _label_ok(value):
            raise BadFile(f"{path}: meta: {key!r} is {_shown(value)}, expected a name of 1 to {_MAX_LABEL} "
                          "printable characters without '$' (figures and videos show it as a label)")
    slot_s = time.get("slot_s", 1.0)
    if isinstance(slot_s, bool) or not isinstance(slot_s, (int, float)) or not 0 < slot_s < math.inf:
        raise BadFile(f"{path}: meta: scenario time.slot_s is {_shown(slot_s)}, expected a finite number > 0")
    return meta, slots, len(meta["agents"]), len(meta["eves"])


def _shown(value):
    return repr(value)[:60]


def _label_ok(text):
    """Whether `text` can be a figure's label as it is: bounded, printable, and free of '$', which
    matplotlib reads as the start of mathematical text (an unbalanced one fails to draw)."""
    return 1 <= len(text) <= _MAX_LABEL and text.isprintable() and "$" not in text


def _check_values(arrays, path):
    """Refuse (`BadFile`) arrays no simulation writes: a NaN or infinite entry anywhere (an Eve's
    estimate is NaN where there is none, `NO_ESTIMATE`, and finite elsewhere), an estimate kind
    that is not one of `ESTIMATE_KINDS`."""
    kinds = arrays["eve_estimate_kind"]
    if kinds.dtype.kind not in "biu" or not np.isin(kinds, list(ESTIMATE_KINDS)).all():
        bad = kinds[~np.isin(kinds, list(ESTIMATE_KINDS))]
        raise BadFile(f"{path}: eve_estimate_kind: holds {bad.flat[0] if bad.size else kinds.dtype!r}, expected "
                      f"the codes {', '.join(f'{k} ({v})' for k, v in ESTIMATE_KINDS.items())}")
    for name in _ARRAYS:
        values = arrays[name]
        if values.dtype.kind != "f":
            continue
        finite = np.isfinite(values)
        if name == "eve_estimate":  # NaN where there is no estimate, and only there
            finite |= np.isnan(values) & (kinds == NO_ESTIMATE)[..., None]
        if not finite.all():
            where = tuple(int(i) for i in np.argwhere(~finite)[0])
            raise BadFile(f"{path}: {name}: holds {values[where]} at {where} (expected finite values: "
                          "not an episode a simulation wrote)")


def load_episode(path):
    """An `Episode` read back from a file `save_episode` wrote: its structure, meta, every array's
    dtype and shape, then its checksum verified (module docstring).  Refuses any problem with a
    `BadFile` naming the file and the entry or key."""
    path = Path(path)
    data = read_bytes(path, "episode file")
    if data.startswith(b"\x93NUMPY"):
        raise BadFile(f"{path}: a single NumPy array (.npy), not an episode's .npz archive")
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        names = archive.namelist()
    except _UNREADABLE as exc:
        raise BadFile(f"{path}: not a NumPy .npz archive, as `save_episode` writes ({_words(exc)}; "
                      "truncated, corrupt, or another kind of file)") from None
    with archive:
        others = [n for n in names if not n.endswith(".npy")]
        if others:
            raise BadFile(f"{path}: a zip archive but not an episode's .npz: entry {others[0][:60]!r} is not "
                          "a NumPy array")
        entries = [n[:-len(".npy")] for n in names]
        if len(set(entries)) != len(entries):
            twice = next(n for n in entries if entries.count(n) > 1)
            raise BadFile(f"{path}: entry {twice[:60]!r} is there twice (not an archive `save_episode` wrote)")
        if "meta" not in entries:
            raise BadFile(f"{path}: not a marjam episode file (no 'meta' entry)")
        unknown = sorted(set(entries) - set(_ARRAYS) - {"meta", CHECKSUM_KEY})
        if unknown:
            raise BadFile(f"{path}: entry {unknown[0][:60]!r} is not one of an episode's arrays")
        missing = [k for k in _ARRAYS if k not in entries]
        if missing:
            raise BadFile(f"{path}: missing arrays {', '.join(missing)}")
        text = str(_entry(archive, "meta", path, _text, "")[()])
        meta, n, u, m = _meta(text, path)
        dims = {"N1": n + 1, "N": n, "U": u, "M": m}
        why = f"for {n} slots, {u} UAV{'s' * (u != 1)} and {m} Eve{'s' * (m != 1)}"
        arrays = {k: _entry(archive, k, path, tuple(dims.get(d, d) for d in _SHAPES[k]), why) for k in _ARRAYS}
        stored = str(_entry(archive, CHECKSUM_KEY, path, _text, "")[()]) if CHECKSUM_KEY in entries else None
    if stored is None:
        warn_unchecked(path)
    elif stored != array_digest(text, arrays):
        raise checksum_mismatch(path)
    _check_values(arrays, path)
    return Episode(meta["scenario"], meta["policy"], meta["seed"], meta["agents"], meta["eves"], arrays)


def _seed_of(file):
    """The seed in an ``episode_<seed>.npz`` name, refusing any other name."""
    seed = file.stem.split("_", 1)[1]
    if not seed.isdigit():
        raise BadFile(f"{file}: not an episode file name (episode_<seed>.npz, as `save_episode` writes)")
    return int(seed)


def load_episodes(path):
    """Every episode of a file or a folder of ``episode_*.npz`` (by seed); a bad file is refused
    (`BadFile`) by name."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("episode_*.npz"), key=_seed_of)
        if not files:
            raise BadFile(f"{path}: no episode_*.npz files there")
        return [load_episode(f) for f in files]
    if not path.is_file():
        raise BadFile(f"{path}: no such episode file or folder")
    return [load_episode(path)]
