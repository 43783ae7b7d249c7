"""Bluetooth pads (DS4 0x11, DualSense 0x31 with their CRC-32; Switch Pro 0x30 without the USB
handshake) and the DS4 USB wireless adapter (054C:0BA0), against the emulators and against reports
built here byte by byte from the kernel's layouts (so emulator and driver cannot share a mistake)."""

import struct
import zlib

import numpy as np
import pytest

from drivers.clock import VirtualClock
from drivers.errors import DeviceError
from drivers.hid import playstation as ps
from drivers.registry import open_source
from drivers.source import LinkStats
from tests.test_hid import G0, UP_AXIS, const_feed, lsb, read_n

PS_PADS = ["ds4", "dualsense"]


def open_emu(uri, feed, clock=None, **kw):
    src = open_source(uri, feed=feed, clock=clock or VirtualClock(), **kw)
    src.open()
    return src


def crc_le(seed, data):
    return struct.pack("<I", zlib.crc32(bytes([seed]) + data))


# -- byte-level layouts, independent of the emulator --------------------------------------------------

def test_crc_seed_check_value():
    # devices.md 13.2: crc32(b'\xa1') = 0x73D37CF3; hid-playstation.c seeds 0xA1 / 0xA2 / 0xA3
    assert ps.ps_crc32(0xA1, b"") == 0x73D37CF3
    assert ps.ps_crc32(0xA3, b"123456789") == zlib.crc32(b"\xa3123456789")


def ds4_bt_report(ts, gyro, accel):
    # hid-playstation.c struct dualshock4_input_report_bt: report_id, hw_control[2], common (32 B:
    # sensor_timestamp at 9, temperature 11, gyro 12..17, accel 18..23), ..., crc32 at 74
    rep = bytearray(74)
    rep[0], rep[1] = 0x11, 0xC0
    struct.pack_into("<HB3h3h", rep, 3 + 9, ts, 0x1A, *gyro, *accel)
    return bytes(rep) + crc_le(0xA1, bytes(rep))


def dualsense_bt_report(ts, gyro, accel):
    # dualsense_parse_report: ds_report = &data[2] on Bluetooth; gyro at 15, accel 21, timestamp 27
    rep = bytearray(74)
    rep[0], rep[1] = 0x31, 0x10
    struct.pack_into("<3h3hI", rep, 2 + 15, *gyro, *accel, ts)
    return bytes(rep) + crc_le(0xA1, bytes(rep))


@pytest.mark.parametrize("name,make", [("ds4", ds4_bt_report), ("dualsense", dualsense_bt_report)])
def test_bt_report_layout_and_crc_from_the_kernel_structs(name, make):
    model = ps.DS4 if name == "ds4" else ps.DUALSENSE
    stats = LinkStats()
    dec = ps.PsReportDecoder(model, ps.default_ps_calibration("test"), stats, bluetooth=True)
    gyro, accel = (160, -320, 480), (100, 8192, -200)
    s1 = dec.decode(make(1000, gyro, accel), 0.0)
    s2 = dec.decode(make(1000 + round(0.004 / model.timestamp_tick_s), gyro, accel), 0.004)
    assert s1 is not None and s2 is not None
    assert np.allclose(s2.gyro_rad_s, np.radians(np.array(gyro) / 16.0))
    assert np.allclose(s2.accel_m_s2, np.array(accel) / 8192.0 * G0)
    assert s2.t_s - s1.t_s == pytest.approx(0.004, abs=model.timestamp_tick_s)
    bad = bytearray(make(1000 + 2 * round(0.004 / model.timestamp_tick_s), gyro, accel))
    bad[20] ^= 0x40  # one bit in the payload: the CRC must catch it
    assert dec.decode(bytes(bad), 0.008) is None
    assert stats.crc_errors == 1 and stats.frames_ok == 2 and stats.framing_errors == 0
    # the short Bluetooth 0x01 report (no IMU) is ignored, not an error
    assert dec.decode(bytes([0x01, 0x80, 0x80, 0x80, 0x80, 0x08, 0, 0, 0, 0]), 0.01) is None
    assert stats.framing_errors == 0
    # a USB-sized 0x01 report on a Bluetooth decoder is a framing error
    assert dec.decode(bytes([0x01]) + bytes(63), 0.012) is None and stats.framing_errors == 1


