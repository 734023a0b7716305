"""Rotary-wing UAV propulsion energy, paper Section III-D (docs/MODEL.md, "UAV energy").

Elementwise functions, usable on scalars and on batched arrays alike.
"""

import numpy as np
from numba import njit

GRAVITY_MPS2 = 9.81


@njit(cache=True)
def propulsion_power_w(speed_mps, blade_profile_w, induced_w, tip_speed_mps,
                       induced_velocity_mps, fuselage_drag_ratio, air_density_kgpm3,
                       rotor_solidity, rotor_area_m2):
    """Propulsion power at horizontal speed v (Zeng, Xu & Zhang 2019; paper Eq. 9).

    P0 (1 + 3 v^2 / U_tip^2)                                  blade profile
    + Pi (sqrt(1 + v^4 / (4 v0^4)) - v^2 / (2 v0^2))^(1/2)    induced
    + 0.5 d0 rho s A v^3                                      parasite
    """
    v2 = speed_mps * speed_mps
    v02 = induced_velocity_mps * induced_velocity_mps
    blade = blade_profile_w * (1.0 + 3.0 * v2 / (tip_speed_mps * tip_speed_mps))
    induced = induced_w * np.sqrt(np.sqrt(1.0 + v2 * v2 / (4.0 * v02 * v02)) - v2 / (2.0 * v02))
    parasite = 0.5 * fuselage_drag_ratio * air_density_kgpm3 * rotor_solidity * rotor_area_m2 * v2 * speed_mps
    return blade + induced + parasite


@njit(cache=True)
def slot_energy_j(propulsion_w, slot_s, mass_kg, flight_speed_mps, previous_flight_speed_mps, climb_m):
    """Energy of one slot (docs/MODEL.md, "UAV energy"):
    P(v_h) dt + 0.5 m (v_f[n]^2 - v_f[n-1]^2) + m g (z[n] - z[n-1]).

    Summed over an episode the kinetic and potential terms telescope into the
    paper's E_U(N); a single slot's energy may be negative.
    """
    kinetic = 0.5 * mass_kg * (flight_speed_mps * flight_speed_mps
                               - previous_flight_speed_mps * previous_flight_speed_mps)
    return propulsion_w * slot_s + kinetic + mass_kg * GRAVITY_MPS2 * climb_m
