"""The bench view: a viser page showing attitude, constraint activity and bias convergence, live.

Frames. The estimator's navigation frame is local-level NED. The viser scene is Z-up, so the scene's
world frame ``v`` is North-West-Up: x = North, y = West, z = Up (a 180 deg rotation of NED about
North): ``C_vn = diag(1, -1, -1)``, ``q_vn = (0, 1, 0, 0)`` (wxyz), and the phone's pose in the
scene is ``q_vb = q_vn (x) q_nb = (-x, w, -z, y)`` for ``q_nb = (w, x, y, z)``. North is marked with a
red arrow and a label along +x. The phone box is drawn in its body frame (Android axes: x right,
y up along the screen, z out of the screen), 75 x 150 x 8 mm, with a light screen face on +z.

Threads. ``BenchView`` is a pipeline ``Listener``: ``on_state`` only stores the newest state,
appends to bounded histories and wakes the render thread (never blocks). The render thread pushes
each new state's attitude, constraint indicators and the ``#bench-state`` marker as soon as it
arrives (at most ``scene_hz``, 20 Hz), the text panels at ``text_hz`` (4 Hz) and the plots, the
constraint timeline and the walked path at ``plot_hz`` (<= 5 Hz): the browser re-renders markdown and
re-reads whole plot arrays, so those go slower than the scene. A slow browser costs frames, never
samples. The server binds 127.0.0.1 unless another host is asked for explicitly.

Reference. A static reference (the gyro mean over a period the user held the device still) is
drawn as dashed lines on the bias plot, and the status shows the estimate's error against it. Live,
the user marks it ("Start reference period" / "End reference period"); the period is also written to
the recording in progress (``/annotations``), where ``gyrocal validate`` finds it. In a replay the
recording's marked period, or else the detected final quasi-static period, is the reference.
"""

from __future__ import annotations

import collections
import json
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from estimator.types import CONSTRAINTS, MOTION_STATES, CalibrationState

from .listener import Listener, ThreadedListener
from .pipeline import Pipeline

__all__ = ["q_viser_from_q_nb", "ViewModel", "BenchView", "run_view_app", "CONSTRAINT_LABELS",
           "ReferenceMarker"]

DEG = math.pi / 180.0

CONSTRAINT_LABELS = {
    "zero_rate": "Zero rate (static)",
    "pseudo_position": "Pseudo-position",
    "pseudo_velocity": "Pseudo-velocity",
    "stride": "Stride displacement",
    "walk_level": "Walk level",
    "accel_tight": "Accelerometer (tight)",
    "accel_loose": "Accelerometer (loose)",
    "mag": "Magnetometer",
}


TIMELINE_ROWS = ("motion",) + CONSTRAINTS  # bottom to top in the timeline strip
MOTION_LEVEL = {m: i for i, m in enumerate(MOTION_STATES)}
CONSTRAINT_BIT = {c: 1 << k for k, c in enumerate(CONSTRAINTS)}
TIMELINE_LABELS = {"motion": "motion", "zero_rate": "zero rate", "pseudo_position": "pseudo-pos",
                   "pseudo_velocity": "pseudo-vel", "stride": "stride", "walk_level": "walk level",
                   "accel_tight": "acc tight", "accel_loose": "acc loose", "mag": "mag"}


def q_viser_from_q_nb(q_nb) -> tuple[float, float, float, float]:
    """Body -> viser world (North-West-Up) from body -> NED, both Hamilton wxyz (module docstring)."""
    w, x, y, z = (float(v) for v in q_nb)
    return (-x, w, -z, y)


