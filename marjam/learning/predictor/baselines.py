"""Baselines for the Eve predictor and the comparison the benchmark prints
(``benchmarks/predictor_rmse.py``): `last_observed_estimate`, `kalman_estimate` (a
constant-velocity Kalman filter over the window) and `rmse_report`, the position RMSE of the
LSTM and the two baselines per Eve pattern on held-out episodes.
"""

import dataclasses

import numpy as np
import torch

from ...scenario import EVE_PATTERNS, load_scenario
from ...sim.layout import world_bounds
from .fitting import collect_histories, train_predictor

TEST_SEED_OFFSET = 1_000_003
"""`rmse_report` tests on simulator copies seeded ``seed + TEST_SEED_OFFSET + i``: never trained on."""
ESTIMATORS = ("lstm", "last_observed", "kalman")
"""The estimators `rmse_report` compares."""


def _last_seen_index(mask):
    """Index of the most recent row with mask 1 along the last axis, -1 where none."""
    rows = np.arange(mask.shape[-1])
    return np.where(mask > 0.5, rows, -1).max(axis=-1)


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
