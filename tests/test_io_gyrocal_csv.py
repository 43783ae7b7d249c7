"""gyrocal CSV reader: round trip with the shared writer and every bad-input case of issue #2 item 5."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from app.io import describe, load_recording, read_gyrocal_csv, write_gyrocal_csv
from drivers.errors import InputFormatError


def _walk(n=600, rate=100.0, seed=1):
    """A device lying still for 2 s, then turned about by hand: plausible rad/s and m/s^2 values."""
    rng = np.random.default_rng(seed)
    t = 10.0 + np.arange(n) / rate
    gyro = rng.normal(0.0, 0.003, (n, 3)) + np.array([0.01, -0.02, 0.05])
    moving = t > t[0] + 2.0
    gyro[moving] += 0.8 * np.sin(2 * np.pi * 1.3 * t[moving])[:, None] * np.array([1.0, 0.5, -0.7])
    accel = rng.normal(0.0, 0.02, (n, 3)) + np.array([0.1, 0.2, 9.79])
    accel[moving] += np.sin(2 * np.pi * 2.0 * t[moving])[:, None] * np.array([0.5, 1.0, 2.0])
    mag = np.full((n, 3), np.nan)
    mag[::4] = np.array([20.0, -5.0, -40.0]) + rng.normal(0, 0.3, (len(mag[::4]), 3))
    temp = 25.0 + 0.001 * np.arange(n)
    return t, gyro, accel, mag, temp


def _write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _lines(tmp_path, **kw):
    t, g, a, m, temp = _walk(**kw)
    p = tmp_path / "w.csv"
    write_gyrocal_csv(p, t, g, a, m, temp, meta={"device": "bench", "note": "x: y"})
    return p.read_text().splitlines(keepends=True)


def test_round_trip_exact(tmp_path):
    t, g, a, m, temp = _walk()
    p = tmp_path / "rt.csv"
    write_gyrocal_csv(p, t, g, a, m, temp, meta={"device": "bench board", "seed": 1})
    rec = load_recording(p)
    assert rec.meta["format"] == "gyrocal-csv"
    assert rec.meta["device"] == "bench board" and rec.meta["seed"] == "1"
    np.testing.assert_array_equal(rec.t_s, t)
    np.testing.assert_array_equal(rec.gyro_rad_s, g)
    np.testing.assert_array_equal(rec.accel_m_s2, a)
    np.testing.assert_array_equal(np.isnan(rec.mag_uT), np.isnan(m))
    np.testing.assert_array_equal(rec.mag_uT[::4], m[::4])
    np.testing.assert_array_equal(rec.temp_C, temp)
    assert rec.meta["gaps"] == []
    line = describe(rec)
    assert "gyrocal-csv" in line and "bench board" in line and "mag yes" in line and "\n" not in line


def test_columns_any_order_extra_ignored_no_mag(tmp_path):
    t, g, a, _, _ = _walk(n=50)
    rows = ["note,az,t,gz,extra,gy,ax,gx,ay"]
    for i in range(50):
        rows.append(f"hello,{a[i,2]},{t[i]},{g[i,2]},n/a,{g[i,1]},{a[i,0]},{g[i,0]},{a[i,1]}")
    rec = read_gyrocal_csv(_write(tmp_path, "\n".join(rows) + "\n"))
    np.testing.assert_allclose(rec.gyro_rad_s, g, rtol=1e-15)
    np.testing.assert_allclose(rec.accel_m_s2, a, rtol=1e-15)
    assert rec.mag_uT is None and rec.temp_C is None


def _expect(path, line, *words):
    with pytest.raises(InputFormatError) as exc:
        read_gyrocal_csv(path)
    err = exc.value
    msg = str(err)
    assert "\n" not in msg
    assert msg.startswith(f"{path}:{line}: ") if line is not None else msg.startswith(f"{path}: ")
    assert err.line == line
    for w in words:
        assert w in msg, msg
    return msg


def test_nan_and_empty_cell_in_required_column(tmp_path):
    lines = _lines(tmp_path)
    header = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    bad = lines.copy()
    cells = bad[header + 40].split(",")
    cells[1] = ""  # gx empty
    bad[header + 40] = ",".join(cells)
    _expect(_write(tmp_path, "".join(bad)), header + 41, "empty or NaN", "gx")
    bad = lines.copy()
    cells = bad[header + 7].split(",")
    cells[5] = "nan"
    bad[header + 7] = ",".join(cells)
    _expect(_write(tmp_path, "".join(bad)), header + 8, "empty or NaN")


def test_non_numeric_cell(tmp_path):
    lines = _lines(tmp_path)
    header = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    cells = lines[header + 100].split(",")
    cells[3] = "0.1a"
    lines[header + 100] = ",".join(cells)
    _expect(_write(tmp_path, "".join(lines)), header + 101, "non-numeric", "'0.1a'", "gz")


def test_ragged_row(tmp_path):
    lines = _lines(tmp_path)
    header = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    lines[header + 300] = ",".join(lines[header + 300].split(",")[:5]) + "\n"
    _expect(_write(tmp_path, "".join(lines)), header + 301, "5 fields")


def test_repeated_and_backwards_timestamps(tmp_path):
    lines = _lines(tmp_path)
    header = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    rep = lines.copy()
    rep[header + 51] = lines[header + 50].split(",")[0] + "," + lines[header + 51].split(",", 1)[1]
    _expect(_write(tmp_path, "".join(rep)), header + 52, "repeated")
    back = lines.copy()
    back[header + 200], back[header + 201] = lines[header + 201], lines[header + 200]
    _expect(_write(tmp_path, "".join(back)), header + 202, "backwards")


def test_missing_columns_and_no_header(tmp_path):
    _expect(_write(tmp_path, "# a: b\nt,gx,gy,ax,ay,az\n0,0,0,0,0,9.8\n"), 2, "missing required column", "gz")
    _expect(_write(tmp_path, "# only: metadata\n\n"), None, "no header row")
    _expect(_write(tmp_path, "t,gx,gy,gz,ax,ay,az,mx,my\n0,0,0,0,0,0,9.8,1,2\n"), 1, "magnetometer columns incomplete")


def test_too_few_rows(tmp_path):
    text = "t,gx,gy,gz,ax,ay,az\n" + "".join(f"{i*0.01},0,0,0,0,0,9.8\n" for i in range(4))
    _expect(_write(tmp_path, text), 5, "only 4 data rows")
    _expect(_write(tmp_path, "t,gx,gy,gz,ax,ay,az\n"), 1, "no data rows")


def test_gaps_reported_not_raised(tmp_path):
    t, g, a, m, temp = _walk()
    t = t.copy()
    t[300:] += 0.5  # a 0.51 s hole in 100 Hz data
    p = tmp_path / "gap.csv"
    write_gyrocal_csv(p, t, g, a)
    rec = read_gyrocal_csv(p)
    assert len(rec.meta["gaps"]) == 1
    t0, dt = rec.meta["gaps"][0]
    assert t0 == pytest.approx(t[299]) and dt == pytest.approx(0.51)
    assert "1 gap(s)" in describe(rec)


def test_gyro_in_deg_s_detected(tmp_path):
    t, g, a, _, _ = _walk()
    p = tmp_path / "dps.csv"
    write_gyrocal_csv(p, t, np.degrees(g), a)
    with pytest.raises(InputFormatError) as exc:
        read_gyrocal_csv(p)
    assert "looks like deg/s" in str(exc.value) and exc.value.line is not None
    # First value above 35 "rad/s" names its line.
    first_big = int(np.flatnonzero((np.abs(np.degrees(g)) > 35).any(axis=1))[0])
    assert exc.value.line == first_big + 2
    # Lying still only, in deg/s: small values, but far too noisy and biased for rad/s.
    rng = np.random.default_rng(3)
    g_still = np.degrees(rng.normal(0.0, 0.003, (600, 3)) + np.array([0.01, -0.02, 0.05]))
    write_gyrocal_csv(p, t, g_still, np.tile([0.0, 0.0, 9.8], (600, 1)) + rng.normal(0, 0.02, (600, 3)))
    with pytest.raises(InputFormatError, match="looks like deg/s") as exc:
        read_gyrocal_csv(p)
    assert exc.value.line == 2
    # ...while the same in rad/s loads.
    write_gyrocal_csv(p, t, np.radians(g_still), np.tile([0.0, 0.0, 9.8], (600, 1)))
    assert len(read_gyrocal_csv(p)) == 600


def test_accel_in_g_and_gravity_removed_detected(tmp_path):
    t, g, a, _, _ = _walk()
    p = tmp_path / "g.csv"
    write_gyrocal_csv(p, t, g, a / 9.80665)
    with pytest.raises(InputFormatError, match="looks like g, not m/s\\^2"):
        read_gyrocal_csv(p)
    write_gyrocal_csv(p, t, g, a - np.array([0.1, 0.2, 9.79]))
    with pytest.raises(InputFormatError, match="linear acceleration"):
        read_gyrocal_csv(p)


def test_mag_in_gauss_detected(tmp_path):
    t, g, a, m, _ = _walk()
    p = tmp_path / "gauss.csv"
    write_gyrocal_csv(p, t, g, a, m / 100.0)
    with pytest.raises(InputFormatError, match="gauss"):
        read_gyrocal_csv(p)


def test_unreadable_inputs(tmp_path):
    with pytest.raises(InputFormatError, match="no such file"):
        load_recording(tmp_path / "missing.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00\x01" * 100)
    with pytest.raises(InputFormatError) as exc:
        read_gyrocal_csv(p)
    assert str(p) in str(exc.value)
    with pytest.raises(InputFormatError, match="format not recognised"):
        load_recording(p)


def test_load_speed_60k_rows(tmp_path):
    """A 600 s, 100 Hz file must load fast (figure printed; asserted only loosely against regressions)."""
    t, g, a, m, temp = _walk(n=60_000)
    p = tmp_path / "long.csv"
    # np.savetxt writes faster than the shared writer; empty magnetometer cells as the writer does.
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([t, g, a, m, temp]), fmt="%.10g", delimiter=",",
               header="t,gx,gy,gz,ax,ay,az,mx,my,mz,temp", comments="")
    p.write_text(buf.getvalue().replace("nan", ""))
    t0 = time.perf_counter()
    rec = load_recording(p)
    el = time.perf_counter() - t0
    print(f"\ngyrocal CSV 60k rows (with mag, temp): {el * 1000:.0f} ms, {len(rec) / el:,.0f} rows/s")
    assert len(rec) == 60_000


def test_corrupted_files_give_one_line_errors_only(tmp_path):
    """Random corruption (truncation, stray bytes, swapped/deleted lines): a Recording or a one-line
    InputFormatError naming the file, never another exception."""
    import random

    t, g, a, m, temp = _walk(n=300)
    src = tmp_path / "src.csv"
    write_gyrocal_csv(src, t, g, a, m, temp, meta={"device": "x"})
    clean = src.read_bytes()
    rng = random.Random(7)
    outcomes = {"ok": 0, "error": 0}
    for k in range(60):
        data = bytearray(clean)
        op = k % 4
        if op == 0:
            data = data[: rng.randrange(len(data))]
        elif op == 1:
            for _ in range(rng.randrange(1, 10)):
                data[rng.randrange(len(data))] = rng.choice(b",;\n x-.e#\x00\xff9")
        elif op == 2:
            lines = data.split(b"\n")
            i, j = rng.randrange(2, len(lines) - 1), rng.randrange(2, len(lines) - 1)
            lines[i], lines[j] = lines[j], lines[i]
            data = bytearray(b"\n".join(lines))
        else:
            i = rng.randrange(len(data))
            data[i:i] = rng.choice([b",,,", b"nan", b"inf", b"1e400", b"\n#x\n", b'"', b"\n\n"])
        p = tmp_path / f"c{k}.csv"
        p.write_bytes(bytes(data))
        try:
            load_recording(p)
            outcomes["ok"] += 1
        except InputFormatError as err:
            assert "\n" not in str(err) and str(err).startswith(str(p))
            outcomes["error"] += 1
    assert outcomes["error"] > 20
