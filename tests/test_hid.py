"""HID pads (DS4, DualSense, Switch Pro) against their emulators: the real driver over a fake hid.device."""

import math
import sys

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.errors import BackendUnavailableError, DeviceError
from drivers.feed import ArrayFeed
from drivers.hid import playstation as ps
from drivers.hid import switch as sw
from drivers.hid.source import open_hid_source, resolve_pad
from drivers.hid.transport import import_hid
from drivers.registry import open_source

G0 = 9.80665
PADS = ["ds4", "dualsense", "switch-pro"]
# Body-frame "up" axis of each pad lying flat (see the module docstrings).
UP_AXIS = {"ds4": 1, "dualsense": 1, "switch-pro": 2}


def const_feed(gyro, accel, duration_s=20.0):
    t = np.arange(0.0, duration_s, 0.01)
    return ArrayFeed(t, np.tile(gyro, (len(t), 1)), np.tile(accel, (len(t), 1)))


def ramp_feed(duration_s=10.0, slope_rad_s2=2.0):
    t = np.arange(0.0, duration_s, 0.001)
    gyro = np.c_[0 * t, 0 * t, slope_rad_s2 * t - 0.4]
    accel = np.c_[0 * t, 0 * t, G0 + 0 * t]
    return ArrayFeed(t, gyro, accel)


def read_n(src, n, timeout_s=0.05, limit=10000):
    out = []
    for _ in range(limit):
        out += src.read(timeout_s)
        if len(out) >= n:
            return out
    raise AssertionError(f"only {len(out)} samples")


def open_emu(name, feed, clock=None, **kw):
    src = open_source(f"emu:{name}", feed=feed, clock=clock or VirtualClock(), **kw)
    src.open()
    return src


def lsb(src):
    """Per-axis (gyro rad/s, accel m/s^2) LSB of the opened pad, from its calibration."""
    sf = src.info.scale_factors
    return (np.array([sf[f"gyro_{a}_rad_s_per_lsb"] for a in "xyz"]),
            np.array([sf[f"accel_{a}_m_s2_per_lsb"] for a in "xyz"]))


@pytest.mark.parametrize("name", PADS)
def test_values_within_one_lsb_and_axes(name):
    gyro = (0.31, -0.52, 0.73)  # rad/s, distinct per axis: a swapped or negated axis fails
    up = UP_AXIS[name]
    accel = [1.1, -2.2, 0.7]
    accel[up] = G0
    src = open_emu(name, const_feed(gyro, accel))
    samples = read_n(src, 200)
    g_lsb, a_lsb = lsb(src)
    for s in samples[5:]:
        assert np.all(np.abs(np.array(s.gyro_rad_s) - gyro) <= 1.0 * g_lsb)
        assert np.all(np.abs(np.array(s.accel_m_s2) - accel) <= 1.0 * a_lsb)
        assert s.mag_uT is None
    # gravity on the pad's documented "up" axis with the right sign
    assert samples[-1].accel_m_s2[up] == pytest.approx(G0, abs=0.01)
    assert src.info.extra["calibration"] == "factory"
    src.close()


@pytest.mark.parametrize("name", PADS)
def test_rotation_sign(name):
    src = open_emu(name, const_feed((0.0, 0.0, +1.0), (0.0, 0.0, G0)))
    s = read_n(src, 20)[-1]
    assert s.gyro_rad_s[2] == pytest.approx(1.0, abs=0.002)
    assert abs(s.gyro_rad_s[0]) < 0.002 and abs(s.gyro_rad_s[1]) < 0.002


