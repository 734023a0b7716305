# The paper's base case (docs/MODEL.md, "World, time and agents"): Alice relays to the vessel,
# one jammer (J = 1) against one Eve (M = 1) that flies towards the vessel.
name: approach
seed: 0
jamming: true
time:        {slots: 100, slot_s: 1.0}
channel:
  carrier_hz: 2.4e9
  noise_dbm: -107
  antenna_gain_dbi: 8
  u2v: {ref_distance_m: 2600, exponent_index: 1.5, offset_db: 116.7,
        shadowing_std_db: 2.0, rician_k: 31.3, small_scale_fading: true}
constraints:
  p_min_mw: 0
  p_max_mw: 4
  p_total_mw: 400
  r_min: 0.0014
  interference_max_dbm: -74
  eve_min_distance_to_alice_m: 30
reward: {w_secrecy: 0.6, w_energy: 0.4, mu_secrecy: 1, mu_energy: 1.0e-3,
         mu_rate_penalty: 10, mu_interference_penalty: 1}
uav:   {mass_kg: 2, max_speed_h_mps: 20, max_speed_v_mps: 5}
alice: {box: {min: [100, 100, 50], max: [200, 200, 70]}, start: random}
bobs:
  - {box: {min: [200, 400, 50], max: [300, 500, 70]}, start: random}
vessel:
  start: [150, 300, 0]
  route: [[150, 300], [250, 300]]
  surge_speed_mps: 1.0
  max_yaw_rate_rps: 0.5
  sea_state: {wind_speed_mps: 5, current_speed_mps: 0.3, wave_height_m: 0.5, wave_period_s: 6}
eves:
  - {pattern: approach, start: [240, 440, 60], speed_mps: 1.5, altitude_m: [50, 70]}
observation: {eve_detect_prob: 0.8, eve_position_noise_m: 1.0, history: 10}
