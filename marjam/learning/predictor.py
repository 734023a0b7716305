"""LSTM-assisted prediction of the Eves' current positions (paper Section V-C; SPEC 6).

Every UAV's observation, and the state, ends with each Eve's masked history:
``Z`` rows ``(x_m, y_m, z_m, mask)``, oldest first, the last row being the
current slot (zeros with mask 0 where Eve was not seen, `marjam.sim.layout`).  The
paper replaces that ``M x Z x 4`` block by one position per Eve: the observed
position when Eve is seen this slot, the LSTM's prediction otherwise.  This
module holds

- `EvePredictor`: the LSTM (paper Eqs. forget / input / output gate, one
  `torch.nn.LSTM` layer) over the Z rows and a linear head;
- `collect_histories`, `train_predictor`, `fine_tune`: its training data,
  drawn from the scenario's own Eve patterns under random UAV actions, and
  its (periodic) training;
- two baselines, `last_observed_estimate` and `kalman_estimate`, and
  `rmse_report`, which compares the three per Eve pattern;
- `EveEstimateTransform`: the wrapper that shrinks observations and state,
  replacing each Eve's history by ``(x, y, z, seen)``.

What the network sees and predicts (**[choice]**): a position differs from its
neighbour in the window by about a metre, a few thousandths of the world's
half-width, too fine for an absolute regression in normalised units (measured:
the same network and training with an absolute target and no offset inputs
scored 2.5 m on `approach`'s unseen rows, against 1.6 m, barely better than
the last observation's 2.6 m).  So each row's input holds, besides the
normalised position ``(p - centre) / half_width`` (in [-1, 1]), the mask and
the row's age ``(Z - 1 - k) / Z``, the row's offset from the *anchor*, the most
recent observed position of the window, in units of `offset_scale_m` (about
Eve's travel over a window); masked rows are zeros but for their age.  The
linear head on the last hidden state predicts the current position's offset
from the anchor in those units.  When nothing was seen in the window there is
no anchor, and every such window reads the same (zeros and ages), so the
network's answer would be one constant: the predictor holds that constant
explicitly, one learnt prior position per Eve (`EvePredictor.prior`, started at
the Eves' start positions; their mean when the Eve is not named).  Training
minimises the mean squared error in those same units (offset units for
anchored windows, normalised world units for blind ones), with Adam on
minibatches.  Each minibatch also hides the current row of half of the
windows where it is seen: detections are independent of everything, so such a
window is a genuine sample of an unseen current slot, the case the prediction
is used for.
"""

import dataclasses
import math
import sys

import numpy as np
import torch
from torch import nn

from ..scenario import EVE_PATTERNS, load_scenario
from ..sim.layout import (
    Layout,
    eve_names,
    observation_layout,
    state_layout,
    uav_names,
    world_bounds,
)
from ..sim.simulator import BatchedSimulator

ROW_FEATURES = 8
"""Per history row: normalised x, y, z, mask, age, offset from the anchor (x, y, z)."""
CURRENT_DROP_PROB = 0.5
"""Share of the training windows with a seen current row whose current row is hidden."""
TEST_SEED_OFFSET = 1_000_003
"""`rmse_report` tests on simulator copies seeded ``seed + TEST_SEED_OFFSET + i``: never trained on."""
ESTIMATORS = ("lstm", "last_observed", "kalman")
"""The estimators `rmse_report` compares."""


def default_offset_scale_m(scenario):
    """The unit of the offsets the network reads and predicts: the farthest a window's
    fastest Eve travels at its mean speed (``slot_s * Z * max speed_mps``), at least
    three noise standard deviations and 1 m."""
    s = scenario
    travel = s.time.slot_s * s.observation.history * max(e.speed_mps for e in s.eves)
    return float(max(travel, 3.0 * s.observation.eve_position_noise_m, 1.0))


def _last_seen_index(mask):
    """Index of the most recent row with mask 1 along the last axis, -1 where none."""
    rows = np.arange(mask.shape[-1])
    return np.where(mask > 0.5, rows, -1).max(axis=-1)


