"""WitMotion WT901: the pure decoder (values, resync, counted faults, fuzz) and the real pyserial
source against the pty emulator (emu:witmotion)."""

import math
import re

import numpy as np
import pytest

from drivers.clock import SystemClock, VirtualClock
from drivers.emul.serial_witmotion import EmulatedWitMotion, uart_resample
from drivers.errors import DeviceError
from drivers.feed import ArrayFeed
from drivers.registry import open_source
from drivers.serial import witmotion as wm
from drivers.serial.source import WitMotionSource, open_serial_source
from drivers.source import LinkStats

from .ptys import raw_pty

G0 = 9.80665
A_LSB = 16 * G0 / 32768
W_LSB = 2000 / 32768 * math.pi / 180


def cycle(acc_lsb, gyro_lsb, mag_lsb=(100, -200, 300), temp=2512):
    return (wm.packet(0x51, [*acc_lsb, temp]) + wm.packet(0x52, [*gyro_lsb, 330])
            + wm.packet(0x53, [1000, -2000, 3000, 0x2E]) + wm.packet(0x54, [*mag_lsb, temp]))


def decode(data, **kw):
    stats = LinkStats()
    dec = wm.WitMotionDecoder(stats, period_s=0.01, mag_uT_per_lsb=0.058, **kw)
    out = []
    for k in range(0, len(data), 7):  # odd chunking: packets split across reads
        out += dec.feed(data[k:k + 7], host_s=0.01 * (k // 44))
    return out, stats, dec


def test_decoder_scales_axes_and_mag_on_next_sample():
    out, stats, dec = decode(cycle((2048, -4096, 1024), (1638, -3277, 16384)) * 3)
    assert len(out) == 3 and stats.frames_ok == 12 and stats.bytes_discarded == 0
    s = out[1]
    assert s.accel_m_s2 == pytest.approx((2048 * A_LSB, -4096 * A_LSB, 1024 * A_LSB))
    assert s.gyro_rad_s == pytest.approx((1638 * W_LSB, -3277 * W_LSB, 16384 * W_LSB))
    assert s.temp_C == pytest.approx(25.12)
    assert out[0].mag_uT is None  # the mag packet follows the gyro packet
    assert s.mag_uT == pytest.approx((5.8, -11.6, 17.4))
    assert dec.angle_deg == pytest.approx((1000 / 32768 * 180, -2000 / 32768 * 180, 3000 / 32768 * 180))


def _good(n):
    return [cycle((k, -k, 2000), (10 * k, 20, -30)) for k in range(n)]


@pytest.mark.parametrize("fault", ["garbage", "bitflip", "truncated", "duplicated", "missing_checksum"])
def test_resync_within_one_packet_and_counted(fault):
    cycles = _good(6)
    bad = bytearray(cycles[2])
    if fault == "garbage":
        stream = b"".join(cycles[:2]) + b"\x55\x52\x00\x55\x13garbage\x55" + b"".join(cycles[2:])
    elif fault == "bitflip":
        bad[11 + 4] ^= 0x10  # a bit of the gyro packet's payload: checksum fails
        stream = b"".join(cycles[:2]) + bytes(bad) + b"".join(cycles[3:])
    elif fault == "truncated":
        stream = b"".join(cycles[:2]) + bytes(bad[:11 + 6]) + b"".join(cycles[3:])
    elif fault == "duplicated":
        stream = b"".join(cycles[:3]) + cycles[2][:22] + b"".join(cycles[3:])
    else:  # the gyro packet loses its checksum byte
        stream = b"".join(cycles[:2]) + bytes(bad[:21] + bad[22:]) + b"".join(cycles[3:])
    out, stats, _ = decode(stream)
    gx = [round(s.gyro_rad_s[0] / W_LSB) for s in out]
    if fault == "garbage":
        assert gx == [0, 10, 20, 30, 40, 50]
        assert stats.bytes_discarded == 13 and stats.dropped_samples == 0
    elif fault == "duplicated":
        assert gx == [0, 10, 20, 20, 30, 40, 50]  # a repeated packet pair is a valid pair
    else:
        # the damaged cycle's sample is lost and counted; the very next packet decodes again
        assert gx == [0, 10, 30, 40, 50]
        assert stats.dropped_samples == 1
        assert out[2].dropped_before == 1
        assert stats.bytes_discarded >= 6
        if fault in ("bitflip", "missing_checksum"):
            assert stats.crc_errors >= 1


def test_checksum_accounting_identity():
    data = b"".join(_good(50))
    out, stats, dec = decode(b"\x00\x55" + data[:-3])
    assert stats.frames_ok * 11 + stats.bytes_discarded + len(dec._buf) == len(data) - 1


def test_fuzz_one_million_packets():
    """10^6 random and mutated packets in big byte strings: nothing raises, every byte is accounted."""
    rng = np.random.default_rng(7)
    n_packets, per_chunk = 1_000_000, 100_000
    stats = LinkStats()
    dec = wm.WitMotionDecoder(stats, period_s=0.005, mag_uT_per_lsb=0.058)
    total = 0
    last_t = -math.inf
    for c in range(n_packets // per_chunk):
        words = rng.integers(-32768, 32768, (per_chunk, 4)).astype("<i2")
        pk = np.zeros((per_chunk, 11), np.uint8)
        pk[:, 0] = 0x55
        pk[:, 1] = rng.choice([0x51, 0x52, 0x53, 0x54, 0x50, 0x59], per_chunk)
        pk[:, 2:10] = words.view(np.uint8).reshape(per_chunk, 8)
        pk[:, 10] = pk[:, :10].sum(axis=1, dtype=np.uint32) & 0xFF
        kind = rng.integers(0, 10, per_chunk)
        flip = kind == 1
        pk[flip, rng.integers(0, 11, int(flip.sum()))] ^= np.uint8(0x04)
        rnd = kind == 2
        pk[rnd] = rng.integers(0, 256, (int(rnd.sum()), 11), dtype=np.uint8)
        rows = [bytes(r) for r in pk]
        parts = []
        for r, k in zip(rows, kind):
            if k == 3:
                parts.append(r[:int(rng.integers(1, 11))])  # truncated
            elif k == 4:
                parts.append(r + r)  # duplicated
            elif k == 5:
                parts.append(r[:10])  # checksum byte missing
            else:
                parts.append(r)
        blob = b"".join(parts)
        total += len(blob)
        for k in range(0, len(blob), 65536):
            for s in dec.feed(blob[k:k + 65536], host_s=c + k / len(blob)):
                assert s.t_s > last_t
                last_t = s.t_s
    assert stats.frames_ok * 11 + stats.bytes_discarded + len(dec._buf) == total
    assert stats.crc_errors > 50_000 and stats.frames_ok > 600_000 and stats.samples > 50_000


# -- the source over a pty, against the emulator -----------------------------------------------------

def feed_const(gyro, accel, mag=(21.0, -7.5, 40.2), duration_s=60.0, temp=31.5):
    t = np.arange(0.0, duration_s, 0.01)
    ones = np.ones((len(t), 1))
    return ArrayFeed(t, ones * gyro, ones * accel, ones * mag, np.full(len(t), temp))


def read_n(src, n):
    out = []
    for _ in range(2000):
        out += src.read(0.1)
        if len(out) >= n:
            return out
    raise AssertionError(f"only {len(out)} samples")


def test_emulated_witmotion_end_to_end_values_axes_rate():
    gyro, accel = (0.4, -0.9, 1.3), (1.2, -3.4, G0)
    src = open_source("emu:witmotion", feed=feed_const(gyro, accel), clock=VirtualClock())
    src.open()
    try:
        samples = read_n(src, 200)
        emu = src.emulator
        # a factory unit (9600 baud, 10 Hz) found by probing; 100 Hz x 44 bytes needs more than 9600
        # baud, so BAUD goes to 115200 first, then RRATE, then SAVE, each after the unlock key
        assert src.info.extra["baud_probed"] == 9600 and src.info.extra["registers"]["RRATE"] == 6
        writes = [c for c in emu.commands if c[0] != wm.REG_READ]
        assert writes == [(0x69, wm.KEY_UNLOCK), (0x04, wm.BAUD_CODES[115200]), (0x69, wm.KEY_UNLOCK),
                          (0x03, wm.RATE_CODES[100]), (0x69, wm.KEY_UNLOCK), (0x00, 0x0000)]
        assert emu.baud == 115200 and src.source.baud == 115200 and emu.rate_hz == 100
        assert emu.flash[0x03] == wm.RATE_CODES[100] and emu.flash[0x04] == wm.BAUD_CODES[115200]
        assert src.info.extra["magtype"] == 4
        for s in samples:
            assert np.all(np.abs(np.array(s.gyro_rad_s) - gyro) <= W_LSB)
            assert np.all(np.abs(np.array(s.accel_m_s2) - accel) <= A_LSB)
            assert s.temp_C == pytest.approx(31.5, abs=0.01)
        mags = [s.mag_uT for s in samples if s.mag_uT is not None]
        assert len(mags) >= len(samples) - 1
        assert np.allclose(mags[-1], (21.0, -7.5, 40.2), atol=0.058)
        t = np.array([s.t_s for s in samples])
        assert np.all(np.diff(t) > 0)
        assert np.median(np.diff(t)) == pytest.approx(0.01, rel=0.05)
        assert src.stats.crc_errors == 0  # no packet failed its checksum
        # WitMotion frames carry no counter, so drops are inferred from arrival times; with the
        # shared virtual clock a CPU-starved emulator thread looks like a stall (seen once under a
        # heavily loaded run: 24 of 200). Bound it rather than pretend the inference is exact.
        assert src.stats.dropped_samples <= 0.15 * len(samples)
    finally:
        src.close()


def test_baud_rate_mismatch_is_a_one_line_device_error():
    src = open_source("emu:witmotion", feed=feed_const((0, 0, 0), (0, 0, G0)), clock=VirtualClock(),
                      baud=115200, host_baud=9600)
    with pytest.raises(DeviceError) as err:
        src.open()
    msg = str(err.value)
    assert "no WitMotion packet" in msg and "9600 baud" in msg and "/dev/pts/" in src.emulator.port
    assert "\n" not in msg


def test_silent_port_is_a_device_error_naming_the_port():
    with raw_pty() as (_, port):
        src = open_serial_source(f"serial:{port}?protocol=witmotion&baud=115200")  # real time: nothing moves a virtual clock here
        src.first_packet_timeout_s = 0.3
        with pytest.raises(DeviceError, match=f"serial:{port}.*no WitMotion packet"):
            src.open()


def test_unplug_raises_device_error_naming_the_port():
    src = open_source("emu:witmotion", feed=feed_const((0, 0, 0), (0, 0, G0)), clock=VirtualClock())
    src.open()
    read_n(src, 10)
    port = src.emulator.port
    src.emulator.unplug()
    with pytest.raises(DeviceError, match=f"{port}.*unplugged"):
        for _ in range(50):
            src.read(0.05)
    src.close()


def test_missing_port_is_a_device_error():
    with pytest.raises(DeviceError, match="/dev/ttyNOPE0 at 9600 baud"):
        open_serial_source("serial:/dev/ttyNOPE0?protocol=witmotion").open()  # the first probe rate
    with pytest.raises(DeviceError, match="/dev/ttyNOPE0 at 115200 baud"):
        open_serial_source("serial:/dev/ttyNOPE0?protocol=witmotion&baud=115200").open()


def test_protocol_dispatch():
    src = open_serial_source("serial:/dev/ttyUSB9?protocol=witmotion&baud=9600&rate=50")
    assert isinstance(src, WitMotionSource) and src.baud == 9600 and src.rate_hz == 50 and not src.probe
    src = open_serial_source("serial:/dev/ttyUSB9?protocol=witmotion&save=0")
    assert src.probe and not src.save
    with pytest.raises(DeviceError, match="baud=12345 not a WitMotion rate"):
        open_serial_source("serial:/dev/ttyUSB9?protocol=witmotion&baud=12345")
    from drivers.serial.bridge import BridgeSource
    assert isinstance(open_serial_source("serial:/dev/ttyACM9"), BridgeSource)
    with pytest.raises(DeviceError, match="protocol='nmea' unknown"):
        open_serial_source("serial:/dev/ttyUSB9?protocol=nmea")
    with pytest.raises(DeviceError, match="rate=33 Hz not supported"):
        open_serial_source("serial:/dev/ttyUSB9?protocol=witmotion&rate=33")


# -- factory defaults, baud probing, save and power cycles ---------------------------------------------

def _stream(n=60):
    return b"".join(cycle((k, -k, 2000), (10 * k, 20, -30)) for k in range(n))


def test_uart_resample_same_rate_is_exact_and_other_rates_never_pass_the_checksum():
    data = _stream()
    assert uart_resample(data, 115200, 115200) == data
    for tx in wm.PROBE_BAUDS:
        for rx in wm.PROBE_BAUDS:
            if rx == tx:
                continue
            stats = LinkStats()
            wm.WitMotionDecoder(stats, period_s=0.01, mag_uT_per_lsb=0.058).feed(uart_resample(data, tx, rx), 0.0)
            assert stats.frames_ok == 0, (tx, rx)
    # a receiver twice as fast reads every byte as a framing error or a half-byte pattern; one at half
    # the rate gets about one byte per two sent
    assert len(uart_resample(data, 9600, 115200)) > len(data)
    assert 0.3 * len(data) < len(uart_resample(data, 19200, 9600)) < 0.6 * len(data)


def _emu(clock, **kw):
    emu = EmulatedWitMotion(feed_const((0.1, 0.2, 0.3), (0.0, 0.0, G0)), clock, **kw)
    emu.start()
    return emu


def test_factory_unit_is_9600_baud_10_hz_and_kept_without_writes():
    clock = VirtualClock()
    emu = _emu(clock)
    src = WitMotionSource("emu", emu.port, clock=clock)  # no baud, no rate: probe and keep the module's
    try:
        assert emu.baud == 9600 and emu.rate_hz == 10
        src.open()
        samples = read_n(src, 20)
        assert src.baud == 9600 and src.rate_hz == 10 and src.info.odr_hz == 10
        assert all(c[0] == wm.REG_READ for c in emu.commands) and emu.saves == 0
        assert np.median(np.diff([s.t_s for s in samples])) == pytest.approx(0.1, rel=0.05)
    finally:
        src.close()
        emu.stop()


@pytest.mark.parametrize("module_baud", [115200, 230400, 19200])
def test_probe_finds_the_module_rate_and_commands_at_a_wrong_rate_do_not_reach_it(module_baud):
    clock = VirtualClock()
    emu = _emu(clock, baud=module_baud)
    src = WitMotionSource("emu", emu.port, clock=clock)
    try:
        src.open()
        assert src.info.extra["baud_probed"] == module_baud and src.baud == module_baud
        assert emu.garbled_commands >= 1  # the register reads sent at 9600 (and ...) arrived as garbage
        assert emu.commands and all(c[0] == wm.REG_READ for c in emu.commands)  # reads only: no rate asked
        assert src.info.extra["setup_bytes_discarded"] > 0  # what came in at the wrong rates was discarded
        assert len(read_n(src, 5)) >= 5
    finally:
        src.close()
        emu.stop()


def test_probe_failure_lists_the_rates_tried():
    with raw_pty() as (_, port):
        src = WitMotionSource(f"serial:{port}", port)  # real time, silent port
        src.PROBE_WINDOW_S = 0.03
        with pytest.raises(DeviceError, match=r"no WitMotion packet on .* at any of 9600, 115200, 230400"):
            src.open()


@pytest.mark.parametrize("save", [True, False])
def test_rate_persists_across_a_power_cycle_only_after_save(save):
    clock = VirtualClock()
    emu = _emu(clock)
    try:
        src = WitMotionSource("emu", emu.port, rate_hz=50, save=save, clock=clock)
        src.open()
        read_n(src, 20)
        src.close()
        assert emu.baud == 115200 and emu.rate_hz == 50 and emu.saves == int(save)
        emu.power_cycle()
        if save:
            assert (emu.baud, emu.rate_hz) == (115200, 50)
        else:
            assert (emu.baud, emu.rate_hz) == (9600, 10)  # RAM only: back to the factory settings
        n_cmds = len(emu.commands)
        src = WitMotionSource("emu", emu.port, rate_hz=50, save=save, clock=clock)
        src.open()
        samples = read_n(src, 20)
        src.close()
        assert np.median(np.diff([s.t_s for s in samples])) == pytest.approx(0.02, rel=0.05)
        again = [c for c in emu.commands[n_cmds:] if c[0] != wm.REG_READ]
        assert (again == []) if save else (wm.REG_BAUD, wm.BAUD_CODES[115200]) in again
    finally:
        emu.stop()


def test_firmware_that_applies_rrate_at_power_up_asks_for_a_power_cycle():
    clock = VirtualClock()
    emu = _emu(clock, rate_needs_power_cycle=True)
    try:
        src = WitMotionSource("emu", emu.port, rate_hz=20, clock=clock)  # 20 Hz x 44 B needs 19200+: 115200
        with pytest.raises(DeviceError) as err:
            src.open()
        msg = str(err.value)
        # the rate is measured from host arrival times: on a loaded machine a late first packet
        # shortens the span (11.6 Hz seen under a parallel test run), so the figure is checked loosely
        sent = re.search(r"asked 20 Hz, the module sends ([0-9.]+) Hz", msg)
        assert sent and 8.0 <= float(sent.group(1)) <= 13.0 and "saved to flash" in msg, msg
        assert "power-cycle the module" in msg and "\n" not in msg
        assert emu.flash[0x03] == wm.RATE_CODES[20] and emu.rate_hz == 10
        emu.power_cycle()
        assert emu.rate_hz == 20
        n_saves = emu.saves
        src = WitMotionSource("emu", emu.port, rate_hz=20, clock=clock)
        src.open()
        samples = read_n(src, 20)
        src.close()
        assert emu.saves == n_saves and src.info.extra["measured_rate_hz"] == pytest.approx(20, rel=0.05)
        assert np.median(np.diff([s.t_s for s in samples])) == pytest.approx(0.05, rel=0.05)
    finally:
        emu.stop()


def test_unlock_lapses_after_10_s_and_writes_need_it():
    clock = VirtualClock()
    emu = EmulatedWitMotion(feed_const((0, 0, 0), (0, 0, G0)), clock)  # not started: commands by hand
    try:
        emu._command(wm.REG_RRATE, wm.RATE_CODES[50])
        assert emu.rate_hz == 10  # locked: ignored
        emu._command(wm.REG_KEY, wm.KEY_UNLOCK)
        clock.sleep(9.0)
        emu._command(wm.REG_RRATE, wm.RATE_CODES[50])
        assert emu.rate_hz == 50
        clock.sleep(2.0)  # 11 s after the key
        emu._command(wm.REG_BAUD, wm.BAUD_CODES[115200])
        emu._command(wm.REG_SAVE, wm.SAVE_PARAM)
        assert emu.baud == 9600 and emu.saves == 0
        emu._command(wm.REG_KEY, wm.KEY_UNLOCK)
        emu._command(wm.REG_SAVE, wm.SAVE_PARAM)
        emu._command(wm.REG_SAVE, wm.SAVE_REBOOT)
        assert emu.saves == 1 and emu.power_cycles == 1 and emu.rate_hz == 50 and not emu.unlocked
    finally:
        emu.stop()


def test_probe_finds_a_silent_module_by_its_register_replies():
    """RRATE 'none' (0x0D) saved in flash: no stream at all, only the replies to the probe's reads.
    Real time: with nothing streaming, nothing would pace a virtual clock against the reader."""
    clock = SystemClock()
    emu = EmulatedWitMotion(feed_const((0, 0, 0), (0, 0, G0)), clock, baud=115200)
    emu.flash[wm.REG_RRATE] = 0x0D
    emu.power_cycle()  # before the UART thread starts: not one cycle goes out
    emu.start()
    src = WitMotionSource("emu", emu.port, clock=clock)
    try:
        assert emu.rate_hz == 0
        src.open()
        assert src.info.extra["baud_probed"] == 115200 and src.info.extra["registers"]["RRATE"] == 0x0D
        assert src.rate_hz is None and emu.cycles_sent == 0
    finally:
        src.close()
        emu.stop()
