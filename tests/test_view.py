"""The bench view: frame mapping, the view model, and the viser server in-process on a live pipeline
(loopback only, status/constraints/plot pushed, record button writes a growing file, controls act)."""

from __future__ import annotations

import asyncio
import dataclasses
import socket
import time
import urllib.request

import numpy as np
import pytest

from app.pipeline import Pipeline, open_device
from app.view import (FULL_VIEW_S, TIMELINE_ROWS, ZOOM_MIN_SPAN_DPS, BenchView, ReferenceMarker, ViewModel,
                      bias_plot_range, hold_range, q_viser_from_q_nb)
from estimator.rotation import quat_from_rotvec, quat_to_dcm
from estimator.types import CONSTRAINTS, CalibrationState, UpdateRecord


def test_ned_to_viser_mapping():
    rng = np.random.default_rng(3)
    C_vn = np.diag([1.0, -1.0, -1.0])  # viser world = North-West-Up
    for _ in range(20):
        q_nb = quat_from_rotvec(*rng.normal(size=3))
        C_vb = quat_to_dcm(q_viser_from_q_nb(q_nb))
        assert np.allclose(C_vb, C_vn @ quat_to_dcm(q_nb), atol=1e-12)
    # lying flat, screen up, top pointing north: screen normal (body z) points up in the scene
    C = quat_to_dcm(q_viser_from_q_nb(quat_from_rotvec(np.pi, 0.0, 0.0)))  # body z = up in NED terms
    assert np.allclose(C @ [0, 0, 1], [0, 0, 1], atol=1e-12)


def fake_state(t, bias=(0.01, -0.02, 0.005), sigma=(0.003, 0.003, 0.004), active=("accel_tight",),
               accepted=True, motion="walking", pos=(0.0, 0.0, 0.0), published=(False, False, False),
               q_nb=(1.0, 0.0, 0.0, 0.0)):
    recs = () if not active else (
        UpdateRecord(t, active[0], (0.1,), (0.2,), 0.05, 1, (0.01,), accepted, "ok" if accepted else "gate: NIS 40 > 16"),)
    return CalibrationState(t, bias, sigma, (0.0, 0.0, 0.0), (0.01,) * 3, (0.0,) * 3, q_nb,
                            pos, (0.0,) * 3, motion, active, published,
                            (np.nan,) * 3, False, None, 1.1, recs)


def test_timeline_strip_bins_constraints_and_motion():
    m = ViewModel(timeline_s=10.0, timeline_bin_s=0.5)
    for k in range(400):  # 40 s at 10 Hz: zero rate while static for 20 s, then walking with mag
        static = k < 200
        m.push(fake_state(k * 0.1, active=("zero_rate",) if static else ("pseudo_velocity", "mag"),
                          motion="static" if static else "walking"))
    arr = m.timeline_arrays()
    assert len(arr) == 1 + len(TIMELINE_ROWS)
    t = arr[0]
    assert t.size == 20 and np.all(np.diff(t) == 0.5) and t[-1] == 39.5  # bounded to the last 10 s
    row = {r: arr[1 + i] for i, r in enumerate(TIMELINE_ROWS)}
    k_mag, k_zr = TIMELINE_ROWS.index("mag"), TIMELINE_ROWS.index("zero_rate")
    assert np.allclose(row["mag"], k_mag + 0.7) and np.allclose(row["zero_rate"], k_zr)
    assert np.allclose(row["motion"], 0.7 * 2 / 3)  # walking = level 2 of 0..3
    m.push(fake_state(40.0, active=("zero_rate",), motion="high_dynamics"))
    m.push(fake_state(40.1, active=("stride",), motion="static"))  # same bin: OR of constraints, max level
    arr = m.timeline_arrays()
    row = {r: arr[1 + i] for i, r in enumerate(TIMELINE_ROWS)}
    assert row["zero_rate"][-1] == k_zr + 0.7 and row["stride"][-1] == TIMELINE_ROWS.index("stride") + 0.7
    assert row["mag"][-1] == k_mag and row["motion"][-1] == pytest.approx(0.7)


