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
drawing inside the step instead measured about 20% slower at B = 8192.  The vessel's trajectory comes
from a bank of ``vessel.bank_size`` trajectories pre-integrated from the
scenario file's seed (see `marjam.physics.vessel`), picked per episode.
"""

import copy
import functools
from dataclasses import dataclass

import numpy as np
from numba import typed

from ..physics.channels import w_to_dbm
from ..physics.vessel import simulate_vessel, vessel_bank
from ..scenario import load_scenario
from ..validation import integer
from . import kernel
from .layout import observation_layout, state_layout, uav_names, world_bounds

# Threads pay off from about this many copies (measured: at B = 64 the threaded
# kernel is 2.7x the serial one on 2 cores; numba's parallel build also compiles
# to faster code, its loop arguments being free of aliasing).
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


# Per-copy arrays (leading axis B), in the order the kernels take them.
_PHYSICS_STATE = ("slot", "vessel_index", "uav_pos", "uav_flight_speed", "uav_budget", "uav_power", "eve_pos",
                  "eve_speed", "eve_heading", "eve_fixed_heading", "eve_waypoint", "eve_hist", "eve_estimate",
                  "eve_estimate_valid", "last_rate_mu", "last_interference_w")
_METRICS = ("rate_mu", "rate_eve", "secrecy_eve", "secrecy", "secrecy_unclipped", "energy_j", "interference_w",
            "violations", "reward_terms", "reward")
_VECTORS = ("obs", "state")
_DRAWS = ("start_uniforms", "uniforms", "normals")
_PER_COPY = _PHYSICS_STATE + _METRICS + _VECTORS + _DRAWS + ("final_obs", "final_state")


class BatchedSimulator:
    """Steps `num_envs` independent episodes of a scenario in one call.

    Parameters
    ----------
    scenario: a `Scenario`, a path to a YAML file or the name of a shipped scenario.
    num_envs: B, the number of copies.
    seed: copy i is seeded ``seed + i``; defaults to the scenario file's seed.
    autoreset: start a new episode in a copy as soon as its episode is truncated.
    """

    def __init__(self, scenario, num_envs=1, seed=None, autoreset=True):
        self.scenario = load_scenario(scenario)
        s = self.scenario
        self.num_envs = integer(num_envs, "num_envs", minimum=1)
        self.autoreset = autoreset
        self.agents = uav_names(s)
        self.n_uavs, self.n_eves = len(self.agents), s.n_eves
        self.slots = s.time.slots
        self.observation_layouts = {a: observation_layout(s, a) for a in self.agents}
        self.state_layout = state_layout(s)
        bank_size = s.vessel.bank_size
        (self._fp, self._ip, self._uav_box, self._uav_start, self._uav_start_random, self._eve_params,
         self._eve_waypoints) = kernel.pack_parameters(s, *world_bounds(s), bank_size)
        if bank_size > 0:
            self._vessel_bank = _shared_vessel_bank(s.vessel, s.time.slots, s.time.slot_s, bank_size, s.seed)
        else:
            self._vessel_bank = np.zeros((self.num_envs, s.time.slots + 1, 15))
        self._allocate()
        self._choose_kernels()
        self.seed(s.seed if seed is None else seed)
        self._needs_reset = True

    def _choose_kernels(self):
        parallel = self.num_envs >= PARALLEL_FROM_BATCH
        self._step_kernel = kernel.step_batch_parallel if parallel else kernel.step_batch
        self._reset_kernel = kernel.reset_batch_parallel if parallel else kernel.reset_batch
        self._draw_kernel = kernel.draw_episodes_parallel if parallel else kernel.draw_episodes

    def _allocate(self):
        B, U, M, N = self.num_envs, self.n_uavs, self.n_eves, self.slots
        Z = self.scenario.observation.history
        d_alice, d_bob, d_state = kernel.observation_sizes(U, M, Z)
        assert (d_alice, d_state) == (len(self.observation_layouts["alice"]), len(self.state_layout))
        f64, f32 = np.float64, np.float32
        shapes = {
            "slot": ((B,), np.int64), "vessel_index": ((B,), np.int64), "uav_pos": ((B, U, 3), f64),
            "uav_flight_speed": ((B, U), f64), "uav_budget": ((B, U), f64), "uav_power": ((B, U), f64),
            "eve_pos": ((B, M, 3), f64), "eve_speed": ((B, M), f64), "eve_heading": ((B, M), f64),
            "eve_fixed_heading": ((B, M), f64), "eve_waypoint": ((B, M), np.int64),
            "eve_hist": ((B, M, Z, 4), f64), "eve_estimate": ((B, M, 3), f64),
            "eve_estimate_valid": ((B, M), np.bool_), "last_rate_mu": ((B,), f64),
            "last_interference_w": ((B,), f64),
            "rate_mu": ((B,), f64), "rate_eve": ((B, M), f64), "secrecy_eve": ((B, M), f64),
            "secrecy": ((B,), f64), "secrecy_unclipped": ((B,), f64), "energy_j": ((B, U), f64),
            "interference_w": ((B,), f64), "violations": ((B, 2), np.bool_), "reward_terms": ((B, 4), f64),
            "reward": ((B,), f64),
            "obs": ((B, U, d_bob), f32), "state": ((B, d_state), f32),
            "final_obs": ((B, U, d_bob), f32), "final_state": ((B, d_state), f32),
            "start_uniforms": ((B, 3 * U + M + 1), f64), "uniforms": ((B, (N + 1) * M), f32),
            "normals": ((B, (N + 1) * kernel.normal_offsets(U, M)[4]), f32),
        }
        for name, (shape, dtype) in shapes.items():
            setattr(self, name, np.zeros(shape, dtype=dtype))
        self._array_names = tuple(shapes)
        self._d_alice, self._d_bob = d_alice, d_bob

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

    def __getstate__(self):  # numba's typed list does not pickle; it is rebuilt from the generators
        state = self.__dict__.copy()
        del state["_generators"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._set_generators(self._rngs)

    def state_dict(self):
        """Everything a copy's episode in progress depends on: the state arrays, each copy's
        generator state and (bank size 0) its vessel trajectory.  Plain data and arrays, as a
        checkpoint keeps them; `load_state_dict` continues exactly where this left off."""
        state = {"arrays": {name: getattr(self, name).copy() for name in self._array_names},
                 "generators": [rng.bit_generator.state for rng in self._rngs],
                 "needs_reset": self._needs_reset, "base_seed": self.base_seed}
        if self.scenario.vessel.bank_size == 0:
            state["vessel_bank"] = self._vessel_bank.copy()
        return state

    def load_state_dict(self, state):
        """Restore what `state_dict` returned (from a simulator of the same scenario and B)."""
        for name in self._array_names:
            current, saved = getattr(self, name), np.asarray(state["arrays"][name])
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
        mask = np.asarray(mask, dtype=bool)
        self._draw_kernel(mask, self._generators, self.start_uniforms, self.normals, self.uniforms)
        s = self.scenario
        if s.vessel.bank_size == 0:
            for b in np.flatnonzero(mask):
                self._vessel_bank[b] = simulate_vessel(s.vessel, s.time.slots, s.time.slot_s, self._rngs[b])
        self._reset_kernel(mask, self._fp, self._ip, self._uav_box, self._uav_start, self._uav_start_random,
                           self._eve_params, self._eve_waypoints, self._vessel_bank, self.start_uniforms,
                           self.uniforms, self.normals, *self._physics_state(), *self._vectors())

    def _physics_state(self):
        return tuple(getattr(self, name) for name in _PHYSICS_STATE)

    def _vectors(self):
        return tuple(getattr(self, name) for name in _VECTORS)

    # --- stepping -----------------------------------------------------------
    def step(self, actions):
        """Advance every copy by one slot.

        actions: ``[B, U, 4]`` (UAV order: `agents`), each in [-1, 1] (clipped).
        A NaN or infinite entry raises `ValueError` naming the UAV, and nothing changes.
        """
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float64)
        expected = (self.num_envs, self.n_uavs, 4)
        if actions.shape != expected:
            raise ValueError(f"actions must have shape {expected} (copies, UAVs {self.agents}, "
                             f"[dx, dy, dz, p]), got {actions.shape}")
        if not self.autoreset and (self.slot >= self.slots).any():
            raise RuntimeError("an episode has ended: call reset() (or use autoreset=True)")
        bad = self._step_kernel(actions, self._fp, self._ip, self._uav_box, self._eve_params, self._eve_waypoints,
                                self._vessel_bank, self.uniforms, self.normals, *self._physics_state(),
                                *(getattr(self, name) for name in _METRICS), *self._vectors())
        if bad >= 0:
            copy_index, uav = divmod(bad, self.n_uavs)
            raise ValueError(f"action of agent {self.agents[uav]!r} (copy {copy_index}) is not finite: "
                             f"{actions[copy_index, uav].tolist()}; the state is unchanged")
        truncated = self.slot >= self.slots
        if self.autoreset and truncated.any():
            self.final_obs[truncated] = self.obs[truncated]
            self.final_state[truncated] = self.state[truncated]
            self.reset_envs(truncated)
        return StepResult(self.obs_alice, self.obs_bobs, self.state, self.reward, truncated,
                          self.final_obs[:, 0, :self._d_alice], self.final_obs[:, 1:, :], self.final_state)

    def mu_position(self):
        """[B, 3] the vessel's position at each copy's current slot."""
        return self._vessel_bank[self.vessel_index, self.slot, 0:3]

    def vessel_row(self):
        """[B, 15] the vessel's full row (`marjam.physics.vessel.VESSEL_COLUMNS`) at each copy's current slot."""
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
        for name in _PER_COPY:
            setattr(other, name, getattr(self, name)[idx].copy())
        other._set_generators([copy.deepcopy(self._rngs[i]) for i in idx])
        if self.scenario.vessel.bank_size == 0:
            other._vessel_bank = self._vessel_bank[idx].copy()
            other.vessel_index = np.arange(other.num_envs)
        other._choose_kernels()
        return other

    # --- metrics of the last slot -------------------------------------------
    def info(self, b=0):
        """The SPEC 9 metrics of copy b's last slot, as JSON-serialisable Python values."""
        agents = self.agents
        eves = [f"eve_{m}" for m in range(self.n_eves)]
        secrecy_eve = self.secrecy_eve[b]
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
            "vessel_attitude": self._vessel_bank[self.vessel_index[b], self.slot[b], 3:6].tolist(),
            "positions": self.positions(b),
        }

    def positions(self, b=0):
        """True positions of every agent, Eve and the MU in copy b, metres."""
        out = dict(zip(self.agents, self.uav_pos[b].tolist()))
        out.update((f"eve_{m}", p) for m, p in enumerate(self.eve_pos[b].tolist()))
        out["mu"] = self._vessel_bank[self.vessel_index[b], self.slot[b], 0:3].tolist()
        return out
