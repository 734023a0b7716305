"""Episodes in the rerun viewer: the 3D scene, the links and the metrics, slot by slot.

`EpisodeLogger.log_row(episode, index, row)` logs row `row` of an `Episode`
(`marjam.episodes`): called with each new row while an evaluation records
(live), or for every row of a stored episode (a replay), so both give the same
recording.

Every episode has its own entity subtree, ``episode_<seed>/`` (``episode_<seed>_2/``
... where one recording holds two episodes of one seed), so that on the one
``slot`` timeline no entity holds two rows at a slot and each plot shows one
episode.  Under it (metres, the scenario's frame, z up):

- ``world/sea`` (the sea surface), ``world/boxes/<uav>`` (each UAV's flight box): static;
- ``world/vessel``: the MU's vessel, a box posed by its roll, pitch and yaw; its
  ``/track`` child the path sailed so far;
- ``world/<agent>`` for ``alice``, ``bob_j``, ``eve_m``: a labelled point; its
  ``/trail`` child the path flown so far;
- ``world/eve_m/estimate``: the Eve's estimate, coloured by kind (observed this
  slot, predicted by the LSTM, last observation held; the kind in its hover
  label), cleared when there is none;
- ``world/links/data`` (Alice -> MU) and ``world/links/<bob>`` (the jammer to
  every Eve): arrows and lines whose width grows with the transmit power (the
  power in their hover labels);
- ``plots/...``: secrecy rate (total and per Eve), MU and Eve rates, each UAV's
  power and remaining budget, the propulsion energy per slot and the reward.

The blueprint gives each episode a tab: its 3D scene beside a grid of its
plots, in the colours of `marjam.viz.palette`.  `open_recording` connects a
recording to where it goes: a spawned viewer, an ``.rrd`` file, a served gRPC
stream with the web viewer, or a running viewer.
"""

import os
import shutil
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import palette
from ..episodes import ESTIMATE_KINDS, NO_ESTIMATE
from ..errors import InvalidInput
from ..scenario import scenario_from_dict
from ..sim.layout import world_bounds

SINKS = ("spawn", "save", "serve", "connect")
WEB_PORT = 9090
"""Port of the web viewer `serve` starts (rerun's default) where none is asked for and it is free;
its gRPC stream is on rerun's 9876 on the same terms."""
VESSEL_HALF_SIZES_M = (10.0, 4.0, 2.0)
"""Half length, beam and height of the vessel's box: drawn larger than a 100 kg craft so that it
reads among flight boxes of 100 m."""
LINK_RADIUS_M = (0.3, 3.0)
"""Line radius at zero and at full transmit power (P_max)."""
LABEL_CLEARANCE_M = 20.0
"""An Eve closer than this to a UAV (a jammer on her) is labelled on hover only: drawn, the two
labels would overprint each other at the viewer's scale."""
AGENT_RADIUS_UI = 7.0
ESTIMATE_RADIUS_UI = 5.0
TRAIL_RADIUS_UI = 1.5
"""Point and line sizes in UI points: the same on screen at any zoom."""
FRAME_MARGIN_M = 40.0
"""Room left around the framed boxes, Eves and route, so that points on an edge stay in view."""
EYE_DIRECTION = np.array([-0.3, -0.6, 1.0])
"""From the framed centre towards the camera: from the south-south-west and high, so that the
flight boxes (50-70 m up) and the vessel's route below them all show, none hiding another."""
EYE_DISTANCE_PER_RADIUS = 1.8
"""Camera distance over the radius of the framed box: the box fills the 3D view, its near corner
(drawn largest) still inside it."""


@dataclass
class _Logged:
    """What the logger keeps about an episode it has begun."""

    episode: object  # held so that its id() is not reused by a later episode
    root: str
    scenario: object
    eye: rrb.EyeControls3D


def episode_root(seed, taken=()):
    """The entity subtree of the episode of `seed`: ``episode_<seed>``, or ``episode_<seed>_<k>``
    (k = 2, 3 ...) where an earlier episode of the recording took that name."""
    root, k = f"episode_{int(seed)}", 2
    while root in taken:
        root, k = f"episode_{int(seed)}_{k}", k + 1
    return root