@pytest.mark.parametrize("name", ["ds4", "dualsense"])
def test_playstation_calibration_is_applied(name):
    # A pad whose sensitivity is 20 % off nominal: only the factory calibration decodes it right.
    cal = dict(bias=(10, -20, 30), plus=(10370, 10348, 10398), minus=(-10358, -10388, -10338),
               speed=(540, 540), acc_plus=(9830, 9900, 9850), acc_minus=(-9830, -9700, -9790))
    gyro, accel = (0.5, -0.4, 0.3), (0.0, G0, 0.0)
    src = open_emu(name, const_feed(gyro, accel), calibration=cal)
    s = read_n(src, 10)[-1]
    g_lsb, a_lsb = lsb(src)
    assert np.all(np.abs(np.array(s.gyro_rad_s) - gyro) <= g_lsb)
    assert np.all(np.abs(np.array(s.accel_m_s2) - accel) <= a_lsb)
    # with the nominal scale the same raw counts would be ~20 % off
    assert abs(s.gyro_rad_s[0] / g_lsb[0] * (math.pi / 180 / 16) - gyro[0]) > 0.05
    # the factory bias is reported, not subtracted (raw gyro: the bias is what gyrocal estimates)
    fb = src.info.extra["factory_gyro_bias_rad_s"]
    assert fb[0] == pytest.approx(10 * g_lsb[0]) and src.info.extra["factory_gyro_bias_subtracted"] is False


def test_playstation_bad_calibration_falls_back_to_nominal():
    zeros = bytes(37)
    cal = ps.parse_ps_calibration(bytes([0x02]) + zeros[1:])
    assert cal.source.startswith("default") and cal.gyro_dps_per_lsb == (1 / 16,) * 3
    short = ps.parse_ps_calibration(b"\x02\x00")
    assert short.source.startswith("default")


def test_ds4_bt_and_usb_field_orders_differ():
    import struct
    words = [0, 0, 0, 8000, 8100, 8200, -8000, -8100, -8200, 540, 540, 8192, -8192, 8192, -8192, 8192, -8192]
    buf = bytes([0x05]) + struct.pack("<17h", *words)
    bt = ps.parse_ps_calibration(buf, order="bt")
    usb = ps.parse_ps_calibration(buf, order="usb")
    assert bt.gyro_dps_per_lsb[0] == pytest.approx(1080 / 16000)
    assert usb.gyro_dps_per_lsb[0] == pytest.approx(1080 / (8000 + 8100))


def test_factory_bias_subtraction_option():
    cal = dict(bias=(100, -200, 300), plus=(8740, 8440, 8940), minus=(-8540, -8840, -8340),
               speed=(540, 540), acc_plus=(8192, 8192, 8192), acc_minus=(-8192, -8192, -8192))
    src = open_source("emu:ds4?factory_bias=1", feed=const_feed((0, 0, 0), (0, G0, 0)), clock=VirtualClock(),
                      calibration=cal)
    src.open()
    s = read_n(src, 5)[-1]
    g_lsb, _ = lsb(src)
    assert s.gyro_rad_s[0] == pytest.approx(-100 * g_lsb[0], abs=g_lsb[0])


def test_switch_calibration_from_spi_flash_user_overrides_factory():
    user = (0, 0, 0, 19661, 19661, 19661, 0, 0, 0, 16045, 16045, 16045)  # 20 % more LSB per unit
    gyro, accel = (0.2, 0.4, -0.6), (0.0, 0.0, G0)
    src = open_emu("switch-pro", const_feed(gyro, accel), user_cal=user)
    s = read_n(src, 10)[-1]
    assert src.info.extra["calibration"] == "user"
    g_lsb, a_lsb = lsb(src)
    assert g_lsb[0] == pytest.approx(936 / 16045 * math.pi / 180)
    assert np.all(np.abs(np.array(s.gyro_rad_s) - gyro) <= g_lsb)
    assert np.all(np.abs(np.array(s.accel_m_s2) - accel) <= a_lsb)
    assert src.info.firmware == "4.33"


def test_switch_blank_flash_uses_linux_defaults():
    cal = sw.parse_switch_calibration(b"\xff" * 24, "factory")
    assert cal.source.startswith("default") and cal.gyro_coeff_lsb == (13371,) * 3


def test_switch_handshake_and_imu_enable_on_the_wire():
    src = open_emu("switch-pro", const_feed((0, 0, 0), (0, 0, G0)))
    log = src.emulator.output_log
    usb = [bytes(p[:2]) for p in log if p[0] == 0x80]
    assert usb[:4] == [b"\x80\x02", b"\x80\x03", b"\x80\x02", b"\x80\x04"]
    subs = [(p[10], p[11]) for p in log if p[0] == 0x01]
    assert (0x03, 0x30) in subs and (0x40, 0x01) in subs
    counters = [p[1] for p in log if p[0] == 0x01]
    assert counters == [k & 0x0F for k in range(len(counters))]
    assert all(len(p) == 64 for p in log)