def test_walked_path_relative_to_newest_position():
    m = ViewModel(path_s=5.0, path_every_s=0.5)
    assert m.path_segments_m().shape == (1, 2, 3)
    for k in range(100):  # 10 s walking north-east at 1 m/s each way
        m.push(fake_state(k * 0.1, pos=(k * 0.1, k * 0.1, 0.0)))
    seg = m.path_segments_m()
    assert seg.shape == (9, 2, 3)  # 10 points kept (5 s / 0.5 s)
    assert np.allclose(seg[-1, 1], 0.0)  # the path ends at the phone
    assert np.allclose(seg[0, 0], [-4.5, 4.5, 0.0])  # 4.5 m south and 4.5 m west of it (x N, y W)


def test_reference_marker_mean_and_spread():
    from drivers.sample import ImuSample

    mk = ReferenceMarker()
    mk.add([ImuSample(0.0, (9.0, 9.0, 9.0), (0.0, 0.0, 9.8))])  # not marking: ignored
    mk.start()
    rng = np.random.default_rng(1)
    g = rng.normal([0.01, -0.02, 0.03], 0.002, size=(500, 3))
    mk.add([ImuSample(1.0 + 0.01 * k, tuple(g[k]), (0.0, 0.0, 9.8)) for k in range(500)])
    ref = mk.stop()
    assert ref["n"] == 500 and ref["t0_s"] == 1.0 and ref["t1_s"] == pytest.approx(5.99)
    assert np.allclose(ref["bias_rad_s"], g.mean(axis=0)) and np.allclose(ref["std_rad_s"], g.std(axis=0))
    mk.start()
    assert mk.stop() is None  # nothing marked


def test_status_shows_the_saved_calibration_prior():
    from types import SimpleNamespace

    from app.pipeline import PipelineStats
    from drivers.source import DeviceInfo, LinkStats
    from estimator.calibrator import CalibratorConfig

    cfg = CalibratorConfig(prior_gyro_bias_rad_s=(np.radians(1.5), 0.0, np.radians(-0.25)),
                           prior_gyro_bias_sigma_rad_s=(np.radians(0.1),) * 3)
    pipe = SimpleNamespace(config=cfg, stats=PipelineStats(),
                           source=SimpleNamespace(info=DeviceInfo("emu:x", "d", "chip"), stats=LinkStats()))
    md = ViewModel().status_markdown(pipe, None, (0.0, 0.0, 0.0), None)
    assert "**started from the saved calibration** (deg/s) x +1.500 ± 0.100" in md and "z -0.250" in md
    pipe.config = CalibratorConfig()
    assert "saved calibration" not in ViewModel().status_markdown(pipe, None, (0.0, 0.0, 0.0), None)


def test_view_model_bounded_history_and_constraint_table():
    m = ViewModel(history_s=30.0, max_points=100)
    for k in range(2000):  # 100 s at 20 Hz
        m.push(fake_state(k * 0.05, active=("accel_tight",) if k % 2 else ("mag",), accepted=k % 3 != 0))
    arr = m.plot_arrays(inject_dps=(0.5, 0.0, 0.0))
    t = arr[0]
    assert len(arr) == 10 and 0 < t.size <= 100
    assert t[-1] - t[0] <= 30.0 and np.all(np.diff(t) > 0)
    assert np.allclose(arr[1], np.degrees(0.01) - 0.5)
    assert np.allclose(arr[5] - arr[4], 2 * np.degrees(0.003))  # x +- sigma band
    rows = {r["constraint"]: r for r in m.constraint_rows()}
    assert set(rows) == set(CONSTRAINTS)
    assert rows["accel_tight"]["active"] and not rows["mag"]["active"]
    assert rows["mag"]["n_accepted"] + rows["mag"]["n_rejected"] == 1000
    md = m.constraint_markdown()
    assert "rejected: gate" in md or "accepted" in md


def test_bias_history_window_thinning_and_ring():
    D = np.radians(1.0)
    m = ViewModel(history_s=600.0, max_points=100, window_s=60.0, history_rows=4000)
    for k in range(12000):  # 20 min at 10 Hz: the 4000-row ring trims to 10 min, then thins
        m.push(fake_state(k * 0.1, bias=(0.5 * D, 0.0, 0.0)))
    a = m.plot_arrays()
    t = a[0]
    assert 0 < t.size <= 100 and t[-1] == pytest.approx(1199.9) and t[-1] - t[0] <= 60.0 and t[0] > 1139.0
    assert np.all(np.diff(t) > 0) and np.allclose(a[1], 0.5)
    m.push(fake_state(1200.0, bias=(0.5 * D, 0.0, 0.0)))
    t2 = m.plot_arrays()[0]  # the points are anchored in the session: one push moves none of them
    assert t2[-1] == 1200.0 and len(set(np.round(t, 6)) & set(np.round(t2, 6))) >= t.size - 3
    m.set_window(600.0)
    t = m.plot_arrays()[0]
    assert t.size <= 100 and 590.0 <= t[-1] - t[0] <= 600.0  # the last 10 min are still held
    m.set_window(3600.0)
    assert m.window_s == 600.0


