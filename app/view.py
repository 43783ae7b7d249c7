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

Layout. The first screen (1280x800 and up, no scrolling; tests/test_browser.py checks it) holds
the 3-D attitude, then in the panel: the motion and constraints in use, one row per bias axis
(calibrated / learning / not observable, with why: ``ViewModel.axis_states``), the link health
line, the bias plot and the constraint strip. Every line of the top block is one line high
(ellipsis, full text as a tooltip), so a long reason never pushes the plot down. The controls come
next, then the full status and the NIS/R table in folders that start closed. The bias plot's y
range is set by the server (``bias_plot_range``, ``hold_range``): everything for the first seconds,
then around the estimates of the last half minute, so that 0.05 deg/s is seen; it shows the last
1/2/5/10 min.

Reference. A static reference (the gyro mean over a period the user held the device still) is
drawn as dashed lines on the bias plot, and the status shows the estimate's error against it; the
first reference switches the plot to the error against it ("Plot" toggle). Live,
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


OBS_WINDOW_S = 30.0   # an axis whose sigma did not shrink over this (device time) is not observable
OBS_SHRINK = 0.05     # ... by at least this fraction
HEADING_VERDICT_S = 4.0  # a heading-check contradiction holds axes until the next check (every 3 s)
FULL_VIEW_S = 10.0    # the bias plot shows everything (sigma bands included) for the first seconds
FULL_VIEW_SIGMA_DPS = 1.0  # ... and while any sigma is above this (start, after a reset)
ZOOM_TAIL_S = 30.0    # then it zooms to the estimates of the last seconds
ZOOM_BAND_DPS = 0.15  # ... with at most this much of each sigma band (wider bands run off the plot)
ZOOM_MIN_SPAN_DPS = 0.25  # ... and at least this span (0.05 deg/s at most a fifth of it: noise not blown up)
LINK_RATE_S, LINK_BAD_S, LINK_STALL_S = 3.0, 10.0, 2.0  # link health: rate window, error memory, stall
PLOT_WINDOWS = {"1 min": 60.0, "2 min": 120.0, "5 min": 300.0, "10 min": 600.0}
PLOT_MODES = ("bias", "error vs reference")
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
STATE_STYLE = {"calibrated": ("#146c2e", "#dff3e4"), "learning": ("#7a4d00", "#fdefd2"),
               "not observable": ("#a3001b", "#fde2e6"), "waiting": ("#555555", "#eeeeee")}
LINK_COLORS = {"ok": "#1e9e45", "dropping": "#d98200", "stalled": "#c8102e", "paused": "#888888",
               "finished": "#888888", "none": "#888888"}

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


def bias_plot_range(arrays: tuple[np.ndarray, ...], extra_levels=(), *, first_t_s: float = math.nan,
                    ) -> tuple[float, float]:
    """The y range (deg/s) the bias plot wants for ``arrays`` = (t, v_x, v_y, v_z, v_x-s, v_x+s, ...)
    as ``ViewModel.plot_arrays`` / ``error_arrays`` give them, plus constant ``extra_levels`` (the
    reference lines, the zero line) that must stay in view.

    Full view (every trace and band) for the first ``FULL_VIEW_S`` after ``first_t_s`` and while a
    sigma is above ``FULL_VIEW_SIGMA_DPS``; then around the estimates of the last ``ZOOM_TAIL_S``
    (after those first seconds), each widened by its newest sigma capped at ``ZOOM_BAND_DPS``, at
    least ``ZOOM_MIN_SPAN_DPS``."""
    t = arrays[0]
    v = np.vstack(arrays[1:4])
    lo_b, hi_b = np.vstack(arrays[4:10:2]), np.vstack(arrays[5:10:2])
    sig_now = 0.5 * (hi_b[:, -1] - lo_b[:, -1])
    levels = [float(x) for x in extra_levels if x == x]
    if not (t[-1] - first_t_s >= FULL_VIEW_S) or float(np.nanmax(sig_now)) > FULL_VIEW_SIGMA_DPS:
        lo, hi = float(np.nanmin(lo_b)), float(np.nanmax(hi_b))
    else:
        tail = t >= max(t[-1] - ZOOM_TAIL_S, first_t_s + FULL_VIEW_S)  # not the start's transient
        band = np.minimum(sig_now, ZOOM_BAND_DPS)
        lo = float(np.nanmin(v[:, tail].min(axis=1) - band))
        hi = float(np.nanmax(v[:, tail].max(axis=1) + band))
    if levels:
        lo, hi = min(lo, *levels), max(hi, *levels)
    if hi - lo < ZOOM_MIN_SPAN_DPS:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * ZOOM_MIN_SPAN_DPS, mid + 0.5 * ZOOM_MIN_SPAN_DPS
    return lo, hi