def eye_controls(uavs, route, eve_pos, mu_pos):
    """A camera framed on the flight boxes of `uavs`, the Eves (where they are at `eve_pos`), the
    vessel (at `mu_pos`) and its `route` of (x, y) waypoints: what moves, not the whole sea."""
    points = [np.asarray(b, float) for uav in uavs for b in (uav.box.min, uav.box.max)]
    points += [np.asarray(p, float) for p in np.reshape(eve_pos, (-1, 3)) if np.all(np.isfinite(p))]
    points += [np.asarray(mu_pos, float)] + [np.array([x, y, 0.0]) for x, y in route]
    low, high = np.min(points, axis=0) - FRAME_MARGIN_M, np.max(points, axis=0) + FRAME_MARGIN_M
    low[2] = 0.0  # the sea surface: the vessel is on it
    centre, radius = (low + high) / 2, float(np.linalg.norm(high - low)) / 2
    direction = EYE_DIRECTION / np.linalg.norm(EYE_DIRECTION)
    return rrb.EyeControls3D(position=centre + EYE_DISTANCE_PER_RADIUS * radius * direction, look_target=centre,
                             eye_up=[0.0, 0.0, 1.0])


PLOTS = (("secrecy", "secrecy rate (bit/s/Hz)", True), ("rate", "MU and Eve rates (bit/s/Hz)", True),
         ("power", "transmit power (mW)", True), ("budget", "remaining power budget (mW)", True),
         ("energy", "propulsion energy (J/slot)", False), ("reward", "team reward (no unit)", False))
"""Each plot's entity under ``plots/``, its title and whether it has a legend (a single line's is
its title), in the grid's reading order."""


def episode_view(root, title, eye):
    """One episode's tab: its 3D scene beside its plots, two columns of three, each tall enough for
    its tick labels."""
    plots = [rrb.TimeSeriesView(origin=f"{root}/plots/{entity}", name=name,
                                plot_legend=rrb.PlotLegend(corner="RightTop", visible=legend))
             for entity, name, legend in PLOTS]
    return rrb.Horizontal(rrb.Spatial3DView(origin=f"{root}/world", name="scene (m)", eye_controls=eye),
                          rrb.Grid(*plots, grid_columns=2), column_shares=[1, 1], name=title)


def blueprint(tabs):
    """The viewer's layout: one tab per episode (`tabs`: (root, title, eye) each), the first in front;
    the time panel on the slot timeline, the other panels folded away."""
    views = [episode_view(root, title, eye) for root, title, eye in tabs]
    return rrb.Blueprint(rrb.Tabs(*views, active_tab=0),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline="slot"), auto_views=False)


