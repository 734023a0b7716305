"""The Eve predictor's network (paper Section V-C, Eqs. forget / input / output gate):
`EvePredictor`, one `torch.nn.LSTM` layer over an Eve's Z history rows and a linear head.

What the network sees and predicts (**[choice]**): a position differs from its
neighbour in the window by about a metre, a few thousandths of the world's
half-width, too fine for an absolute regression in normalised units (measured:
the same network and training with an absolute target and no offset inputs
did barely better on unseen rows than the last observation; benchmarks/README.md,
"Eve predictor").  So each row's input holds, besides the
normalised position ``(p - centre) / half_width`` (in [-1, 1]), the mask and
the row's age ``(Z - 1 - k) / Z``, the row's offset from the *anchor*, the most
recent observed position of the window, in units of `offset_scale_m` (about
Eve's travel over a window); masked rows are zeros but for their age.  The
linear head on the last hidden state predicts the current position's offset
from the anchor in those units.  When nothing was seen in the window there is
no anchor, and every such window reads the same (zeros and ages), so the
network's answer would be one constant: the predictor holds that constant
explicitly, one learnt prior position per Eve (`EvePredictor.prior`, started at
the Eves' start positions; their mean when the Eve is not named).
`EvePredictor.loss` is the mean squared error in those same units (offset
units for anchored windows, normalised world units for blind ones); its
fitting is `marjam.learning.predictor.fitting`'s.
"""

import math

import numpy as np
import torch
from torch import nn

from ...scenario import load_scenario
from ...sim.layout import world_bounds

ROW_FEATURES = 8
"""Per history row: normalised x, y, z, mask, age, offset from the anchor (x, y, z)."""


def default_offset_scale_m(scenario):
    """The unit of the offsets the network reads and predicts: the farthest a window's
    fastest Eve travels at its mean speed (``slot_s * Z * max speed_mps``), at least
    three noise standard deviations and 1 m."""
    s = scenario
    travel = s.time.slot_s * s.observation.history * max(e.speed_mps for e in s.eves)
    return float(max(travel, 3.0 * s.observation.eve_position_noise_m, 1.0))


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
        with torch.random.fork_rng(devices=[]):  # weights to be replaced draw nothing from the run's generator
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