class EvePredictor(nn.Module):
    """One LSTM layer over an Eve's Z history rows, then a linear head: its current position.

    Build it from a scenario, ``EvePredictor(scenario, hidden=64)``, or from a
    checkpoint, ``EvePredictor.from_config(config, state_dict)``.  The world
    bounds (metres, `marjam.sim.layout.world_bounds`) and the offset unit are
    buffers, so they travel with the state dict and the device.

    `eve` (optional, in `forward`, `loss` and `estimate`): which Eve ``m`` each
    history belongs to, an int or int array broadcast over the leading axes
    (-1: unknown).  It matters only when nothing was seen in the window, where
    the prediction is Eve m's learnt prior position (or their mean).
    """

    def __init__(self, scenario=None, hidden=64, *, history=None, n_eves=None, world_low_m=None,
                 world_high_m=None, offset_scale_m=None):
        super().__init__()
        starts = None
        if scenario is not None:
            s = load_scenario(scenario)
            low, high = world_bounds(s)
            history = s.observation.history if history is None else history
            n_eves = s.n_eves if n_eves is None else n_eves
            world_low_m = low if world_low_m is None else world_low_m
            world_high_m = high if world_high_m is None else world_high_m
            offset_scale_m = default_offset_scale_m(s) if offset_scale_m is None else offset_scale_m
            starts = np.array([e.start for e in s.eves], dtype=np.float64)
        if any(v is None for v in (history, n_eves, world_low_m, world_high_m, offset_scale_m)):
            raise ValueError("EvePredictor needs a scenario, or history, n_eves, world bounds and offset_scale_m")
        self.hidden, self.history, self.n_eves = int(hidden), int(history), int(n_eves)
        low = torch.as_tensor(np.asarray(world_low_m, dtype=np.float64), dtype=torch.float32)
        high = torch.as_tensor(np.asarray(world_high_m, dtype=np.float64), dtype=torch.float32)
        self.register_buffer("world_low_m", low)
        self.register_buffer("world_high_m", high)
        self.register_buffer("offset_scale_m", torch.tensor(float(offset_scale_m)))
        self.register_buffer("age", (self.history - 1 - torch.arange(self.history, dtype=torch.float32))
                             / self.history)
        # Eqs. (forget gate)-(output gate): f, i, C~, o gates over [h[n-1], o[n]]; h[n] -> linear head
        self.lstm = nn.LSTM(ROW_FEATURES, self.hidden, num_layers=1, batch_first=True)
        self.head = nn.Linear(self.hidden, 3)  # the current position's offset from the anchor
        # Where each Eve is when nothing was seen in the window, normalised: a blind window's
        # input is the same every time (zeros and ages), so the network's answer there is one
        # learnt constant; this table makes it one per Eve.  Starts at the Eves' start positions.
        centre, half = (high + low) / 2, (high - low) / 2
        prior = torch.zeros(self.n_eves, 3) if starts is None else (torch.as_tensor(starts).float() - centre) / half
        self.prior = nn.Parameter(prior)

    # --- checkpoints ----------------------------------------------------------
    def config(self):
        """Everything but the weights that `from_config` needs, as plain Python values."""
        return {"hidden": self.hidden, "history": self.history, "n_eves": self.n_eves,
                "world_low_m": self.world_low_m.tolist(), "world_high_m": self.world_high_m.tolist(),
                "offset_scale_m": float(self.offset_scale_m)}

    @classmethod
    def from_config(cls, config, state_dict=None):
        """The predictor `config()` describes, with `state_dict` loaded when given; in eval mode, as
        training leaves it (the LSTM's CPU kernels differ in the last bits between the modes)."""
        model = cls(None, hidden=config["hidden"], history=config["history"], n_eves=config["n_eves"],
                    world_low_m=config["world_low_m"], world_high_m=config["world_high_m"],
                    offset_scale_m=config["offset_scale_m"])
        if state_dict is not None:
            model.load_state_dict(state_dict)
        return model.eval()

    # --- the network ----------------------------------------------------------
    def _centre_half(self):
        return (self.world_high_m + self.world_low_m) / 2, (self.world_high_m - self.world_low_m) / 2

    def _eve_index(self, eve, lead):
        """`eve` (None, int, array or tensor) -> flat long tensor over the leading axes, -1 unknown."""
        device = self.world_low_m.device
        if eve is None:
            return torch.full((math.prod(lead),), -1, dtype=torch.long, device=device)
        eve = torch.as_tensor(np.asarray(eve) if not torch.is_tensor(eve) else eve, device=device).long()
        if (eve >= self.n_eves).any():
            raise ValueError(f"eve index out of range: the predictor knows {self.n_eves} Eves")
        return eve.expand(lead).reshape(-1)

    def _predict(self, hist, eve):
        """hist [S, Z, 4] metres, eve [S] -> (prediction [S, 3] metres, error unit [S, 3] metres)."""
        if hist.shape[-2:] != (self.history, 4):
            raise ValueError(f"histories must end with ({self.history}, 4) rows, got {tuple(hist.shape)}")
        hist = hist.to(self.world_low_m.dtype)
        centre, half = self._centre_half()
        mask = hist[..., 3:4]
        pos = hist[..., :3]
        rows = torch.arange(1, self.history + 1, device=hist.device, dtype=hist.dtype)
        latest = (mask[..., 0] * rows).max(dim=-1)
        anchored = latest.values > 0  # something seen in the window
        last = (latest.indices).clamp(min=0)
        anchor = pos.gather(1, last[:, None, None].expand(-1, 1, 3))  # [S, 1, 3]: the latest observation
        scale = self.offset_scale_m
        features = torch.cat([(pos - centre) / half * mask, mask, self.age.expand(hist.shape[0], -1)[..., None],
                              (pos - anchor) / scale * mask], dim=-1)
        out, _ = self.lstm(features)
        from_anchor = anchor[:, 0] + scale * self.head(out[:, -1])
        prior = torch.where((eve >= 0)[:, None], self.prior[eve.clamp(min=0)], self.prior.mean(dim=0))
        prediction = torch.where(anchored[:, None], from_anchor, centre + half * prior)
        unit = torch.where(anchored[:, None], scale, half)  # offset units, or normalised world units
        return prediction, unit

    def forward(self, hist, eve=None):
        """hist [..., Z, 4] float tensor (metres, masks) -> predicted current position [..., 3] metres.

        The raw prediction: it does not substitute the observation of a seen current row."""
        lead = tuple(hist.shape[:-2])
        prediction, _ = self._predict(hist.reshape(-1, self.history, 4), self._eve_index(eve, lead))
        return prediction.reshape(*lead, 3)

    def loss(self, hist, target, eve=None):
        """Mean squared error of the prediction of hist [S, Z, 4] against target [S, 3]
        in the training units (module docstring)."""
        prediction, unit = self._predict(hist, self._eve_index(eve, tuple(hist.shape[:1])))
        return (((prediction - target) / unit) ** 2).mean()

    @torch.no_grad()
    def estimate(self, hist, eve=None):
        """hist [..., Z, 4] (numpy, metres) -> [..., 4] (x, y, z, seen), float64.

        The observed position where the last row's mask is 1 (seen = 1), else the
        prediction clipped into the world bounds (seen = 0; also when nothing at
        all was seen in the window).  One network call for the whole batch."""
        hist = np.asarray(hist)
        lead = hist.shape[:-2]
        flat = hist.reshape(-1, hist.shape[-2], hist.shape[-1]).astype(np.float64, copy=False)
        out = np.zeros((flat.shape[0], 4))
        if flat.shape[0]:
            device = self.world_low_m.device
            hist_t = torch.as_tensor(flat, dtype=torch.float32, device=device)
            prediction, _ = self._predict(hist_t, self._eve_index(eve, tuple(lead)))
            prediction = np.clip(prediction.cpu().numpy().astype(np.float64), self.world_low_m.cpu().numpy(),
                                 self.world_high_m.cpu().numpy())
            seen = flat[:, -1, 3] > 0.5
            out[:, :3] = np.where(seen[:, None], flat[:, -1, :3], prediction)
            out[:, 3] = seen
        return out.reshape(*lead, 4)


