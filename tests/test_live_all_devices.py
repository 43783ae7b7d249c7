"""Issue #3: ``gyrocal live --device emu:NAME --duration 6 --headless --estimates OUT.csv`` runs every
emulator end to end through the calibrator (in real time: ``live`` has no virtual-time option)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.estimates import ESTIMATE_COLUMNS
from drivers.registry import EMULATORS

CONTRACT = ["t", "bias_x", "bias_y", "bias_z", "sigma_x", "sigma_y", "sigma_z"]  # design.md
DURATION_S = 6.0


@pytest.fixture(autouse=True)
def no_saved_calibrations(tmp_path, monkeypatch):
    # live starts from the device's saved calibration: keep the user's config folder out of tests
    monkeypatch.setenv("GYROCAL_CONFIG_DIR", str(tmp_path / "config"))


def read_estimates(path: Path):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:]]
    assert rows, f"{path}: no estimate rows"
    assert all(len(r) == len(header) for r in rows)
    col = {name: header.index(name) for name in CONTRACT}
    arr = {name: np.array([float(r[i]) for r in rows]) for name, i in col.items()}
    return header, arr


@pytest.mark.parametrize("name", list(EMULATORS))
def test_live_headless_every_emulator(tmp_path, capsys, name):
    out = tmp_path / "est.csv"
    rc = main(["live", "--device", f"emu:{name}", "--duration", f"{DURATION_S:g}", "--headless",
               "--estimates", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    header, est = read_estimates(out)
    assert set(CONTRACT) <= set(header) and header == ESTIMATE_COLUMNS
    t = est["t"]
    assert np.all(np.diff(t) > 0)
    span = t[-1] - t[0]
    # at least 10 rows per second of data (the data lasted about the run's duration, minus start-up)
    assert span > 0.5 * DURATION_S, (span, text)
    # one row per 0.1 s epoch of data; an epoch that a stall of the emulated link (2 loaded cores)
    # leaves empty has no row, and the last epoch is partial: allow 5 % for those (62 rows over
    # 6.26 s failed the exact bound once, with one 0.12 s stall)
    assert t.size >= 0.95 * 10 * span, (t.size, span)
    for ax in "xyz":
        b, s = est[f"bias_{ax}"], est[f"sigma_{ax}"]
        assert np.all(np.isfinite(b)) and np.all(np.isfinite(s)) and np.all(s > 0)
        # no injected bias: the estimate stays within the simulator's turn-on range (+-1 deg/s) plus
        # a few (honest) sigma; a wrong scale, axis or timestamp would show up as a rotation rate
        assert np.all(np.abs(b) < math.radians(1.0) + 5 * s), ax
    summary = next(ln for ln in text.splitlines() if "samples/s" in ln)
    assert f"emu:{name}" in summary
    assert f"estimates: {t.size} rows" in text
