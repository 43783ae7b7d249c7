"""``gyrocal replay F --view``: the replay player (paced by timestamps, pause, seek = fresh calibrator
fast-forwarded to the chosen time) driving the bench view, without a browser."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from app.commands.inputs import load_input
from app.io.gyrocal_csv import write_gyrocal_csv
from app.io.recording import Recording
from app.recorder import write_recording_mcap
from app.replay import replay_recording
from app.replay_view import ReplayPlayer
from app.view import BenchView, parse_speed
from estimator.sim import simulate_walk

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def walk():
    return simulate_walk("hold", 45.0, 3, rate_hz=100.0)


def _rec(w) -> Recording:
    return Recording(w.t_s, w.gyro_rad_s, w.accel_m_s2, w.mag_uT, w.temp_C, meta={"context": "hold"})


def _wait(cond, timeout_s=20.0):
    t_end = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < t_end:
        time.sleep(0.02)
    return cond()


def test_parse_speed():
    assert parse_speed("1") == 1.0 and parse_speed("4") == 4.0 and math.isinf(parse_speed("max"))
    with pytest.raises(ValueError):
        parse_speed("0")


def test_player_at_max_speed_is_the_batch_replay(walk):
    rec = _rec(walk)
    player = ReplayPlayer(rec, speed=math.inf)
    player.start()
    assert player.wait_finished(60.0)
    player.stop()
    batch = replay_recording(rec, progress=False)
    s = player.last_state
    assert player.stats.samples == len(rec)
    assert abs(s.t_s - batch.t_s[-1]) < 1e-9
    assert np.allclose(s.gyro_bias_rad_s, batch.bias_rad_s[-1], rtol=0, atol=1e-9)


def test_replay_view_paced_pause_seek_stop(walk, tmp_path):
    path = write_recording_mcap(tmp_path / "walk.mcap", _rec(walk))
    rec = load_input(str(path))  # any input load_input accepts; here gyrocal MCAP
    player = ReplayPlayer(rec, speed=4.0, name=path.name)
    view = BenchView(replay=player, port=0)
    try:
        player.start()
        assert _wait(lambda: view.model.state is not None)
        time.sleep(1.0)
        pos = player.position_s
        assert 0.0 < pos < player.duration_s and not player.finished  # paced: 45 s at 4x is not over
        assert player.stats.samples < len(rec)
        view.render(plot=True)
        assert "replay" in view.md_replay.content and "playing" in view.md_replay.content
        # the recording's final static period is the reference from the start, drawn on the plot
        ref = view.model.reference
        assert ref is not None and ref["source"] == "final static period"
        assert abs(ref["t0_s"] - rec.t_s[0] - walk.meta()["static_start_s"]) < 2.0
        assert view.plot_mode() == "error vs reference" and len(view.plot.data) == 11  # error vs it
        assert view.pipe is player and f"replay:{path.name}" in view.md_status.content
        # pause: the position holds
        view.cb_replay_pause.value = True
        player.pause()
        time.sleep(0.3)
        held = player.position_s
        time.sleep(0.5)
        assert player.position_s == held
        view.render(plot=False)
        assert "paused" in view.md_replay.content
        # seek (while paused): a fresh calibrator fast-forwarded to 30 s, the view's history restarted
        n_before = view.model.n_states
        view.seek(30.0)
        player.resume()
        assert _wait(lambda: player.restarts == 1 and player.position_s >= 30.0)
        assert view.model.state.t_s - rec.t_s[0] >= 30.0 - 0.2
        assert view.model.n_states < n_before + 31 * 10 + 50  # cleared, then refilled from 0 to ~30 s
        view.render(plot=True)
        t_plot = view.plot.data[0]
        assert t_plot.size > 0 and np.all(np.diff(t_plot) > 0)  # one history, no mix of before/after
        marker_t = float(view.marker.content.split('data-t="')[1].split('"')[0])
        assert marker_t - rec.t_s[0] >= 30.0 - 0.2
        # a reference marked during the replay comes from the recording's own samples
        view.toggle_reference()
        time.sleep(0.6)
        marked = view.toggle_reference()
        assert marked is not None and marked["n"] > 50 and view.model.reference["source"] == "marked"
        # seek backwards, then stop
        player.seek(5.0)
        assert _wait(lambda: player.restarts == 2)
        assert _wait(lambda: view.model.state is not None and view.model.state.t_s - rec.t_s[0] < 15.0)
    finally:
        player.stop()
        view.close()
    assert not player.running


def test_cli_replay_view_on_csv(walk, tmp_path):
    n = 1500  # 15 s at 100 Hz
    csv = tmp_path / "short.csv"
    write_gyrocal_csv(csv, walk.t_s[:n], walk.gyro_rad_s[:n], walk.accel_m_s2[:n], walk.mag_uT[:n])
    env = dict(os.environ, GYROCAL_CONFIG_DIR=str(tmp_path / "config"), PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "replay", str(csv), "--view", "--speed", "max",
                             "--port", "0", "--no-browser"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = json.loads(proc.stdout.readline())
        assert first["device"] == f"replay:{csv}"
        with urllib.request.urlopen(first["url"], timeout=10) as r:
            assert r.status == 200
        time.sleep(1.0)
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err[-2000:]
    assert "replayed up to" in out


def test_cli_replay_view_bad_speed(tmp_path):
    from app.cli import main

    with pytest.raises(SystemExit) as e:
        main(["replay", str(tmp_path / "x.csv"), "--view", "--speed", "2"])
    assert e.value.code == 2