def test_dongle_status_bit_only_matters_on_the_adapter():
    rep = bytearray(64)
    rep[0] = 0x01
    struct.pack_into("<HB6h", rep, 10, 500, 0x1A, 16, 0, 0, 0, 8192, 0)
    rep[31] = 0x04
    wired = ps.PsReportDecoder(ps.DS4, ps.default_ps_calibration("t"), LinkStats())
    adapter = ps.PsReportDecoder(ps.DS4, ps.default_ps_calibration("t"), LinkStats(), dongle=True)
    assert wired.decode(bytes(rep), 0.0) is not None  # a wired DS4 never sets it (hid-sony.c)
    assert adapter.decode(bytes(rep), 0.0) is None and adapter.no_pad_reports == 1


# -- Bluetooth against the emulators ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["ds4", "dualsense", "switch-pro"])
def test_bluetooth_values_within_one_lsb(name):
    gyro = (0.31, -0.52, 0.73)
    up = UP_AXIS[name]
    accel = [1.1, -2.2, 0.7]
    accel[up] = G0
    src = open_emu(f"emu:{name}?bus=bt", const_feed(gyro, accel))
    samples = read_n(src, 300)
    g_lsb, a_lsb = lsb(src)
    for s in samples[5:]:
        assert np.all(np.abs(np.array(s.gyro_rad_s) - gyro) <= g_lsb)
        assert np.all(np.abs(np.array(s.accel_m_s2) - accel) <= a_lsb)
    assert src.info.extra["connection"] == "bluetooth" and "Bluetooth" in src.name
    assert src.info.extra["calibration"] in ("factory", "user")
    assert src.stats.crc_errors == 0 and src.stats.framing_errors == 0 and src.stats.dropped_samples == 0
    assert np.all(np.diff([s.t_s for s in samples]) > 0)
    log = src.emulator.output_log
    if name == "switch-pro":  # no USB handshake over Bluetooth, 49-byte output reports
        assert not [p for p in log if p[0] == 0x80] and all(len(p) == 49 for p in log)
    else:
        rep = src.emulator.make_input_report(1, 0.004)
        assert len(rep) == 78 and rep[0] == (0x11 if name == "ds4" else 0x31)
        assert ps.check_ps_crc(0xA1, rep)


@pytest.mark.parametrize("name", PS_PADS)
def test_bluetooth_corrupt_crc_counted_and_dropped(name):
    src = open_emu(f"emu:{name}?bus=bt", const_feed((0.2, 0.1, -0.3), (0, G0, 0)), corrupt_crc_every=7)
    samples = read_n(src, 700)
    st = src.stats
    assert st.crc_errors >= 95  # one report in 7 over ~700 reports
    # each dropped report leaves a one-report hole in the pad's timestamps: counted, not hidden
    assert st.dropped_samples == st.crc_errors
    assert sum(s.dropped_before for s in samples) == st.dropped_samples
    g_lsb, _ = lsb(src)
    assert all(abs(s.gyro_rad_s[0] - 0.2) <= g_lsb[0] for s in samples)


@pytest.mark.parametrize("name", PS_PADS)
def test_bluetooth_calibration_report_crc_failure_means_nominal_scales(name):
    clock = VirtualClock()
    src = open_source(f"emu:{name}?bus=bt", feed=const_feed((0, 0, 0), (0, G0, 0)), clock=clock)
    pad = src.emulator
    good = pad.feature_report

    def corrupt(report_id):
        rep = bytearray(good(report_id))
        rep[-1] ^= 0x80
        return bytes(rep)

    pad.feature_report = corrupt
    src.open()
    assert src.info.extra["nominal_scales"] is True
    assert "CRC-32" in src.info.extra["calibration"] and src.info.extra["calibration_reads"] == 5
    assert src.info.scale_factors["gyro_x_rad_s_per_lsb"] == pytest.approx(np.radians(1 / 16))