# --- training data and training ------------------------------------------------
def collect_histories(scenario, episodes, seed, num_envs=64, with_eve=False):
    """Histories of whole episodes under uniformly random UAV actions.

    Runs a `BatchedSimulator` (copy i seeded ``seed + i``; its episodes follow
    one another on that generator) for `episodes` episodes and takes every
    slot (0 ... N) of every Eve.  Returns ``hist [S, Z, 4]`` (as observed),
    ``target [S, 3]`` (the true positions, m) and ``pattern [S]`` (the Eve's
    pattern as an index into `marjam.scenario.EVE_PATTERNS`); with `with_eve`
    also ``eve [S]``, the Eve's index m."""
    s = load_scenario(scenario)
    episodes = int(episodes)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    copies = min(int(num_envs), episodes)
    sim = BatchedSimulator(s, copies, seed=seed, autoreset=False)
    actions_rng = np.random.default_rng([int(seed), 1])
    pattern_of_eve = np.array([EVE_PATTERNS.index(e.pattern) for e in s.eves])
    hists, targets, eves = [], [], []
    done = 0
    while done < episodes:
        keep = min(copies, episodes - done)
        sim.reset()
        round_hist, round_pos = [sim.eve_hist[:keep].copy()], [sim.eve_pos[:keep].copy()]
        for _ in range(s.time.slots):
            sim.step(actions_rng.uniform(-1.0, 1.0, (copies, sim.n_uavs, 4)))
            round_hist.append(sim.eve_hist[:keep].copy())
            round_pos.append(sim.eve_pos[:keep].copy())
        hists.append(np.stack(round_hist).reshape(-1, *sim.eve_hist.shape[2:]))  # [slot, copy, eve] order
        targets.append(np.stack(round_pos).reshape(-1, 3))
        eves.append(np.broadcast_to(np.arange(s.n_eves), (len(round_hist), keep, s.n_eves)).reshape(-1))
        done += keep
    hist, target, eve = np.concatenate(hists), np.concatenate(targets), np.concatenate(eves)
    return (hist, target, pattern_of_eve[eve]) + ((eve,) if with_eve else ())