def _band(t, centre, sigma):
    out = [t] + [np.full(t.shape, c) for c in centre]
    for c, s in zip(centre, sigma):
        out += [np.full(t.shape, c - s), np.full(t.shape, c + s)]
    return tuple(out)


def test_bias_plot_zooms_after_the_first_seconds():
    t = np.arange(0.0, 60.0, 0.1)
    sig = np.where(t < 3.0, 5.0, 0.03)  # the first seconds' wide band, then converged
    arr = list(_band(t, (0.55, -0.5, -0.4), (0.0, 0.0, 0.0)))
    for i in range(3):
        arr[4 + 2 * i], arr[5 + 2 * i] = arr[1 + i] - sig, arr[1 + i] + sig
    arr = tuple(arr)
    early = tuple(a[t < FULL_VIEW_S - 1.0] for a in arr)
    lo, hi = bias_plot_range(early, first_t_s=0.0)
    assert lo <= -5.4 and hi >= 5.5  # full view: the whole band
    lo, hi = bias_plot_range(arr, first_t_s=0.0)
    assert -0.6 <= lo < -0.5 and 0.55 < hi <= 0.65  # around the estimates, bands of 0.03
    # 15 s in, the estimate's start transient (x at 2 deg/s for 3 s) is not zoomed on
    arr = list(arr)
    arr[1] = np.where(t < 3.0, 2.0, arr[1])
    lo, hi = bias_plot_range(tuple(a[t < 15.0] for a in arr), first_t_s=0.0)
    assert 0.55 < hi <= 0.65
    # error vs reference: around zero, where 0.05 deg/s is at least a fifth of the height
    err = _band(t, (0.02, -0.01, 0.03), (0.03, 0.03, 0.04))
    lo, hi = bias_plot_range(err, (0.0,), first_t_s=0.0)
    assert lo <= -0.04 and hi >= 0.07 and hi - lo == pytest.approx(ZOOM_MIN_SPAN_DPS)
    assert 0.05 / (hi - lo) >= 0.2
    # a wide band is capped (it runs off the plot); a sigma back at the prior (reset) gives the full view
    lo, hi = bias_plot_range(_band(t, (0.0, 0.0, 0.0), (0.8, 0.03, 0.03)), first_t_s=0.0)
    assert hi - lo < 0.4
    lo, hi = bias_plot_range(_band(t, (0.0, 0.0, 0.0), (5.0, 0.03, 0.03)), first_t_s=0.0)
    assert hi - lo >= 10.0
    # the reference lines stay in view
    lo, hi = bias_plot_range(_band(t, (0.0, 0.0, 0.0), (0.03,) * 3), (0.9,), first_t_s=0.0)
    assert hi >= 0.9


def test_hold_range_moves_only_when_needed():
    r = hold_range(None, (-0.52, 0.61))
    assert r == pytest.approx((-0.8, 0.8))  # padded by 15 %, rounded out to a step of 0.2
    assert hold_range(r, (-0.5, 0.6)) is r  # still holds: unchanged
    assert hold_range(r, (-0.5, 0.9)) != r  # the estimate left it
    assert hold_range(r, (0.01, 0.12)) != r  # much too wide now: zoom in
    r = hold_range(None, (-0.021, 0.036))
    assert r[1] - r[0] < 0.1


