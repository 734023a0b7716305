"""The marine user (vessel): a 6-DOF Fossen-style boat on a patrol route (docs/MODEL.md, "The vessel";
paper III-B).

Model (paper Eqs. (vessel-location1), (vessel-location2)), integrated with RK4 sub-steps::

    eta_dot = J(eta) nu
    (M_RB + M_A) nu_dot + C_RB(nu) nu + C_A(nu) nu + D(nu_r) nu_r + g(eta)
        = tau_wind + tau_waves + tau_thrust

* ``eta = [N, E, D, roll, pitch, yaw]`` in the marine NED frame and
  ``nu = [u, v, w, p, q, r]`` in the body frame (x bow, y starboard, z down).
  ``J(eta)`` is the zyx rotation for the linear part and the Euler-rate
  transform for the angular part.
* ``M_RB = diag(m, m, m, I_h, I_h, I_v)`` (CG at the body origin) and a
  diagonal added mass ``M_A = diag(A_i)``, ``A_i = fraction_i * M_RB,ii``.
* ``C_RB(nu) nu = [w x (m v), w x (I w)]`` and, for the diagonal ``M_A``,
  Fossen's ``C_A(nu) nu = [w x (A_1 v), v x (A_1 v) + w x (A_2 w)]`` whose
  ``v x (A_1 v)`` is the Munk moment (``v``: linear, ``w``: angular velocity).
* ``D(nu_r) nu_r``: linear plus quadratic diagonal damping on the velocity
  relative to the water, ``nu_r = nu - [R^T v_current, 0, 0, 0]``. This is
  how the current enters (``tau_current = D(nu) nu - D(nu_r) nu_r``).
* ``g(eta)``: heave stiffness ``rho_w g A_wp`` acting on ``D`` (rotated into
  the body frame), roll ``rho_w g Vol GM_T sin(roll)`` and pitch
  ``rho_w g Vol GM_L sin(pitch)``, with ``Vol = m / rho_w``.
* Waves: a few regular components around the peak period (Pierson-Moskowitz
  weights, significant height ``wave_height_m``), random phases, a random
  dominant direction with a small spread. First order only: heave force
  ``-rho_w g A_wp zeta`` from the elevation ``zeta`` at the vessel, roll and
  pitch moments that tilt the deck towards the local surface slope, small
  Froude-Krylov surge/sway forces ``-c m g grad(zeta)``. No wave yaw moment.
* Wind: mean ``wind_speed_mps`` blowing towards a random direction, plus a
  first-order Gauss-Markov gust on the speed; surge/sway forces
  ``0.5 rho_air C A V_rel |V_rel|``, a yaw moment ``~ sin(2 gamma)`` and a
  heeling moment (lateral force times its lever above the CG).
* Current: constant ``current_speed_mps`` flowing towards a random direction.
* Thrust (autopilot): line-of-sight heading to the current waypoint, yaw-rate
  command ``clip(K_psi * heading_error, +-max_yaw_rate)``, yaw moment =
  proportional on the rate error + damping feed-forward; surge force =
  damping feed-forward at the target speed + proportional on the speed
  error. Sway, heave, roll and pitch are uncontrolled. A waypoint closer
  than the acceptance radius counts as reached; after the last waypoint the
  route loops back to the first (a patrol). The start pose points the bow at
  the first waypoint farther than the acceptance radius (so a first waypoint
  equal to the start is skipped) with surge speed = target, all else at rest.

Output convention (docs/MODEL.md, "World, time and agents"): the world frame
is ENU, ``x = E``, ``y = N``, ``z = -D`` (sea surface ``z = 0``); the world yaw
is measured from ``+x`` counter-clockwise, ``yaw = wrap(pi/2 - psi_ned)`` in
(-pi, pi]. Roll and pitch keep the marine sign convention: roll > 0 is
starboard down, pitch > 0 is bow up. ``u..r`` are the marine body velocities;
``vx, vy, vz`` the ENU velocity. ``ROW_*`` say where each block of a row
starts, ``ETA_*`` and ``NU_*`` name the entries of the integrator's NED / body
state: both are read by name, never by number.

What the compiled integrator reads travels in named tuples (numba takes them as
arguments): `HullModel` (the hull's coefficients), `Patrol` (route and set-points),
`TimeGrid` (slots and RK4 sub-steps) and `Disturbances` (the seeded sea and wind).

Random draws (all from the caller's ``numpy.random.Generator``, always the
same count for a given ``slots, slot_s`` whatever the sea state, so the same
seed with a different wave height gives the same phases and directions), in
order: wave dominant direction, per-component frequency jitter, per-component
direction offsets, per-component phases, wind direction, one standard normal
per sub-step plus one for the gust's initial value, current direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

VESSEL_COLUMNS: tuple[str, ...] = (
    "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad",
    "u_mps", "v_mps", "w_mps", "p_rps", "q_rps", "r_rps",
    "vx_mps", "vy_mps", "vz_mps",
)
"""Columns of a vessel trajectory: pose in world ENU (roll/pitch marine sign),
body velocities (marine body frame), world-frame ENU velocity."""

# Where each block of a trajectory row (VESSEL_COLUMNS) starts.
ROW_POSITION = 0  # x_m, y_m, z_m: world ENU
ROW_ATTITUDE = 3  # roll_rad, pitch_rad (marine signs), yaw_rad (world, from +x)
ROW_BODY_VELOCITY = 6  # u_mps, v_mps, w_mps, p_rps, q_rps, r_rps: marine body frame
ROW_WORLD_VELOCITY = 12  # vx_mps, vy_mps, vz_mps: world ENU
ROW_SIZE = 15

# The integrator's state x = [eta, nu]: NED pose, then marine body velocities.
ETA_NORTH, ETA_EAST, ETA_DOWN, ETA_ROLL, ETA_PITCH, ETA_YAW = range(6)
NU_SURGE, NU_SWAY, NU_HEAVE, NU_ROLL_RATE, NU_PITCH_RATE, NU_YAW_RATE = range(6, 12)
STATE_SIZE = 12


@dataclass(frozen=True)
class HullConstants:
    """Every constant of the vessel model, tuned for the paper's 100 kg boat.

    With the default ``VesselConfig`` (m = 100 kg, I_h = 300, I_v = 150 kg m^2)
    the natural periods are heave 1.25 s, roll 5.0 s, pitch 2.5 s
    (see ``natural_periods_s``).
    """

    rho_water_kgpm3: float = 1025.0
    """Sea-water density rho_w."""
    rho_air_kgpm3: float = 1.225
    """Air density rho_air."""
    gravity_mps2: float = 9.81
    """Gravitational acceleration g."""
    added_mass_fractions: tuple[float, ...] = (0.1, 0.5, 1.0, 0.2, 0.5, 0.3)
    """A_ii / M_RB,ii for surge, sway, heave, roll, pitch, yaw."""
    linear_damping: tuple[float, ...] = (20.0, 80.0, 600.0, 90.0, 460.0, 100.0)
    """Linear damping per DOF, N/(m/s) or N m/(rad/s); heave ~0.3, roll ~0.1, pitch ~0.2 of critical."""
    quadratic_damping: tuple[float, ...] = (30.0, 120.0, 200.0, 20.0, 100.0, 50.0)
    """Quadratic damping per DOF, N/(m/s)^2 or N m/(rad/s)^2."""
    waterplane_area_m2: float = 0.5
    """Waterplane area A_wp; heave stiffness rho_w g A_wp (draft Vol / A_wp ~ 0.2 m)."""
    gm_transverse_m: float = 0.58
    """Transverse metacentric height GM_T (sets the roll period)."""
    gm_longitudinal_m: float = 3.0
    """Longitudinal metacentric height GM_L (sets the pitch period)."""
    wind_area_frontal_m2: float = 0.4
    """Projected frontal area above water, for the surge wind force."""
    wind_area_lateral_m2: float = 0.8
    """Projected lateral area above water, for the sway force and the yaw and heel moments."""
    wind_length_m: float = 2.5
    """Length overall, the lever of the wind yaw moment."""
    wind_coeff_x: float = 0.6
    """Surge wind-force coefficient C_X."""
    wind_coeff_y: float = 0.9
    """Sway wind-force coefficient C_Y."""
    wind_coeff_n: float = 0.1
    """Wind yaw-moment coefficient C_N (moment ~ -C_N sin(2 gamma), gamma the relative wind's angle off the bow)."""
    wind_heel_arm_m: float = 0.3
    """Height of the lateral wind force's centre above the CG (heeling lever)."""
    gust_intensity: float = 0.2
    """Gust standard deviation as a fraction of the mean wind speed."""
    gust_time_constant_s: float = 5.0
    """Correlation time of the first-order Gauss-Markov gust."""
    wave_components: int = 5
    """Number of regular wave components."""
    wave_band: tuple[float, float] = (0.75, 1.6)
    """Frequency band of the components, as multiples of the peak frequency 2 pi / wave_period_s."""
    wave_spread_rad: float = 0.4
    """Standard deviation of each component's direction about the dominant one."""
    wave_horizontal_gain: float = 0.5
    """Surge/sway Froude-Krylov force = -gain * m * g * grad(zeta) (kept small)."""
    acceptance_radius_m: float = 3.0
    """A waypoint closer than this counts as reached."""
    surge_gain_ps: float = 4.0
    """Surge-speed loop gain: thrust += gain * (m + A_11) * (u_d - u)."""
    heading_gain_ps: float = 1.0
    """Yaw-rate command = gain * heading error, then clipped to +-max_yaw_rate."""
    yaw_rate_gain_ps: float = 8.0
    """Yaw-rate loop gain: moment += gain * (I_v + A_66) * (r_d - r)."""
    max_step_s: float = 0.05
    """Largest RK4 sub-step; a slot is split into ceil(slot_s / max_step_s) equal sub-steps."""


HULL = HullConstants()
"""The default hull."""


class HullModel(NamedTuple):
    """A hull's derived coefficients, as the compiled integrator reads them (numba takes NamedTuples)."""

    m_rb: tuple  # diag(M_RB), 6 floats
    m_added: tuple  # diag(M_A), 6 floats
    m_total: tuple  # diag(M_RB + M_A), 6 floats
    d_lin: tuple
    d_quad: tuple
    k_heave: float  # rho_w g A_wp, N/m
    k_roll: float  # rho_w g Vol GM_T, N m/rad
    k_pitch: float  # rho_w g Vol GM_L, N m/rad
    k_wave_horizontal: float  # gain * m * g, N per unit slope
    q_air_x: float  # 0.5 rho_air C_X A_F
    q_air_y: float  # 0.5 rho_air C_Y A_L
    q_air_n: float  # 0.5 rho_air C_N A_L L
    heel_arm: float
    acceptance_radius: float
    surge_gain: float
    heading_gain: float
    yaw_rate_gain: float


def hull_model(mass_kg: float, inertia_h_kgm2: float, inertia_v_kgm2: float,
               hull: HullConstants = HULL) -> HullModel:
    """Mass matrices, damping, stiffnesses and gains of a boat of this mass and inertia."""
    m_rb = (mass_kg, mass_kg, mass_kg, inertia_h_kgm2, inertia_h_kgm2, inertia_v_kgm2)
    m_added = tuple(f * mi for f, mi in zip(hull.added_mass_fractions, m_rb))
    weight = mass_kg * hull.gravity_mps2  # = rho_w g Vol, Vol = m / rho_w
    q_air = 0.5 * hull.rho_air_kgpm3
    return HullModel(
        m_rb=tuple(float(x) for x in m_rb),
        m_added=tuple(float(x) for x in m_added),
        m_total=tuple(float(a + b) for a, b in zip(m_rb, m_added)),
        d_lin=tuple(float(x) for x in hull.linear_damping),
        d_quad=tuple(float(x) for x in hull.quadratic_damping),
        k_heave=hull.rho_water_kgpm3 * hull.gravity_mps2 * hull.waterplane_area_m2,
        k_roll=weight * hull.gm_transverse_m,
        k_pitch=weight * hull.gm_longitudinal_m,
        k_wave_horizontal=hull.wave_horizontal_gain * weight,
        q_air_x=q_air * hull.wind_coeff_x * hull.wind_area_frontal_m2,
        q_air_y=q_air * hull.wind_coeff_y * hull.wind_area_lateral_m2,
        q_air_n=q_air * hull.wind_coeff_n * hull.wind_area_lateral_m2 * hull.wind_length_m,
        heel_arm=hull.wind_heel_arm_m,
        acceptance_radius=hull.acceptance_radius_m,
        surge_gain=hull.surge_gain_ps,
        heading_gain=hull.heading_gain_ps,
        yaw_rate_gain=hull.yaw_rate_gain_ps,
    )


def natural_periods_s(mass_kg: float, inertia_h_kgm2: float, hull: HullConstants = HULL) -> dict[str, float]:
    """Undamped natural periods of heave, roll and pitch, 2 pi sqrt((M_RB + M_A) / stiffness)."""
    model = hull_model(mass_kg, inertia_h_kgm2, inertia_h_kgm2, hull)
    return {
        "heave": 2.0 * math.pi * math.sqrt(model.m_total[2] / model.k_heave),
        "roll": 2.0 * math.pi * math.sqrt(model.m_total[3] / model.k_roll),
        "pitch": 2.0 * math.pi * math.sqrt(model.m_total[4] / model.k_pitch),
    }


# --------------------------------------------------------------------------
# Disturbances, drawn in NumPy from the caller's generator.


class Disturbances(NamedTuple):
    """Seeded environment of one trajectory (NED, SI units)."""

    wave_amplitude_m: np.ndarray  # (K,) component amplitudes
    wave_omega_rps: np.ndarray  # (K,) angular frequencies
    wave_number_pm: np.ndarray  # (K,) deep-water wave numbers omega^2 / g
    wave_direction_rad: np.ndarray  # (K,) propagation directions, from north towards east
    wave_phase_rad: np.ndarray  # (K,)
    wind_direction_rad: float  # direction the wind blows towards, from north towards east
    wind_speed_mps: np.ndarray  # (steps,) mean + gust, held over each sub-step
    current_ne_mps: tuple[float, float]  # current velocity (north, east)


class Patrol(NamedTuple):
    """What the autopilot steers by: the route (NED) and its two set-points."""

    waypoints_ne_m: np.ndarray  # (W, 2) north, east
    first_waypoint: int  # index of the first target (`start_state`)
    surge_speed_mps: float  # target surge speed
    max_yaw_rate_rps: float  # clip of the yaw-rate command


class TimeGrid(NamedTuple):
    """The integration's steps: rows are kept at slot boundaries, each slot split into RK4 sub-steps."""

    slots: int
    substeps: int  # per slot
    dt_s: float  # one sub-step


@numba.njit(cache=True)
def _gauss_markov(first: float, decay: float, scale: float, noise: np.ndarray) -> np.ndarray:
    """x[0] = first, x[k+1] = decay * x[k] + scale * noise[k]; len(noise) + 1 values."""
    out = np.empty(noise.size + 1)
    out[0] = first
    for k in range(noise.size):
        out[k + 1] = decay * out[k] + scale * noise[k]
    return out


def draw_disturbances(
    wind_speed_mps: float,
    current_speed_mps: float,
    wave_height_m: float,
    wave_period_s: float,
    steps: int,
    dt_s: float,
    rng: np.random.Generator,
    hull: HullConstants = HULL,
) -> Disturbances:
    """Draw waves, wind (with one gust value per sub-step) and current; order in the module docstring."""
    n_wave = hull.wave_components
    # Waves: Pierson-Moskowitz-weighted components, one per equal frequency bin.
    dominant = rng.uniform(-math.pi, math.pi)
    jitter = rng.uniform(0.0, 1.0, n_wave)
    spread = rng.normal(0.0, hull.wave_spread_rad, n_wave)
    phase = rng.uniform(0.0, 2.0 * math.pi, n_wave)
    calm_waves = wave_height_m <= 0.0 or wave_period_s <= 0.0
    omega_peak = 1.0 if calm_waves else 2.0 * math.pi / wave_period_s
    edges = np.linspace(hull.wave_band[0], hull.wave_band[1], n_wave + 1)
    omega = omega_peak * (edges[:-1] + jitter * np.diff(edges))
    spectrum = omega ** -5.0 * np.exp(-1.25 * (omega_peak / omega) ** 4)  # PM shape
    m0 = (max(wave_height_m, 0.0) / 4.0) ** 2  # H_s = 4 sqrt(m0)
    amplitude = np.zeros(n_wave) if calm_waves else np.sqrt(2.0 * m0 * spectrum / spectrum.sum())
    # Wind: mean speed towards a random direction plus a stationary Gauss-Markov gust.
    wind_dir = rng.uniform(-math.pi, math.pi)
    sigma = hull.gust_intensity * max(wind_speed_mps, 0.0)
    decay = math.exp(-dt_s / hull.gust_time_constant_s)
    gust_noise = rng.standard_normal(steps + 1)
    gust = _gauss_markov(sigma * gust_noise[0], decay, sigma * math.sqrt(1.0 - decay * decay), gust_noise[1:])
    wind = np.maximum(max(wind_speed_mps, 0.0) + gust[:steps], 0.0)
    # Current: constant, towards a random direction.
    cur_dir = rng.uniform(-math.pi, math.pi)
    cur = max(current_speed_mps, 0.0)
    return Disturbances(
        wave_amplitude_m=amplitude,
        wave_omega_rps=omega,
        wave_number_pm=omega * omega / hull.gravity_mps2,
        wave_direction_rad=dominant + spread,
        wave_phase_rad=phase,
        wind_direction_rad=float(wind_dir),
        wind_speed_mps=wind,
        current_ne_mps=(cur * math.cos(cur_dir), cur * math.sin(cur_dir)),
    )


# --------------------------------------------------------------------------
# Compiled physics. Vectors are tuples of floats (no allocation in the loop).


class _Sea(NamedTuple):
    """The disturbances that hold over a whole trajectory, as `_derivative` reads them (built once
    by `integrate_ned`, which computes the directions' cosines and sines)."""

    wave_amplitude_m: np.ndarray  # (K,)
    wave_omega_rps: np.ndarray  # (K,)
    wave_number_pm: np.ndarray  # (K,)
    wave_cos_direction: np.ndarray  # (K,)
    wave_sin_direction: np.ndarray  # (K,)
    wave_phase_rad: np.ndarray  # (K,)
    current_north_mps: float
    current_east_mps: float


class _Forcing(NamedTuple):
    """What is held over one sub-step: the autopilot's thrust and the wind (NED)."""

    thrust_surge_n: float
    thrust_yaw_nm: float
    wind_north_mps: float
    wind_east_mps: float


@numba.njit(cache=True)
def _rotation(phi, theta, psi):
    """Body-to-NED rotation R(phi, theta, psi) = Rz(psi) Ry(theta) Rx(phi), row-major 9-tuple."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
        sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
        -st, ct * sf, ct * cf,
    )


@numba.njit(cache=True)
def _body_to_ned(rot, x, y, z):
    return (
        rot[0] * x + rot[1] * y + rot[2] * z,
        rot[3] * x + rot[4] * y + rot[5] * z,
        rot[6] * x + rot[7] * y + rot[8] * z,
    )


@numba.njit(cache=True)
def _ned_to_body(rot, x, y, z):
    return (
        rot[0] * x + rot[3] * y + rot[6] * z,
        rot[1] * x + rot[4] * y + rot[7] * z,
        rot[2] * x + rot[5] * y + rot[8] * z,
    )


@numba.njit(cache=True)
def _euler_rates(phi, theta, p, q, r):
    """Angular part of J(eta): (phi_dot, theta_dot, psi_dot) from body rates."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return (p + (q * sf + r * cf) * tt, q * cf - r * sf, (q * sf + r * cf) / ct)


@numba.njit(cache=True)
def _coriolis_rigid_body(nu, m_rb):
    """C_RB(nu) nu for the CG at the origin: [w x (m v), w x (I w)]."""
    u, v, w, p, q, r = nu
    m, ix, iy, iz = m_rb[0], m_rb[3], m_rb[4], m_rb[5]
    return (
        m * (q * w - r * v), m * (r * u - p * w), m * (p * v - q * u),
        (iz - iy) * q * r, (ix - iz) * r * p, (iy - ix) * p * q,
    )


@numba.njit(cache=True)
def _coriolis_added_mass(nu, a):
    """Fossen's C_A(nu) nu for diagonal M_A: [w x (A1 v), v x (A1 v) + w x (A2 w)] (v x (A1 v): Munk)."""
    u, v, w, p, q, r = nu
    return (
        q * a[2] * w - r * a[1] * v,
        r * a[0] * u - p * a[2] * w,
        p * a[1] * v - q * a[0] * u,
        (a[2] - a[1]) * v * w + (a[5] - a[4]) * q * r,
        (a[0] - a[2]) * u * w + (a[3] - a[5]) * r * p,
        (a[1] - a[0]) * u * v + (a[4] - a[3]) * p * q,
    )


@numba.njit(cache=True)
def _damping(nu_r, d_lin, d_quad):
    """D(nu_r) nu_r, linear + quadratic diagonal."""
    return (
        (d_lin[0] + d_quad[0] * abs(nu_r[0])) * nu_r[0],
        (d_lin[1] + d_quad[1] * abs(nu_r[1])) * nu_r[1],
        (d_lin[2] + d_quad[2] * abs(nu_r[2])) * nu_r[2],
        (d_lin[3] + d_quad[3] * abs(nu_r[3])) * nu_r[3],
        (d_lin[4] + d_quad[4] * abs(nu_r[4])) * nu_r[4],
        (d_lin[5] + d_quad[5] * abs(nu_r[5])) * nu_r[5],
    )


@numba.njit(cache=True)
def _restoring(rot, down, phi, theta, model):
    """g(eta): heave stiffness on D rotated into the body frame; roll GM_T sin(phi), pitch GM_L sin(theta)."""
    fz = model.k_heave * down
    return (
        rot[6] * fz, rot[7] * fz, rot[8] * fz,
        model.k_roll * math.sin(phi), model.k_pitch * math.sin(theta), 0.0,
    )


@numba.njit(cache=True)
def _wave_elevation(north, east, t, sea):
    """Elevation zeta (up, m) and its gradient (d zeta / dN, d zeta / dE) at a point."""
    amp, omega, wavenumber = sea.wave_amplitude_m, sea.wave_omega_rps, sea.wave_number_pm
    cos_dir, sin_dir = sea.wave_cos_direction, sea.wave_sin_direction
    zeta = 0.0
    d_north = 0.0
    d_east = 0.0
    for i in range(amp.size):
        chi = omega[i] * t - wavenumber[i] * (north * cos_dir[i] + east * sin_dir[i]) + sea.wave_phase_rad[i]
        zeta += amp[i] * math.cos(chi)
        slope = amp[i] * wavenumber[i] * math.sin(chi)
        d_north += slope * cos_dir[i]
        d_east += slope * sin_dir[i]
    return zeta, d_north, d_east


@numba.njit(cache=True)
def _wave_force(rot, psi, zeta, d_north, d_east, model):
    """First-order tau_waves: heave from the elevation, roll/pitch from the slope, small surge/sway."""
    fx, fy, fz = _ned_to_body(
        rot, -model.k_wave_horizontal * d_north, -model.k_wave_horizontal * d_east, -model.k_heave * zeta
    )
    slope_bow = d_north * math.cos(psi) + d_east * math.sin(psi)  # surface rises towards the bow
    slope_starboard = -d_north * math.sin(psi) + d_east * math.cos(psi)
    # The deck is pulled parallel to the surface: bow up (pitch > 0), starboard up (roll < 0).
    return (fx, fy, fz, -model.k_roll * slope_starboard, model.k_pitch * slope_bow, 0.0)


@numba.njit(cache=True)
def _wind_force(rot, u, v, wind_north, wind_east, model):
    """tau_wind from the relative wind 0.5 rho_air C A V_rel |V_rel| (surge, sway, heel, yaw)."""
    wx, wy, _ = _ned_to_body(rot, wind_north, wind_east, 0.0)
    u_rel = wx - u
    v_rel = wy - v
    fx = model.q_air_x * u_rel * abs(u_rel)
    fy = model.q_air_y * v_rel * abs(v_rel)
    gamma = math.atan2(-v_rel, -u_rel)  # angle the relative wind comes from, off the bow
    yaw = -model.q_air_n * (u_rel * u_rel + v_rel * v_rel) * math.sin(2.0 * gamma)
    return (fx, fy, 0.0, model.heel_arm * fy, 0.0, yaw)


@numba.njit(cache=True)
def _wrap(angle):
    """Wrap to (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


@numba.njit(cache=True)
def _autopilot(x, wp_north, wp_east, patrol, model):
    """tau_thrust = (surge force, yaw moment): damping feed-forward + proportional, LOS heading."""
    u, r = x[NU_SURGE], x[NU_YAW_RATE]
    surge_speed, max_yaw_rate = patrol.surge_speed_mps, patrol.max_yaw_rate_rps
    surge = (model.d_lin[0] + model.d_quad[0] * abs(surge_speed)) * surge_speed
    surge += model.surge_gain * model.m_total[0] * (surge_speed - u)
    heading = math.atan2(wp_east - x[ETA_EAST], wp_north - x[ETA_NORTH])
    rate_cmd = model.heading_gain * _wrap(heading - x[ETA_YAW])
    rate_cmd = min(max(rate_cmd, -max_yaw_rate), max_yaw_rate)
    yaw = (model.d_lin[5] + model.d_quad[5] * abs(rate_cmd)) * rate_cmd
    yaw += model.yaw_rate_gain * model.m_total[5] * (rate_cmd - r)
    return surge, yaw


@numba.njit(cache=True)
def _derivative(x, t, forcing, sea, model, out):
    """out = d/dt [eta, nu] for the state x = [eta, nu] (NED / body) at time t (s)."""
    phi, theta, psi = x[ETA_ROLL], x[ETA_PITCH], x[ETA_YAW]
    u, v, w = x[NU_SURGE], x[NU_SWAY], x[NU_HEAVE]
    p, q, r = x[NU_ROLL_RATE], x[NU_PITCH_RATE], x[NU_YAW_RATE]
    rot = _rotation(phi, theta, psi)
    # Kinematics, eta_dot = J(eta) nu.
    out[ETA_NORTH], out[ETA_EAST], out[ETA_DOWN] = _body_to_ned(rot, u, v, w)
    out[ETA_ROLL], out[ETA_PITCH], out[ETA_YAW] = _euler_rates(phi, theta, p, q, r)
    # Kinetics.
    nu = (u, v, w, p, q, r)
    c_rb = _coriolis_rigid_body(nu, model.m_rb)
    c_a = _coriolis_added_mass(nu, model.m_added)
    cu, cv, cw = _ned_to_body(rot, sea.current_north_mps, sea.current_east_mps, 0.0)
    damp = _damping((u - cu, v - cv, w - cw, p, q, r), model.d_lin, model.d_quad)
    rest = _restoring(rot, x[ETA_DOWN], phi, theta, model)
    zeta, d_north, d_east = _wave_elevation(x[ETA_NORTH], x[ETA_EAST], t, sea)
    wave = _wave_force(rot, psi, zeta, d_north, d_east, model)
    wind = _wind_force(rot, u, v, forcing.wind_north_mps, forcing.wind_east_mps, model)
    thrust = (forcing.thrust_surge_n, 0.0, 0.0, 0.0, 0.0, forcing.thrust_yaw_nm)
    for i in range(6):
        tau = wind[i] + wave[i] + thrust[i]
        out[NU_SURGE + i] = (tau - c_rb[i] - c_a[i] - damp[i] - rest[i]) / model.m_total[i]


@numba.njit(cache=True)
def integrate_ned(state0, patrol, model, grid, disturbances):
    """RK4-integrate one trajectory from the state ``state0`` = [eta, nu] (NED / body) along
    `patrol` (a `Patrol`) on `grid` (a `TimeGrid`) under `disturbances` (`Disturbances`, with
    one wind speed per sub-step); returns (slots + 1, 12) [eta, nu] at slot boundaries.

    The thrust and the wind are held over each sub-step.
    """
    out = np.empty((grid.slots + 1, STATE_SIZE))
    x = state0.copy()
    out[0] = x
    k1, k2, k3, k4 = np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    tmp = np.empty(STATE_SIZE)
    direction = disturbances.wave_direction_rad
    sea = _Sea(disturbances.wave_amplitude_m, disturbances.wave_omega_rps, disturbances.wave_number_pm,
               np.cos(direction), np.sin(direction), disturbances.wave_phase_rad,
               disturbances.current_ne_mps[0], disturbances.current_ne_mps[1])
    wind_speed = disturbances.wind_speed_mps
    wind_cos, wind_sin = math.cos(disturbances.wind_direction_rad), math.sin(disturbances.wind_direction_rad)
    waypoints_ne = patrol.waypoints_ne_m
    n_wp = waypoints_ne.shape[0]
    wp = patrol.first_waypoint
    radius2 = model.acceptance_radius * model.acceptance_radius
    dt = grid.dt_s
    step = 0
    for n in range(grid.slots):
        for _ in range(grid.substeps):
            t = step * dt
            dn, de = waypoints_ne[wp, 0] - x[ETA_NORTH], waypoints_ne[wp, 1] - x[ETA_EAST]
            if dn * dn + de * de < radius2:
                wp = (wp + 1) % n_wp  # patrol: after the last waypoint, back to the first
            tau_s, tau_y = _autopilot(x, waypoints_ne[wp, 0], waypoints_ne[wp, 1], patrol, model)
            forcing = _Forcing(tau_s, tau_y, wind_speed[step] * wind_cos, wind_speed[step] * wind_sin)
            _derivative(x, t, forcing, sea, model, k1)
            for i in range(STATE_SIZE):
                tmp[i] = x[i] + 0.5 * dt * k1[i]
            _derivative(tmp, t + 0.5 * dt, forcing, sea, model, k2)
            for i in range(STATE_SIZE):
                tmp[i] = x[i] + 0.5 * dt * k2[i]
            _derivative(tmp, t + 0.5 * dt, forcing, sea, model, k3)
            for i in range(STATE_SIZE):
                tmp[i] = x[i] + dt * k3[i]
            _derivative(tmp, t + dt, forcing, sea, model, k4)
            for i in range(STATE_SIZE):
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            step += 1
        out[n + 1] = x
    return out


@numba.njit(cache=True)
def ned_to_world_rows(states):
    """(T, 12) [eta, nu] NED/body -> (T, 15) rows in VESSEL_COLUMNS order (ENU pose and velocity)."""
    rows = np.empty((states.shape[0], ROW_SIZE))
    for n in range(states.shape[0]):
        s = states[n]
        rot = _rotation(s[ETA_ROLL], s[ETA_PITCH], s[ETA_YAW])
        vn, ve, vd = _body_to_ned(rot, s[NU_SURGE], s[NU_SWAY], s[NU_HEAVE])
        row = rows[n]
        row[ROW_POSITION], row[ROW_POSITION + 1], row[ROW_POSITION + 2] = s[ETA_EAST], s[ETA_NORTH], -s[ETA_DOWN]
        row[ROW_ATTITUDE], row[ROW_ATTITUDE + 1] = s[ETA_ROLL], s[ETA_PITCH]
        row[ROW_ATTITUDE + 2] = _wrap(0.5 * math.pi - s[ETA_YAW])
        for i in range(6):
            row[ROW_BODY_VELOCITY + i] = s[NU_SURGE + i]
        row[ROW_WORLD_VELOCITY], row[ROW_WORLD_VELOCITY + 1], row[ROW_WORLD_VELOCITY + 2] = ve, vn, -vd
    return rows


# --------------------------------------------------------------------------
# Public entry points.


def start_state(start_enu, route_enu, surge_speed_mps: float, hull: HullConstants = HULL):
    """Initial NED state, route in NED and the first target waypoint's index.

    The bow points at the first waypoint farther than the acceptance radius
    from the start; surge speed = target, everything else at rest and level.
    """
    route_ne = np.array([[float(y), float(x)] for x, y in route_enu], dtype=np.float64).reshape(-1, 2)
    north, east, down = float(start_enu[1]), float(start_enu[0]), -float(start_enu[2])
    dist = np.hypot(route_ne[:, 0] - north, route_ne[:, 1] - east)
    far = np.flatnonzero(dist >= hull.acceptance_radius_m)
    if far.size == 0:
        raise ValueError(
            f"vessel route needs a waypoint at least {hull.acceptance_radius_m} m from the start"
        )
    wp0 = int(far[0])
    psi = math.atan2(route_ne[wp0, 1] - east, route_ne[wp0, 0] - north)
    state = np.zeros(STATE_SIZE)
    state[ETA_NORTH], state[ETA_EAST], state[ETA_DOWN] = north, east, down
    state[ETA_YAW] = psi
    state[NU_SURGE] = surge_speed_mps
    return state, route_ne, wp0


def _substeps(slot_s: float, hull: HullConstants) -> int:
    return max(1, math.ceil(slot_s / hull.max_step_s - 1e-9))


def _simulate(vessel, slots, slot_s, rng, model, state0, route_ne, wp0, hull):
    substeps = _substeps(slot_s, hull)
    grid = TimeGrid(int(slots), substeps, slot_s / substeps)
    patrol = Patrol(route_ne, wp0, float(vessel.surge_speed_mps), float(vessel.max_yaw_rate_rps))
    sea = vessel.sea_state
    dist = draw_disturbances(
        sea.wind_speed_mps, sea.current_speed_mps, sea.wave_height_m, sea.wave_period_s,
        grid.slots * grid.substeps, grid.dt_s, rng, hull,
    )
    return ned_to_world_rows(integrate_ned(state0, patrol, model, grid, dist))


def simulate_vessel(vessel, slots: int, slot_s: float, rng: np.random.Generator,
                    hull: HullConstants = HULL) -> np.ndarray:
    """(slots + 1, 15) float64 in VESSEL_COLUMNS order; row n is the state at slot n.

    Row 0 is the start: ``vessel.start``, level, at rest apart from the surge
    speed, bow towards the first waypoint farther than the acceptance radius.
    ``vessel`` is a VesselConfig-like object; every random number comes from
    ``rng`` (order in the module docstring).
    """
    model = hull_model(vessel.mass_kg, vessel.inertia_h_kgm2, vessel.inertia_v_kgm2, hull)
    state0, route_ne, wp0 = start_state(vessel.start, vessel.route, vessel.surge_speed_mps, hull)
    return _simulate(vessel, slots, slot_s, rng, model, state0, route_ne, wp0, hull)


def bank_rng(seed: int, k: int) -> np.random.Generator:
    """The generator of trajectory ``k`` of ``vessel_bank(..., seed)`` (= SeedSequence(seed).spawn(size)[k])."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))


def vessel_bank(vessel, slots: int, slot_s: float, size: int, seed: int,
                hull: HullConstants = HULL) -> np.ndarray:
    """(size, slots + 1, 15) float64: trajectory k is ``simulate_vessel(vessel, slots, slot_s, bank_rng(seed, k))``."""
    model = hull_model(vessel.mass_kg, vessel.inertia_h_kgm2, vessel.inertia_v_kgm2, hull)
    state0, route_ne, wp0 = start_state(vessel.start, vessel.route, vessel.surge_speed_mps, hull)
    bank = np.empty((size, slots + 1, ROW_SIZE))
    for k in range(size):
        bank[k] = _simulate(vessel, slots, slot_s, bank_rng(seed, k), model, state0, route_ne, wp0, hull)
    return bank
