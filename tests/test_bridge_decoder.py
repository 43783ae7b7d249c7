"""Stream decoder robustness: damage, resynchronisation, gaps, duplicates, clock wrap and drift, fuzz."""

from __future__ import annotations

import random

import numpy as np

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge import codec
from firmware_bridge.codec import FrameDecoder, Hello, HelloFlags, ImuBatch, Status

PERIOD_US = 5000


def batch(k: int, n: int = 8) -> ImuBatch:
    return ImuBatch(PERIOD_US, False, True, tuple((k, -k, 4096, i, -i, 7, 100 + i) for i in range(n)))


def stream(count: int, *, start_seq: int = 0, start_us: int = 1_000_000, n: int = 8) -> list[bytes]:
    """IMU frames as the firmware sends them: consecutive seq, first-sample times n periods apart."""
    return [codec.encode_message(batch(k, n), start_seq + k, start_us + k * n * PERIOD_US)
            for k in range(count)]


def decode_all(data: bytes, **kw) -> tuple[FrameDecoder, list[codec.Frame]]:
    dec = FrameDecoder(synced=True, **kw)
    return dec, dec.feed(data)


def test_clean_stream_decodes_every_frame_and_split_points_do_not_matter():
    frames = stream(50)
    data = b"".join(frames)
    dec, out = decode_all(data)
    assert [f.seq for f in out] == list(range(50))
    c = dec.counters
    assert (c.crc_errors, c.framing_errors, c.bytes_discarded, c.frames_lost, c.samples_lost) == (0,) * 5
    rng = random.Random(1)
    dec2 = FrameDecoder(synced=True)
    got, i = [], 0
    while i < len(data):
        j = i + rng.randint(1, 40)
        got += dec2.feed(data[i:j])
        i = j
    assert [f.message for f in got] == [f.message for f in out]


def test_unsynced_start_discards_the_partial_frame():
    frames = stream(5)
    data = frames[0][7:] + b"".join(frames[1:])
    dec = FrameDecoder()
    out = dec.feed(data)
    assert [f.seq for f in out] == [1, 2, 3, 4]
    assert dec.counters.bytes_discarded == len(frames[0]) - 7
    assert dec.counters.framing_errors == 0


def test_garbage_between_frames_costs_only_itself():
    frames = stream(4)
    garbage = bytes([0x13, 0x37, 0xAB, 0x00, 0xFF, 0xFF, 0x01, 0x00])
    dec, out = decode_all(frames[0] + garbage + b"".join(frames[1:]))
    assert [f.seq for f in out] == [0, 1, 2, 3]
    assert dec.counters.crc_errors + dec.counters.framing_errors == 2
    assert dec.counters.bytes_discarded == len(garbage)


def test_bit_flip_loses_exactly_that_frame_and_counts_its_samples():
    frames = stream(6)
    bad = bytearray(frames[2])
    bad[10] ^= 0x04
    dec, out = decode_all(b"".join(frames[:2]) + bytes(bad) + b"".join(frames[3:]))
    assert [f.seq for f in out] == [0, 1, 3, 4, 5]
    assert dec.counters.crc_errors + dec.counters.framing_errors >= 1
    assert out[2].frames_lost_before == 1 and out[2].samples_lost_before == 8
    assert dec.counters.samples_lost == 8