def _hide_current_rows(hist, generator):
    """A copy of hist [S, Z, 4] (tensor) with the seen current row of about
    `CURRENT_DROP_PROB` of the windows replaced by an unseen one (zeros)."""
    hide = (hist[:, -1, 3] > 0.5) & (torch.rand(hist.shape[0], generator=generator) < CURRENT_DROP_PROB)
    hist = hist.clone()
    hist[hide, -1, :] = 0.0
    return hist


class _TorchThreads:
    """Run a block with `count` torch intra-op threads (None: as they are), restored after."""

    def __init__(self, count):
        self.count, self.before = count, None

    def __enter__(self):
        if self.count is not None:
            self.before = torch.get_num_threads()
            torch.set_num_threads(int(self.count))

    def __exit__(self, *exc):
        if self.before is not None:
            torch.set_num_threads(self.before)


def _fit(predictor, hist, target, eve, steps, batch_size, lr, seed, final_lr_frac=1.0, progress=False,
         threads=1):
    """Adam on random minibatches for `steps` steps, lr decaying (cosine) to lr * final_lr_frac;
    the mean training loss.  One torch thread by default: minibatches this small gain
    nothing from more (measured on 2 cores: 10 ms a step either way), and several threads
    slow down many times over when another process shares the cores."""
    with _TorchThreads(threads):
        return _fit_steps(predictor, hist, target, eve, steps, batch_size, lr, seed, final_lr_frac, progress)