def test_bluetooth_bus_comes_from_the_enumeration_entry():
    # emu:ds4?bus=bt only tells the emulator; the driver reads hidapi's bus_type from the entry
    src = open_source("emu:ds4", feed=const_feed((0, 0, 0), (0, G0, 0)), clock=VirtualClock(), bus="bt")
    assert src.bluetooth is True
    with pytest.raises(DeviceError, match="bus=usb or bus=bt"):
        open_source("emu:ds4?bus=serial", feed=const_feed((0, 0, 0), (0, G0, 0)), clock=VirtualClock())


# -- the DS4 USB wireless adapter (054C:0BA0) ---------------------------------------------------------

# per-axis plus/minus so different that reading them in the other order moves the scale by > 5 %
ASYM_CAL = dict(bias=(4, -6, 2), plus=(9800, 8600, 8800), minus=(-7900, -9600, -8300),
                speed=(540, 540), acc_plus=(8200, 8150, 8260), acc_minus=(-8100, -8230, -8120))


def test_dongle_reads_calibration_in_bluetooth_order():
    gyro, accel = (0.5, -0.4, 0.3), (0.0, G0, 0.0)
    src = open_emu("emu:ds4", const_feed(gyro, accel), dongle=True, calibration=ASYM_CAL)
    s = read_n(src, 20)[-1]
    g_lsb, _ = lsb(src)
    assert src.info.extra["calibration_field_order"] == "bt" and "0BA0" in src.name
    assert np.all(np.abs(np.array(s.gyro_rad_s) - gyro) <= g_lsb)
    # the same report read in USB order would have scaled the gyro wrongly
    buf = src.emulator.feature_report(0x02)
    usb = ps.parse_ps_calibration(buf, order="usb")
    bt = ps.parse_ps_calibration(buf, order="bt")
    assert max(abs(u / b - 1) for u, b in zip(usb.gyro_dps_per_lsb, bt.gyro_dps_per_lsb)) > 0.05


def test_dongle_without_a_pad_gives_no_samples_and_says_so():
    src = open_source("emu:ds4", feed=const_feed((0, 0, 0), (0, G0, 0)), clock=VirtualClock(),
                      dongle=True, pad_connected=False)
    with pytest.raises(DeviceError) as err:
        src.open()
    msg = str(err.value)
    assert "no DualShock 4 connected" in msg and "054C:0BA0" in msg and "\n" not in msg
    assert src.stats.samples == 0


def test_dongle_pad_switched_off_and_on_again():
    clock = VirtualClock()
    src = open_emu("emu:ds4", const_feed((0.2, 0, 0), (0, G0, 0)), clock=clock, dongle=True)
    pad = src.emulator
    before = read_n(src, 50)
    reads_at_open = pad.calibration_reads
    pad.pad_connected = False
    gone = []
    for _ in range(20):
        gone += src.read(0.01)
    assert src._ps_decoder.no_pad_reports > 0
    pad.pad_connected = True
    after = read_n(src, 50)
    assert pad.calibration_reads > reads_at_open  # the new pad's calibration is read (hid-playstation)
    t = np.array([s.t_s for s in before + gone + after])
    assert np.all(np.diff(t) > 0)
    g_lsb, _ = lsb(src)
    assert all(abs(s.gyro_rad_s[0] - 0.2) <= g_lsb[0] for s in after)
    assert src.stats.framing_errors == 0


@pytest.mark.parametrize("blank,expect_nominal", [(2, False), (5, True)])
def test_all_zero_calibration_is_retried_then_nominal(blank, expect_nominal):
    src = open_emu("emu:ds4", const_feed((0, 0, 0), (0, G0, 0)), dongle=True, blank_calibration_reads=blank)
    extra = src.info.extra
    assert extra["nominal_scales"] is expect_nominal
    if expect_nominal:
        assert extra["calibration_reads"] == 5 and "all zeros 5 times" in extra["calibration"]
    else:
        assert extra["calibration"] == "factory" and extra["calibration_reads"] == blank + 1


# -- fuzz: Bluetooth reports -------------------------------------------------------------------------

