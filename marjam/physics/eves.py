"""Eavesdropper motion (journal version of paper Section III-A;
docs/MODEL.md, "Eves: motion, observation and prediction").

Speed and heading each follow a Gauss-Markov process; the pattern sets the
heading's asymptotic mean.  Elementwise helpers work on scalars and batched
arrays; the two that branch per Eve (`mean_heading_rad`,
`push_out_horizontally`) are scalar, called per Eve by the step kernel.
"""

import numpy as np
from numba import njit

APPROACH, RETREAT, RANDOM_WALK, STATIC, WAYPOINTS = 0, 1, 2, 3, 4
PATTERN_CODES = {"approach": APPROACH, "retreat": RETREAT, "random_walk": RANDOM_WALK,
                 "static": STATIC, "waypoints": WAYPOINTS}


@njit(cache=True)
def wrap_angle_rad(angle_rad):
    """Wrap to (-pi, pi]."""
    return np.pi - (np.pi - angle_rad) % (2.0 * np.pi)


@njit(cache=True)
def gauss_markov(previous, mean, memory, std, standard_normal):
    """x[n] = l_g x[n-1] + (1 - l_g) xi + sqrt(1 - l_g^2) J[n-1], J ~ N(0, std^2)."""
    return memory * previous + (1.0 - memory) * mean + np.sqrt(1.0 - memory * memory) * std * standard_normal


@njit(cache=True)
def next_heading_rad(previous_rad, mean_rad, memory, std_rad, standard_normal):
    """Gauss-Markov heading whose mean is taken on the same branch as the previous heading."""
    mean_near = previous_rad + wrap_angle_rad(mean_rad - previous_rad)
    return wrap_angle_rad(gauss_markov(previous_rad, mean_near, memory, std_rad, standard_normal))


@njit(cache=True)
def mean_heading_rad(pattern, x_m, y_m, target_x_m, target_y_m, fixed_heading_rad):
    """Heading mean of a pattern (scalar): towards the target (the MU for `approach`,
    the current waypoint for `waypoints`), away from it for `retreat`, fixed for
    `random_walk` and `static`."""
    if pattern == RANDOM_WALK or pattern == STATIC:
        return fixed_heading_rad
    towards = np.arctan2(target_y_m - y_m, target_x_m - x_m)
    if pattern == RETREAT:
        return wrap_angle_rad(towards + np.pi)
    return towards


@njit(cache=True)
def push_out_horizontally(x_m, y_m, z_m, alice_x_m, alice_y_m, alice_z_m, min_distance_m):
    """The security constraint (scalar): an Eve closer than `min_distance_m` to Alice is
    pushed out radially, in the horizontal plane so that it keeps its altitude band,
    to exactly that distance.  Returns the new (x, y).  The step kernel then clips the
    Eve to its area, which wins: the distance holds wherever Alice's box lies at least
    `min_distance_m` inside the Eve's area (as in every shipped scenario)."""
    rx = x_m - alice_x_m
    ry = y_m - alice_y_m
    rz = z_m - alice_z_m
    if rx * rx + ry * ry + rz * rz >= min_distance_m * min_distance_m:
        return x_m, y_m
    needed_h = np.sqrt(max(min_distance_m * min_distance_m - rz * rz, 0.0))
    h = np.sqrt(rx * rx + ry * ry)
    if h == 0.0:  # directly above or below Alice: any direction is radial
        rx, h = 1.0, 1.0
    return alice_x_m + rx / h * needed_h, alice_y_m + ry / h * needed_h
