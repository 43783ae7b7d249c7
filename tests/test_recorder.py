"""Recorder: MCAP round trip (bit-identical replay), crash tolerance (SIGKILL, cut files), recovery,
write failures that never stop the calibration."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from app.io import load_recording
from app.io.gyrocal_csv import write_gyrocal_csv
from app.recorder import (CHUNK_SIZE, McapRecorder, default_recording_path, read_recording_mcap,
                          recover_mcap, write_recording_mcap)
from app.replay import replay_recording
from drivers.errors import InputFormatError, RecordingError
from drivers.sample import ImuSample
from estimator.sim import simulate_walk

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


@pytest.fixture(scope="module")
def walk_csv(tmp_path_factory):
    w = simulate_walk("mixed", 40.0, 7, rate_hz=100.0)
    p = tmp_path_factory.mktemp("rec") / "walk.csv"
    write_gyrocal_csv(p, *w.to_feed_arrays(), meta=w.meta())
    return p


def test_csv_to_mcap_replay_is_bit_identical(walk_csv, tmp_path):
    rec_csv = load_recording(walk_csv)
    mc = write_recording_mcap(tmp_path / "walk.mcap", rec_csv)
    rec_mc = read_recording_mcap(mc)
    assert rec_mc.meta["truncated"] is None
    assert np.array_equal(rec_csv.t_s, rec_mc.t_s)
    assert np.array_equal(rec_csv.gyro_rad_s, rec_mc.gyro_rad_s)
    assert np.array_equal(np.isnan(rec_csv.mag_uT), np.isnan(rec_mc.mag_uT))
    a = replay_recording(rec_csv, inject_gyro_bias_dps=(0.5, -0.3, 0.2), progress=False)
    b = replay_recording(rec_mc, inject_gyro_bias_dps=(0.5, -0.3, 0.2), progress=False)
    assert a.t_s.size > 10 * 35
    for name in ("t_s", "bias_rad_s", "sigma_rad_s", "scale", "published", "published_bias_rad_s"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert a.motion == b.motion and a.active == b.active


def test_cut_file_reads_every_whole_chunk_and_recovers(walk_csv, tmp_path):
    full = write_recording_mcap(tmp_path / "full.mcap", load_recording(walk_csv))
    data = full.read_bytes()
    n_full = len(read_recording_mcap(full))
    prev = 0
    for frac in (0.3, 0.6, 0.9):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        rec = read_recording_mcap(cut)
        assert rec.meta["truncated"] is not None
        assert prev < len(rec) < n_full
        # the loss is at most about one chunk of samples (32 KiB / 108-byte messages + framing)
        assert len(rec) > frac * n_full - 2 * CHUNK_SIZE / 100
        prev = len(rec)
        out = tmp_path / f"cut{frac}.fixed.mcap"
        counts = recover_mcap(cut, out)
        fixed = read_recording_mcap(out)
        assert fixed.meta["truncated"] is None and len(fixed) == len(rec)
        assert np.array_equal(fixed.gyro_rad_s, rec.gyro_rad_s)
        from mcap.reader import make_reader

        with open(out, "rb") as f:
            stats = make_reader(f).get_summary().statistics
        assert stats.message_count == counts["messages"] >= len(rec)


def test_bad_files_give_one_line_errors(tmp_path):
    p = tmp_path / "not.mcap"
    p.write_text("t,gx\n1,2\n")
    with pytest.raises(InputFormatError) as e:
        read_recording_mcap(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputFormatError, match="cannot open"):
        read_recording_mcap(tmp_path / "missing.mcap")
    # a header only (cut before the first chunk)
    r = McapRecorder(tmp_path / "empty.mcap")
    r.stop()
    head = (tmp_path / "empty.mcap").read_bytes()[:200]
    (tmp_path / "head.mcap").write_bytes(head)
    with pytest.raises(InputFormatError, match="head.mcap"):
        read_recording_mcap(tmp_path / "head.mcap")


def test_write_failure_is_kept_not_raised(tmp_path):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    r = McapRecorder("/dev/full")
    s = ImuSample(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.8))
    for k in range(2000):
        r.on_samples([ImuSample(k * 0.005, s.gyro_rad_s, s.accel_m_s2)])
    r.stop()
    assert isinstance(r.error, RecordingError) and "/dev/full" in str(r.error)
    blocked = tmp_path / "file"
    blocked.write_text("x")
    with pytest.raises(RecordingError, match="cannot create"):
        McapRecorder(blocked / "sub" / "r.mcap")


def test_default_path_names_date_device_context():
    import datetime as dt

    p = default_recording_path("emu:bridge", "mixed", now=dt.datetime(2026, 1, 2, 3, 4, 5))
    assert p == Path("recordings/20260102-030405_emu-bridge_mixed.mcap")


def test_sigkill_record_then_recover(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen([PY, "-m", "app.cli", "record", "--device", "emu:bridge", "--out", str(out),
                             "--duration", "60"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("record:"), line + proc.stderr.read()
        time.sleep(8.0)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    rec = read_recording_mcap(out)
    assert rec.meta["truncated"] is not None
    assert rec.duration_s >= 7.0, rec.duration_s
    assert rec.meta["device"]["chip"] == "MPU-6050"
    fixed = tmp_path / "killed.recovered.mcap"
    r = subprocess.run([PY, "-m", "app.cli", "recover", str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert fixed.exists() and "samples" in r.stdout
    again = read_recording_mcap(fixed)
    assert again.meta["truncated"] is None and len(again) == len(rec)
    res = replay_recording(again, progress=False)
    assert res.t_s.size >= 10 * 6


# ------------------------------------------------------------------ raw frames and annotations
def _record_device(uri, path, seconds, **kw):
    from app.listener import ThreadedListener
    from app.pipeline import Pipeline, open_device

    src, _ = open_device(uri, duration_s=30, **kw)
    rec = McapRecorder(path, source=src)
    pipe = Pipeline(src, listeners=[ThreadedListener(rec, "recorder")])
    pipe.start()
    deadline = time.monotonic() + 30
    while pipe.stats.samples < seconds * 200 and time.monotonic() < deadline:
        time.sleep(0.05)
    pipe.stop()
    return rec


def test_raw_bridge_bytes_redecode_to_the_recorded_samples(tmp_path):
    """/device/raw keeps the board's own bytes: the bridge codec decodes them back to exactly the
    samples in /imu (same scale, axes and order)."""
    from app.recorder import read_raw_frames
    from drivers.serial.bridge import scale_batch
    from firmware_bridge.codec import FrameDecoder, HelloFlags, MsgType

    path = tmp_path / "bridge.mcap"
    rec = _record_device("emu:bridge", path, 3, realtime=False)
    assert rec.raw_frames_written > 0
    frames = read_raw_frames(path)
    assert frames and {k for k, _, _ in frames} == {"serial-bytes"}
    assert all(b[0] <= a[0] for a, b in zip(frames[1:], frames[:-1]))  # host receive times in order
    # the source's policy: batches before the first HELLO are scaled with it (unless it reports a reboot)
    dec, hello, early, samples = FrameDecoder(), None, [], []
    for _, _, data in frames:
        for fr in dec.feed(data, 0):
            if fr.msg_type == MsgType.HELLO:
                hello = fr.message
                if not hello.flags & HelloFlags.BOOT:
                    for e in early:
                        samples += scale_batch(e.message, hello, e.time_us)
                early = []
            elif fr.msg_type == MsgType.IMU_BATCH:
                if hello is None:
                    early.append(fr)
                else:
                    samples += scale_batch(fr.message, hello, fr.time_us)
    assert dec.counters.crc_errors == 0
    recorded = read_recording_mcap(path)
    assert len(samples) == len(recorded) > 400
    np.testing.assert_array_equal(np.array([s.gyro_rad_s for s in samples]), recorded.gyro_rad_s)
    np.testing.assert_array_equal(np.array([s.accel_m_s2 for s in samples]), recorded.accel_m_s2)
    assert recorded.meta["raw_frames"] == {"serial-bytes": len(frames)}


@pytest.mark.parametrize("uri,kind", [("emu:ds4", "hid-report"), ("emu:mpu6050", "i2c-read")])
def test_raw_frames_of_hid_and_i2c_devices(tmp_path, uri, kind):
    from app.recorder import read_raw_frames
    from drivers.clock import VirtualClock

    path = tmp_path / "dev.mcap"
    _record_device(uri, path, 2, clock=VirtualClock())
    frames = read_raw_frames(path)
    assert frames and {k for k, _, _ in frames} == {kind}
    n = len(read_recording_mcap(path))
    if kind == "hid-report":  # one report per IMU sample on a DS4 over USB
        assert all(f[2][0] == 0x01 and len(f[2]) == 64 for f in frames)
        assert len(frames) == n
    else:  # register reads: (address, register, bytes); the FIFO bursts carry every sample
        assert all(f[2][0] == 0x68 for f in frames)
        fifo = [f for f in frames if f[2][1] == 0x74]  # MPU-6050 FIFO_R_W
        assert sum(len(f[2]) - 2 for f in fifo) >= 12 * n


def test_annotation_marks_the_reference_for_validate(tmp_path, capsys):
    """A reference period marked in the view is written to /annotations; validate takes it."""
    from app.cli import main
    w = simulate_walk("hold", 60.0, 3, rate_hz=100.0)
    t, g, a, m = w.to_feed_arrays()[:4]
    path = tmp_path / "marked.mcap"
    r = McapRecorder(path, metadata={"context": "hold"})
    samples = [ImuSample(t_s=float(t[k]), gyro_rad_s=tuple(g[k]), accel_m_s2=tuple(a[k])) for k in range(len(t))]
    r.on_samples(samples)
    static = (w.meta()["static_start_s"] + 1.0, float(t[-1]) - 1.0)
    r.on_annotation("reference", {"t0_s": float(static[0]), "t1_s": float(static[1]), "n": 1})
    r.stop()
    rec = read_recording_mcap(path)
    assert rec.meta["marked_reference_s"] == (float(static[0]), float(static[1]))
    assert rec.meta["annotations"][0]["kind"] == "reference"
    assert main(["validate", str(path)]) == 0
    assert "marked in the view" in capsys.readouterr().out
