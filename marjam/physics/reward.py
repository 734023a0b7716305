"""Reward of paper Section V-A with the penalties of constraints C5 and C8
(docs/MODEL.md, "Reward and penalties").

r = w1 mu1 C_s - w2 mu2 sum E - mu3 W1 - mu4 W2, shared by all agents.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def rate_penalty(rate_mu_bps_hz, r_min_bps_hz):
    """W1 (C5): (R_min - R_M) / R_min when R_M <= R_min, else 0 [choice]."""
    # R_min = 0 (no rate constraint) gives no penalty rather than 0 / 0.
    return np.maximum(0.0, (r_min_bps_hz - rate_mu_bps_hz) / np.maximum(r_min_bps_hz, 1e-300))


@njit(cache=True)
def interference_penalty_db(interference_w, interference_max_w):
    """W2 (C8): the excess 10 log10(I / I_0) in dB when I > I_0, else 0 [choice]."""
    return np.maximum(0.0, 10.0 * np.log10(np.maximum(interference_w, 1e-300) / interference_max_w))