def quaternion_xyzw(roll, pitch, yaw):
    """The rotation R = Rz(yaw) Ry(pitch) Rx(roll) as a quaternion [x, y, z, w]."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy]


class EpisodeLogger:
    """Logs `Episode` rows into one rerun recording (see the module docstring)."""

    def __init__(self, recording):
        self.recording = recording
        self._logged = {}  # id(episode) -> _Logged, in the order the episodes began

    def _log(self, path, value, static=False):
        self.recording.log(path, value, static=static)

    def _begin(self, episode, row):
        """The episode's `_Logged`; on its first row, its static entities, series styles and tab."""
        logged = self._logged.get(id(episode))
        if logged is not None:
            return logged
        scenario = scenario_from_dict(episode.scenario, source="episode")
        root = episode_root(episode.seed, taken={entry.root for entry in self._logged.values()})
        arrays = episode.arrays
        uavs = [scenario.alice, *scenario.bobs][:len(episode.agents)]  # without jamming: Alice alone
        eye = eye_controls(uavs, scenario.vessel.route, arrays["eve_pos"][row], arrays["mu_pos"][row])
        logged = _Logged(episode, root, scenario, eye)
        self._logged[id(episode)] = logged
        self._static(logged, episode, uavs)
        self.recording.send_blueprint(blueprint([(entry.root, f"episode seed {entry.episode.seed}", entry.eye)
                                                 for entry in self._logged.values()]))
        return logged

    def _static(self, logged, episode, uavs):
        world, plots = f"{logged.root}/world", f"{logged.root}/plots"
        low, high = world_bounds(logged.scenario)
        self._log(f"{world}/sea", rr.Boxes3D(mins=[[low[0], low[1], -0.05]],
                                             sizes=[[high[0] - low[0], high[1] - low[1], 0.1]],
                                             colors=[palette.SEA], fill_mode="solid"), static=True)
        for agent, uav in zip(episode.agents, uavs):
            lo, hi = np.asarray(uav.box.min, float), np.asarray(uav.box.max, float)
            self._log(f"{world}/boxes/{agent}", rr.Boxes3D(mins=[lo], sizes=[hi - lo],
                                                           colors=[palette.agent_colour(agent)],
                                                           labels=[f"{agent}'s flight box"], show_labels=False),
                      static=True)
        # the plots' line colours and legend names, once: the 3D scene's colours
        series = [("secrecy/total", "total (min over Eves)", palette.TOTAL, 2.5),
                  ("rate/mu", "MU", palette.VESSEL, 2.0), ("energy/total", "all UAVs", palette.TOTAL, 2.0),
                  ("reward/reward", "reward", palette.TOTAL, 2.0)]
        for eve in episode.eves:
            series += [(f"rate/{eve}", eve, palette.agent_colour(eve), 1.5)]
            if len(episode.eves) > 1:
                series += [(f"secrecy/{eve}", f"against {eve}", palette.agent_colour(eve), 1.2)]
        for agent in episode.agents:
            series += [(f"power/{agent}", agent, palette.agent_colour(agent), 2.0),
                       (f"budget/{agent}", agent, palette.agent_colour(agent), 2.0)]
        for path, name, colour, width in series:
            self._log(f"{plots}/{path}", rr.SeriesLines(colors=[colour], names=[name], widths=[width]), static=True)

    def log_row(self, episode, index, row):
        """Log row `row` of `episode` (0: after the reset; n: after slot n).  `index`, the episode's
        place among those recorded (the recorder's listeners are given it), is not needed: the
        episode's seed names its subtree."""
        logged = self._begin(episode, row)
        world, plots, scenario = f"{logged.root}/world", f"{logged.root}/plots", logged.scenario
        self.recording.set_time("slot", sequence=int(row))
        arrays = episode.arrays
        for u, agent in enumerate(episode.agents):
            self._agent(world, agent, arrays["uav_pos"][:row + 1, u])
        for m, eve in enumerate(episode.eves):
            apart = np.linalg.norm(arrays["uav_pos"][row] - arrays["eve_pos"][row, m], axis=-1).min() > LABEL_CLEARANCE_M
            self._agent(world, eve, arrays["eve_pos"][:row + 1, m], show_label=bool(apart))
            self._estimate(world, eve, arrays["eve_estimate"][row, m], int(arrays["eve_estimate_kind"][row, m]))
        roll, pitch, yaw = arrays["vessel_attitude"][row]
        self._log(f"{world}/vessel", rr.Boxes3D(centers=[arrays["mu_pos"][row]], half_sizes=[VESSEL_HALF_SIZES_M],
                                                quaternions=[rr.Quaternion(xyzw=quaternion_xyzw(roll, pitch, yaw))],
                                                colors=[palette.VESSEL], fill_mode="solid", labels=["MU"]))
        self._log(f"{world}/vessel/track", rr.LineStrips3D([arrays["mu_pos"][:row + 1]], colors=[palette.VESSEL],
                                                           radii=[rr.Radius.ui_points(TRAIL_RADIUS_UI)]))
        for u, agent in enumerate(episode.agents):
            self._log(f"{plots}/budget/{agent}", rr.Scalars([1e3 * arrays["uav_budget_w"][row, u]]))
        if row == 0:
            return
        t = row - 1  # the slot's metrics
        p_max_w = scenario.constraints.p_max_mw * 1e-3
        power = arrays["uav_power_w"][t]
        alice, mu = arrays["uav_pos"][row, 0], arrays["mu_pos"][row]
        # the links' powers are in their hover labels: drawn, they would sit on Alice's and the jammers'
        self._log(f"{world}/links/data", rr.Arrows3D(origins=[alice], vectors=[mu - alice],
                                                     radii=[self._radius(power[0], p_max_w)],
                                                     colors=[palette.ALICE], show_labels=False,
                                                     labels=[f"alice -> MU: {1e3 * power[0]:.2f} mW"]))
        for u, agent in enumerate(episode.agents[1:], start=1):
            bob = arrays["uav_pos"][row, u]
            strips = [[bob, eve] for eve in arrays["eve_pos"][row]]
            self._log(f"{world}/links/{agent}", rr.LineStrips3D(
                strips, radii=self._radius(power[u], p_max_w), colors=[palette.agent_colour(agent)],
                labels=[f"{agent} jamming {eve}: {1e3 * power[u]:.2f} mW" for eve in episode.eves],
                show_labels=False))
        self._log(f"{plots}/secrecy/total", rr.Scalars([arrays["secrecy"][t]]))
        self._log(f"{plots}/rate/mu", rr.Scalars([arrays["rate_mu"][t]]))
        for m, eve in enumerate(episode.eves):
            self._log(f"{plots}/rate/{eve}", rr.Scalars([arrays["rate_eve"][t, m]]))
            if len(episode.eves) > 1:  # with one Eve, her line is the total's
                self._log(f"{plots}/secrecy/{eve}", rr.Scalars([arrays["secrecy_per_eve"][t, m]]))
        for u, agent in enumerate(episode.agents):
            self._log(f"{plots}/power/{agent}", rr.Scalars([1e3 * power[u]]))
        self._log(f"{plots}/energy/total", rr.Scalars([float(np.sum(arrays["energy_j"][t]))]))
        self._log(f"{plots}/reward/reward", rr.Scalars([arrays["reward"][t]]))

    def _agent(self, world, name, path, show_label=True):
        colour = palette.agent_colour(name)
        self._log(f"{world}/{name}", rr.Points3D([path[-1]], labels=[name], colors=[colour], show_labels=show_label,
                                                 radii=[rr.Radius.ui_points(AGENT_RADIUS_UI)]))
        self._log(f"{world}/{name}/trail", rr.LineStrips3D([path], colors=[colour],
                                                           radii=[rr.Radius.ui_points(TRAIL_RADIUS_UI)]))

    def _estimate(self, world, eve, estimate, kind):
        if kind == NO_ESTIMATE or not np.all(np.isfinite(estimate)):
            self._log(f"{world}/{eve}/estimate", rr.Clear(recursive=False))
            return
        # labelled on hover only: drawn, the label would sit on the Eve's own
        self._log(f"{world}/{eve}/estimate", rr.Points3D([estimate], labels=[f"{eve} estimate: {ESTIMATE_KINDS[kind]}"],
                                                         show_labels=False, colors=[palette.ESTIMATES[kind]],
                                                         radii=[rr.Radius.ui_points(ESTIMATE_RADIUS_UI)]))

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