def test_axis_states_from_published_and_sigma():
    D = np.radians(1.0)
    m = ViewModel()
    assert [a["state"] for a in m.axis_states()] == ["waiting"] * 3
    for k in range(600):  # 60 s walking: x converges, y flat at 0.3 deg/s, z (vertical) flat at 0.4
        t = k * 0.1
        m.push(fake_state(t, sigma=(max(0.5 - 0.01 * t, 0.06) * D, 0.3 * D, 0.4 * D), active=("pseudo_velocity",)))
        if k == 100:
            st = m.axis_states()
            assert [a["state"] for a in st] == ["learning"] * 3  # young run: learning
    st = {a["axis"]: a for a in m.axis_states()}
    assert st["x"]["state"] == "learning" and "0.201 → 0.060 in 30 s" in st["x"]["why"]  # still shrinking
    m.push(fake_state(59.95, sigma=(0.04 * D, 0.3 * D, 0.4 * D), active=("pseudo_velocity",)))
    st = {a["axis"]: a for a in m.axis_states()}
    assert st["x"]["state"] == "learning" and "waiting for consistent innovations" in st["x"]["why"]
    assert st["y"]["state"] == "not observable" and "flat" in st["y"]["why"]
    assert st["z"]["state"] == "not observable" and "vertical" in st["z"]["why"]  # body z = down here
    assert st["z"]["sigma_dps"] == pytest.approx(0.4)
    m.push(fake_state(60.0, sigma=(0.04 * D, 0.3 * D, 0.4 * D), active=("mag",), published=(True, False, False)))
    st = {a["axis"]: a for a in m.axis_states()}
    assert st["x"]["state"] == "calibrated" and st["y"]["state"] == "not observable"
    assert "vertical" not in st["z"]["why"]  # the magnetometer is in use: the heading is seen
    # no constraint at all for 30 s / mostly high dynamics
    m2, m3 = ViewModel(), ViewModel()
    for k in range(600):
        m2.push(fake_state(k * 0.1, sigma=(0.3 * D,) * 3, active=()))
        m3.push(fake_state(k * 0.1, sigma=(0.3 * D,) * 3, motion="high_dynamics", active=("accel_loose",)))
    assert all("no constraint" in a["why"] for a in m2.axis_states())
    m4 = ViewModel()
    for k in range(600):  # flat just above the target: near it, not "not observable"
        m4.push(fake_state(k * 0.1, sigma=(0.08 * D,) * 3, active=("pseudo_velocity",)))
    assert all(a["state"] == "learning" and "near the 0.05" in a["why"] for a in m4.axis_states())
    assert all("high dynamics" in a["why"] for a in m3.axis_states())


def test_axis_states_show_the_heading_checks_verdict_while_it_holds_axes_back():
    D = np.radians(1.0)
    m = ViewModel()
    for k in range(400):  # 40 s walking, every sigma below the target
        m.push(fake_state(k * 0.1, sigma=(0.04 * D,) * 3, active=("mag",)))
    verdict = UpdateRecord(40.0, "heading_check", (0.6 * D,), ((0.1 * D) ** 2,), 36.0, 1, (), False,
                           "heading check: over 40 s the magnetometer puts the bias along down +0.60 +- "
                           "0.10 deg/s off; holding x z")
    base = fake_state(40.0, sigma=(0.04 * D,) * 3, active=("mag",))
    m.push(dataclasses.replace(base, records=base.records + (verdict,)))
    st = {a["axis"]: a for a in m.axis_states()}
    assert st["x"]["state"] == st["z"]["state"] == "learning"
    assert st["x"]["why"].startswith("held back: over 40 s the magnetometer") and "+0.60" in st["z"]["why"]
    assert "held back" not in st["y"]["why"]
    for k in range(1, 50):  # no new verdict: after the next checks it no longer holds
        m.push(fake_state(40.0 + 0.1 * k, sigma=(0.04 * D,) * 3, active=("mag",)))
    assert not any("held back" in a["why"] for a in m.axis_states())


def test_link_health_rate_drops_and_stall():
    from types import SimpleNamespace

    from app.pipeline import PipelineStats
    from drivers.source import DeviceInfo, LinkStats

    st, ls = PipelineStats(), LinkStats()
    pipe = SimpleNamespace(stats=st, source=SimpleNamespace(info=DeviceInfo("emu:x", "d", "chip"), stats=ls))
    m = ViewModel()
    assert m.link_health(None)["state"] == "none"
    for k in range(30):  # 200 samples/s for 3 s, seen every 0.1 s
        st.samples = 20 * k
        h = m.link_health(pipe, now_s=100.0 + 0.1 * k)
    assert h["state"] == "ok" and h["rate"] == pytest.approx(200.0, rel=0.05) and "emu:x" in h["device"]
    ls.crc_errors = 3
    st.samples += 20
    h = m.link_health(pipe, now_s=103.0)
    assert h["state"] == "dropping" and h["crc"] == 3
    h = m.link_health(pipe, now_s=103.5 + 11.0)  # no new sample for 11.5 s
    assert h["state"] == "stalled"
    pipe.paused = True
    assert m.link_health(pipe, now_s=115.0)["state"] == "paused"