def test_switch_sample_order_with_ramp():
    src = open_emu("switch-pro", ramp_feed())
    samples = read_n(src, 300)
    gz = [s.gyro_rad_s[2] for s in samples]
    t = [s.t_s for s in samples]
    assert all(b > a for a, b in zip(gz, gz[1:])), "IMU samples of a 0x30 report decoded in the wrong order"
    # 15 ms reports: 5 ms samples, measured from the (8 ms-quantised) arrival cadence within 3 %
    assert np.allclose(np.diff(t), 0.005, rtol=0.03)


@pytest.mark.parametrize("interval_s", [0.015, 0.011])
@pytest.mark.parametrize("tick_s", [0.004, 0.005])
def test_switch_time_axis_follows_the_report_cadence_not_the_timer(interval_s, tick_s):
    # hid-nintendo saw 15 and 11 ms report intervals; the timer's tick is unknown. The time axis
    # must follow the cadence (samples interval/3 apart) whatever the timer counts: a driver that
    # turns timer ticks into 5 ms, or assumes 5 ms samples, is off by 27-36 % on one of these.
    src = open_emu("switch-pro", const_feed((0, 0, 0.3), (0, 0, G0), duration_s=30.0),
                   report_interval_s=interval_s, timer_tick_s=tick_s)
    samples = read_n(src, 4500)
    t = np.array([s.t_s for s in samples])
    true_dt = interval_s / 3
    assert src.stats.dropped_samples == 0 and np.all(np.diff(t) > 0)
    # the arrivals really are irregular (USB polls every 8 ms): 8 and 16 ms gaps on the host
    host = np.unique([s.t_host_ns for s in samples]) / 1e9
    gaps_ms = set(np.round(np.diff(host) * 1000).astype(int))
    assert {8, 16} <= gaps_ms
    # steady state (after 2 s): the slope of the time axis is the true one within 0.2 %
    j = np.arange(len(t))
    late = t > t[0] + 2.0
    slope = np.polyfit(j[late], t[late], 1)[0]
    assert slope == pytest.approx(true_dt, rel=0.002)
    # and over the whole run (including the first reports timed on the 15 ms prior) within 1 %
    assert (t[-1] - t[0]) / ((len(t) - 1) * true_dt) == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("bus", ["usb", "bt"])
def test_switch_single_lost_reports_counted_under_arrival_jitter(bus):
    # every 37th report lost on the way: the timer jump locates each one; with the 8 ms USB poll
    # jitter the host gap alone (22-38 ms for two 15 ms reports) could not tell them reliably
    src = open_emu("switch-pro", const_feed((0, 0, 0.3), (0, 0, G0)), lose_every=37, bus=bus)
    samples = read_n(src, 3000)
    lost = src.emulator.reports_lost
    assert lost >= 20
    assert src.stats.dropped_samples == 3 * lost == sum(s.dropped_before for s in samples)
    t = np.array([s.t_s for s in samples])
    gaps = np.diff(t)[[i - 1 for i, s in enumerate(samples) if s.dropped_before][1:]]
    assert np.allclose(gaps, 4 * 0.005, rtol=0.03)  # the three lost samples + one period


@pytest.mark.parametrize("name,kw,wrap_s", [
    ("ds4", {"timestamp_start": 0xF000}, 65536 * 16 / 3 * 1e-6),
    ("dualsense", {"timestamp_start": (1 << 32) - 3_000_000}, None),
    ("switch-pro", {"timer_start": 0xF0}, 256 * 0.005),
])
def test_timestamps_monotonic_across_counter_wraps(name, kw, wrap_s):
    src = open_emu(name, const_feed((0, 0, 0), (0, 0, G0)), **kw)
    samples = read_n(src, 1200)
    t = np.array([s.t_s for s in samples])
    if name == "switch-pro":  # sample times from the measured cadence (8 ms arrival jitter): 3 %
        assert np.allclose(np.diff(t), 0.005, rtol=0.03)
    else:
        assert np.allclose(np.diff(t), 0.004, atol=2e-6)  # one counter LSB (5.3 us) at most
    assert t[-1] - t[0] > 1.0  # several DS4/Switch wraps, one DualSense wrap
    assert src.stats.dropped_samples == 0


