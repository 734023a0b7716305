"""The batched simulator: B independent copies of one scenario, stepped in one call.

Copy ``i`` of a batch seeded ``s`` draws from its own generator,
``numpy.random.default_rng(s + i)`` (a `SeedSequence` of ``s + i``), so it
reproduces a single environment reset with seed ``s + i``, step for step.

Random draws, in order, at the start of every episode of a copy (its
generator carries on across the episodes of that copy):

1. ``3 U + M + 1`` uniforms: each UAV's random start (3 per UAV, Alice
   first), each Eve's random mean heading (`random_walk`), the vessel bank
   index; drawn whether or not the scenario uses them, so that fixing one
   start does not shift the other streams;
2. the episode's standard normals ``[N + 1, 6 M + 3 U]``, slot by slot: per
   slot, Eve motion (speed, heading, altitude per Eve), U2V shadowing (per
   UAV), U2V fading (re, im per UAV), Eve observation noise (x, y, z per Eve);
   slot 0 (the reset) uses only its observation noise;
3. ``(N + 1) M`` uniforms for the Eve detections of slots 0 ... N;
4. with ``vessel.bank_size: 0`` only: the vessel's own trajectory.

The normals and detection uniforms are stored as float32 (half the memory
and cache traffic of a large batch; their precision does not matter to the
model).  Everything random in an episode is thus drawn before its first step, and the
compiled step (`marjam.sim.kernel`) only reads it.  The draws themselves run
compiled and in parallel over copies (`kernel.draw_episodes`: numba runs
NumPy's own algorithms on each copy's generator, so the streams are NumPy's);
drawing inside the step instead measured slower at large batches
(benchmarks/README.md, "Design choices, measured").  The vessel's trajectory comes
from a bank of ``vessel.bank_size`` trajectories pre-integrated from the
scenario file's seed (see `marjam.physics.vessel`), picked per episode.
"""

import copy
import functools
from dataclasses import dataclass

import numba
import numpy as np
from numba import typed

from ..errors import InvalidInput
from ..physics.channels import w_to_dbm
from ..physics.vessel import (
    ROW_ATTITUDE,
    ROW_POSITION,
    ROW_SIZE,
    simulate_vessel,
    vessel_bank,
)
from ..scenario import load_scenario
from ..validation import integer
from . import kernel
from .layout import (
    observation_layout,
    state_layout,
    uav_names,
    vector_sizes,
    world_bounds,
)

# Threads pay off from about this many copies (measured in
# benchmarks/README.md, "Design choices, measured"; numba's parallel build also
# compiles to faster code, its loop arguments being free of aliasing).
PARALLEL_FROM_BATCH = 16


@functools.lru_cache(maxsize=16)
def _shared_vessel_bank(vessel, slots, slot_s, size, seed):
    bank = vessel_bank(vessel, slots, slot_s, size, seed)
    bank.setflags(write=False)
    return bank


@dataclass
class StepResult:
    """What one batched step returns.  The arrays are the simulator's own
    buffers, overwritten by the next call: copy what you keep.

    For a copy whose episode ended (``truncated[i]``) and was reset,
    ``obs_*`` and ``state`` already belong to the new episode and the last
    slot's vectors are in ``final_*``.
    """

    obs_alice: np.ndarray  # [B, D_alice] float32
    obs_bobs: np.ndarray  # [B, J, D_bob] float32
    state: np.ndarray  # [B, D_state] float32
    reward: np.ndarray  # [B]
    truncated: np.ndarray  # [B] bool
    final_obs_alice: np.ndarray
    final_obs_bobs: np.ndarray
    final_state: np.ndarray


# The per-copy arrays (leading axis B) that a checkpoint keeps and a clone copies, each also an
# attribute of the simulator (`sim.uav_pos`, `sim.obs`, ...): the fields of the kernel's named tuples.
_ARRAY_NAMES = kernel.State._fields + kernel.Vectors._fields + kernel.Draws._fields


def _type_key(value):
    """What numba's type of an argument depends on, cheaply: equal keys, equal numba types."""
    if isinstance(value, np.ndarray):
        f = value.flags
        return value.dtype.str, value.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned
    if isinstance(value, tuple):
        return type(value), tuple(_type_key(v) for v in value)
    if isinstance(value, typed.List):
        return type(value), value._numba_type_
    return type(value)


_ENTRY_POINTS = {}


