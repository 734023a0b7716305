"""Episodes in the rerun viewer: the 3D scene, the links and the metrics, slot by slot.

`EpisodeLogger.log_row(episode, index, row)` logs row `row` of an `Episode`
(`marjam.episodes`): called with each new row while an evaluation records
(live), or for every row of a stored episode (a replay), so both give the same
recording.  Entities (metres, the scenario's frame, z up):

- ``world/sea`` (the sea surface), ``world/boxes/<uav>`` (each UAV's flight box): static;
- ``world/vessel``: the MU's vessel, a box posed by its roll, pitch and yaw;
- ``world/<agent>`` for ``alice``, ``bob_j``, ``eve_m``: a labelled point; its
  ``/trail`` child the path flown so far;
- ``world/eve_m/estimate``: the Eve's estimate, coloured and labelled by kind
  (observed this slot, predicted by the LSTM, last observation held), cleared
  when there is none;
- ``world/links/data`` (Alice -> MU) and ``world/links/<bob>`` (the jammer to
  every Eve): arrows and lines whose width grows with the transmit power;
- ``plots/...``: secrecy rate (total and per Eve), MU and Eve rates, each UAV's
  power and remaining budget, the propulsion energy per slot and the reward.

Timelines: ``slot``, and ``episode`` (the episode's index among those logged).
`open_recording` connects a recording to where it goes: a spawned viewer, an
``.rrd`` file, a served gRPC stream with the web viewer, or a running viewer.
"""

import os
import shutil
import sys
import time
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .episodes import ESTIMATE_KINDS, HELD, NO_ESTIMATE, OBSERVED, PREDICTED
from .layout import world_bounds
from .scenario import scenario_from_dict

SINKS = ("spawn", "save", "serve", "connect")
WEB_PORT = 9090
"""Port of the web viewer `serve` starts (rerun's default); its gRPC stream is on rerun's 9876."""
COLOURS = {"alice": (40, 170, 90), "vessel": (60, 90, 200),
           "sea": (20, 70, 140, 90)}
ESTIMATE_COLOURS = {OBSERVED: (255, 120, 200), PREDICTED: (160, 60, 230), HELD: (150, 150, 150)}
VESSEL_HALF_SIZES_M = (4.0, 1.5, 0.8)
"""Half length, beam and height of the vessel's box: drawn a little larger than a 100 kg craft so
it shows at the scene's hundreds of metres."""
LINK_RADIUS_M = (0.3, 3.0)
"""Line radius at zero and at full transmit power (P_max)."""