def _fit_steps(predictor, hist, target, eve, steps, batch_size, lr, seed, final_lr_frac, progress):
    device = predictor.world_low_m.device
    hist_t = torch.as_tensor(np.asarray(hist), dtype=torch.float32)
    target_t = torch.as_tensor(np.asarray(target), dtype=torch.float32)
    size = hist_t.shape[0]
    eve_t = torch.full((size,), -1, dtype=torch.long) if eve is None else torch.as_tensor(np.asarray(eve)).long()
    generator = torch.Generator().manual_seed(int(seed))
    optimiser = torch.optim.Adam(predictor.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda k: final_lr_frac + (1 - final_lr_frac) * 0.5 * (1 + math.cos(math.pi * k / steps)))
    batch_size = min(int(batch_size), size)
    total, order, cursor = 0.0, torch.randperm(size, generator=generator), 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=steps, desc="predictor", file=sys.stderr, leave=False)
    predictor.train()
    for _ in range(steps):
        if cursor + batch_size > size:
            order, cursor = torch.randperm(size, generator=generator), 0
        idx = order[cursor:cursor + batch_size]
        cursor += batch_size
        batch = _hide_current_rows(hist_t[idx], generator).to(device)
        loss = predictor.loss(batch, target_t[idx].to(device), eve_t[idx].to(device))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        total += loss.item()
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{total / bar.n:.4f}")
    if bar is not None:
        bar.close()
    predictor.eval()
    return total / max(steps, 1)


def train_predictor(scenario, episodes=200, epochs=20, seed=0, hidden=64, batch_size=256, lr=3e-3,
                    progress=False, data=None, threads=1):
    """An `EvePredictor` trained on `episodes` episodes of the scenario's own Eves.

    Adam, minibatches of `batch_size`, `epochs` passes over the windows, the
    learning rate decaying (cosine) from `lr` to lr / 30.  `data` may hold
    ``(hist, target)`` or ``(hist, target, eve)`` collected beforehand (then
    `episodes` is unused).  The initial weights come from `seed` without
    touching torch's global generator; `threads` torch threads train (None: as
    set).  On the base scenario (200 episodes: 20,200 windows, 1,580 steps) the
    defaults take about 10 s on two CPU cores, the `extended` one (3 Eves) 30 s."""
    s = load_scenario(scenario)
    if data is None:
        hist, target, _, eve = collect_histories(s, episodes, seed, with_eve=True)
    else:
        hist, target, eve = (*data[:2], data[2] if len(data) > 2 else None)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        predictor = EvePredictor(s, hidden=hidden)
    steps = max(1, int(epochs) * math.ceil(len(hist) / batch_size))
    _fit(predictor, hist, target, eve, steps, batch_size, lr, seed, final_lr_frac=1 / 30, progress=progress,
         threads=threads)
    return predictor


def fine_tune(predictor, hist, target, steps=50, lr=3e-4, batch_size=256, seed=0, eve=None, threads=1):
    """`steps` Adam steps on histories collected during RL training (the paper's
    periodic fine-tuning): hist [S, Z, 4], target [S, 3] true positions (m),
    optionally eve [S] (each history's Eve index).  Returns the mean loss."""
    if len(hist) == 0:
        raise ValueError("fine_tune needs at least one history")
    return _fit(predictor, hist, target, eve, int(steps), batch_size, lr, seed, threads=threads)


# --- baselines ---------------------------------------------------------------------
def last_observed_estimate(hist, fallback_m=None):
    """hist [..., Z, 4] -> [..., 3]: the most recent observed position in the window;
    `fallback_m` (default the origin; `rmse_report` uses the world's centre) where
    nothing was seen."""
    hist = np.asarray(hist, dtype=np.float64)
    last = _last_seen_index(hist[..., 3])
    rows = np.take_along_axis(hist[..., :3], np.maximum(last, 0)[..., None, None], axis=-2)[..., 0, :]
    fallback = np.zeros(3) if fallback_m is None else np.asarray(fallback_m, dtype=np.float64)
    return np.where((last >= 0)[..., None], rows, fallback)