def hold_range(shown: tuple[float, float] | None, wanted: tuple[float, float],
               slack: float = 2.5) -> tuple[float, float]:
    """The y range to show: ``shown`` while it still holds ``wanted`` and is at most ``slack`` times
    its span (so the axis does not move at every update), else ``wanted`` padded by 15 % and
    rounded out to a step of 1, 2 or 5 x 10^k of about a tenth of the span."""
    lo, hi = wanted
    span = max(hi - lo, 1e-9)
    if shown is not None and shown[0] <= lo and shown[1] >= hi and shown[1] - shown[0] <= slack * span:
        return shown
    lo, hi = lo - 0.15 * span, hi + 0.15 * span
    raw = (hi - lo) / 10.0
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw)
    return (math.floor(lo / step) * step, math.ceil(hi / step) * step)


class ViewModel:
    """What the page shows, built from calibrator states and pipeline counters (no viser here).

    Bias history: every state's bias and sigma in a ring of ``history_rows`` rows covering at
    least ``history_s`` (when the ring fills it drops the rows older than that, and if it is still
    full it keeps every other row and from then on every other state). The plot shows the last
    ``window_s`` of it (``set_window``) thinned to at most ``max_points`` points (rows chosen by
    their index in the whole session, so a point does not jump between two pushes). The constraint
    timeline keeps the last ``timeline_s`` of device time in ``timeline_bin_s`` bins (a constraint
    counts as active in a bin if any epoch in it used it; the motion level is the bin's highest); the
    walked path keeps a horizontal position every ``path_every_s`` for the last ``path_s``."""

    def __init__(self, history_s: float = 600.0, max_points: int = 600, timeline_s: float = 180.0,
                 timeline_bin_s: float = 0.5, path_s: float = 300.0, path_every_s: float = 0.5,
                 window_s: float = 120.0, history_rows: int = 1 << 14) -> None:
        self.history_s = history_s
        self.window_s = min(window_s, history_s)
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
        self._h = np.empty((max(int(history_rows), 2 * max_points, 16), 7))  # t, b xyz, sigma xyz (rad/s)
        self._hn = 0        # rows in use: _h[:_hn], oldest first
        self._hbase = 0     # session index of row 0 (in kept rows)
        self._hstride = 1   # keep one state in _hstride
        self._hskip = 0
        self._htail: tuple | None = None
        self.first_t_s = math.nan  # device time of the first state (since start or clear)
        self.last_used_t: dict[str, float] = {}  # constraint -> device time it was last used
        self._link: collections.deque = collections.deque(maxlen=64)  # (host s, samples, dropped + CRC)
        self._link_samples, self._link_new_s = -1, math.nan  # sample count and when it last grew
        self.last_record: dict[str, Any] = {}   # constraint -> last UpdateRecord
        self.heading_verdict: Any = None  # the last "heading_check" record (a contradiction)
        self.counts: dict[str, list[int]] = {c: [0, 0] for c in CONSTRAINTS}  # accepted, rejected
        self.active: tuple[str, ...] = ()  # constraints of the newest filter epoch (held between them)

    def clear(self) -> None:
        """Forget everything (a replay restarted from another time)."""
        with self._lock:
            self.state = None
            self.n_states = 0
            self._hn = self._hbase = self._hskip = 0
            self._hstride = 1
            self._htail = None
            self.first_t_s = math.nan
            self.last_used_t.clear()
            self.last_record.clear()
            self.heading_verdict = None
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

    def set_window(self, window_s: float) -> None:
        """Show the last ``window_s`` of the bias history (at most ``history_s``)."""
        self.window_s = min(float(window_s), self.history_s)

    def _append_history(self, row) -> None:
        h = self._h
        if self._hn == h.shape[0]:
            n = self._hn
            i0 = int(np.searchsorted(h[:n, 0], row[0] - self.history_s, "left"))
            if i0 == 0:  # all within history_s: keep every other row (even session indices)
                keep = np.arange((-self._hbase) % 2, n, 2)
                m = keep.size
                h[:m] = h[keep]
                self._hbase = (self._hbase + int(keep[0])) // 2
                self._hstride *= 2
            else:
                m = n - i0
                h[:m] = h[i0:n].copy()
                self._hbase += i0
            self._hn = m
        h[self._hn] = row
        self._hn += 1

    def push(self, s: CalibrationState) -> None:
        with self._lock:
            self.state = s
            self.n_states += 1
            if self.first_t_s != self.first_t_s:
                self.first_t_s = s.t_s
            if s.records or s.active:  # output epochs between filter epochs carry no updates
                self.active = tuple(s.active)
                for c in s.active:
                    self.last_used_t[c] = s.t_s
            for r in s.records:
                self.last_record[r.constraint] = r
                if r.constraint == "heading_check":
                    self.heading_verdict = r
                self.counts.setdefault(r.constraint, [0, 0])[0 if r.accepted else 1] += 1
            row = (s.t_s, *s.gyro_bias_rad_s, *s.gyro_bias_sigma_rad_s)
            self._htail = row  # the newest state is always plotted, kept in the ring or not
            self._hskip += 1
            if self._hskip >= self._hstride:
                self._hskip = 0
                self._append_history(row)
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

    def _window_rows(self, window_s: float | None = None) -> np.ndarray:
        """The history rows of the last ``window_s`` (default ``self.window_s``), thinned to at most
        ``max_points`` (every k-th row of the session, and always the newest)."""
        with self._lock:
            n = self._hn
            if n == 0:
                return np.empty((0, 7))
            h = self._h[:n]
            w = self.window_s if window_s is None else window_s
            i0 = int(np.searchsorted(h[:, 0], h[-1, 0] - w, "left"))
            k = max(1, math.ceil((n - i0) / self.max_points))
            first = i0 + (-(self._hbase + i0)) % k
            idx = np.arange(first, n, k)
            if idx.size == 0 or idx[-1] != n - 1:
                idx = np.append(idx, n - 1)
            rows = h[idx]
            tail = self._htail
            if tail is not None and tail[0] > rows[-1, 0]:
                rows = np.vstack([rows, tail])
            return rows[-self.max_points:].copy()

    def plot_arrays(self, inject_dps=(0.0, 0.0, 0.0), window_s: float | None = None) -> tuple[np.ndarray, ...]:
        """(t, bx, by, bz, bx-s, bx+s, by-s, by+s, bz-s, bz+s) in s and deg/s (injected part
        removed) over the plot window."""
        h = self._window_rows(window_s)
        t = h[:, 0]
        b = h[:, 1:4] / DEG - np.asarray(inject_dps, float)
        sg = h[:, 4:7] / DEG
        out = [t, b[:, 0], b[:, 1], b[:, 2]]
        for i in range(3):
            out += [b[:, i] - sg[:, i], b[:, i] + sg[:, i]]
        return tuple(out)

    def error_arrays(self, inject_dps=(0.0, 0.0, 0.0), window_s: float | None = None) -> tuple[np.ndarray, ...] | None:
        """(t, ex, ey, ez, ex-s, ex+s, ..., ez+s, zero): the estimate (injected part removed) minus
        the reference, deg/s, with its ±1σ band and the reference itself as the zero line; None
        without a reference."""
        ref = self.reference
        if ref is None:
            return None
        a = self.plot_arrays(inject_dps, window_s)
        r = [v / DEG for v in ref["bias_rad_s"]]
        out = [a[0]] + [a[1 + i] - r[i] for i in range(3)]
        for i in range(3):
            out += [a[4 + 2 * i] - r[i], a[5 + 2 * i] - r[i]]
        return tuple(out) + (np.zeros(a[0].shape),)

    def reference_arrays(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The reference (deg/s) as three constant series on the plot's time base, or None."""
        ref = self.reference
        if ref is None:
            return None
        return tuple(np.full(t.shape, v / DEG) for v in ref["bias_rad_s"])  # type: ignore[return-value]

    def sigma_at(self, t_s: float) -> np.ndarray | None:
        """The bias sigma (rad/s) of the newest history row at or before device time ``t_s``."""
        with self._lock:
            n = self._hn
            if n == 0 or self._h[0, 0] > t_s:
                return None
            i = int(np.searchsorted(self._h[:n, 0], t_s, "right")) - 1
            return self._h[i, 4:7].copy()

    def axis_states(self, publish_sigma_dps: float = 0.05, inject_dps=(0.0, 0.0, 0.0)) -> list[dict[str, Any]]:
        """Per bias axis: {"axis", "state", "bias_dps", "sigma_dps", "why"}; state one of "waiting",
        "calibrated", "learning", "not observable".

        CalibrationState carries no observability reason, so the view derives it: "calibrated" is
        the estimator's published flag; "learning" with the heading check's verdict while that check
        holds the axis back (a "heading_check" record of the last ``HEADING_VERDICT_S``); otherwise
        "learning" while the sigma is below the publishing
        threshold (the evaluation waits for consistent innovations), while the run is younger than
        ``OBS_WINDOW_S``, while the sigma shrank by at least ``OBS_SHRINK`` over that window, or while
        it is within twice the threshold; otherwise "not observable", with the reason
        read from the same states: no constraint used, mostly high dynamics, or the axis near the
        vertical without magnetometer or zero-rate updates (its bias only turns the heading)."""
        s = self.state
        if s is None:
            return [{"axis": a, "state": "waiting", "bias_dps": math.nan, "sigma_dps": math.nan,
                     "why": "no data yet"} for a in "xyz"]
        b = np.asarray(s.gyro_bias_rad_s) / DEG - np.asarray(inject_dps, float)
        sg = np.asarray(s.gyro_bias_sigma_rad_s) / DEG
        age = s.t_s - self.first_t_s
        then = self.sigma_at(s.t_s - OBS_WINDOW_S)
        then_dps = None if then is None else then / DEG
        used = {c for c, t in self.last_used_t.items() if s.t_s - t <= OBS_WINDOW_S}
        with self._lock:
            bins = [b_ for b_ in self._timeline if s.t_s - b_[0] <= OBS_WINDOW_S]
        high = MOTION_LEVEL["high_dynamics"]
        mostly_high = bool(bins) and sum(1 for b_ in bins if b_[1] >= high) > 0.5 * len(bins)
        w, x, y, z = s.q_nb
        down = (2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z)  # C_nb[2, :]
        hv = self.heading_verdict
        held = ()
        if hv is not None and s.t_s - hv.t_s <= HEADING_VERDICT_S:
            held = hv.reason.rpartition("holding ")[2].split()
        out = []
        for i, a in enumerate("xyz"):
            row = {"axis": a, "bias_dps": float(b[i]), "sigma_dps": float(sg[i])}
            if s.published[i]:
                row.update(state="calibrated", why=f"published: σ < {publish_sigma_dps:g}, innovations consistent")
            elif a in held:
                row.update(state="learning", why="held back: " + hv.reason.partition(": ")[2].partition("; ")[0])
            elif sg[i] <= publish_sigma_dps:
                row.update(state="learning", why=f"σ below the {publish_sigma_dps:g} target: waiting for "
                                                 "consistent innovations")
            elif age < OBS_WINDOW_S or then_dps is None:
                row.update(state="learning", why=f"σ {sg[i]:.3f} → target {publish_sigma_dps:g}")
            elif sg[i] < (1.0 - OBS_SHRINK) * then_dps[i]:
                row.update(state="learning", why=f"σ {then_dps[i]:.3f} → {sg[i]:.3f} in {OBS_WINDOW_S:g} s, "
                                                 f"target {publish_sigma_dps:g}")
            elif sg[i] <= 2.0 * publish_sigma_dps:
                row.update(state="learning", why=f"σ {sg[i]:.3f}, near the {publish_sigma_dps:g} target")
            else:
                if not used:
                    why = f"no constraint used in {OBS_WINDOW_S:g} s"
                elif mostly_high:
                    why = "mostly high dynamics: constraints off"
                elif abs(down[i]) > 0.9 and not used & {"mag", "zero_rate"}:
                    why = "about the vertical: needs the magnetometer or lying still"
                else:
                    why = f"σ flat for {OBS_WINDOW_S:g} s: this motion does not excite it"
                row.update(state="not observable", why=why)
            out.append(row)
        return out

    def link_health(self, pipe, now_s: float | None = None) -> dict[str, Any]:
        """The link's health: {"state": "ok"|"dropping"|"stalled"|"paused"|"finished"|"none",
        "rate", "dropped", "crc", "latency_ms", "text" (the numbers in one line), "device"}. ``rate`` is samples/s over the last
        ``LINK_RATE_S`` (host time); "dropping": dropped samples or CRC errors grew in the last
        ``LINK_BAD_S``; "stalled": no sample for ``LINK_STALL_S``."""
        if pipe is None:
            return {"state": "none", "rate": 0.0, "dropped": 0, "crc": 0, "latency_ms": math.nan,
                    "text": "no device", "device": ""}
        now = time.monotonic() if now_s is None else now_s
        st, ls = pipe.stats, pipe.source.stats
        dropped = max(ls.dropped_samples, st.dropped_before)
        bad = dropped + ls.crc_errors
        hist = self._link
        if not hist or st.samples != self._link_samples:
            self._link_samples, self._link_new_s = st.samples, now
        if not hist or now - hist[-1][0] >= 0.2:
            hist.append((now, st.samples, bad))
        old = [e for e in hist if now - e[0] <= LINK_RATE_S]
        dt = now - old[0][0] if old else 0.0
        rate = (st.samples - old[0][1]) / dt if dt >= 0.5 else st.samples_per_s
        stalled = now - self._link_new_s >= LINK_STALL_S
        recent_bad = any(e[2] < bad for e in hist if now - e[0] <= LINK_BAD_S)
        if getattr(pipe, "finished", False):
            state = "finished"
        elif getattr(pipe, "paused", False):
            state = "paused"
        elif stalled:
            state = "stalled"
        elif recent_bad:
            state = "dropping"
        else:
            state = "ok"
        lat = st.last_latency_s
        lat_ms = lat * 1e3 if lat == lat else math.nan
        info = pipe.source.info
        text = (f"{rate:.0f} samples/s · dropped {dropped} · CRC errors {ls.crc_errors} · "
                f"latency {'-' if lat_ms != lat_ms else f'{lat_ms:.0f} ms'}")
        return {"state": state, "rate": rate, "dropped": dropped, "crc": ls.crc_errors, "latency_ms": lat_ms,
                "text": text, "device": f"{info.uri} ({info.chip}, {info.driver})"}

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
        # the first screen (1280x800 and up): axis states and link, the bias plot, the constraint
        # strip; the counters and the NIS/R table below, in folders that start closed
        self._plot_mode_chosen = False  # the user picked a plot mode: no automatic switch
        self._y_shown: tuple[float, float] | None = None
        with gui.add_folder("Calibration"):
            self.html_calibration = gui.add_html(self._calibration_html())
            self.marker = gui.add_html(self._marker_html())
        with gui.add_folder("Bias convergence") as self._bias_folder:
            self.dd_plot = gui.add_dropdown("Plot", PLOT_MODES, initial_value=PLOT_MODES[0])
            self.dd_plot.on_update(lambda _e: self._choose_plot_mode())
            self._plot_asked = PLOT_MODES[0]
            self.plot = self._add_bias_plot(("bias", False, False))
        with gui.add_folder("Constraints and motion, last 3 min"):
            row_colors = ("#7f7f7f", "#17becf", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#ff7f0e",
                          "#2ca02c", "#d62728")
            tl_series = [uplot.Series(label="t [s]")] + [
                uplot.Series(label=CONSTRAINT_LABELS.get(r, "motion (static..high)"), stroke=c, width=2,
                             points={"show": False})
                for r, c in zip(TIMELINE_ROWS, row_colors)]
            labels = tuple(TIMELINE_LABELS[r] for r in TIMELINE_ROWS)
            self.timeline = gui.add_uplot(
                data=_placeholder(len(TIMELINE_ROWS) + 1), series=tuple(tl_series),
                scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=False, range=(-0.2, float(len(TIMELINE_ROWS))))},
                axes=(uplot.Axis(size=22, font="10px sans-serif"),
                      uplot.Axis(splits=tuple(k + 0.35 for k in range(len(TIMELINE_ROWS))), values=labels,
                                 size=72, font="10px sans-serif", gap=2)),
                legend=uplot.Legend(show=False), height=125, padding=(6, 12, 0, 0))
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
            self.dd_window = gui.add_dropdown("Bias plot: last", tuple(PLOT_WINDOWS), initial_value="2 min")
            self.dd_window.on_update(lambda _e: self.model.set_window(PLOT_WINDOWS[str(self.dd_window.value)]))
            self.cb_path = gui.add_checkbox(f"Show walked path (1:{self.PATH_SCALE:g})", True)
            self.cb_path.on_update(lambda _e: setattr(self.path, "visible", bool(self.cb_path.value)))
        with gui.add_folder("Status and counters", expand_by_default=False):
            self.md_status = gui.add_markdown("**motion** waiting for data")
        with gui.add_folder("Constraints: NIS, R, verdicts", expand_by_default=False):
            self.cb = {c: gui.add_checkbox(CONSTRAINT_LABELS[c], False, disabled=True) for c in CONSTRAINTS}
            self.md_constraints = gui.add_markdown(self.model.constraint_markdown())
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

    def _add_bias_plot(self, layout: tuple[str, bool, bool], order: float | None = None):
        """The bias plot for ``layout`` = (mode, with_reference, with_injected).

        "bias": estimate and ±1σ band per axis, the reference as dashed lines, and the injected
        bias as dotted lines while one is injected (the estimate then includes it, as the filter
        sees it, and the reference line is the device's reference plus the injected part).
        "error vs reference": the estimate (injected part removed) minus the reference, its ±1σ
        band, and the reference as the dashed zero line.

        No legend (its rows of empty readouts took more room than the plot): the axis colours are
        the ones of the axis rows above it. viser's uPlot does not take new series on a live chart,
        so the plot is rebuilt (in place) when the layout changes; the y range is set by the server
        (``bias_plot_range``, ``hold_range``) and sent only when it moves."""
        import viser.uplot as uplot

        mode, with_reference, with_injected = layout
        name = "b" if mode == "bias" else "e"
        series = [uplot.Series(label="t [s]")]
        series += [uplot.Series(label=f"{name}_{a} [deg/s]", stroke=c, width=2) for a, c in zip("xyz", AXIS_COLORS)]
        for a, c in zip("xyz", AXIS_COLORS):
            series += [uplot.Series(label=f"{a}-σ", stroke=c + "55", width=1),
                       uplot.Series(label=f"{a}+σ", stroke=c + "55", width=1)]
        notes = []
        if mode != "bias":
            series.append(uplot.Series(label="reference", stroke="#333333", width=1.5, dash=(6.0, 4.0)))
            title = "Error vs reference ± 1σ, deg/s"
        else:
            title = "Gyro bias ± 1σ, deg/s"
            if with_reference:
                series += [uplot.Series(label=f"ref {a}", stroke=c, width=1.5, dash=(6.0, 4.0))
                           for a, c in zip("xyz", AXIS_COLORS)]
                notes.append("dashed: reference" + (" + injected" if with_injected else ""))
            if with_injected:
                series += [uplot.Series(label=f"injected {a}", stroke=c, width=1.5, dash=(2.0, 3.0))
                           for a, c in zip("xyz", AXIS_COLORS)]
                notes.append("dotted: injected")
            if str(self.dd_plot.value) != "bias":
                notes.append("no reference yet")
        bands = tuple(uplot.Band(series=(5 + 2 * i, 4 + 2 * i), fill=c + "22") for i, c in enumerate(AXIS_COLORS))
        self._plot_layout = layout
        return self.server.gui.add_uplot(
            data=_placeholder(len(series)), series=tuple(series), bands=bands,
            title=title + (f" ({'; '.join(notes)})" if notes else ""),
            scales=self._bias_scales(), axes=(uplot.Axis(size=28), uplot.Axis(size=48)),
            legend=uplot.Legend(show=False), height=200, padding=(10, 12, 0, 0), order=order)

    def _bias_scales(self) -> dict:
        import viser.uplot as uplot

        sc = {"x": uplot.Scale(time=False, auto=True)}
        if self._y_shown is not None:
            sc["y"] = uplot.Scale(auto=False, range=self._y_shown)
        return sc

    def _choose_plot_mode(self) -> None:
        self._plot_mode_chosen = True

    def plot_mode(self) -> str:
        """The mode the bias plot shows: "error vs reference" when asked for and a reference is
        known, else "bias". The first reference switches it to "error vs reference" once, unless
        the user has picked a mode."""
        if self.model.reference is not None and not self._plot_mode_chosen and str(self.dd_plot.value) == "bias":
            self._plot_mode_chosen = True  # once
            self.dd_plot.value = PLOT_MODES[1]
        return PLOT_MODES[1] if str(self.dd_plot.value) != "bias" and self.model.reference is not None else "bias"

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
    def _publish_sigma_dps(self) -> float:
        cfg = getattr(self.pipe, "config", None)
        return float(getattr(cfg, "publish_sigma_dps", None) or 0.05)

    def _calibration_html(self) -> str:
        """The first lines of the panel: motion and the constraints in use, one row per bias axis
        (state, estimate ± sigma, and why while not calibrated), the link health line, any error.
        The rows carry ``data-axis``/``data-state``/``data-bias``/``data-sigma`` for scripts and
        tests; the block ``#calibration`` carries ``data-t`` (device time of the state shown)."""
        import html

        m = self.model
        s = m.state
        inj = self._inject()
        head = "waiting for data"
        if s is not None:
            using = " + ".join(TIMELINE_LABELS.get(c, c) for c in m.active) or "no constraint"
            head = f"<b>{html.escape(s.motion.replace('_', ' '))}</b> · t {s.t_s:.1f} s · using {html.escape(using)}"
        one = "white-space:nowrap;overflow:hidden;text-overflow:ellipsis"  # one line each: a fixed height
        rows = []
        for i, a in enumerate(m.axis_states(self._publish_sigma_dps(), inj)):
            fg, bg = STATE_STYLE[a["state"]]
            num = "" if a["bias_dps"] != a["bias_dps"] else f"{a['bias_dps']:+.3f} ± {a['sigma_dps']:.3f}"
            why = "" if a["state"] == "calibrated" else (
                f'<div class="why" title="{html.escape(a["why"])}" style="font-size:11px;color:#666;'
                f'margin:-2px 0 1px 18px;line-height:1.3;{one}">{html.escape(a["why"])}</div>')
            rows.append(
                f'<div class="axis-state" data-axis="{a["axis"]}" data-state="{a["state"]}" '
                f'data-bias="{a["bias_dps"]:.5f}" data-sigma="{a["sigma_dps"]:.5f}">'
                f'<div style="display:flex;align-items:center;gap:6px;line-height:1.55">'
                f'<b style="color:{AXIS_COLORS[i]};width:12px">{a["axis"]}</b>'
                f'<span style="color:{fg};background:{bg};border-radius:4px;padding:0 6px;font-size:12px;'
                f'font-weight:600">{a["state"]}</span>'
                f'<span style="margin-left:auto;font-variant-numeric:tabular-nums">{num}</span></div>{why}</div>')
        link = self.model.link_health(self.pipe)
        rec = self.recorder
        recording = f"recording {Path(str(rec.path)).name}" if rec is not None else "not recording"
        device = link["device"]
        lines = [f'<div style="display:flex;gap:6px;font-size:12px;color:#444;margin-bottom:1px">'
                 f'<span style="{one}">{head}</span><span style="margin-left:auto;color:#888;white-space:nowrap">'
                 f'deg/s{", injected part removed" if any(inj) else ""}</span></div>',
                 *rows,
                 f'<div id="link-health" data-state="{link["state"]}" style="font-size:12px;color:#444;'
                 f'margin-top:3px;line-height:1.4">'
                 f'<div style="{one}"><span style="color:{LINK_COLORS[link["state"]]}">●</span> link '
                 f'{link["state"]} · {html.escape(link["text"])}</div>'
                 f'<div style="{one}">{html.escape(device + " · " if device else "")}{html.escape(recording)}'
                 '</div></div>']
        if self.error:
            lines.append(f'<div title="{html.escape(self.error)}" style="font-size:12px;color:#b0001e;'
                         f'margin-top:1px;{one}"><b>error</b> {html.escape(self.error)}</div>')
        t = f"{s.t_s:.4f}" if s is not None else ""
        return f'<div id="calibration" data-t="{t}" style="font-size:13px">{"".join(lines)}</div>'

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
                self.html_calibration.content = self._calibration_html()
                if self.replay is not None:
                    self.md_replay.content = self._replay_markdown()
            if plot and s is not None:  # nothing to plot before the first state
                self._render_plots()

    def _render_plots(self) -> None:
        inj = tuple(float(v) for v in self._inject())
        injected = any(inj)
        mode = self.plot_mode()
        if mode == "bias":
            arrays = self.model.plot_arrays()  # (deg/s) as the filter sees it
            t = arrays[0]
            ref = self.model.reference
            extra: tuple = ()
            levels: list[float] = []
            if ref is not None:
                levels += [v / DEG + d for v, d in zip(ref["bias_rad_s"], inj)]
            if injected:
                levels += list(inj)
            extra = tuple(np.full(t.shape, v) for v in levels)
            layout = ("bias", ref is not None, injected)
        else:
            arrays = self.model.error_arrays(inj)
            t = arrays[0]
            extra, levels = (), [0.0]
            layout = ("error", True, False)
        if t.size:  # never an empty chart: see _placeholder
            y = hold_range(self._y_shown, bias_plot_range(arrays, levels, first_t_s=self.model.first_t_s))
        else:
            y = self._y_shown
        if layout != self._plot_layout or str(self.dd_plot.value) != self._plot_asked:
            self._plot_asked = str(self.dd_plot.value)
            self._y_shown = y
            order = self.plot.order
            self.plot.remove()
            with self._bias_folder:
                self.plot = self._add_bias_plot(layout, order=order)
        elif y != self._y_shown:
            self._y_shown = y
            self.plot.scales = self._bias_scales()
        if t.size:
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
    feed); default ``app.session.build_pipeline(args)``. The first stdout line is JSON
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