def _port_or_free(preferred):
    """`preferred` where nothing listens on it, else a port the system says is free."""
    for port in (preferred, 0):
        with socket.socket() as probe:
            try:
                probe.bind(("", port))
            except OSError:
                continue
            return probe.getsockname()[1]
    raise OSError("no free TCP port")


def open_recording(sink, target=None, application_id="marjam", announce=print):
    """A rerun recording sent to `sink`: 'spawn' (a local viewer; where none can open, say so and
    serve instead), 'save' (`target`, an .rrd file), 'serve' (gRPC and the web viewer on this
    machine, on `target`'s (gRPC port, web port) where given, else rerun's 9876 and `WEB_PORT` or
    free ones; `announce` gets the URL to open) or 'connect' (`target`, a running viewer's gRPC URL,
    default rerun's own).  Returns (recording, what was done: 'spawn', 'save', 'serve' or 'connect')."""
    if sink not in SINKS:
        raise ValueError(f"rerun sink must be one of {', '.join(SINKS)}, got {sink!r}")
    try:
        return _open_recording(sink, target, application_id, announce)
    except RuntimeError as exc:  # rerun's errors (a port in use, a bad URL, a file it cannot make)
        raise InvalidInput(f"rerun {sink}{'' if target is None else ' ' + _target(target)}: rerun refused it: "
                           f"{_words(exc)}") from None


def _target(target):
    return " ".join(str(t) for t in target if t is not None) if isinstance(target, tuple) else str(target)


def _words(exc):
    """A library error's message as one line (rerun's are Rust errors, sometimes multi-line)."""
    return " ".join(str(exc).split())[:300] or type(exc).__name__


def flush(recording, sink, target=None):
    """Send what `recording` holds; a viewer that cannot be reached (rerun's `RuntimeError`) is
    refused as `InvalidInput`, in one paragraph."""
    try:
        recording.flush()
    except RuntimeError as exc:
        raise InvalidInput(f"rerun {sink}{'' if target is None else ' ' + _target(target)}: could not send the "
                           f"recording: {_words(exc)}") from None


def _open_recording(sink, target, application_id, announce):
    recording = rr.RecordingStream(application_id)
    if sink == "spawn" and not viewer_can_open():
        announce("marjam: no display (or no rerun viewer) here, so no viewer can be spawned: serving instead")
        sink, target = "serve", None
    if sink == "spawn":
        rr.spawn(recording=recording)
    elif sink == "save":
        if not target:
            raise ValueError("--rerun save needs a FILE.rrd")
        Path(target).absolute().parent.mkdir(parents=True, exist_ok=True)  # rerun makes no folder
        rr.save(target, recording=recording)
    elif sink == "connect":
        rr.connect_grpc(target, recording=recording)
    else:
        grpc_port, web_port = target if target else (None, None)
        url = rr.serve_grpc(grpc_port=grpc_port, recording=recording)  # None: 9876, or a free port if taken
        web_port = _port_or_free(WEB_PORT) if web_port is None else web_port
        rr.serve_web_viewer(web_port=web_port, connect_to=url, open_browser=False)
        announce(f"marjam: serving the recording at {url}; open the web viewer at "
                 f"http://localhost:{web_port}/?url={quote(url, safe=':/')} (or run `rerun --connect {url}`)")
    return recording, sink


def open_logger(sink, target=None):
    """(recording, what was done, its `EpisodeLogger`): `open_recording` announcing on stderr, and
    the logger every live view (the command line's --rerun, the env's render mode) logs through."""
    recording, sink = open_recording(sink, target, announce=lambda line: print(line, file=sys.stderr))
    return recording, sink, EpisodeLogger(recording)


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