def test_missing_crc_byte_and_truncated_frame():
    frames = stream(5)
    no_crc_byte = frames[1][:-2] + b"\x00"  # last CRC byte gone (delimiter kept)
    truncated = frames[3][: len(frames[3]) // 2] + b"\x00"  # cut mid-frame, then a sync byte
    dec, out = decode_all(frames[0] + no_crc_byte + frames[2] + truncated + frames[4])
    assert [f.seq for f in out] == [0, 2, 4]
    assert dec.counters.crc_errors + dec.counters.framing_errors == 2
    assert dec.counters.frames_lost == 2 and dec.counters.samples_lost == 16


def test_truncated_frame_merged_with_the_next_resyncs_after_one_frame():
    frames = stream(5)
    truncated = frames[1][:9]  # no delimiter: it swallows frame 2 up to frame 2's delimiter
    dec, out = decode_all(frames[0] + truncated + b"".join(frames[2:]))
    assert [f.seq for f in out] == [0, 3, 4]
    assert out[1].samples_lost_before == 16


def test_duplicated_frame_is_dropped_and_counted():
    frames = stream(4)
    dec, out = decode_all(frames[0] + frames[1] + frames[1] + frames[2] + frames[3])
    assert [f.seq for f in out] == [0, 1, 2, 3]
    assert dec.counters.duplicates == 1 and dec.counters.samples_lost == 0


def test_sequence_gap_reports_dropped_samples_with_their_count():
    frames = stream(30, start_seq=65530)  # also crosses the u16 seq wrap
    kept = frames[:10] + frames[13:]
    dec, out = decode_all(b"".join(kept))
    gap = out[10]
    assert gap.seq == (65530 + 13) & 0xFFFF
    assert gap.frames_lost_before == 3 and gap.samples_lost_before == 24
    assert dec.counters.frames_lost == 3 and dec.counters.samples_lost == 24
    assert all(f.samples_lost_before == 0 for f in out if f is not gap)


def test_device_side_loss_seen_in_time_not_in_seq():
    # FIFO overflow on the device: seq is continuous but 30 samples are missing in time
    a = codec.encode_message(batch(0), 0, 1_000_000)
    b = codec.encode_message(batch(1), 1, 1_000_000 + (8 + 30) * PERIOD_US)
    _, out = decode_all(a + b)
    assert out[1].frames_lost_before == 0 and out[1].samples_lost_before == 30


def test_over_long_run_without_delimiter_is_dropped_then_stream_recovers():
    frames = stream(3)
    junk = bytes(random.Random(2).randrange(1, 256) for _ in range(3000))
    dec = FrameDecoder(synced=True)
    out = dec.feed(frames[0]) + dec.feed(junk[:1500]) + dec.feed(junk[1500:]) + dec.feed(frames[1] + frames[2])
    assert [f.seq for f in out] == [0, 2]  # frame 1 is glued to the junk run
    assert dec.counters.framing_errors == 1
    assert dec.counters.bytes_discarded == len(junk) + len(frames[1])


def test_reboot_hello_restarts_sequence_and_keeps_time_monotonic():
    hello = Hello((1, 0, 0), HelloFlags.BOOT, "MPU-6050", "x", 0x68, 8, 2000, 8, 0, 200.0,
                  1e-3, 2e-3, 0.0, 1 / 340, 36.53)
    before = stream(5, start_seq=100, start_us=50_000_000)
    after = stream(3, start_seq=1, start_us=200_000)
    dec, out = decode_all(b"".join(before) + codec.encode_message(hello, 0, 150_000) + b"".join(after))
    assert len(out) == 9 and dec.counters.reboots == 1 and dec.counters.duplicates == 0
    times = [f.time_us for f in out]
    assert times == sorted(times)


def test_clock_wrap_and_drift_over_ten_minutes():
    """10 min at 200 Hz, device clock 50 ppm fast, wrapping 5 min in; host sees 0.3-4 ms latency."""
    rng = random.Random(7)
    start_raw = (1 << 32) - 300_000_000
    drift = 50e-6
    n, spf = 120_000 // 8, 8
    dec = FrameDecoder(synced=True)
    worst, last, expected_first = 0, -1, None
    for k in range(n):
        true_s = k * spf * PERIOD_US * 1e-6 / (1 + drift)  # device period is 5 ms of device clock
        dev_us = start_raw + k * spf * PERIOD_US
        wire = codec.encode_message(batch(k), k, dev_us)
        host_ns = int((100.0 + true_s + (spf - 1) * 0.005 + rng.uniform(0.0003, 0.004)) * 1e9)
        (frame,) = dec.feed(wire, host_ns)
        for i in range(spf):
            t = frame.time_us + i * PERIOD_US
            assert t > last
            last = t
        expected_first = expected_first or frame.time_us
        worst = max(worst, abs(frame.time_us - (dev_us - start_raw) - expected_first))
    assert dec.clock.wraps == 1
    assert worst < 1000  # within 1 ms of the device's own clock (exact here)
    assert abs(dec.clock.drift_ppm + 50.0) < 3.0  # device fast => host-minus-device offset shrinks
    assert 0.0 <= dec.clock.latency_us < 5000.0


def test_silence_longer_than_the_wrap_period_is_resolved_with_the_host_clock():
    dec = FrameDecoder(synced=True)
    t0_raw = 4_000_000_000
    (a,) = dec.feed(codec.encode_message(batch(0), 0, t0_raw), 10**9)
    silence_us = 3 * 3600 * 10**6 + 5000 * 7  # 3 h: 2.5 wraps of the u32 clock
    (b,) = dec.feed(codec.encode_message(batch(1), 1, (t0_raw + silence_us) % (1 << 32)),
                    10**9 + silence_us * 1000 + 2_000_000)
    assert b.time_us - a.time_us == silence_us
    assert b.samples_lost_before == silence_us // PERIOD_US - 8
    assert dec.clock.wraps == 3


def test_status_and_hello_frames_pass_through():
    status = Status(3, 1, 99, 0, 1)
    dec, out = decode_all(codec.encode_message(status, 0, 10) + codec.encode_message(codec.Reply(0x13, 0, 4, 100.0), 1, 20))
    assert out[0].message == status and out[1].message.value == 100.0


# ------------------------------------------------------------------------------ property tests

records = st.lists(st.tuples(*[st.integers(-32768, 32767)] * 7), min_size=1, max_size=codec.MAX_BATCH)


@settings(max_examples=200, deadline=None)
@given(records, st.integers(1, 65535), st.integers(0, 65535), st.integers(0, (1 << 32) - 1))
def test_encode_decode_round_trip(recs, period, seq, t_us):
    msg = ImuBatch(period, False, True, tuple(recs))
    wire = codec.encode_message(msg, seq, t_us)
    assert b"\x00" not in wire[:-1] and len(wire) - 1 <= codec.MAX_ENCODED_BYTES
    f = codec.decode_frame(wire[:-1])
    assert (f.message, f.seq, f.device_time_us) == (msg, seq, t_us)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=2000))
