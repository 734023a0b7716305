"""Fitting the Eve predictor: its training data (`collect_histories`: histories drawn from the
scenario's own Eve patterns under random UAV actions), its first training (`train_predictor`)
and its periodic fine-tuning on histories met in RL training (`fine_tune`, which the trainer
calls).

Training minimises `EvePredictor.loss` (the mean squared error in offset units for anchored
windows, normalised world units for blind ones, `marjam.learning.predictor.model`) with Adam
on minibatches, the learning rate decaying on a cosine.  Each minibatch also hides the
current row of half of the windows where it is seen: detections are independent of
everything, so such a window is a genuine sample of an unseen current slot, the case the
prediction is used for.

The cosine is a `torch.optim.lr_scheduler.LambdaLR` of the closed form, not a
`CosineAnnealingLR`: the latter computes each rate from the previous one (its chainable
form), which differs from the closed form in the last bits from the third step on, so the
same seed would no longer give the same weights.
"""

import math
import sys
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from ...scenario import EVE_PATTERNS, load_scenario
from ...sim.simulator import BatchedSimulator
from .model import EvePredictor

CURRENT_DROP_PROB = 0.5
"""Share of the training windows with a seen current row whose current row is hidden."""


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


class _Windows(NamedTuple):
    """What a fit trains on: hist [S, Z, 4] (as observed), target [S, 3] (true positions, m) and
    eve [S] (each window's Eve index; None: unknown)."""

    hist: np.ndarray
    target: np.ndarray
    eve: np.ndarray | None


class _FitSettings(NamedTuple):
    """How a fit runs: `steps` Adam steps on minibatches of `batch_size` drawn from `seed`, the
    learning rate decaying (cosine) from `lr` to lr * final_lr_frac."""

    steps: int
    batch_size: int
    lr: float
    seed: int
    final_lr_frac: float = 1.0


def _fit(predictor, windows, settings, progress=False, threads=1):
    """Adam on random minibatches of `windows` as `settings` say; the mean training loss.  One
    torch thread by default: minibatches this small gain nothing from more (measured on 2
    cores: 10 ms a step either way), and several threads slow down many times over when
    another process shares the cores."""
    with _TorchThreads(threads):
        return _fit_steps(predictor, windows, settings, progress)


def _fit_steps(predictor, windows, settings, progress):
    device = predictor.world_low_m.device
    hist_t = torch.as_tensor(np.asarray(windows.hist), dtype=torch.float32)
    target_t = torch.as_tensor(np.asarray(windows.target), dtype=torch.float32)
    size = hist_t.shape[0]
    eve = windows.eve
    eve_t = torch.full((size,), -1, dtype=torch.long) if eve is None else torch.as_tensor(np.asarray(eve)).long()
    steps, final_lr_frac = settings.steps, settings.final_lr_frac
    generator = torch.Generator().manual_seed(int(settings.seed))
    optimiser = torch.optim.Adam(predictor.parameters(), lr=settings.lr)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda k: final_lr_frac + (1 - final_lr_frac) * 0.5 * (1 + math.cos(math.pi * k / steps)))
    batch_size = min(int(settings.batch_size), size)
    total, order, cursor = 0.0, torch.randperm(size, generator=generator), 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=steps, desc="LSTM predictor fit", unit="step", file=sys.stderr, leave=False)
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


def train_predictor(scenario, episodes, epochs, seed=0, hidden=64, batch_size=256, lr=3e-3,
                    progress=False, data=None, threads=1):
    """An `EvePredictor` trained on `episodes` episodes of the scenario's own Eves.

    Adam, minibatches of `batch_size`, `epochs` passes over the windows, the
    learning rate decaying (cosine) from `lr` to lr / 30.  `episodes` and `epochs`
    have no default here: a training run's are `TrainConfig.predictor_episodes`
    and `predictor_epochs` (`marjam.runs.settings`), the one place they are set.  `data` may hold
    ``(hist, target)`` or ``(hist, target, eve)`` collected beforehand (then
    `episodes` is unused).  The initial weights come from `seed` without
    touching torch's global generator; `threads` torch threads train (None: as
    set).  On the base scenario (200 episodes: 20,200 windows, 1,580 steps at 20
    epochs) this takes about 10 s on two CPU cores, the `extended` one (3 Eves) 30 s."""
    s = load_scenario(scenario)
    if data is None:
        hist, target, _, eve = collect_histories(s, episodes, seed, with_eve=True)
    else:
        hist, target, eve = (*data[:2], data[2] if len(data) > 2 else None)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        predictor = EvePredictor(s, hidden=hidden)
    steps = max(1, int(epochs) * math.ceil(len(hist) / batch_size))
    _fit(predictor, _Windows(hist, target, eve), _FitSettings(steps, batch_size, lr, seed, final_lr_frac=1 / 30),
         progress=progress, threads=threads)
    return predictor


def fine_tune(predictor, hist, target, steps=50, lr=3e-4, batch_size=256, seed=0, eve=None, threads=1):
    """`steps` Adam steps on histories collected during RL training (the paper's
    periodic fine-tuning): hist [S, Z, 4], target [S, 3] true positions (m),
    optionally eve [S] (each history's Eve index).  Returns the mean loss."""
    if len(hist) == 0:
        raise ValueError("fine_tune needs at least one history")
    return _fit(predictor, _Windows(hist, target, eve), _FitSettings(int(steps), batch_size, lr, seed), threads=threads)


CACHE_VERSION = 1
"""Part of a cached predictor's key: raised when the fitting changes, so old fits are not reused."""


def cached_predictor(scenario, episodes, epochs, cache=None, threads=1, announce=None):
    """`train_predictor` for `scenario`, fitted once per scenario content and fitting settings:
    with a `cache` folder, a predictor fitted there before (by any run) is loaded instead.
    `episodes` and `epochs` are the trainer's (`TrainConfig.predictor_episodes`, `predictor_epochs`).

    The fit depends on the scenario's Eve patterns, never on a run's seed (it draws from seed 0),
    so the runs of a seed grid share one.  A cached file that fails its checksum is fitted again.
    `announce` (a function of one line), where given, is told what happens first, and a progress
    bar shows the fit: it is the longest silent phase of a run's start otherwise."""
    def fit(s):
        if announce is not None:
            announce(f"marjam: fitting the LSTM Eve predictor on {episodes:,} episodes of {s.name}'s Eve patterns "
                     f"({epochs} epochs)" + (f"; cached in {cache} for the runs beside this one" if cache else ""))
        return train_predictor(s, episodes=episodes, epochs=epochs, threads=threads, progress=announce is not None)

    if cache is None:
        return fit(load_scenario(scenario))
    from ...errors import BadFile
    from ...files import content_digest, read_tensors, write_tensors

    s = load_scenario(scenario)
    key = content_digest({"scenario": {k: v for k, v in s.to_dict().items() if k != "name"}, "episodes": episodes,
                        "epochs": epochs, "version": CACHE_VERSION})
    path = Path(cache) / f"predictor-{key[:16]}.safetensors"
    if path.is_file():
        try:
            saved = read_tensors(path, "cached predictor")
            if announce is not None:
                announce(f"marjam: the LSTM Eve predictor fitted before for {s.name}, from {path}")
            return EvePredictor.from_config(saved["config"], saved["state_dict"])
        except BadFile as exc:
            warnings.warn(f"{exc}; fitting it again", stacklevel=2)
    predictor = fit(s)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_tensors(path, {"config": predictor.config(), "state_dict": predictor.state_dict()})
    return predictor