def bt_reports(name, n):
    from drivers.emul.hid_playstation import EmulatedPlayStationPad

    pad = EmulatedPlayStationPad(name, const_feed((0.1, -0.2, 0.3), (0, G0, 0)), VirtualClock(), bus="bt")
    pad.full_reports = True
    return [pad.make_input_report(k, k * 0.004) for k in range(1, n + 1)]


@pytest.mark.parametrize("name", PS_PADS)
def test_bluetooth_parser_fuzz(name):
    """150k valid, bit-flipped (1-3 bits), random, wrong-ID, truncated and duplicated 0x11/0x31
    reports: CRC-32 catches every corrupted payload (all errors of <= 3 bits), nothing escapes."""
    rng = np.random.default_rng(7 if name == "ds4" else 8)
    base = np.frombuffer(b"".join(bt_reports(name, 2000)), dtype=np.uint8).reshape(-1, 78)
    model = ps.DS4 if name == "ds4" else ps.DUALSENSE
    stats = LinkStats()
    dec = ps.PsReportDecoder(model, ps.default_ps_calibration("fuzz"), stats, bluetooth=True)
    n = 150_000
    orig = base[rng.integers(0, len(base), n)]
    rows = orig.copy()
    kind = rng.integers(0, 6, n)
    idx = np.flatnonzero(kind == 1)
    flips = rng.integers(1, 4, idx.size)
    for j in range(3):
        sel = idx[flips > j]
        rows[sel, rng.integers(1, 78, sel.size)] ^= (1 << rng.integers(0, 8, sel.size)).astype(np.uint8)
    idx = np.flatnonzero(kind == 2)
    rows[idx, 1:] = rng.integers(0, 256, (idx.size, 77), dtype=np.uint8)
    idx = np.flatnonzero(kind == 3)  # other IDs, including the other pad's Bluetooth report
    rows[idx, 0] = rng.choice([0x00, 0x02, 0x05, 0x12, 0x21, 0x30, 0x32, 0x11 ^ 0x31 ^ int(base[0, 0])], idx.size)
    changed = np.any(rows != orig, axis=1) & ((kind == 1) | (kind == 2))
    fed = host_s = 0
    last_t = -np.inf
    blob = rows.tobytes()
    for i in range(n):
        rep = blob[i * 78:(i + 1) * 78]
        if kind[i] == 4:
            rep = rep[:rng.integers(11, 78)]
        for r in ([rep, rep] if kind[i] == 5 else [rep]):
            fed += 1
            host_s += 0.004
            s = dec.decode(r, host_s)
            if s is not None:
                assert not changed[i], "a corrupted report passed the CRC"
                assert s.t_s > last_t
                last_t = s.t_s
    assert stats.crc_errors == int(changed.sum()) >= 0.3 * n  # every changed payload, nothing else
    assert stats.frames_ok + stats.framing_errors + stats.crc_errors == fed
    assert stats.frames_ok > 0.3 * n and stats.samples == stats.frames_ok


# -- gyrocal devices: says when nominal scales are in use ----------------------------------------------

@pytest.mark.parametrize("kw,expect", [
    ({}, "factory calibration"),
    ({"dongle": True, "blank_calibration_reads": 9}, "NOMINAL scales: calibration report 0x02 all zeros 5 times"),
    ({"bus": "bt"}, "factory calibration"),
])
def test_devices_line_says_when_nominal_scales_are_in_use(kw, expect):
    from app.commands.devices import list_hid_pads
    from drivers.emul.hid_playstation import EmulatedPlayStationPad
    from drivers.hid.probe import calibration_note

    clock = VirtualClock()
    pad = EmulatedPlayStationPad("ds4", const_feed((0, 0, 0), (0, G0, 0)), clock, **kw)
    entry = pad.enumerate_entry()
    lines, _ = list_hid_pads(lambda: [entry], probe=lambda e: calibration_note(e, device=pad, clock=clock))
    assert len(lines) == 1 and lines[0].endswith(f"[{expect}]")
    # the Switch Pro is not probed (its SPI flash needs the USB handshake)
    assert calibration_note({"vendor_id": 0x057E, "product_id": 0x2009, "path": b"x"}) is None