def blueprint(scenario):
    """The 3D view beside the plots: secrecy, rates, powers and budgets, energy and reward.  The
    camera looks at the UAVs' boxes from above one corner, far enough to see them all."""
    boxes = [np.asarray(b, float) for uav in (scenario.alice, *scenario.bobs) for b in (uav.box.min, uav.box.max)]
    boxes += [np.array([*e.area.min, 0.0]) for e in scenario.eves] + [np.array([*e.area.max, 0.0]) for e in scenario.eves]
    low, high = np.min(boxes, axis=0), np.max(boxes, axis=0)
    centre, span = (low + high) / 2, float(np.max(high - low))
    eye = rrb.EyeControls3D(position=centre + span * np.array([-0.55, -0.9, 0.7]), look_target=centre,
                            eye_up=[0.0, 0.0, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="scene", eye_controls=eye),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/secrecy", name="secrecy rate (bit/s/Hz)"),
                rrb.TimeSeriesView(origin="plots/rate", name="rates (bit/s/Hz)"),
                rrb.TimeSeriesView(origin="plots/power", name="transmit power (mW)"),
                rrb.TimeSeriesView(origin="plots/budget", name="remaining budget (mW)"),
                rrb.TimeSeriesView(origin="plots/energy", name="propulsion energy per slot (J)"),
                rrb.TimeSeriesView(origin="plots/reward", name="reward"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def quaternion_xyzw(roll, pitch, yaw):
    """The rotation R = Rz(yaw) Ry(pitch) Rx(roll) as a quaternion [x, y, z, w]."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy]


PALETTES = {"bob": [(245, 150, 30), (190, 100, 10), (250, 205, 70), (210, 130, 90)],
            "eve": [(215, 40, 40), (150, 20, 110), (250, 110, 120), (120, 30, 30)]}
"""Jammers in shades of orange, Eves of red, so every one of the extended scenario's is distinct."""


def agent_colour(name):
    """RGB of `alice`, `bob_j` or `eve_m`."""
    if name == "alice":
        return COLOURS["alice"]
    role, index = name.split("_")
    palette = PALETTES[role]
    return palette[int(index) % len(palette)]


class EpisodeLogger:
    """Logs `Episode` rows into one rerun recording (see the module docstring)."""

    def __init__(self, recording):
        self.recording = recording
        self._static_done = set()
        self._scenarios = {}  # id(episode) -> its parsed scenario, parsed once per episode

    def _log(self, path, value, static=False):
        self.recording.log(path, value, static=static)

    def _static(self, episode):
        if id(episode) not in self._scenarios:
            self._scenarios[id(episode)] = scenario_from_dict(episode.scenario, source="episode")
        scenario = self._scenarios[id(episode)]
        key = (scenario.name, tuple(episode.agents), tuple(episode.eves))
        if key in self._static_done:
            return scenario
        self._static_done.add(key)
        low, high = world_bounds(scenario)
        self._log("world/sea", rr.Boxes3D(mins=[[low[0], low[1], -0.05]], sizes=[[high[0] - low[0], high[1] - low[1],
                                                                                 0.1]],
                                          colors=[COLOURS["sea"]], fill_mode="solid"), static=True)
        uavs = [scenario.alice, *scenario.bobs][:len(episode.agents)]
        for agent, uav in zip(episode.agents, uavs):
            lo, hi = np.asarray(uav.box.min, float), np.asarray(uav.box.max, float)
            self._log(f"world/boxes/{agent}", rr.Boxes3D(mins=[lo], sizes=[hi - lo], colors=[agent_colour(agent)],
                                                         labels=[f"{agent} box"], show_labels=False), static=True)
        self.recording.send_blueprint(blueprint(scenario))
        return scenario

    def log_row(self, episode, index, row):
        """Log row `row` of `episode` (0: after the reset; n: after slot n) as episode `index`."""
        scenario = self._static(episode)
        rec = self.recording
        rec.set_time("episode", sequence=int(index))
        rec.set_time("slot", sequence=int(row))
        e = episode.arrays
        for u, agent in enumerate(episode.agents):
            self._agent(agent, e["uav_pos"][:row + 1, u])
        for m, eve in enumerate(episode.eves):
            self._agent(eve, e["eve_pos"][:row + 1, m])
            self._estimate(eve, e["eve_estimate"][row, m], int(e["eve_estimate_kind"][row, m]))
        roll, pitch, yaw = e["vessel_attitude"][row]
        self._log("world/vessel", rr.Boxes3D(centers=[e["mu_pos"][row]], half_sizes=[VESSEL_HALF_SIZES_M],
                                             quaternions=[rr.Quaternion(xyzw=quaternion_xyzw(roll, pitch, yaw))],
                                             colors=[COLOURS["vessel"]], fill_mode="solid", labels=["MU"]))
        for u, agent in enumerate(episode.agents):
            self._log(f"plots/budget/{agent}", rr.Scalars([1e3 * e["uav_budget_w"][row, u]]))
        if row == 0:
            return
        t = row - 1  # the slot's metrics
        p_max_w = scenario.constraints.p_max_mw * 1e-3
        power = e["uav_power_w"][t]
        alice, mu = e["uav_pos"][row, 0], e["mu_pos"][row]
        self._log("world/links/data", rr.Arrows3D(origins=[alice], vectors=[mu - alice],
                                                  radii=[self._radius(power[0], p_max_w)],
                                                  colors=[COLOURS["alice"]], labels=[f"{1e3 * power[0]:.1f} mW"]))
        for u, agent in enumerate(episode.agents[1:], start=1):
            bob = e["uav_pos"][row, u]
            strips = [[bob, eve] for eve in e["eve_pos"][row]]
            self._log(f"world/links/{agent}", rr.LineStrips3D(strips, radii=self._radius(power[u], p_max_w),
                                                              colors=[agent_colour(agent)]))
        self._log("plots/secrecy/total", rr.Scalars([e["secrecy"][t]]))
        self._log("plots/rate/mu", rr.Scalars([e["rate_mu"][t]]))
        for m, eve in enumerate(episode.eves):
            self._log(f"plots/secrecy/{eve}", rr.Scalars([e["secrecy_per_eve"][t, m]]))
            self._log(f"plots/rate/{eve}", rr.Scalars([e["rate_eve"][t, m]]))
        for u, agent in enumerate(episode.agents):
            self._log(f"plots/power/{agent}", rr.Scalars([1e3 * power[u]]))
        self._log("plots/energy/total", rr.Scalars([float(np.sum(e["energy_j"][t]))]))
        self._log("plots/reward/reward", rr.Scalars([e["reward"][t]]))

    def _agent(self, name, path):
        self._log(f"world/{name}", rr.Points3D([path[-1]], labels=[name], colors=[agent_colour(name)],
                                               radii=[rr.Radius.ui_points(7.0)]))
        self._log(f"world/{name}/trail", rr.LineStrips3D([path], colors=[agent_colour(name)],
                                                         radii=[rr.Radius.ui_points(1.5)]))

    def _estimate(self, eve, estimate, kind):
        if kind == NO_ESTIMATE or not np.all(np.isfinite(estimate)):
            self._log(f"world/{eve}/estimate", rr.Clear(recursive=False))
            return
        self._log(f"world/{eve}/estimate", rr.Points3D([estimate], labels=[f"{eve}: {ESTIMATE_KINDS[kind]}"],
                                                       colors=[ESTIMATE_COLOURS[kind]],
                                                       radii=[rr.Radius.ui_points(5.0)]))

    @staticmethod
    def _radius(power_w, p_max_w):
        share = 0.0 if p_max_w <= 0 else float(np.clip(power_w / p_max_w, 0.0, 1.0))
        return LINK_RADIUS_M[0] + share * (LINK_RADIUS_M[1] - LINK_RADIUS_M[0])

    def log_episode(self, episode, index=0):
        for row in range(episode.slots + 1):
            self.log_row(episode, index, row)


def viewer_can_open():
    """Whether a native viewer can be spawned here: the `rerun` executable and a display."""
    return shutil.which("rerun") is not None and bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_recording(sink, target=None, application_id="marjam", announce=print):
    """A rerun recording sent to `sink`: 'spawn' (a local viewer; where none can open, say so and
    serve instead), 'save' (`target`, an .rrd file), 'serve' (gRPC and the web viewer on this
    machine; `announce` gets the URL to open) or 'connect' (`target`, a running viewer's gRPC URL,
    default rerun's own).  Returns (recording, what was done: 'spawn', 'save', 'serve' or 'connect')."""
    if sink not in SINKS:
        raise ValueError(f"rerun sink must be one of {', '.join(SINKS)}, got {sink!r}")
    recording = rr.RecordingStream(application_id)
    if sink == "spawn" and not viewer_can_open():
        announce("marjam: no display (or no rerun viewer) here, so no viewer can be spawned: serving instead")
        sink = "serve"
    if sink == "spawn":
        rr.spawn(recording=recording)
    elif sink == "save":
        if not target:
            raise ValueError("--rerun save needs a FILE.rrd")
        rr.save(target, recording=recording)
    elif sink == "connect":
        rr.connect_grpc(target, recording=recording)
    else:
        url = rr.serve_grpc(recording=recording)
        rr.serve_web_viewer(web_port=WEB_PORT, connect_to=url, open_browser=False)
        announce(f"marjam: serving the recording at {url}; open the web viewer at "
                 f"http://localhost:{WEB_PORT}/?url={quote(url, safe=':/')} (or run `rerun --connect {url}`)")
    return recording, sink


def wait_while_served(sink, stream=sys.stderr):
    """After logging to a served recording, keep serving until Ctrl-C (viewers connect later)."""
    if sink != "serve":
        return
    print("marjam: everything is logged; serving until Ctrl-C", file=stream, flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("marjam: stopped serving", file=stream)