def kalman_estimate(hist, slot_s, noise_m, accel_std_mps2=0.1, init_speed_std_mps=5.0, fallback_m=None):
    """hist [..., Z, 4] -> [..., 3]: a constant-velocity Kalman filter per axis over the window.

    State (position, velocity); white-noise acceleration of std `accel_std_mps2`
    (process noise ``q [dt^4/4, dt^3/2; dt^3/2, dt^2]``; the default 0.1 m/s^2
    did about best of 0.03 ... 1 tried on the shipped scenarios), measurement noise
    `noise_m` (the scenario's ``eve_position_noise_m``).  The filter starts at
    the window's first observation (velocity 0, std `init_speed_std_mps`),
    predicts through missing rows, and returns the position after the last row;
    `fallback_m` (default the origin) where nothing was seen.  With zero noise
    a seen last row is returned exactly."""
    hist = np.asarray(hist, dtype=np.float64)
    dt, r = float(slot_s), float(noise_m) ** 2
    q = float(accel_std_mps2) ** 2
    q11, q12, q22 = q * dt ** 4 / 4, q * dt ** 3 / 2, q * dt ** 2
    shape = hist.shape[:-2]
    p = np.zeros((*shape, 3))
    v = np.zeros((*shape, 3))
    p_pp, p_pv, p_vv = np.zeros((*shape, 1)), np.zeros((*shape, 1)), np.zeros((*shape, 1))
    started = np.zeros((*shape, 1), dtype=bool)
    for k in range(hist.shape[-2]):
        if k > 0:  # predict one slot ahead (rows not yet started stay untouched)
            p = np.where(started, p + dt * v, p)
            p_pp, p_pv, p_vv = (np.where(started, p_pp + 2 * dt * p_pv + dt * dt * p_vv + q11, p_pp),
                                np.where(started, p_pv + dt * p_vv + q12, p_pv),
                                np.where(started, p_vv + q22, p_vv))
        z = hist[..., k, :3]
        seen = hist[..., k, 3:4] > 0.5
        update = seen & started
        gain_p = p_pp / np.maximum(p_pp + r, 1e-300)
        gain_v = p_pv / np.maximum(p_pp + r, 1e-300)
        innovation = z - p
        p = np.where(update, (1 - gain_p) * p + gain_p * z, p)
        v = np.where(update, v + gain_v * innovation, v)
        p_pp, p_pv, p_vv = (np.where(update, (1 - gain_p) * p_pp, p_pp),
                            np.where(update, (1 - gain_p) * p_pv, p_pv),
                            np.where(update, p_vv - gain_v * p_pv, p_vv))
        first = seen & ~started
        p, v = np.where(first, z, p), np.where(first, 0.0, v)
        p_pp, p_pv, p_vv = (np.where(first, r, p_pp), np.where(first, 0.0, p_pv),
                            np.where(first, float(init_speed_std_mps) ** 2, p_vv))
        started = started | seen
    fallback = np.zeros(3) if fallback_m is None else np.asarray(fallback_m, dtype=np.float64)
    return np.where(started, p, fallback)


# --- the comparison ------------------------------------------------------------------
def static_variant(scenario="approach"):
    """The scenario with every Eve `static` (it hovers at its start), named ``static``."""
    s = load_scenario(scenario)
    return dataclasses.replace(s, name="static", eves=tuple(dataclasses.replace(e, pattern="static")
                                                            for e in s.eves))


def _rmse(error_m, where):
    return float(np.sqrt((error_m[where] ** 2).sum(axis=-1).mean())) if where.any() else float("nan")


