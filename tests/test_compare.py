"""``gyrocal compare`` and the baselines: every method listed, JSON layout, the documented limits of
Fusion's Bias and VQF at their defaults, the stillness baseline, Android's estimate, missing extra."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.baselines import BASELINES, hold_onto, imufusion_bias, static_only, vqf_bias
from app.cli import main

DEG = math.pi / 180.0
TYREX = Path("/work/shared/data/real/tyrex-attitude-smartphones/android")
ALL_METHODS = {"gyrocal", "static_only", "imufusion", "imufusion_thr8", "vqf", "vqf_clip8"}
AXIS_KEYS = {"conv_time_s", "rms_after_conv_deg_s", "final_err_deg_s", "rms_last_deg_s"}


def _still(bias_dps, seconds=40.0, rate=100.0, seed=0):
    """A device lying flat (screen up) with a constant gyro bias and white sensor noise."""
    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    t = np.arange(n) / rate
    gyro = np.asarray(bias_dps, float) * DEG + rng.normal(0, 0.002, (n, 3))
    accel = np.array([0.0, 0.0, 9.80665]) + rng.normal(0, 0.01, (n, 3))
    return t, gyro, accel


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cmp") / "walk.csv"
    assert main(["simulate", "--context", "ear", "--duration", "36", "--seed", "2", "-o", str(out),
                 "--final-static", "10"]) == 0
    return out


def test_static_only_averages_still_windows_and_holds_causally():
    t, g, a = _still([0.5, -1.0, 2.0], seconds=20.0)
    # Motion from 12 s on: large rotations and accelerations.
    m = t >= 12.0
    g[m] += np.column_stack([np.sin(7 * t[m]), np.cos(5 * t[m]), np.sin(3 * t[m])])
    a[m] += 3.0 * np.column_stack([np.sin(9 * t[m]), np.cos(9 * t[m]), np.zeros(m.sum())])
    tt, b = static_only(t, g, a)
    assert np.all(b[t < 5.0] == 0.0)  # less than 5 s of stillness yet: no estimate
    sel = (t > 11.0) & (t < 11.5)
    np.testing.assert_allclose(b[sel], np.broadcast_to(g[t < 11.0].mean(axis=0), (sel.sum(), 3)), atol=5e-5)
    np.testing.assert_allclose(b[sel][0], np.array([0.5, -1.0, 2.0]) * DEG, atol=3e-4)
    held = b[t > 14.0]
    assert np.all(held == held[0]) and np.allclose(held[0], np.array([0.5, -1.0, 2.0]) * DEG, atol=3e-4)
    # Causal: changing the data after a sample does not change the estimate at that sample.
    g2 = g.copy()
    g2[t > 9.0] += 0.3
    _, b2 = static_only(t, g2, a)
    k = np.searchsorted(t, 9.0) - 1
    np.testing.assert_array_equal(b2[: k + 1], b[: k + 1])


def test_fusion_bias_default_threshold_cannot_start_above_3_dps():
    t, g, a = _still([1.0, -0.5, 0.5])
    _, b = imufusion_bias(t, g, a)
    np.testing.assert_allclose(b[-1] / DEG, [1.0, -0.5, 0.5], atol=0.05)  # learns a small bias
    t, g, a = _still([0.5, 0.0, 4.0])
    _, b = imufusion_bias(t, g, a)
    assert np.all(b == 0.0)  # 4 deg/s on z: the corrected gyro never looks still
    _, b8 = imufusion_bias(t, g, a, stationary_threshold_dps=8.0)
    np.testing.assert_allclose(b8[-1] / DEG, [0.5, 0.0, 4.0], atol=0.1)


def test_vqf_default_clips_at_2_dps_and_clip8_reaches_the_bias():
    t, g, a = _still([0.5, 0.0, 4.0], seconds=30.0)
    _, b = vqf_bias(t, g, a)
    assert np.max(np.abs(b[:, 2])) / DEG <= 2.0 + 1e-6
    clip8 = next(x for x in BASELINES if x.name == "vqf_clip8")
    _, b8 = clip8.func(t, g, a, None)
    np.testing.assert_allclose(b8[-1] / DEG, [0.5, 0.0, 4.0], atol=0.1)


def test_hold_onto_takes_the_estimate_in_force():
    t = np.array([0.0, 1.0, 2.0])
    b = np.array([[1.0] * 3, [2.0] * 3, [3.0] * 3])
    np.testing.assert_array_equal(hold_onto([-1.0, 0.0, 0.5, 1.0, 5.0], t, b)[:, 0], [1, 1, 1, 2, 3])


def test_compare_lists_every_method_in_table_and_json(walk, tmp_path, capsys):
    j = tmp_path / "c.json"
    assert main(["compare", str(walk), "--json", str(j)]) == 0
    out = capsys.readouterr().out
    data = json.loads(j.read_text())
    assert set(data) == ALL_METHODS
    for method, axes in data.items():
        assert set(axes) == {"x", "y", "z"}
        for ax in "xyz":
            assert set(axes[ax]) == AXIS_KEYS
            assert axes[ax]["final_err_deg_s"] is not None
    rows = {line.split("|")[0].strip().rstrip(" !") for line in out.splitlines() if "|" in line}
    assert ALL_METHODS <= rows
    assert "missing methods" not in out
    # gyrocal's row equals validate's figures on the same input and reference.
    v = tmp_path / "v.json"
    assert main(["validate", str(walk), "--no-progress", "--no-report", "--json", str(v)]) == 0
    val = json.loads(v.read_text())["axes"]
    for ax in "xyz":
        assert data["gyrocal"][ax]["final_err_deg_s"] == pytest.approx(val[ax]["final_err"])
        assert data["gyrocal"][ax]["rms_last_deg_s"] == pytest.approx(val[ax]["rms_last"])


def test_compare_with_injected_bias_flags_the_limited_defaults(walk, capsys):
    assert main(["compare", str(walk), "--inject-gyro-bias-dps", "3.5,-3.5,3.5"]) == 0
    out = capsys.readouterr().out
    flagged = {line.split(":")[0][2:] for line in out.splitlines() if line.startswith("! ")}
    assert flagged == {"imufusion", "vqf"}  # 3.5 deg/s: above Fusion's 3 and VQF's 2 deg/s, below 8


def test_missing_extra_names_the_methods_and_the_install(walk, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imufusion", None)  # import imufusion -> ImportError
    monkeypatch.setitem(sys.modules, "vqf", None)
    j = tmp_path / "c.json"
    assert main(["compare", str(walk), "--json", str(j)]) == 0
    out = capsys.readouterr().out
    assert set(json.loads(j.read_text())) == {"gyrocal", "static_only"}
    line = next(x for x in out.splitlines() if x.startswith("missing methods"))
    for name in ("imufusion", "imufusion_thr8", "vqf", "vqf_clip8"):
        assert name in line
    assert "pip install gyrocal[compare]" in out


@pytest.mark.skipif(not TYREX.is_dir(), reason="shared Tyrex data not present")
def test_compare_recording_on_a_tyrex_walk_includes_android():
    from app.commands.compare import compare_recording
    from app.io import load_recording

    rec = load_recording(TYREX / "Thibaud_Nexus5_NoDist_Phoning")
    n = int(np.searchsorted(rec.t_s, rec.t_s[0] + 30.0))  # the first 30 s keep the test fast
    meta = dict(rec.meta, android_bias_rad_s=rec.meta["android_bias_rad_s"][:n])
    rec = replace(rec, t_s=rec.t_s[:n], gyro_rad_s=rec.gyro_rad_s[:n], accel_m_s2=rec.accel_m_s2[:n],
                  mag_uT=rec.mag_uT[:n], meta=meta)
    ref = np.array([0.696, 0.030, 4.211]) * DEG  # SOURCE.md, from the same phone's static recordings
    out = compare_recording(rec, ref)
    assert set(out) == ALL_METHODS | {"android"}
    android_final = meta["android_bias_rad_s"][-1] / DEG
    for i, ax in enumerate("xyz"):
        assert out["android"][ax]["final_err_deg_s"] == pytest.approx(android_final[i] - ref[i] / DEG)
    # No stillness in the walk: the stillness baseline and Fusion's Bias stay at zero.
    for m in ("static_only", "imufusion"):
        assert out[m]["z"]["final_err_deg_s"] == pytest.approx(-4.211)
