"""Fuzz the HID report parsers with 10^6 random and mutated reports in all (DS4 350k, DualSense 300k,
Switch 350k; the three share the framing logic and the budget of < 20 s): nothing escapes but counted
errors, every report is accounted for, and sample times stay strictly increasing."""

import math

import numpy as np
import pytest

from drivers.hid import playstation as ps
from drivers.hid import switch as sw
from drivers.hid.bench import make_reports
from drivers.source import LinkStats

N_REPORTS = {"ds4": 350_000, "dualsense": 300_000, "switch-pro": 350_000}
assert sum(N_REPORTS.values()) >= 1_000_000
CHUNK = 100_000


def mutated_reports(name, rng, n, length=64):
    """Yield ``n`` reports: valid ones, duplicates, bit flips, random bytes, wrong IDs, truncations."""
    base = np.frombuffer(b"".join(make_reports(name, 3000)), dtype=np.uint8).reshape(-1, length)
    for start in range(0, n, CHUNK):
        m = min(CHUNK, n - start)
        rows = base[rng.integers(0, len(base), m)].copy()
        kind = rng.integers(0, 8, m)
        # 1: bit flips anywhere (1..3 bits)
        idx = np.flatnonzero(kind == 1)
        for _ in range(3):
            rows[idx, rng.integers(0, length, idx.size)] ^= (1 << rng.integers(0, 8, idx.size)).astype(np.uint8)
        # 2: random bytes with the right report ID; 3: random bytes throughout
        idx = np.flatnonzero((kind == 2) | (kind == 3))
        rows[idx] = rng.integers(0, 256, (idx.size, length), dtype=np.uint8)
        rows[kind == 2, 0] = base[0, 0]
        # 4: wrong report ID
        rows[kind == 4, 0] = rng.integers(0, 256, int((kind == 4).sum()), dtype=np.uint8)
        lengths = np.full(m, length)
        cut = kind == 5  # truncated
        lengths[cut] = rng.integers(0, length, int(cut.sum()))
        blob = rows.tobytes()
        for i in range(m):
            rep = blob[i * length:i * length + lengths[i]]
            yield rep
            if kind[i] == 6:  # duplicated report
                yield rep


@pytest.mark.parametrize("name", ["ds4", "dualsense"])
def test_playstation_parser_fuzz(name):
    rng = np.random.default_rng(1234)
    stats = LinkStats()
    model = ps.DS4 if name == "ds4" else ps.DUALSENSE
    dec = ps.PsReportDecoder(model, ps.default_ps_calibration("fuzz"), stats)
    fed, last_t, host_s = 0, -math.inf, 0.0
    for rep in mutated_reports(name, rng, N_REPORTS[name]):
        fed += 1
        host_s += 0.004
        s = dec.decode(rep, host_s)
        if s is not None:
            assert s.t_s > last_t
            last_t = s.t_s
            assert all(math.isfinite(v) for v in s.gyro_rad_s + s.accel_m_s2)
    assert fed >= N_REPORTS[name]
    assert stats.frames_ok + stats.framing_errors == fed
    assert stats.framing_errors > 0.2 * fed and stats.frames_ok > 0.3 * fed
    assert stats.samples == stats.frames_ok


def test_switch_parser_fuzz():
    rng = np.random.default_rng(99)
    stats = LinkStats()
    dec = sw.SwitchReportDecoder(sw.DEFAULT_SWITCH_CALIBRATION, stats)
    fed = ignored = 0
    last_newest, host_s = -math.inf, 0.0
    for rep in mutated_reports("switch-pro", rng, N_REPORTS["switch-pro"]):
        fed += 1
        host_s += 0.015
        if rep and rep[0] in (0x21, 0x81, 0x3F):
            ignored += 1
        out = dec.decode(rep, host_s)
        assert len(out) in (0, 3)
        if out:
            assert out[0].t_s < out[1].t_s < out[2].t_s
            assert out[2].t_s > last_newest
            last_newest = out[2].t_s
    assert fed >= N_REPORTS["switch-pro"]
    assert stats.frames_ok + stats.framing_errors + ignored == fed
    assert stats.samples == 3 * stats.frames_ok and stats.framing_errors > 0.2 * fed