def rmse_report(scenario_names=("approach", "retreat", "random_walk", "extended"), episodes_train=200,
                episodes_test=50, seed=0, epochs=20, include_static=True, progress=False):
    """Position RMSE (m, 3D) of the LSTM, last-observed and Kalman estimators, per Eve pattern.

    Each scenario gets its own predictor trained on `episodes_train` episodes
    (seed `seed`) and is tested on `episodes_test` held-out episodes (seed
    ``seed + TEST_SEED_OFFSET``).  With `include_static`, a `static_variant` of
    the first scenario is added.  Each estimator's raw output is scored on all
    rows (``rmse_all_m``), on rows whose current slot is unseen
    (``rmse_unseen_m``: where the prediction is used), and on those among them
    with at least one observation in the window (``rmse_unseen_tracked_m``:
    leaves out the first slots of an episode, where the baselines have nothing
    to go on and only the LSTM's learnt prior helps).  The baselines fall back
    on the world's centre."""
    scenarios = [load_scenario(name) for name in scenario_names]
    if include_static and scenarios:
        scenarios.append(static_variant(scenarios[0]))
    rows = []
    for s in scenarios:
        predictor = train_predictor(s, episodes_train, epochs=epochs, seed=seed, progress=progress)
        hist, target, pattern, eve = collect_histories(s, episodes_test, seed + TEST_SEED_OFFSET, with_eve=True)
        low, high = world_bounds(s)
        centre = (low + high) / 2
        with torch.no_grad():
            lstm = predictor(torch.as_tensor(hist, dtype=torch.float32), eve).numpy().astype(np.float64)
        estimates = {
            "lstm": np.clip(lstm, low, high),
            "last_observed": last_observed_estimate(hist, fallback_m=centre),
            "kalman": kalman_estimate(hist, s.time.slot_s, s.observation.eve_position_noise_m, fallback_m=centre),
        }
        unseen = hist[:, -1, 3] < 0.5
        tracked = unseen & (hist[:, :, 3] > 0.5).any(axis=-1)
        for code in np.unique(pattern):
            of_pattern = pattern == code
            for name in ESTIMATORS:
                error = estimates[name] - target
                rows.append({"pattern": EVE_PATTERNS[code], "scenario": s.name, "estimator": name,
                             "rmse_all_m": _rmse(error, of_pattern),
                             "rmse_unseen_m": _rmse(error, of_pattern & unseen),
                             "rmse_unseen_tracked_m": _rmse(error, of_pattern & tracked),
                             "samples": int(of_pattern.sum()), "samples_unseen": int((of_pattern & unseen).sum())})
    return rows


