"""UAV actions and hard constraints C1-C4, C6, C7 (docs/MODEL.md, "Actions and hard constraints").

An action is ``[dx, dy, dz, p]`` in [-1, 1]^4.  Elementwise functions,
usable on scalars and on batched arrays alike.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def norm_clip_scale(norm, max_norm, gain):
    """The factor that clips a vector of length `norm` to length `max_norm`, then multiplies it
    by `gain`: gain min(1, max_norm / norm), computed as gain max_norm / max(norm, max_norm)
    (a zero vector, or a zero `max_norm`, gets a finite factor)."""
    return gain * max_norm / np.maximum(np.maximum(norm, max_norm), 1e-300)


@njit(cache=True)
def horizontal_displacement_m(dx, dy, max_speed_h_mps, slot_s):
    """(dx, dy) * v_h_max * slot_s with its norm clipped to v_h_max * slot_s [choice]."""
    scale = norm_clip_scale(np.sqrt(dx * dx + dy * dy), 1.0, max_speed_h_mps * slot_s)
    return dx * scale, dy * scale


@njit(cache=True)
def vertical_displacement_m(dz, max_speed_v_mps, slot_s):
    """dz * v_v_max * slot_s [choice]."""
    return dz * max_speed_v_mps * slot_s


@njit(cache=True)
def clip_to_box(coordinate_m, low_m, high_m):
    """C1, C3: a UAV asked to leave its box stays on its boundary."""
    return np.minimum(np.maximum(coordinate_m, low_m), high_m)


@njit(cache=True)
def transmit_power_w(p, p_min_w, p_max_w, budget_left_w):
    """C6, C7: map p in [-1, 1] onto [P_min, P_max], then cap at the remaining budget."""
    requested = p_min_w + (p + 1.0) * 0.5 * (p_max_w - p_min_w)
    return np.minimum(requested, np.maximum(budget_left_w, 0.0))


def power_action_for(power, p_min, p_max):
    """The action p in [-1, 1] that asks for `power` (`transmit_power_w`'s map onto
    [P_min, P_max] inverted, clipped), elementwise; powers and bounds in one unit.  -1 when
    P_max == P_min (every p then maps to the same power)."""
    if p_max == p_min:
        return np.full(np.shape(power), -1.0)
    return np.clip(2.0 * (power - p_min) / (p_max - p_min) - 1.0, -1.0, 1.0)


def power_action(constraints, power_mw):
    """The action p in [-1, 1] that asks for `power_mw` of a scenario's `constraints` (`power_action_for`)."""
    return float(power_action_for(power_mw, constraints.p_min_mw, constraints.p_max_mw))