def test_arbitrary_bytes_only_produce_counted_errors(data):
    dec = FrameDecoder()
    dec.feed(data)
    c = dec.counters
    assert c.bytes_discarded <= len(data)


# --------------------------------------------------------------------------------------- fuzz


def _fuzz_pool(rng: np.random.Generator) -> list[bytes]:
    pool = [codec.encode_message(batch(k % 97, 1 + k % 4), k, k * 40_000) for k in range(256)]
    pool.append(codec.encode_message(Status(1, 2, 3, 4, 1), 7, 99))
    pool += [rng.bytes(int(n)) + b"\x00" for n in rng.integers(1, 80, 2000)]  # random chunks
    pool += [rng.bytes(600).replace(b"\x00", b"\x01") + b"\x00" for _ in range(8)]  # over-long
    return pool


def _fuzz_stream(rng: np.random.Generator, pool: list[bytes], count: int) -> bytes:
    """``count`` frames drawn from the pool (valid frames in random seq order, repeats, garbage),
    then mutated: bit flips (half a flip per frame on average), deleted bytes (a CRC byte, or a
    delimiter: truncated frames glued to the next) and a duplicated-frame run."""
    idx = rng.integers(0, len(pool), count)
    dup = rng.random(count - 1) < 0.1
    idx[1:][dup] = idx[:-1][dup]
    data = np.frombuffer(b"".join([pool[i] for i in idx]), dtype=np.uint8).copy()
    flips = rng.integers(0, len(data), count // 2)
    data[flips] ^= (1 << rng.integers(0, 8, flips.size)).astype(np.uint8)
    data = np.delete(data, rng.integers(0, len(data), count // 10))
    return data.tobytes()


def test_fuzz_a_million_random_and_mutated_frames():
    rng = np.random.default_rng(20261212)
    pool = _fuzz_pool(rng)
    dec = FrameDecoder(synced=True)
    total_bytes = ok_bytes = ok = items = 0
    while items < 1_000_000:
        data = _fuzz_stream(rng, pool, 100_000)
        items += 100_000
        total_bytes += len(data)
        frames = dec.feed(data)  # must never raise
        ok += len(frames)
        for f in frames:
            assert f.msg_type in (codec.MsgType.IMU_BATCH, codec.MsgType.STATUS)
            assert f.samples_lost_before >= 0 and f.frames_lost_before >= 0
            ok_bytes += len(codec.encode_message(f.message, f.seq, f.device_time_us))
    c = dec.counters
    assert c.frames_ok == ok > 0
    # every byte is accounted for: delivered frames, counted discards, or the unfinished tail
    assert ok_bytes + c.bytes_discarded + len(dec._buf) == total_bytes
    assert c.crc_errors > 0 and c.framing_errors > 0 and c.duplicates > 0 and c.frames_lost > 0


def test_bench_decoder_reports_consistent_figures():
    from drivers.serial.bridge_bench import bench_decoder

    r = bench_decoder(n_frames=200)
    assert r["samples"] == 1600 and r["decode_samples_per_s"] > 0
    assert r["decode_and_scale_samples_per_s"] <= r["decode_samples_per_s"]