@pytest.mark.parametrize("name,pause_s", [("ds4", 0.5), ("ds4", 1.0), ("switch-pro", 3.0), ("dualsense", 0.6)])
def test_reader_falling_behind_counts_dropped_reports(name, pause_s):
    clock = VirtualClock()
    src = open_emu(name, const_feed((0, 0, 0), (0, 0, G0)), clock=clock)
    # the Switch decoder learns the timer's increment per report first (200 reports)
    before = read_n(src, 600 if name == "switch-pro" else 30)
    clock.sleep(pause_s)  # the reader stalls: hidraw keeps the newest 64 reports
    after = read_n(src, 100)
    lost_reports = src.emulator.queue_overflows
    assert lost_reports > 0
    per_report = 3 if name == "switch-pro" else 1
    assert src.stats.dropped_samples == lost_reports * per_report
    gap = [s for s in after if s.dropped_before]
    assert len(gap) == 1 and gap[0].dropped_before == lost_reports * per_report
    t = np.array([s.t_s for s in before + after])
    assert np.all(np.diff(t) > 0)
    if name == "switch-pro":  # measured cadence: the gap is right within 0.5 %
        assert (gap[0].t_s - t[t < gap[0].t_s][-1]) == pytest.approx(0.005 * (1 + gap[0].dropped_before), rel=0.005)
    else:
        assert (gap[0].t_s - t[t < gap[0].t_s][-1]) == pytest.approx(0.004 * (1 + gap[0].dropped_before), abs=1e-5)


@pytest.mark.parametrize("name,vid_pid", [("ds4", "054C:05C4"), ("dualsense", "054C:0CE6"), ("switch-pro", "057E:2009")])
def test_device_not_answering_names_the_device(name, vid_pid):
    src = open_source(f"emu:{name}", feed=const_feed((0, 0, 0), (0, 0, G0)), clock=VirtualClock(), answer=False)
    with pytest.raises(DeviceError) as err:
        src.open()
    msg = str(err.value)
    assert vid_pid in msg and "\n" not in msg and "not answered" in msg


@pytest.mark.parametrize("name", PADS)
def test_unplug_raises_device_error_from_read(name):
    src = open_emu(name, const_feed((0, 0, 0), (0, 0, G0)))
    read_n(src, 5)
    src.emulator.unplug()
    with pytest.raises(DeviceError, match="unplugged"):
        for _ in range(10):
            src.read(0.05)


def test_uri_resolution():
    assert resolve_pad("ds4")[0] == "ds4" and len(resolve_pad("ds4")[1]) == 3
    assert resolve_pad("057e:2009")[0] == "switch-pro"
    with pytest.raises(DeviceError, match="1234:5678 is not a supported pad"):
        resolve_pad("1234:5678")
    with pytest.raises(DeviceError, match="hid:gamepad"):
        resolve_pad("gamepad")


def test_no_pad_plugged_in_gives_one_line_error():
    pytest.importorskip("hid")
    with pytest.raises(DeviceError, match=r"hid:ds4: no ds4 pad found \(VID:PID 054C:05C4"):
        open_hid_source("hid:ds4")


def test_missing_hidapi_is_backend_unavailable(monkeypatch):
    monkeypatch.setitem(sys.modules, "hid", None)
    with pytest.raises(BackendUnavailableError, match="hidapi"):
        import_hid()


def test_hidapi_timeout_normalisation():
    from drivers.hid.transport import HidapiTransport

    class Recorder:
        def __init__(self):
            self.calls = []

        def set_nonblocking(self, v):
            self.calls.append(("nb", v))

        def read(self, n, timeout_ms=0):
            self.calls.append(("read", n, timeout_ms))
            return []

    dev = Recorder()
    t = HidapiTransport(dev, "hid:test")
    assert t.read(64, 0) == b""
    t.read(64, 0.0101)
    t.read(64, None)
    assert dev.calls == [("nb", 1), ("read", 64, 0), ("nb", 0), ("read", 64, 11), ("read", 64, 0)]