class ViewModel:
    """What the page shows, built from calibrator states and pipeline counters (no viser here).

    ``history_s``: plot window; the plot keeps at most ``max_points`` points (older ones are
    decimated away by dropping every other point when full). The constraint timeline keeps the last
    ``timeline_s`` of device time in ``timeline_bin_s`` bins (a constraint counts as active in a bin
    if any epoch in it used it; the motion level is the bin's highest); the walked path keeps a
    horizontal position every ``path_every_s`` for the last ``path_s``."""

    def __init__(self, history_s: float = 120.0, max_points: int = 600, timeline_s: float = 180.0,
                 timeline_bin_s: float = 0.5, path_s: float = 300.0, path_every_s: float = 0.5) -> None:
        self.history_s = history_s
        self.max_points = max_points
        self.timeline_bin_s = timeline_bin_s
        self._timeline: collections.deque = collections.deque(maxlen=max(1, int(timeline_s / timeline_bin_s)))
        self.path_every_s = path_every_s
        self._path: collections.deque = collections.deque(maxlen=max(2, int(path_s / path_every_s)))
        self.reference: dict[str, Any] | None = None  # {"t0_s", "t1_s", "bias_rad_s", "std_rad_s", "n", "source"}
        self.saved_note: str | None = None  # where and when the calibration was last saved
        self._lock = threading.Lock()
        self.state: CalibrationState | None = None
        self.n_states = 0
        self._hist: collections.deque = collections.deque()
        self._decim = 1
        self.last_record: dict[str, Any] = {}   # constraint -> last UpdateRecord
        self.counts: dict[str, list[int]] = {c: [0, 0] for c in CONSTRAINTS}  # accepted, rejected
        self.active: tuple[str, ...] = ()  # constraints of the newest filter epoch (held between them)

    def clear(self) -> None:
        """Forget everything (a replay restarted from another time)."""
        with self._lock:
            self.state = None
            self.n_states = 0
            self._hist.clear()
            self._decim = 1
            self.last_record.clear()
            self.counts = {c: [0, 0] for c in CONSTRAINTS}
            self.active = ()
            self._timeline.clear()
            self._path.clear()

    def set_reference(self, t0_s: float, t1_s: float, bias_rad_s, std_rad_s=None, n: int = 0,
                      source: str = "marked") -> None:
        """A static reference: gyro mean (rad/s) over device time ``t0_s``..``t1_s``."""
        with self._lock:
            self.reference = {"t0_s": float(t0_s), "t1_s": float(t1_s),
                              "bias_rad_s": tuple(float(v) for v in bias_rad_s),
                              "std_rad_s": None if std_rad_s is None else tuple(float(v) for v in std_rad_s),
                              "n": int(n), "source": source}

    def push(self, s: CalibrationState) -> None:
        with self._lock:
            self.state = s
            self.n_states += 1
            if s.records or s.active:  # output epochs between filter epochs carry no updates
                self.active = tuple(s.active)
            for r in s.records:
                self.last_record[r.constraint] = r
                self.counts.setdefault(r.constraint, [0, 0])[0 if r.accepted else 1] += 1
            if self.n_states % self._decim == 0:
                self._hist.append((s.t_s, *s.gyro_bias_rad_s, *s.gyro_bias_sigma_rad_s))
            while self._hist and s.t_s - self._hist[0][0] > self.history_s:
                self._hist.popleft()
            if len(self._hist) > self.max_points:  # thin out: keep every other point, halve the rate
                self._hist = collections.deque(list(self._hist)[::2])
                self._decim *= 2
            mask = 0
            for c in self.active:
                mask |= CONSTRAINT_BIT.get(c, 0)
            level = MOTION_LEVEL.get(s.motion, 0)
            tb = math.floor(s.t_s / self.timeline_bin_s) * self.timeline_bin_s
            tl = self._timeline
            if tl and tl[-1][0] == tb:
                _, lv, mk = tl[-1]
                tl[-1] = (tb, max(lv, level), mk | mask)
            else:
                tl.append((tb, level, mask))
            if not self._path or s.t_s - self._path[-1][0] >= self.path_every_s:
                self._path.append((s.t_s, s.pos_n_m[0], s.pos_n_m[1]))

    def plot_arrays(self, inject_dps=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, ...]:
        """(t, bx, by, bz, bx-s, bx+s, by-s, by+s, bz-s, bz+s) in s and deg/s (injected part removed)."""
        with self._lock:
            h = np.array(self._hist, float).reshape(-1, 7)
        t = h[:, 0]
        b = h[:, 1:4] / DEG - np.asarray(inject_dps, float)
        sg = h[:, 4:7] / DEG
        out = [t, b[:, 0], b[:, 1], b[:, 2]]
        for i in range(3):
            out += [b[:, i] - sg[:, i], b[:, i] + sg[:, i]]
        return tuple(out)

    def reference_arrays(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The reference (deg/s) as three constant series on the plot's time base, or None."""
        ref = self.reference
        if ref is None:
            return None
        return tuple(np.full(t.shape, v / DEG) for v in ref["bias_rad_s"])  # type: ignore[return-value]

    def timeline_arrays(self) -> tuple[np.ndarray, ...]:
        """(t, motion, zero_rate, ..., mag): one logic trace per row of ``TIMELINE_ROWS``.

        Row k sits at y = k; a constraint is y = k + 0.7 while active and k otherwise; the motion row
        steps from 0 (static) to 0.7 (high dynamics)."""
        with self._lock:
            tl = list(self._timeline)
        n = len(tl)
        t = np.fromiter((b[0] for b in tl), float, n)
        level = np.fromiter((b[1] for b in tl), float, n)
        mask = np.fromiter((b[2] for b in tl), np.int64, n)
        out = [t, level * (0.7 / max(len(MOTION_STATES) - 1, 1))]
        for k in range(len(CONSTRAINTS)):
            out.append((k + 1) + 0.7 * ((mask >> k) & 1).astype(float))
        return tuple(out)

    def path_segments_m(self) -> np.ndarray:
        """The walked path as line segments (N-1, 2, 3) in the viser frame (North-West-Up), metres
        relative to the newest position (the phone sits at its head)."""
        with self._lock:
            p = np.array(self._path, float).reshape(-1, 3)
        if p.shape[0] < 2:
            return np.zeros((1, 2, 3), np.float32)
        xy = np.column_stack([p[:, 1] - p[-1, 1], -(p[:, 2] - p[-1, 2]), np.zeros(p.shape[0])])
        return np.stack([xy[:-1], xy[1:]], axis=1).astype(np.float32)

    def constraint_rows(self) -> list[dict[str, Any]]:
        with self._lock:
            active = set(self.active)
            rows = []
            for c in CONSTRAINTS:
                r = self.last_record.get(c)
                rows.append({
                    "constraint": c, "label": CONSTRAINT_LABELS.get(c, c), "active": c in active,
                    "nis": None if r is None else r.nis, "dof": None if r is None else r.dof,
                    "R": None if r is None else r.R_diag, "accepted": None if r is None else r.accepted,
                    "reason": None if r is None else r.reason,
                    "n_accepted": self.counts[c][0], "n_rejected": self.counts[c][1],
                })
            return rows

    def constraint_markdown(self) -> str:
        lines = ["| constraint | NIS (dof) | R | last |", "|---|---|---|---|"]
        for r in self.constraint_rows():
            if r["nis"] is None:
                lines.append(f"| {r['label']} | - | - | - |")
                continue
            R = ", ".join(f"{v:.2g}" for v in r["R"][:3]) + ("..." if len(r["R"]) > 3 else "")
            verdict = "accepted" if r["accepted"] else f"rejected: {r['reason']}"
            lines.append(f"| {'**' + r['label'] + '**' if r['active'] else r['label']} | "
                         f"{r['nis']:.2f} ({r['dof']}) | {R} | {verdict} ({r['n_accepted']}/{r['n_rejected']}) |")
        return "\n".join(lines)

    def status_markdown(self, pipe: Pipeline | None, recording: str | None, inject_dps, error: str | None,
                        backlog: int = 0) -> str:
        s = self.state
        lines = []
        if pipe is not None:
            info, st, ls = pipe.source.info, pipe.stats, pipe.source.stats
            lines.append(f"**device** {info.uri} ({info.chip}, {info.driver})")
            lat = st.last_latency_s
            lines.append(f"**samples/s** {st.samples_per_s:.1f} · **dropped** "
                         f"{max(ls.dropped_samples, st.dropped_before)} · **CRC errors** {ls.crc_errors} · "
                         f"**latency** {'-' if lat != lat else f'{lat * 1e3:.0f} ms'}")
        if s is not None:
            b = np.asarray(s.gyro_bias_rad_s) / DEG - np.asarray(inject_dps)
            sg = np.asarray(s.gyro_bias_sigma_rad_s) / DEG
            lines.append(f"**motion** {s.motion} · **t** {s.t_s:.2f} s · **active** "
                         f"{' + '.join(self.active) or 'none'}")
            lines.append(f"**bias** (deg/s{', injected part removed' if any(inject_dps) else ''}) " + "  ".join(
                f"{ax} {b[i]:+.3f} ± {sg[i]:.3f}{' ✓' if s.published[i] else ''}" for i, ax in enumerate("xyz")))
            lines.append("**scale** (%) " + "  ".join(
                f"{ax} {100 * v:+.2f} ± {100 * e:.2f}" for ax, v, e in zip("xyz", s.gyro_scale, s.gyro_scale_sigma)))
            ref = self.reference
            if ref is not None:
                rb = np.asarray(ref["bias_rad_s"]) / DEG
                lines.append(f"**reference** ({ref['source']}, {ref['t0_s']:.1f}-{ref['t1_s']:.1f} s) " + "  ".join(
                    f"{ax} {rb[i]:+.3f}" for i, ax in enumerate("xyz")) + " · **error** " + "  ".join(
                    f"{ax} {b[i] - rb[i]:+.3f}" for i, ax in enumerate("xyz")))
        else:
            lines.append("**motion** waiting for data")
        cfg = getattr(pipe, "config", None)
        prior = getattr(cfg, "prior_gyro_bias_rad_s", None)
        if prior is not None:
            ps = getattr(cfg, "prior_gyro_bias_sigma_rad_s", None) or (math.nan,) * 3
            lines.append("**started from the saved calibration** (deg/s) " + "  ".join(
                f"{ax} {prior[i] / DEG:+.3f} ± {ps[i] / DEG:.3f}" for i, ax in enumerate("xyz")))
        if self.saved_note:
            lines.append(f"**saved** {self.saved_note}")
        if any(inject_dps):
            lines.append(f"**injected** {inject_dps[0]:g}, {inject_dps[1]:g}, {inject_dps[2]:g} deg/s")
        lines.append(f"**recording** {recording or 'off'}" + (f" · backlog {backlog}" if backlog else ""))
        if error:
            lines.append(f"**error** {error}")
        return "  \n".join(lines)


class ReferenceMarker:
    """Mean and spread of the raw gyro between ``start`` and ``stop`` (fed on the source thread).

    The gyro is the device's raw reading (no injected bias): it is what the estimate, with the
    injected part removed, converges to."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.active = False
        self._reset()

    def _reset(self) -> None:
        self.n = 0
        self._sum = [0.0, 0.0, 0.0]
        self._sq = [0.0, 0.0, 0.0]
        self.t0_s = math.nan
        self.t1_s = math.nan

    def start(self) -> None:
        with self._lock:
            self._reset()
            self.active = True

    def add(self, samples) -> None:
        if not self.active:
            return
        with self._lock:
            if not self.active:
                return
            sm, sq = self._sum, self._sq
            for smp in samples:
                g = smp.gyro_rad_s
                for i in range(3):
                    sm[i] += g[i]
                    sq[i] += g[i] * g[i]
            if samples:
                if self.n == 0:
                    self.t0_s = samples[0].t_s
                self.t1_s = samples[-1].t_s
                self.n += len(samples)

    def stop(self) -> dict[str, Any] | None:
        """End the period: {"t0_s", "t1_s", "bias_rad_s", "std_rad_s", "n"} (None: < 2 samples)."""
        with self._lock:
            self.active = False
            n = self.n
            if n < 2:
                return None
            mean = [v / n for v in self._sum]
            std = [math.sqrt(max(q / n - m * m, 0.0)) for q, m in zip(self._sq, mean)]
            return {"t0_s": self.t0_s, "t1_s": self.t1_s, "bias_rad_s": mean, "std_rad_s": std, "n": n}


class _ViewListener(Listener):
    def __init__(self, model: ViewModel, marker: ReferenceMarker, wake: threading.Event) -> None:
        self.model = model
        self.marker = marker
        self.wake = wake

    def on_samples(self, samples):
        self.marker.add(samples)

    def on_state(self, state):
        self.model.push(state)
        self.wake.set()


class BenchView:
    """The viser server, its scene and GUI, and a render thread.

    Parameters: ``pipe`` (optional: controls act on it and the status reads its counters), ``host``
    (default 127.0.0.1), ``port`` (0 = free port; read ``port`` after construction), ``record_dir``
    where the record button writes, ``context`` label for recording names, ``replay`` an
    ``app.replay_view.ReplayPlayer`` (it is then also ``pipe``): a replay panel (position, pause,
    speed, seek slider) replaces the record and save buttons.

    The hidden marker ``#bench-state`` carries machine-readable state for scripts and tests:
    ``data-tick`` (renders so far), ``data-t`` (device time of the state shown, s), ``data-motion``,
    ``data-active`` (comma-separated constraints), ``data-bias`` (deg/s, x,y,z), ``data-recording``,
    ``data-reference`` (deg/s, x,y,z; empty until known).
    """

    PATH_SCALE = 20.0

    def __init__(self, pipe: Pipeline | None = None, *, host: str = "127.0.0.1", port: int = 8080,
                 scene_hz: float = 20.0, text_hz: float = 4.0, plot_hz: float = 4.0,
                 record_dir: str | Path = "recordings",
                 context: str | None = None, sim_meta: dict | None = None, replay=None) -> None:
        import viser
        import viser.uplot as uplot

        if replay is not None and pipe is None:
            pipe = replay
        self.pipe = pipe
        self.replay = replay
        self.model = ViewModel()
        self.ref_marker = ReferenceMarker()
        self._wake = threading.Event()
        self.listener = _ViewListener(self.model, self.ref_marker, self._wake)
        if pipe is not None:
            pipe.add_listener(self.listener)
        self.scene_dt = 1.0 / scene_hz
        self.text_dt = 1.0 / text_hz
        self.plot_dt = 1.0 / min(plot_hz, 5.0)
        self._shown_active: frozenset | None = None
        self.record_dir = Path(record_dir)
        self.context = context
        self.sim_meta = sim_meta or {}
        self.recorder = None
        self._rec_listener = None
        self.error: str | None = None
        self.paused = False
        self.ticks = 0
        self._replay_ref_t0 = 0.0
        self._stop = threading.Event()
        self._lock = threading.Lock()

        import contextlib

        with contextlib.redirect_stdout(sys.stderr):  # viser's banner: keep stdout for our URL line
            server = self.server = viser.ViserServer(host=host, port=port, label="gyrocal bench", verbose=False)
        self.host, self.port = server.get_host(), server.get_port()
        server.gui.configure_theme(show_share_button=False, control_width="large",
                                   titlebar_content=None)
        server.initial_camera.position = (-0.35, -0.25, 0.3)
        server.initial_camera.look_at = (0.0, 0.0, 0.0)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        sc = server.scene
        # no shadow pass and no environment map: the page renders the scene at twice the frame rate
        # (6.9 -> 16.9 frames/s under software WebGL), which halves the sample-to-screen latency
        sc.configure_default_lights(enabled=True, cast_shadow=False)
        sc.configure_environment_map(None)
        # the level plane as plain line segments: viser's shader grid costs half the page's frame time
        # under software WebGL (16.9 -> 25.8 frames/s without it, make bench)
        sc.add_line_segments("/level", _level_grid_segments(half_m=0.5, step_m=0.1), colors=(175, 175, 185),
                             thickness=1.0, thickness_units="screen")
        sc.add_arrows("/north", points=np.array([[[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]]], np.float32),
                      colors=(220, 30, 30), shaft_radius=0.003, head_radius=0.009, head_length=0.025)
        sc.add_label("/north/label", "N", position=(0.33, 0.0, 0.0))
        self.body = sc.add_frame("/body", axes_length=0.1, axes_radius=0.003)
        sc.add_box("/body/phone", color=(40, 40, 55), dimensions=(0.075, 0.15, 0.008))
        sc.add_box("/body/screen", color=(120, 170, 230), dimensions=(0.068, 0.135, 0.001),
                   position=(0.0, 0.0, 0.0045))
        # the walked path (horizontal, metres, drawn at 1:PATH_SCALE so a few minutes fit the grid)
        self.path = sc.add_line_segments("/path", self.model.path_segments_m(), colors=(255, 150, 0),
                                         thickness=2.0, thickness_units="screen", scale=1.0 / self.PATH_SCALE)

        gui = server.gui
        with gui.add_folder("Status"):
            self.md_status = gui.add_markdown("**motion** waiting for data")
            self.marker = gui.add_html(self._marker_html())
        with gui.add_folder("Constraint activity"):
            self.cb = {c: gui.add_checkbox(CONSTRAINT_LABELS[c], False, disabled=True) for c in CONSTRAINTS}
            self.md_constraints = gui.add_markdown(self.model.constraint_markdown())
            row_colors = ("#7f7f7f", "#17becf", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#ff7f0e",
                          "#2ca02c", "#d62728")
            tl_series = [uplot.Series(label="t [s]")] + [
                uplot.Series(label=CONSTRAINT_LABELS.get(r, "motion (static..high)"), stroke=c, width=3)
                for r, c in zip(TIMELINE_ROWS, row_colors)]
            labels = tuple(TIMELINE_LABELS[r] for r in TIMELINE_ROWS)
            self.timeline = gui.add_uplot(
                data=_placeholder(len(TIMELINE_ROWS) + 1), series=tuple(tl_series),
                title="Constraint timeline (last 3 min)",
                scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=False, range=(-0.2, float(len(TIMELINE_ROWS))))},
                axes=(uplot.Axis(), uplot.Axis(splits=tuple(k + 0.35 for k in range(len(TIMELINE_ROWS))),
                                               values=labels, size=100)),
                legend=uplot.Legend(show=False), aspect=1.6)
        with gui.add_folder("Bias convergence") as self._bias_folder:
            self.plot = self._add_bias_plot(with_reference=False)
        if replay is not None:
            self._add_replay_panel(gui, replay)
        with gui.add_folder("Controls"):
            self.txt_notes = gui.add_text("Notes for the recording", "", visible=replay is None)
            self.btn_record = gui.add_button("Start recording", visible=replay is None)
            self.btn_record.on_click(lambda _e: self.toggle_recording())
            self.btn_reference = gui.add_button("Start reference period")
            self.btn_reference.on_click(lambda _e: self.toggle_reference())
            self.btn_reset = gui.add_button("Reset filter")
            self.btn_reset.on_click(lambda _e: self.reset_filter())
            self.vec_inject = gui.add_vector3("Inject bias (deg/s)", (0.0, 0.0, 0.0), step=0.1)
            self.btn_inject = gui.add_button("Apply injected bias")
            self.btn_inject.on_click(lambda _e: self.inject_bias(self.vec_inject.value))
            self.cb_pause = gui.add_checkbox("Pause view", False)
            self.cb_pause.on_update(lambda _e: setattr(self, "paused", bool(self.cb_pause.value)))
            self.btn_save = gui.add_button("Save calibration for this device", visible=replay is None)
            self.btn_save.on_click(lambda _e: self.save_calibration())
            self.cb_path = gui.add_checkbox(f"Show walked path (1:{self.PATH_SCALE:g})", True)
            self.cb_path.on_update(lambda _e: setattr(self.path, "visible", bool(self.cb_path.value)))
        if replay is not None:
            self._reference_from_recording(replay)
        self._thread = threading.Thread(target=self._render_loop, name="gyrocal-view", daemon=True)
        self._thread.start()

    def _add_replay_panel(self, gui, replay) -> None:
        dur = max(float(replay.duration_s), 0.1)
        with gui.add_folder("Replay"):
            self.md_replay = gui.add_markdown(self._replay_markdown())
            self.cb_replay_pause = gui.add_checkbox("Pause replay", replay.paused)
            self.cb_replay_pause.on_update(
                lambda _e: replay.pause() if self.cb_replay_pause.value else replay.resume())
            options = ("1", "4", "max")
            now = "max" if math.isinf(replay.speed) else f"{replay.speed:g}"
            self.dd_speed = gui.add_dropdown("Speed", options, initial_value=now if now in options else "1")
            self.dd_speed.on_update(lambda _e: replay.set_speed(parse_speed(self.dd_speed.value)))
            self.sl_seek = gui.add_slider("Seek to (s)", min=0.0, max=round(dur, 1), step=0.1, initial_value=0.0)
            self.btn_seek = gui.add_button("Restart from there")
            self.btn_seek.on_click(lambda _e: self.seek(self.sl_seek.value))
        replay.on_restart.append(self.model.clear)

    def _replay_markdown(self) -> str:
        r = self.replay
        state = "finished" if r.finished else ("paused" if r.paused else "playing")
        speed = "max" if math.isinf(r.speed) else f"{r.speed:g}x"
        return (f"**replay** {r.name} · {state} at {speed}  \n"
                f"**position** {r.position_s:.1f} / {r.duration_s:.1f} s")

    def _add_bias_plot(self, with_reference: bool, with_injected: bool = False, order: float | None = None):
        """The bias plot: estimate and ±1σ band per axis, the reference as dashed lines, and the
        injected bias as dotted lines while one is injected (the estimate then includes it, as the
        filter sees it, and the reference line is the device's reference plus the injected part).

        viser's uPlot does not take new series on a live chart, so the plot is rebuilt (in place)
        when a reference or an injection appears or goes."""
        import viser.uplot as uplot

        colors = ("#d62728", "#2ca02c", "#1f77b4")
        series = [uplot.Series(label="t [s]")]
        series += [uplot.Series(label=f"b_{a} [deg/s]", stroke=c, width=2) for a, c in zip("xyz", colors)]
        for a, c in zip("xyz", colors):
            series += [uplot.Series(label=f"{a}-σ", stroke=c + "55", width=1),
                       uplot.Series(label=f"{a}+σ", stroke=c + "55", width=1)]
        notes = []
        if with_reference:
            series += [uplot.Series(label=f"ref {a}", stroke=c, width=1.5, dash=(6.0, 4.0))
                       for a, c in zip("xyz", colors)]
            notes.append("dashed: reference" + (" + injected" if with_injected else ""))
        if with_injected:
            series += [uplot.Series(label=f"injected {a}", stroke=c, width=1.5, dash=(2.0, 3.0))
                       for a, c in zip("xyz", colors)]
            notes.append("dotted: injected")
        bands = tuple(uplot.Band(series=(5 + 2 * i, 4 + 2 * i), fill=c + "22") for i, c in enumerate(colors))
        self._plot_layout = (with_reference, with_injected)
        return self.server.gui.add_uplot(
            data=_placeholder(len(series)), series=tuple(series), bands=bands,
            title="Gyro bias ± 1σ" + (f" ({'; '.join(notes)})" if notes else ""),
            scales={"x": uplot.Scale(time=False, auto=True)}, aspect=1.6, order=order)

    @staticmethod
    def _recording_reference(rec, t0_s: float, t1_s: float) -> dict[str, Any] | None:
        """The gyro mean and spread of ``rec`` over ``t0_s``..``t1_s`` (None: no samples there), in
        the form ``ReferenceMarker.stop`` returns."""
        from estimator.reference import reference_bias

        try:
            mean, std, n = reference_bias(rec.t_s, rec.gyro_rad_s, t0_s, t1_s)
        except ValueError:
            return None
        return {"t0_s": t0_s, "t1_s": t1_s, "bias_rad_s": mean.tolist(), "std_rad_s": std.tolist(), "n": n}

    def _reference_from_recording(self, replay) -> None:
        """Replay: the recording's marked reference period, else its detected final static period."""
        from estimator.reference import final_reference_period

        rec = replay.rec
        marked = (rec.meta or {}).get("marked_reference_s")
        if marked is not None:
            period, source = (float(marked[0]), float(marked[1])), "marked"
        else:
            period, source = final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2), "final static period"
        ref = self._recording_reference(rec, *period) if period is not None else None
        if ref is not None:
            self.model.set_reference(ref["t0_s"], ref["t1_s"], ref["bias_rad_s"], ref["std_rad_s"], ref["n"], source)

    def toggle_reference(self) -> dict[str, Any] | None:
        """Start marking a reference period, or end it: the gyro mean over it becomes the reference
        (plotted, compared in the status, and written to the recording in progress). Returns the
        reference when one was just ended, else None."""
        with self._lock:
            if not self.ref_marker.active:
                if self.replay is not None:
                    s = self.model.state
                    self._replay_ref_t0 = s.t_s if s is not None else float(self.replay.rec.t_s[0])
                self.ref_marker.start()
                self.btn_reference.label = "End reference period"
                return None
            ref = self.ref_marker.stop()
            self.btn_reference.label = "Start reference period"
            if self.replay is not None:  # the player feeds no raw samples: take them from the recording
                s = self.model.state
                t1 = s.t_s if s is not None else self._replay_ref_t0
                ref = self._recording_reference(self.replay.rec, self._replay_ref_t0, t1)
            if ref is None:
                self.error = "reference period too short (no samples): hold the device still, then end it"
                return None
            from estimator.reference import GYRO_STD_MAX_RAD_S

            moved = max(ref["std_rad_s"])
            self.error = (f"the device moved during the reference period (gyro std {moved / DEG:.2f} deg/s > "
                          f"{GYRO_STD_MAX_RAD_S / DEG:.1f}): it is not a bias reference; mark it again while "
                          "holding the device still" if moved > GYRO_STD_MAX_RAD_S else None)
            self.model.set_reference(ref["t0_s"], ref["t1_s"], ref["bias_rad_s"], ref["std_rad_s"], ref["n"])
            annotate = getattr(self.pipe, "annotate", None)
            if annotate is not None:
                annotate("reference", ref)
            return ref

    def seek(self, t_s: float) -> None:
        """Replay only: restart from ``t_s`` (s from the recording's start) with a fresh calibrator."""
        if self.replay is not None:
            self.replay.seek(float(t_s))

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    # -------------------------------------------------------------- controls
    def _inject(self):
        return self.pipe.inject_gyro_bias_dps if self.pipe is not None else (0.0, 0.0, 0.0)

    def toggle_recording(self) -> str | None:
        """Start or stop recording; returns the file while recording (None when stopped)."""
        from .recorder import McapRecorder, default_recording_path

        with self._lock:
            if self.recorder is None:
                if self.pipe is None:
                    return None
                info = self.pipe.source.info
                path = default_recording_path(info.uri.replace(":", "-"), self.context, self.record_dir)
                try:
                    rec = McapRecorder(path, source=self.pipe.source, metadata={
                        "context": self.context or "", "device_uri": info.uri,
                        "injected_gyro_bias_dps": list(self._inject()), "simulation": self.sim_meta,
                        "notes": str(self.txt_notes.value)})
                except Exception as err:  # noqa: BLE001 - shown in the view; calibration goes on
                    self.error = str(err)
                    return None
                self.recorder, self._rec_listener = rec, ThreadedListener(rec, "view-recorder")
                self.pipe.add_listener(self._rec_listener)
                self.btn_record.label = "Stop recording"
                return str(path)
            if self._rec_listener is None:  # the --record file: runs as long as the pipeline
                return str(self.recorder.path)
            self.pipe.remove_listener(self._rec_listener)
            self._rec_listener.stop()
            if self.recorder.error is not None:
                self.error = str(self.recorder.error)
            self.recorder = self._rec_listener = None
            self.btn_record.label = "Start recording"
            return None

    def reset_filter(self) -> None:
        if self.pipe is not None:
            self.pipe.reset_filter()

    def inject_bias(self, dps) -> None:
        if self.pipe is not None:
            self.pipe.inject_gyro_bias_dps = tuple(float(v) for v in dps)

    def save_calibration(self) -> str | None:
        if self.pipe is None or self.model.state is None:
            return None
        try:
            from .calibration_store import CalibrationStore

            path = CalibrationStore().save(self.pipe.source.info, self.model.state, self._inject())
        except Exception as err:  # noqa: BLE001 - shown in the view
            self.error = f"saving calibration failed: {err}"
            return None
        self.error = None
        self.model.saved_note = f"{path} at t = {self.model.state.t_s:.1f} s ({time.strftime('%H:%M:%S')})"
        return str(path)

    # -------------------------------------------------------------- rendering
    def _marker_html(self) -> str:
        s = self.model.state
        active = ",".join(self.model.active) if s else ""
        motion = s.motion if s else ""
        t = f"{s.t_s:.4f}" if s else ""
        bias = ""
        if s is not None:
            b = np.asarray(s.gyro_bias_rad_s) / DEG - np.asarray(self._inject())
            bias = ",".join(f"{v:.5f}" for v in b)
        rec = str(self.recorder.path) if self.recorder is not None else ""
        ref = self.model.reference
        refs = ",".join(f"{v / DEG:.5f}" for v in ref["bias_rad_s"]) if ref is not None else ""
        return (f'<div id="bench-state" data-tick="{self.ticks}" data-t="{t}" data-active="{active}" '
                f'data-motion="{motion}" data-bias="{bias}" data-recording="{rec}" '
                f'data-reference="{refs}"></div>')

    def render(self, plot: bool = True, text: bool = True) -> None:
        """Push the newest state to the page (called by the render thread; callable in tests).

        Always: attitude, constraint indicators (when they change) and the marker; ``text``: the
        status, constraint table and replay panels; ``plot``: the bias plot, the timeline, the path.
        One ``atomic`` batch, so the page applies it in one frame."""
        if self.paused:
            return
        self.ticks += 1
        s = self.model.state
        rec = self.recorder
        if rec is not None and rec.error is not None:
            self.error = str(rec.error)
        with self.server.atomic():
            if s is not None:
                self.body.wxyz = q_viser_from_q_nb(s.q_nb)
                active = frozenset(self.model.active)
                if active != self._shown_active:
                    self._shown_active = active
                    for c, box in self.cb.items():
                        box.value = c in active
            self.marker.content = self._marker_html()
            if text:
                backlog = self._rec_listener.backlog if self._rec_listener is not None else 0
                self.md_status.content = self.model.status_markdown(
                    self.pipe, str(rec.path) if rec is not None else None, self._inject(), self.error, backlog)
                self.md_constraints.content = self.model.constraint_markdown()
                if self.replay is not None:
                    self.md_replay.content = self._replay_markdown()
            if plot and s is not None:  # nothing to plot before the first state
                self._render_plots()

    def _render_plots(self) -> None:
        inj = tuple(float(v) for v in self._inject())
        injected = any(inj)
        arrays = self.model.plot_arrays((0.0, 0.0, 0.0) if injected else inj)  # (deg/s) as the filter sees it
        t = arrays[0]
        ref = self.model.reference_arrays(t)
        extra: tuple = ()
        if ref is not None:
            extra += tuple(r + v for r, v in zip(ref, inj)) if injected else tuple(ref)
        if injected:
            extra += tuple(np.full(t.shape, v) for v in inj)
        layout = (ref is not None, injected)
        if layout != self._plot_layout:
            order = self.plot.order
            self.plot.remove()
            with self._bias_folder:
                self.plot = self._add_bias_plot(*layout, order=order)
        if t.size:  # never an empty chart: see _placeholder
            self.plot.data = arrays + extra
        timeline = self.model.timeline_arrays()
        if timeline[0].size:
            self.timeline.data = timeline
        if self.cb_path.value:
            self.path.points = self.model.path_segments_m()

    def _render_loop(self) -> None:
        """Render each new state as it comes (at most ``scene_hz``); text and plots at their rates.
        With no new state (paused source, waiting) the text still refreshes at ``text_hz``."""
        last_state = next_text = next_plot = 0.0
        while not self._stop.is_set():
            new_state = self._wake.wait(self.text_dt)
            self._wake.clear()
            now = time.monotonic()
            if new_state and now - last_state < self.scene_dt:  # at most scene_hz state pushes
                if self._stop.wait(self.scene_dt - (now - last_state)):
                    break
                now = time.monotonic()
            do_text, do_plot = now >= next_text, now >= next_plot
            if not (new_state or do_text or do_plot):
                continue
            if do_text:
                next_text = now + self.text_dt
            if do_plot:
                next_plot = now + self.plot_dt
            try:
                self.render(plot=do_plot, text=do_text)
                self.server.flush()  # send now, not at the end of viser's 1/60 s batching window
            except Exception as err:  # noqa: BLE001 - a client vanishing must not kill the view
                self.error = f"view: {err}"
            if new_state:
                last_state = now

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        if self.recorder is not None and self.pipe is not None:
            self.toggle_recording()
        self.server.stop()


def announce(view: BenchView, device_uri: str, label: str = "gyrocal view", no_browser: bool = False) -> None:
    """Print the JSON line ``{"url", "port", "device"}`` (first stdout line, for scripts and tests)
    and a human line, and open a browser unless ``no_browser``."""
    print(json.dumps({"url": view.url, "port": view.port, "device": device_uri}), flush=True)
    print(f"{label} at {view.url}  (Ctrl-C to stop)", flush=True)
    if not no_browser:
        import webbrowser

        webbrowser.open(view.url)


def _level_grid_segments(half_m: float, step_m: float) -> np.ndarray:
    """Line segments (N, 2, 3) of a square grid in the level plane z = 0, centred on the origin."""
    ticks = np.arange(-half_m, half_m + 1e-9, step_m)
    segs = [((x, -half_m, 0.0), (x, half_m, 0.0)) for x in ticks]
    segs += [((-half_m, y, 0.0), (half_m, y, 0.0)) for y in ticks]
    return np.asarray(segs, np.float32)


def _placeholder(n_arrays: int) -> tuple[np.ndarray, ...]:
    """One point at t = 0 for a chart that has no data yet. viser's uPlot keeps the x range
    relative to the data's span; an empty first array gives an infinite span and a NaN range that
    the chart never recovers from (the page then shows an empty plot for good)."""
    return tuple(np.zeros(1) for _ in range(n_arrays))


def parse_speed(text) -> float:
    """Replay speed: ``1``, ``4`` (x real time) or ``max`` (as fast as the calibrator runs)."""
    if str(text).strip().lower() in ("max", "inf"):
        return math.inf
    v = float(text)
    if not v > 0:
        raise ValueError(f"speed must be > 0 or 'max', got {text!r}")
    return v


def run_view_app(args, *, device: str | None = None, built=None) -> int:
    """``gyrocal live`` (not headless) and ``gyrocal demo``: pipeline + view until duration/Ctrl-C.

    ``built``: (pipeline, recorder, estimates_writer, sim_meta) made by the caller (the demo's own
    feed); default ``cmd_live.build_pipeline(args)``. The first stdout line is JSON
    ``{"url": ..., "port": ...}`` (for scripts and tests)."""
    from .session import StopFlag as _StopFlag, build_pipeline, summary_lines

    if built is None:
        built = build_pipeline(args, record_path=getattr(args, "record", None))
    pipe, rec, est, sim_meta = built
    stop = _StopFlag()
    pipe.start()
    try:
        view = BenchView(pipe, host=args.host, port=args.port, context=args.context, sim_meta=sim_meta)
    except BaseException:
        pipe.stop()
        raise
    if rec is not None:
        view.recorder = rec  # shown in the status; stopped with the pipeline
    announce(view, pipe.source.info.uri, no_browser=getattr(args, "no_browser", False))
    try:
        pipe.run_for(getattr(args, "duration", None), stop)
    finally:
        if rec is not None:
            view.recorder = None
        view.close()
    for line in summary_lines(pipe):
        print(line)
    sys.stdout.flush()
    return 0
