"""CSV-lines devices: the pure decoder (units, field counts, wraps, counted faults, 10^6-line fuzz)
and the real pyserial source reading a pty that a test "sketch" writes to."""

import math
import os
import threading
import time
import tty

import numpy as np
import pytest

from drivers.errors import DeviceError
from drivers.serial.csvlines import CsvLinesDecoder
from drivers.serial.source import CsvLinesSource, open_serial_source
from drivers.source import LinkStats


def dec(**kw):
    stats = LinkStats()
    return CsvLinesDecoder(stats, **kw), stats


def test_units_field_counts_and_first_line_skipped():
    d, stats = dec(time="us", accel="g", gyro="dps", mag="gauss")
    data = (b"23,0.1,0.2\n"  # partial first line after open
            b"# t_us,ax,ay,az,gx,gy,gz,mx,my,mz,temp\n"
            b"1000,0,0,1,90,0,-45\r\n"
            b"2000,0,0,1,90,0,-45,0.2,-0.1,0.4\n"
            b"3000,0,0,1,90,0,-45,0.2,-0.1,0.4,31.5\n"
            b"4000,0,0,1,90,0,-45,29.0\n")
    out = d.feed(data[:17], 0.0) + d.feed(data[17:], 0.0)
    assert [s.t_s for s in out] == pytest.approx([0.001, 0.002, 0.003, 0.004])
    s = out[2]
    assert s.accel_m_s2 == pytest.approx((0, 0, 9.80665))
    assert s.gyro_rad_s == pytest.approx((math.pi / 2, 0, -math.pi / 4))
    assert s.mag_uT == pytest.approx((20.0, -10.0, 40.0)) and s.temp_C == 31.5
    assert out[0].mag_uT is None and out[0].temp_C is None and out[3].temp_C == 29.0
    assert stats.framing_errors == 0 and stats.samples == 4


@pytest.mark.parametrize("bad", [b"5,0,0,nan,0,0,0", b"5,0,0,,0,0,0", b"5,0,0,1,0,0", b"5,0,0,1,0,0,0,0,0",
                                 b"5,0,0,x1,0,0,0", b"2,0,0,1,0,0,0", b"4,0,0,1,0,0,0", b"5,0,0,inf,0,0,0",
                                 b"5" * 300])
def test_bad_lines_are_dropped_and_counted(bad):
    d, stats = dec()
    out = d.feed(b"\n3,0,0,1,0,0,0\n4,0,0,1,0,0,0\n" + bad + b"\n6,0,0,1,0,0,0\n", 0.0)
    assert [round(s.t_s * 1000) for s in out] == [3, 4, 6]
    assert stats.framing_errors == 1 and stats.bytes_discarded >= len(bad)


def test_millis_wrap_and_gap_counting():
    d, stats = dec(time="ms")
    top = (1 << 32) - 30
    lines = [f"{(top + 10 * k) % (1 << 32)},0,0,1,0,0,0" for k in range(6)]
    lines.insert(0, "")
    lines.append(f"{(top + 10 * 8) % (1 << 32)},0,0,1,0,0,0")  # two samples missing
    out = d.feed(("\n".join(lines) + "\n").encode(), 0.0)
    t = np.array([s.t_s for s in out])
    assert np.allclose(np.diff(t), [0.01] * 5 + [0.03])
    assert stats.dropped_samples == 2 and out[-1].dropped_before == 2


def test_bad_unit_option_names_the_uri():
    with pytest.raises(DeviceError, match=r"serial:/dev/ttyACM0\?protocol=csv&gyro=rpm: gyro='rpm'"):
        open_serial_source("serial:/dev/ttyACM0?protocol=csv&gyro=rpm")


def test_fuzz_one_million_lines():
    rng = np.random.default_rng(3)
    d, stats = dec(time="us", accel="g", gyro="dps")
    n_lines, chunk = 1_000_000, 100_000
    fed = 0
    t_us = 0
    suffixes = [f",{v[0]:.4f},{v[1]:.4f},{v[2]:.4f},{v[3]:.3f},{v[4]:.3f},{v[5]:.3f}"
                for v in rng.normal(0, 2, (997, 6))]
    ts, vals = [], []
    for c in range(n_lines // chunk):
        steps = rng.integers(4000, 6000, chunk)
        times = (t_us + np.cumsum(steps)) % (1 << 32)
        t_us = int(t_us + steps.sum())
        pick = rng.integers(0, len(suffixes), chunk)
        lines = [(str(t) + suffixes[j]).encode() for t, j in zip(times.tolist(), pick.tolist())]
        kind = rng.integers(0, 10, chunk)
        for i in np.flatnonzero(kind == 1):  # bit flips
            b = bytearray(lines[i])
            b[int(rng.integers(0, len(b)))] ^= 1 << int(rng.integers(0, 7))
            lines[i] = bytes(b)
        for i in np.flatnonzero(kind == 2):  # random bytes
            lines[i] = bytes(rng.integers(0, 256, int(rng.integers(0, 80)), dtype=np.uint8))
        for i in np.flatnonzero(kind == 3):  # truncated
            lines[i] = lines[i][:int(rng.integers(0, len(lines[i])))]
        for i in np.flatnonzero(kind == 4):  # duplicated
            lines[i] = lines[i] + b"\n" + lines[i]
        blob = b"\n".join(lines) + b"\n"
        fed += chunk
        for k in range(0, len(blob), 65536):
            for s in d.feed(blob[k:k + 65536], c):
                ts.append(s.t_s)
                vals.append(s.gyro_rad_s + s.accel_m_s2)
    t = np.array(ts)
    assert np.all(np.diff(t) > 0) and np.all(np.isfinite(np.array(vals)))
    assert fed >= 1_000_000
    assert stats.samples > 0.6 * fed and stats.framing_errors > 0.1 * fed


def test_source_reads_a_sketch_on_a_pty():
    master, slave = os.openpty()
    tty.setraw(slave)
    port = os.ttyname(slave)
    src = open_serial_source(f"serial:{port}?protocol=csv&baud=115200&time=ms&accel=g&gyro=dps")
    assert isinstance(src, CsvLinesSource)
    src.open()
    stop = threading.Event()

    def sketch():  # what an Arduino loop() printing at ~200 Hz sends
        k = 0
        while not stop.is_set():
            os.write(master, f"{1000 + 5 * k},0.00,0.00,1.00,1.5,-2.5,0.0\r\n".encode())
            k += 1
            time.sleep(0.002)

    th = threading.Thread(target=sketch, daemon=True)
    th.start()
    try:
        out = []
        for _ in range(200):
            out += src.read(0.2)
            if len(out) >= 50:
                break
        assert len(out) >= 50
        assert out[-1].accel_m_s2 == pytest.approx((0, 0, 9.80665))
        assert out[-1].gyro_rad_s == pytest.approx((math.radians(1.5), math.radians(-2.5), 0.0))
        assert np.allclose(np.diff([s.t_s for s in out]), 0.005)
        stop.set()
        th.join()
        os.close(master)  # unplug
        with pytest.raises(DeviceError, match=port):
            for _ in range(20):
                src.read(0.1)
    finally:
        stop.set()
        src.close()
        os.close(slave)