def _lan_address():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.connect(("10.255.255.255", 1))
        ip = s.getsockname()[0]
    except OSError:
        return None
    finally:
        s.close()
    return None if ip.startswith("127.") else ip


async def _count_frames(port, seconds, enough=None):
    import websockets

    n = 0
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["viser-v1.1.1"],
                                  max_size=None) as ws:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            try:
                await asyncio.wait_for(ws.recv(), timeout=max(0.01, t_end - time.monotonic()))
                n += 1
                if enough is not None and n >= enough:
                    break
            except asyncio.TimeoutError:
                break
    return n


def test_view_server_on_live_pipeline(tmp_path, monkeypatch):
    monkeypatch.setenv("GYROCAL_CONFIG_DIR", str(tmp_path / "config"))
    # real-time pacing, as a plugged-in board (a free-running virtual clock would starve the
    # render thread of the GIL, which no real device does)
    src, _ = open_device("emu:icm20948", duration_s=60)
    pipe = Pipeline(src)
    view = BenchView(pipe, port=0, record_dir=tmp_path, context="mixed")
    try:
        assert view.host == "127.0.0.1" and view.port > 0
        pipe.start()
        with urllib.request.urlopen(view.url, timeout=10) as r:
            assert r.status == 200
        lan = _lan_address()
        if lan is not None:  # bound to loopback only: another interface's address refuses
            with pytest.raises(OSError):
                socket.create_connection((lan, view.port), timeout=2).close()
        # the render thread streams updates (20 Hz scene); a loaded CI box may delay the first ones
        frames = asyncio.run(_count_frames(view.port, 10.0, enough=11))
        assert frames > 10
        deadline = time.monotonic() + 10
        while view.model.state is None and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        s = view.model.state
        assert s is not None
        assert "samples/s" in view.md_status.content and "emu:icm20948" in view.md_status.content
        assert 'data-tick="' in view.marker.content and view.ticks > 5
        deadline = time.monotonic() + 10  # some epochs use no constraint: wait for one that does
        while not any(cb.value for cb in view.cb.values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert any(cb.value for cb in view.cb.values())
        view.render(plot=True)
        assert 0 < view.plot.data[0].size <= view.model.max_points
        assert len(view.plot.data) == 10 and len(view.timeline.data) == 1 + len(TIMELINE_ROWS)
        assert view.timeline.data[0].size > 0 and view.path.points.shape[1:] == (2, 3)
        # record button: a file that grows, named by date/device/context, then stops
        view.txt_notes.value = "left hand, stairs"
        path = view.toggle_recording()
        assert path is not None and path.endswith("_emu-icm20948_mixed.mcap")
        time.sleep(1.0)
        size1 = (tmp_path / path.split("/")[-1]).stat().st_size
        time.sleep(1.0)
        assert (tmp_path / path.split("/")[-1]).stat().st_size > size1
        assert view.toggle_recording() is None and view.btn_record.label == "Start recording"
        from app.recorder import read_recording_mcap

        assert len(read_recording_mcap(path)) > 100
        assert read_recording_mcap(path).meta["gyrocal"]["notes"] == "left hand, stairs"
        # mark a reference period while recording: plotted, in the status, in the file
        path = view.toggle_recording()
        assert view.toggle_reference() is None and view.btn_reference.label == "End reference period"
        time.sleep(1.0)
        ref = view.toggle_reference()
        assert ref is not None and ref["n"] > 50 and ref["t1_s"] > ref["t0_s"]
        # the first reference switches the plot to the error against it (zero line = reference)
        view.render(plot=True)
        d = view.plot.data
        assert str(view.dd_plot.value) == "error vs reference" and len(d) == 11 and np.allclose(d[10], 0.0)
        shown = view.model.plot_arrays()
        assert np.allclose(d[1], shown[1] - np.degrees(ref["bias_rad_s"][0]))
        assert np.allclose(d[9] - d[8], shown[9] - shown[8])  # the z band, moved with the estimate
        view.dd_plot.value = "bias"  # the page's toggle: back to the bias, the reference dashed
        view.render(plot=True)
        assert len(view.plot.data) == 13 and np.allclose(view.plot.data[10], np.degrees(ref["bias_rad_s"][0]))
        assert view.plot_mode() == "bias"  # chosen by the user: no switch back
        assert "**reference** (marked" in view.md_status.content and 'data-reference="' in view.marker.content
        view.toggle_recording()
        assert read_recording_mcap(path).meta["marked_reference_s"] == (ref["t0_s"], ref["t1_s"])
        # controls act on the pipeline
        view.inject_bias((1.0, 2.0, 3.0))
        assert pipe.inject_gyro_bias_dps == (1.0, 2.0, 3.0)
        # the plot then shows the estimate as the filter sees it, the reference plus the injected
        # part (dashed) and the injected bias (dotted)
        view.render(plot=True)
        d = view.plot.data
        assert len(d) == 16 and np.allclose(d[13], 1.0) and np.allclose(d[15], 3.0)
        assert np.allclose(d[10], np.degrees(ref["bias_rad_s"][0]) + 1.0)
        assert "injected part removed" in view.md_status.content
        # an unwritable folder: the view shows the error, the calibration goes on
        (tmp_path / "afile").write_text("x")
        view.record_dir = tmp_path / "afile" / "sub"
        n0 = pipe.stats.samples
        assert view.toggle_recording() is None and "cannot create" in view.error
        view.render(plot=False)
        assert "**error**" in view.md_status.content and "afile" in view.md_status.content
        time.sleep(0.3)
        assert pipe.stats.samples > n0 and pipe.running
        saved = view.save_calibration()
        assert saved is not None and saved.startswith(str(tmp_path / "config")), view.error
        view.render(plot=False)
        assert f"**saved** {saved}" in view.md_status.content
        view.paused = True
        t0 = view.ticks
        time.sleep(0.3)
        assert view.ticks == t0
        view.paused = False
    finally:
        view.close()
        pipe.stop()


def test_demo_command_prints_url_and_serves(tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, GYROCAL_CONFIG_DIR=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "demo", "--port", "0", "--no-browser",
                             "--duration", "6"], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        first = json.loads(proc.stdout.readline())
        assert first["device"] == "emu:bridge" and first["url"] == f"http://127.0.0.1:{first['port']}"
        with urllib.request.urlopen(first["url"], timeout=10) as r:
            assert r.status == 200
        assert asyncio.run(_count_frames(first["port"], 1.0)) > 5
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "samples/s" in out


def test_charts_are_never_sent_empty():
    """viser's uPlot never recovers from an empty first data array (NaN x range): every chart
    starts with one placeholder point, and an empty history (before data, after a seek) is not sent."""
    view = BenchView(None, port=0)
    try:
        for chart in (view.plot, view.timeline):
            assert all(a.size == 1 for a in chart.data)
        view.render(plot=True)
        assert view.plot.data[0].size == 1 and view.timeline.data[0].size == 1
        view.model.push(fake_state(1.0))
        view.render(plot=True)
        assert view.plot.data[0][0] == 1.0 and view.timeline.data[0].size == 1
        view.model.clear()  # as a replay seek does
        view.render(plot=True)
        assert view.plot.data[0][0] == 1.0  # the last real data stays until new data comes
    finally:
        view.close()


def test_bias_plot_y_range_set_by_the_server():
    """The page's plot gets a fixed y range: the whole band at first, then around the estimates,
    then around zero in the error against a reference."""
    D = np.radians(1.0)
    view = BenchView(None, port=0)
    try:
        for k in range(50):  # 5 s: sigma still near the prior
            view.model.push(fake_state(k * 0.1, bias=(0.5 * D, -0.5 * D, 0.2 * D), sigma=(3.0 * D,) * 3))
        view.render(plot=True)
        lo, hi = view.plot.scales["y"]["range"]
        assert lo <= -3.5 and hi >= 3.5
        for k in range(50, 400):
            view.model.push(fake_state(k * 0.1, bias=(0.5 * D, -0.5 * D, 0.2 * D), sigma=(0.03 * D,) * 3))
        view.render(plot=True)
        lo, hi = view.plot.scales["y"]["range"]
        assert -0.8 <= lo <= -0.53 and 0.53 <= hi <= 0.8
        view.model.set_reference(0.0, 5.0, (0.49 * D, -0.52 * D, 0.21 * D))
        view.render(plot=True)
        lo, hi = view.plot.scales["y"]["range"]
        assert view.plot_mode() == "error vs reference" and lo < -0.02 and hi > 0.03 and hi - lo <= 0.5
        assert np.allclose(view.plot.data[1], 0.01) and np.allclose(view.plot.data[2], 0.02)
    finally:
        view.close()
