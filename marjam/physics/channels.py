"""Channels and rates of paper Section III-C (docs/MODEL.md, "Channels and rates").

Every function is elementwise: call it with scalars (as the compiled step
kernel does) or with arrays of any leading batch shape.  Powers are in W,
losses in dB, distances in m, rates in bit/s/Hz.
"""

import numpy as np
from numba import njit

SPEED_OF_LIGHT_MPS = 299_792_458.0
MIN_DISTANCE_M = 1.0  # [choice] every path-loss formula floors the distance here
DBM_FLOOR = -300.0  # reported dBm of zero power


@njit(cache=True)
def dbm_to_w(power_dbm):
    return 10.0 ** ((power_dbm - 30.0) / 10.0)


@njit(cache=True)
def w_to_dbm(power_w):
    """dBm of a power in W, floored at -300 dBm so that 0 W stays finite."""
    return np.maximum(10.0 * np.log10(np.maximum(power_w, 1e-300)) + 30.0, DBM_FLOOR)


@njit(cache=True)
def u2v_path_loss_db(distance_m, ref_distance_m, exponent_index, offset_db, shadow_db):
    """U2V path loss (paper Eq. 3): 10 I_r log10(d / d_r) + shadowing + P_d."""
    d = np.maximum(distance_m, MIN_DISTANCE_M)
    return 10.0 * exponent_index * np.log10(d / ref_distance_m) + shadow_db + offset_db


@njit(cache=True)
def rician_power_gain(rician_k, h_re, h_im):
    """|sqrt(K/(1+K)) + sqrt(1/(1+K)) h|^2 for h = (h_re + j h_im) / sqrt(2), h_re, h_im ~ N(0, 1).

    The small-scale part of the U2V composite channel (paper Eq. 4); its mean is 1.
    """
    los = np.sqrt(rician_k / (1.0 + rician_k))
    nlos = np.sqrt(0.5 / (1.0 + rician_k))
    return (los + nlos * h_re) ** 2 + (nlos * h_im) ** 2


@njit(cache=True)
def free_space_loss_db(distance_m, carrier_hz):
    """U2U free-space loss 20 log10(4 pi d f / c) [choice: the physical law, docs/MODEL.md,
    "Channels and rates"]."""
    d = np.maximum(distance_m, MIN_DISTANCE_M)
    return 20.0 * np.log10(4.0 * np.pi * d * carrier_hz / SPEED_OF_LIGHT_MPS)


@njit(cache=True)
def free_space_gain(distance_m, carrier_hz):
    """10^(-free_space_loss_db / 10) = (c / (4 pi d f))^2, without the round trip through dB."""
    wavelength_ratio = SPEED_OF_LIGHT_MPS / (4.0 * np.pi * np.maximum(distance_m, MIN_DISTANCE_M) * carrier_hz)
    return wavelength_ratio * wavelength_ratio


@njit(cache=True)
def loss_db_to_gain(loss_db):
    """Linear power gain beta = 10^(-PL / 10) of a loss in dB."""
    return 10.0 ** (-loss_db / 10.0)


@njit(cache=True)
def rate_bps_hz(signal_w, interference_w, noise_w):
    """Achievable rate log2(1 + S / (I + sigma^2)) (paper Eqs. 6 and 7)."""
    return np.log2(1.0 + signal_w / (interference_w + noise_w))


@njit(cache=True)
def clipped_secrecy_bps_hz(rate_mu_bps_hz, rate_eve_bps_hz):
    """[R_M - R_E]^+ (paper Eq. 8), one Eve.  `fmax` rather than `maximum`: on torch its
    gradient at R_M = R_E is the clip's own, 1 (torch's `maximum` halves it there)."""
    return np.fmax(rate_mu_bps_hz - rate_eve_bps_hz, 0.0)
