"""One slot's outcome: received powers, rates, secrecy over the Eves and the reward's terms
(paper Sections III-C and V-A; docs/MODEL.md, "Channels and rates" and "Reward and penalties"),
composed once.

`slot_outcome` is what the step kernel (`marjam.sim.kernel`, one copy at a time, on scalars)
and the offline upper bound (`marjam.analysis.upper_bound`, every slot of an episode at once,
on torch tensors through `marjam.physics.autograd.on_namespace`) both call, so the two cannot
drift apart.  It is written for both: elementwise arithmetic on ``x[at, ...]`` entries, loops
over the UAVs and the Eves, and only ``np`` calls that torch's namespace has.
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from .channels import clipped_secrecy_bps_hz, rate_bps_hz
from .reward import interference_penalty_db, rate_penalty

__all__ = ["SlotConstants", "SlotOutcome", "slot_outcome"]


class SlotConstants(NamedTuple):
    """The scenario's numbers a slot's outcome depends on: what `slot_outcome` reads from its
    `constants` (any named tuple with these fields; the kernel's `Params` has them all)."""

    antenna_gain: float  # G_A = G_B, linear (not dBi)
    noise_w: float  # sigma^2
    r_min_bps_hz: float  # R_min of C5
    interference_max_w: float  # I_0 of C8
    w_secrecy: float  # w1
    w_energy: float  # w2
    mu_secrecy: float  # mu1, per bit/s/Hz
    mu_energy: float  # mu2, per J
    mu_rate_penalty: float  # mu3, on W1
    mu_interference_penalty: float  # mu4, on W2 (per dB)


class SlotOutcome(NamedTuple):
    """What `slot_outcome` returns, each of the shape of ``power_w[at, 0]``."""

    rate_mu: object  # R_M, bit/s/Hz
    secrecy_unclipped: object  # min_m (R_M - R_Em)
    secrecy: object  # C_s = min_m [R_M - R_Em]^+
    interference_w: object  # total jammer power received at the MU, W
    rate_violated: object  # C5 broken: R_M <= R_min
    interference_violated: object  # C8 broken: I > I_0
    secrecy_term: object  # w1 mu1 C_s
    energy_term: object  # -w2 mu2 sum_uav E
    rate_term: object  # -mu3 W1
    interference_term: object  # -mu4 W2
    reward: object  # the sum of the four terms


@njit(cache=True, inline="always")
def slot_outcome(at, power_w, u2v_gain, u2u_gain, energy_j, constants, rate_eve_out, secrecy_eve_out):
    """The rates, secrecy and reward of one slot from its transmit powers and link gains.

    ``at`` selects the slot(s) in every array: the kernel passes its copy's index, the upper
    bound ``...`` (every slot at once, and its Eves as a batch axis of their own, so that it
    gets each Eve's secrecy).  ``power_w[at, u]``: W transmitted by UAV u (Alice is
    u = 0, the jammers follow); ``u2v_gain[at, u]``: |C|^2 from UAV u to the MU (path loss,
    shadowing and fading); ``u2u_gain[at, u, m]``: beta from UAV u to Eve m; ``energy_j``:
    every UAV's energy of the slot, summed, J; ``constants``: `SlotConstants`' fields.  Writes each
    Eve's rate R_Em into ``rate_eve_out[at, m]`` and R_M - R_Em into ``secrecy_eve_out[at, m]``;
    returns a `SlotOutcome`.

    C_s is taken against the Eve with the highest rate, ``[R_M - max_m R_Em]^+``: the same
    number as ``min_m [R_M - R_Em]^+`` (rounding is monotonic), with one clip.
    """
    c = constants
    n_uavs, n_eves = u2u_gain.shape[-2], u2u_gain.shape[-1]
    # received powers (docs/MODEL.md, "Channels and rates"): Alice's signal, and every jammer's
    # power summed, at the MU ...
    signal_mu = power_w[at, 0] * c.antenna_gain * u2v_gain[at, 0]
    jam_mu = 0.0
    for u in range(1, n_uavs):
        jam_mu = jam_mu + power_w[at, u] * c.antenna_gain * u2v_gain[at, u]
    rate_mu = rate_bps_hz(signal_mu, jam_mu, c.noise_w)
    # ... and at each Eve; secrecy against the best-placed Eve
    worst_rate_eve = -np.inf
    for m in range(n_eves):
        signal_eve = power_w[at, 0] * c.antenna_gain * u2u_gain[at, 0, m]
        jam_eve = 0.0
        for u in range(1, n_uavs):
            jam_eve = jam_eve + power_w[at, u] * c.antenna_gain * u2u_gain[at, u, m]
        rate_eve = rate_bps_hz(signal_eve, jam_eve, c.noise_w)
        rate_eve_out[at, m] = rate_eve
        secrecy_eve_out[at, m] = rate_mu - rate_eve
        worst_rate_eve = rate_eve if m == 0 else np.maximum(worst_rate_eve, rate_eve)
    secrecy = clipped_secrecy_bps_hz(rate_mu, worst_rate_eve)
    # penalties (C5, C8) and the reward's weighted terms (docs/MODEL.md, "Reward and penalties")
    secrecy_term = c.w_secrecy * c.mu_secrecy * secrecy
    energy_term = -c.w_energy * c.mu_energy * energy_j
    rate_term = -c.mu_rate_penalty * rate_penalty(rate_mu, c.r_min_bps_hz)
    interference_term = -c.mu_interference_penalty * interference_penalty_db(jam_mu, c.interference_max_w)
    return SlotOutcome(rate_mu, rate_mu - worst_rate_eve, secrecy, jam_mu, rate_mu <= c.r_min_bps_hz,
                       jam_mu > c.interference_max_w, secrecy_term, energy_term, rate_term, interference_term,
                       secrecy_term + energy_term + rate_term + interference_term)