# --- the wrapper ------------------------------------------------------------------------
class EveEstimateTransform:
    """Replaces each Eve's history (the trailing ``M x Z x 4`` entries of every
    observation and of the state) by its estimate ``(x, y, z, seen)``: ``M x 4``
    entries named ``eve_m.est.{x,y,z}_m``, ``eve_m.seen`` (paper Eq. (Simplified
    state)).  The rest of each vector is unchanged.  Works on batched arrays
    (one `EvePredictor.estimate` call for a batch, shared by all vectors of a
    copy, since every UAV sees the same histories) and on one agent's vector
    (decentralised execution: a UAV reads the histories from its own
    observation).  Outputs are float32; the histories are read as float32, as
    they appear in the observations, so both forms agree."""

    def __init__(self, scenario, predictor):
        self.scenario = s = load_scenario(scenario)
        self.predictor = predictor
        self.n_eves, self.history = s.n_eves, s.observation.history
        low, high = world_bounds(s)
        config = predictor.config()
        if (config["history"], config["n_eves"]) != (self.history, self.n_eves) or not (
                np.allclose(config["world_low_m"], low) and np.allclose(config["world_high_m"], high)):
            raise ValueError(f"the predictor (history {config['history']}, {config['n_eves']} Eves, world "
                             f"{config['world_low_m']} .. {config['world_high_m']}) was not built for scenario "
                             f"{s.name!r} (history {self.history}, {self.n_eves} Eves, world {low.tolist()} .. "
                             f"{high.tolist()})")
        self._raw_block = self.n_eves * self.history * 4
        self.raw_observation_layouts = {a: observation_layout(s, a) for a in uav_names(s)}
        self.raw_state_layout = state_layout(s)
        self.observation_layouts = {a: self._shrink(lay, low, high)
                                    for a, lay in self.raw_observation_layouts.items()}
        self.state_layout = self._shrink(self.raw_state_layout, low, high)

    def _shrink(self, layout, low, high):
        keep = len(layout) - self._raw_block
        names, lo, hi = list(layout.names[:keep]), list(layout.low[:keep]), list(layout.high[:keep])
        for eve in eve_names(self.scenario):
            for k, axis in enumerate("xyz"):
                names.append(f"{eve}.est.{axis}_m")
                lo.append(low[k])
                hi.append(high[k])
            names.append(f"{eve}.seen")
            lo.append(0.0)
            hi.append(1.0)
        return Layout(tuple(names), np.array(lo, dtype=np.float32), np.array(hi, dtype=np.float32))

    # --- layouts ------------------------------------------------------------------
    def observation_names(self, agent):
        return self.observation_layouts[agent].names

    def state_names(self):
        return self.state_layout.names

    def observation_space(self, agent):
        from gymnasium import spaces
        layout = self.observation_layouts[agent]
        return spaces.Box(layout.low, layout.high, dtype=np.float32)

    def state_space(self):
        from gymnasium import spaces
        return spaces.Box(self.state_layout.low, self.state_layout.high, dtype=np.float32)

    # --- the transform --------------------------------------------------------------
    def _histories(self, vectors):
        """The Eve histories [B, M, Z, 4] read back from the tail of vectors [B, D]."""
        return vectors[:, -self._raw_block:].reshape(-1, self.n_eves, self.history, 4)

    def estimates(self, eve_hist):
        """eve_hist [B, M, Z, 4] -> the estimate block [B, M * 4], float32."""
        hist = np.asarray(eve_hist).astype(np.float32)  # as the observations carry them
        estimate = self.predictor.estimate(hist, eve=np.arange(self.n_eves)[None, :])
        return estimate.astype(np.float32).reshape(hist.shape[0], self.n_eves * 4)

    def _replace(self, vectors, block):
        vectors = np.asarray(vectors, dtype=np.float32)
        return np.concatenate([vectors[..., :-self._raw_block], block], axis=-1)

    def _block_for(self, obs_alice, eve_hist):
        return self.estimates(self._histories(np.asarray(obs_alice, dtype=np.float32)) if eve_hist is None
                              else eve_hist)

    def _with_block(self, obs_alice, obs_bobs, block):
        obs_bobs = np.asarray(obs_bobs, dtype=np.float32)
        bobs_block = np.broadcast_to(block[:, None, :], (*obs_bobs.shape[:2], block.shape[-1]))
        return self._replace(obs_alice, block), self._replace(obs_bobs, bobs_block)

    def observations(self, obs_alice, obs_bobs, eve_hist=None):
        """obs_alice [B, Da], obs_bobs [B, J, Db], eve_hist [B, M, Z, 4] (default: read from
        obs_alice) -> (obs_alice' [B, Da'], obs_bobs' [B, J, Db'])."""
        return self._with_block(obs_alice, obs_bobs, self._block_for(obs_alice, eve_hist))

    def apply(self, obs_alice, obs_bobs, state, eve_hist=None):
        """`observations` and `state` at once, sharing one estimate call."""
        block = self._block_for(obs_alice, eve_hist)
        return (*self._with_block(obs_alice, obs_bobs, block), self._replace(state, block))

    def state(self, state, eve_hist=None):
        """state [B, Ds], eve_hist [B, M, Z, 4] (default: read from the state) -> [B, Ds']."""
        state = np.asarray(state, dtype=np.float32)
        return self._replace(state, self.estimates(self._histories(state) if eve_hist is None else eve_hist))

    def observation(self, agent, obs):
        """One agent's observation [D] -> [D'], from the histories it carries itself."""
        obs = np.asarray(obs, dtype=np.float32)
        expected = len(self.raw_observation_layouts[agent])
        if obs.shape != (expected,):
            raise ValueError(f"observation of {agent!r} must have shape ({expected},), got {obs.shape}")
        return self._replace(obs[None], self.estimates(self._histories(obs[None])))[0]