def _compiled(dispatcher, *args):
    """The machine code of the numba `dispatcher` for these arguments' types (compiled, or
    loaded from numba's cache, on first use).  Calling it directly skips numba's type
    dispatch, which for named-tuple arguments costs more than a whole step at B = 1; its
    arguments must then keep these types (the simulator's arrays do; actions and masks are
    made C-contiguous float64 and bool)."""
    key = (dispatcher, tuple(_type_key(a) for a in args))
    if key not in _ENTRY_POINTS:
        _ENTRY_POINTS[key] = dispatcher.compile(tuple(numba.typeof(a) for a in args))
    return _ENTRY_POINTS[key]


class BatchedSimulator:
    """Steps `num_envs` independent episodes of a scenario in one call.

    Parameters
    ----------
    scenario: a `Scenario`, a path to a YAML file or the name of a shipped scenario.
    num_envs: B, the number of copies.
    seed: copy i is seeded ``seed + i``; defaults to the scenario file's seed.
    autoreset: start a new episode in a copy as soon as its episode is truncated.
    parallel: step the copies on numba's threads (the same numbers as serially); None: from
        `PARALLEL_FROM_BATCH` copies on.  A trainer steps serially: its few copies take
        microseconds beside its updates, and the threads, spinning between steps, took a core
        from torch.
    """

    MAX_NUM_ENVS = 1_000_000
    """The most copies one simulator holds: above any evaluation's (`marjam.evaluation.MAX_EPISODES`)
    and trainer's (``--envs``) bound; a count beyond it is refused before anything is allocated."""

    def __init__(self, scenario, num_envs=1, seed=None, autoreset=True, parallel=None):
        self.scenario = load_scenario(scenario)
        s = self.scenario
        self.num_envs = integer(num_envs, "num_envs", minimum=1)
        if self.num_envs > self.MAX_NUM_ENVS:
            raise InvalidInput(f"num_envs must be at most {self.MAX_NUM_ENVS:,}, got {self.num_envs:,}")
        self.autoreset = autoreset
        self._parallel = parallel
        self.agents = uav_names(s)
        self.n_uavs, self.n_eves = len(self.agents), s.n_eves
        self.slots = s.time.slots
        self.observation_layouts = {a: observation_layout(s, a) for a in self.agents}
        self.state_layout = state_layout(s)
        bank_size = s.vessel.bank_size
        self._params = kernel.pack_parameters(s, *world_bounds(s), bank_size)
        if bank_size > 0:
            self._vessel_bank = _shared_vessel_bank(s.vessel, s.time.slots, s.time.slot_s, bank_size, s.seed)
        else:
            self._vessel_bank = np.zeros((self.num_envs, s.time.slots + 1, ROW_SIZE))
        self._d_alice, self._d_bob, d_state = vector_sizes(self.n_uavs, self.n_eves, s.observation.history)
        assert (self._d_alice, d_state) == (len(self.observation_layouts["alice"]), len(self.state_layout))
        self._bind(*kernel.allocate(self.num_envs, self._params))
        self._choose_kernels()
        self.seed(s.seed if seed is None else seed)
        self._needs_reset = True

    def _bind(self, state, vectors, draws, links):
        """Hold the kernels' named tuples, and each saved array as an attribute of its own name."""
        attributes = self.__dict__
        attributes.update(_state=state, _vectors=vectors, _draws=draws, _links=links)
        for arrays in (state, vectors, draws):
            attributes.update(zip(arrays._fields, arrays))

    def __setattr__(self, name, value):
        if name in _ARRAY_NAMES:
            raise AttributeError(f"{name} is an array the kernels hold: write into it ({name}[...] = ...), "
                                 "do not rebind it")
        super().__setattr__(name, value)

    def _choose_kernels(self):
        parallel = self.num_envs >= PARALLEL_FROM_BATCH if self._parallel is None else bool(self._parallel)
        self._step_kernel = kernel.step_batch_parallel if parallel else kernel.step_batch
        self._reset_kernel = kernel.reset_batch_parallel if parallel else kernel.reset_batch
        self._draw_kernel = kernel.draw_episodes_parallel if parallel else kernel.draw_episodes
        self._compiled_kernels = {}

    def _call(self, dispatcher, *args):
        """Run a kernel through its machine code for these argument types (see `_compiled`)."""
        entry = self._compiled_kernels.get(dispatcher)
        if entry is None:
            entry = self._compiled_kernels[dispatcher] = _compiled(dispatcher, *args)
        return entry(*args)

    def _arrays(self):
        """Every saved per-copy array, by name."""
        return {name: self.__dict__[name] for name in _ARRAY_NAMES}

    # Alice's and the jammers' observations are views into one [B, U, D_jammer] array.
    @property
    def obs_alice(self):
        """[B, D_alice] float32: Alice's observation in each copy."""
        return self.obs[:, 0, :self._d_alice]

    @property
    def obs_bobs(self):
        """[B, J, D_jammer] float32: each jammer's observation in each copy."""
        return self.obs[:, 1:, :]

    # --- seeding and resets -------------------------------------------------
    def seed(self, seed):
        """Give copy i a fresh generator seeded ``seed + i``."""
        self.base_seed = integer(seed, "seed", minimum=0)
        self._set_generators([np.random.default_rng(self.base_seed + i) for i in range(self.num_envs)])
        self._needs_reset = True

    def __getstate__(self):  # numba's typed list and machine code do not pickle: they are rebuilt
        state = self.__dict__.copy()
        del state["_generators"], state["_compiled_kernels"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._set_generators(self._rngs)
        self._compiled_kernels = {}

    def state_dict(self):
        """Everything a copy's episode in progress depends on: the state arrays, each copy's
        generator state and (bank size 0) its vessel trajectory.  Plain data and arrays, as a
        checkpoint keeps them; `load_state_dict` continues exactly where this left off."""
        state = {"arrays": {name: array.copy() for name, array in self._arrays().items()},
                 "generators": [rng.bit_generator.state for rng in self._rngs],
                 "needs_reset": self._needs_reset, "base_seed": self.base_seed}
        if self.scenario.vessel.bank_size == 0:
            state["vessel_bank"] = self._vessel_bank.copy()
        return state

    def load_state_dict(self, state):
        """Restore what `state_dict` returned (from a simulator of the same scenario and B)."""
        for name, current in self._arrays().items():
            saved = np.asarray(state["arrays"][name])
            if saved.shape != current.shape:
                raise ValueError(f"simulator state: {name} has shape {saved.shape}, expected {current.shape} "
                                 "(saved from another scenario or number of copies)")
            current[...] = saved
        if len(state["generators"]) != self.num_envs:
            raise ValueError(f"simulator state holds {len(state['generators'])} generators, expected {self.num_envs}")
        generators = []
        for saved in state["generators"]:
            rng = np.random.default_rng()
            rng.bit_generator.state = saved
            generators.append(rng)
        self._set_generators(generators)
        if "vessel_bank" in state:
            self._vessel_bank[...] = np.asarray(state["vessel_bank"])
        self._needs_reset, self.base_seed = bool(state["needs_reset"]), int(state["base_seed"])

    def _set_generators(self, generators):
        self._rngs = generators
        self._generators = typed.List(generators)  # what the compiled draws read

    def reset(self, seed=None):
        """Start a new episode in every copy (reseeding them first when `seed` is given)."""
        if seed is not None:
            self.seed(seed)
        self.reset_envs(np.ones(self.num_envs, dtype=bool))
        self._needs_reset = False
        return self.obs_alice, self.obs_bobs, self.state

    def reset_envs(self, mask):
        """Start a new episode in each copy i with mask[i], from its own generator."""
        mask = np.ascontiguousarray(mask, dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"the mask must have shape ({self.num_envs},), got {mask.shape}")
        self._call(self._draw_kernel, mask, self._generators, self._draws)
        s = self.scenario
        if s.vessel.bank_size == 0:
            for b in np.flatnonzero(mask):
                self._vessel_bank[b] = simulate_vessel(s.vessel, s.time.slots, s.time.slot_s, self._rngs[b])
        self._call(self._reset_kernel, mask, self._params, self._vessel_bank, self._draws, self._state,
                   self._vectors)

    # --- stepping -----------------------------------------------------------
    def step(self, actions):
        """Advance every copy by one slot.

        actions: ``[B, U, 4]`` (UAV order: `agents`), each in [-1, 1] (clipped).
        A NaN or infinite entry raises `ValueError` naming the UAV, and nothing changes.
        """
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        expected = (self.num_envs, self.n_uavs, 4)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected} (copies, UAVs {self.agents}, "
                             f"[dx, dy, dz, p]), got {actions.shape}")
        if not self.autoreset and (self.slot >= self.slots).any():
            raise RuntimeError("an episode has ended: call reset() (or use autoreset=True)")
        bad = self._call(self._step_kernel, actions, self._params, self._vessel_bank, self._draws, self._state,
                         self._vectors, self._links)
        if bad >= 0:
            copy_index, uav = divmod(bad, self.n_uavs)
            raise ValueError(f"action of agent {self.agents[uav]!r} (copy {copy_index}) is not finite: "
                             f"{actions[copy_index, uav].tolist()}; the state is unchanged")
        truncated = self.slot >= self.slots
        if self.autoreset and truncated.any():
            # in place, without the temporaries of boolean indexing (half the time at B = 8192)
            np.copyto(self.final_obs, self.obs, where=truncated[:, None, None])
            np.copyto(self.final_state, self.state, where=truncated[:, None])
            self.reset_envs(truncated)
        return StepResult(self.obs_alice, self.obs_bobs, self.state, self.reward, truncated,
                          self.final_obs[:, 0, :self._d_alice], self.final_obs[:, 1:, :], self.final_state)

    def mu_position(self):
        """[B, 3] the vessel's position at each copy's current slot."""
        return self._vessel_bank[self.vessel_index, self.slot, ROW_POSITION:ROW_POSITION + 3]

    def vessel_row(self):
        """[B, ROW_SIZE] the vessel's full row (`marjam.physics.vessel.VESSEL_COLUMNS`) at each copy's
        current slot."""
        return self._vessel_bank[self.vessel_index, self.slot]

    # --- cloning ------------------------------------------------------------
    def clone(self, index=None, copies=1):
        """A new simulator holding `copies` copies of copy `index` (or of the whole batch).

        A clone carries the episode's pre-drawn randomness, so stepping it with an
        action sees exactly the draws the original's next step will see; the
        original's generators are copied, never advanced.
        """
        other = copy.copy(self)
        idx = np.arange(self.num_envs) if index is None else np.full(int(copies), int(index))
        other.num_envs = len(idx)
        state, vectors, draws = (arrays._make(a[idx].copy() for a in arrays)
                                 for arrays in (self._state, self._vectors, self._draws))
        other._set_generators([copy.deepcopy(self._rngs[i]) for i in idx])
        if self.scenario.vessel.bank_size == 0:
            other._vessel_bank = self._vessel_bank[idx].copy()
            state = state._replace(vessel_index=np.arange(other.num_envs))
        other._bind(state, vectors, draws, kernel.allocate_links(other.num_envs, self._params))
        other._choose_kernels()
        return other

    # --- metrics of the last slot -------------------------------------------
    def info(self, b=0):
        """The metrics of copy b's last slot (docs/MODEL.md, "What every step reports"), as
        JSON-serialisable Python values."""
        agents = self.agents
        eves = [f"eve_{m}" for m in range(self.n_eves)]
        secrecy_eve = self.secrecy_eve[b]
        row = self._vessel_bank[self.vessel_index[b], self.slot[b]]
        estimate = self.eve_estimate[b].tolist()
        valid = self.eve_estimate_valid[b].tolist()
        terms = self.reward_terms[b].tolist()
        interference = float(self.interference_w[b])
        return {
            "slot": int(self.slot[b]),
            "secrecy_rate": float(self.secrecy[b]),
            "secrecy_rate_unclipped": float(self.secrecy_unclipped[b]),
            "secrecy_rate_per_eve": np.maximum(secrecy_eve, 0.0).tolist(),
            "rate_mu": float(self.rate_mu[b]),
            "rate_eve": self.rate_eve[b].tolist(),
            "power_w": dict(zip(agents, self.uav_power[b].tolist())),
            "budget_left_w": dict(zip(agents, self.uav_budget[b].tolist())),
            "energy_j": dict(zip(agents, self.energy_j[b].tolist())),
            "interference_w": interference,
            "interference_dbm": float(w_to_dbm(interference)),
            "violations": {"rate": bool(self.violations[b, 0]), "interference": bool(self.violations[b, 1])},
            "reward": float(self.reward[b]),
            "reward_terms": dict(zip(("secrecy", "energy", "rate_penalty", "interference_penalty"), terms)),
            "eve_estimates": {e: (estimate[m] if valid[m] else None) for m, e in enumerate(eves)},
            "vessel_attitude": row[ROW_ATTITUDE:ROW_ATTITUDE + 3].tolist(),
            "positions": self.positions(b),
        }

    def positions(self, b=0):
        """True positions of every agent, Eve and the MU in copy b, metres."""
        out = dict(zip(self.agents, self.uav_pos[b].tolist()))
        out.update((f"eve_{m}", p) for m, p in enumerate(self.eve_pos[b].tolist()))
        out["mu"] = self._vessel_bank[self.vessel_index[b], self.slot[b], ROW_POSITION:ROW_POSITION + 3].tolist()
        return out
