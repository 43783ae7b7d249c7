"""Ground-truth bias files (app/io/reference_file.py) and scoring against a truth with its own
uncertainty (estimator/scoring.py: reference_on, score_against_truth, summarise_truth_scores)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from app.io.reference_file import BiasReference, is_bias_reference_file, read_reference_file
from drivers.errors import InputFormatError
from estimator.scoring import reference_on, score_against_truth, summarise_truth_scores

from .shared_data import MOCAP, TYREX_ROOT, needs_mocap

DEG = math.pi / 180.0


# --- reader round trips --------------------------------------------------------------------------

def test_small_json_constant_round_trip(tmp_path):
    p = tmp_path / "truth.json"
    p.write_text(json.dumps({"bias_deg_s": [0.5, -0.25, 4.0], "sigma_deg_s": [0.02, 0.03, 0.04]}))
    r = read_reference_file(p)
    assert not r.is_series and r.t_s is None
    np.testing.assert_allclose(r.bias_rad_s / DEG, [0.5, -0.25, 4.0])
    np.testing.assert_allclose(r.sigma_rad_s / DEG, [0.02, 0.03, 0.04])
    assert "truth.json" in r.describe() and "+0.500+-0.020" in r.describe()
    assert is_bias_reference_file(p)


def test_small_json_series_round_trip_and_time_base(tmp_path):
    p = tmp_path / "series.json"
    doc = {"t_s": [0.0, 30.0, 60.0], "bias_rad_s": [[0.01, 0.0, 0.07], [0.012, 0.001, 0.072], [0.014, 0.0, 0.074]],
           "sigma_deg_s": [[0.05, 0.05, 0.05], [0.04, 0.04, 0.04], [0.03, 0.03, 0.03]], "time_base": "since_start"}
    p.write_text(json.dumps(doc))
    r = read_reference_file(p)
    assert r.is_series and r.time_base == "since_start"
    np.testing.assert_allclose(r.bias_rad_s, doc["bias_rad_s"])
    np.testing.assert_allclose(r.sigma_rad_s / DEG, doc["sigma_deg_s"])
    np.testing.assert_allclose(r.times_on_input(1000.0), [1000.0, 1030.0, 1060.0])


def test_csv_series_and_constants_round_trip(tmp_path):
    rows = [(10.0, 0.011, -0.002, 0.073, 0.001, 0.001, 0.002), (20.0, 0.012, -0.003, 0.074, 0.001, 0.001, 0.002),
            (30.0, 0.013, -0.004, 0.075, 0.001, 0.002, 0.002)]
    p = tmp_path / "truth.csv"
    p.write_text("# my own ground truth\nt,bias_x,bias_y,bias_z,sigma_x,sigma_y,sigma_z\n"
                 + "".join(",".join(repr(v) for v in r) + "\n" for r in rows))
    r = read_reference_file(p)
    a = np.array(rows)
    assert r.is_series and r.time_base == "input"
    np.testing.assert_array_equal(r.t_s, a[:, 0])
    np.testing.assert_array_equal(r.bias_rad_s, a[:, 1:4])
    np.testing.assert_array_equal(r.sigma_rad_s, a[:, 4:7])
    assert is_bias_reference_file(p)

    one = tmp_path / "one.csv"
    one.write_text("bias_x,bias_y,bias_z\n0.01,0.002,-0.07\n")  # one row, no t: a constant, no sigma
    c = read_reference_file(one)
    assert not c.is_series
    np.testing.assert_array_equal(c.bias_rad_s, [0.01, 0.002, -0.07])
    np.testing.assert_array_equal(c.sigma_rad_s, [0.0, 0.0, 0.0])

    one_t = tmp_path / "one_t.csv"
    one_t.write_text("t,bias_x,bias_y,bias_z,sigma_x,sigma_y,sigma_z\n5,0.01,0.002,-0.07,0.001,0.001,0.001\n")
    assert not read_reference_file(one_t).is_series


def test_a_recording_csv_is_not_a_bias_reference(tmp_path):
    p = tmp_path / "rec.csv"
    p.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n")
    assert not is_bias_reference_file(p)


@needs_mocap
def test_mocap_walk_from_the_input_folder_and_by_name():
    doc = json.loads(MOCAP.read_text())["walks"]
    name = "Guillaume_Nexus5_NoDist_Phoning"
    folder = TYREX_ROOT / "android" / name
    r = read_reference_file(MOCAP, input_path=folder)
    assert r.walk == name and r.quality == doc[name]["quality"] and name in r.source
    np.testing.assert_allclose(r.bias_rad_s / DEG, doc[name]["bias_deg_s"])
    np.testing.assert_allclose(r.sigma_rad_s / DEG, doc[name]["bias_unc_deg_s"])
    # the 20 s windows go onto the input's clock: gyroscope.txt's first timestamp + t
    t_gyro0 = float((folder / "gyroscope.txt").read_text().split()[0])
    np.testing.assert_allclose(r.windows_t_s, np.array(doc[name]["bias_windows_20s"])[:, 0] + t_gyro0)
    # an explicit walk wins over the folder's name; a file inside the folder names its folder too
    other = read_reference_file(MOCAP, walk="Jakob_Nexus5_NoDist_BackPocket", input_path=folder)
    np.testing.assert_allclose(other.bias_rad_s / DEG, doc["Jakob_Nexus5_NoDist_BackPocket"]["bias_deg_s"])
    assert read_reference_file(MOCAP, input_path=folder / "gyroscope.txt").walk == name


# --- bad input: one line naming the file (and the line) ------------------------------------------

BAD_CSV = [
    ("t,bias_x,bias_y\n0,0,0\n", 1, "bias_z"),
    ("t,bias_x,bias_y,bias_z\n0,0,0,0\n1,0,abc,0\n", 3, "not a number"),
    ("t,bias_x,bias_y,bias_z\n0,0,0,0\n0,0,0,0\n", 3, "strictly increasing"),
    ("t,bias_x,bias_y,bias_z\n0,0.7,-0.2,4.2\n", 2, "deg/s"),
    ("t,bias_x,bias_y,bias_z,sigma_x,sigma_y,sigma_z\n0,0,0,0,0.1,-0.1,0.1\n", 2, "negative"),
    ("t,bias_x,bias_y,bias_z,sigma_x\n0,0,0,0,0.1\n", 1, "sigma_y"),
    ("bias_x,bias_y,bias_z\n0,0,0\n0,0,0\n", 3, "one row"),
    ("t,bias_x,bias_y,bias_z\n", 1, "no data rows"),
    ("t,bias_x,bias_y,bias_z\n0,0,0\n", 2, "cells"),
]


@pytest.mark.parametrize("text,line,why", BAD_CSV, ids=[w for _, _, w in BAD_CSV])
def test_bad_csv_names_file_and_line(tmp_path, text, line, why):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputFormatError) as e:
        read_reference_file(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}:{line}: ") and why in msg and "\n" not in msg


BAD_JSON = [
    ('{"bias_deg_s": [1, 2]', "not valid JSON"),
    ('{"bias_deg_s": [1, 2]}', "expected [x, y, z]"),
    ('{"sigma_deg_s": [1, 2, 3]}', "neither given"),
    ('{"bias_deg_s": [1, 2, 3], "bias_rad_s": [0, 0, 0]}', "both given"),
    ('{"bias_deg_s": [1, "a", 3]}', "bias_deg_s[1]"),
    ('{"t_s": [0, 1], "bias_deg_s": [[1, 2, 3]]}', "1 rows but t_s has 2"),
    ('{"t_s": [1, 0], "bias_deg_s": [[1, 2, 3], [1, 2, 3]]}', "strictly increasing"),
    ('{"bias_deg_s": [1, 2, 3], "time_base": "utc"}', "time_base"),
    ('{"walks": {}}', "non-empty"),
    ('[1, 2, 3]', "JSON object"),
]


@pytest.mark.parametrize("text,why", BAD_JSON, ids=[w for _, w in BAD_JSON])
def test_bad_json_names_the_file(tmp_path, text, why):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(InputFormatError) as e:
        read_reference_file(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and why in msg and "\n" not in msg


@needs_mocap
def test_mocap_without_a_known_walk_says_how_to_name_one(tmp_path):
    with pytest.raises(InputFormatError, match="--reference-walk NAME"):
        read_reference_file(MOCAP)
    with pytest.raises(InputFormatError, match=r"no walk 'recordings' \(from the input folder's name\)"):
        read_reference_file(MOCAP, input_path=tmp_path / "recordings")
    with pytest.raises(InputFormatError, match=r"no walk 'Nope' \(from --reference-walk\)"):
        read_reference_file(MOCAP, walk="Nope")
    small = tmp_path / "c.json"
    small.write_text('{"bias_deg_s": [0, 0, 0]}')
    with pytest.raises(InputFormatError, match="not a mocap-truth.json"):
        read_reference_file(small, walk="X")


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(InputFormatError, match="cannot read"):
        read_reference_file(tmp_path / "none.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputFormatError, match="empty"):
        read_reference_file(tmp_path / "empty.csv")


# --- scoring against a truth with its own uncertainty --------------------------------------------

def test_reference_on_interpolates_a_series_and_holds_its_ends():
    t = np.array([0.0, 5.0, 10.0, 15.0, 20.0, 30.0])
    ref_t = np.array([5.0, 15.0, 25.0])
    ref_b = np.array([[1.0, 0.0, 2.0], [2.0, 0.0, 4.0], [0.0, 1.0, 4.0]])
    b, s = reference_on(t, ref_b, [0.1, 0.2, 0.3], ref_t)
    np.testing.assert_allclose(b[:, 0], [1.0, 1.0, 1.5, 2.0, 1.0, 0.0])
    np.testing.assert_allclose(b[:, 2], [2.0, 2.0, 3.0, 4.0, 4.0, 4.0])
    np.testing.assert_allclose(s, np.tile([0.1, 0.2, 0.3], (6, 1)))
    c, z = reference_on(t, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(c, np.tile([1.0, 2.0, 3.0], (6, 1)))
    assert not z.any()
    with pytest.raises(ValueError):
        reference_on(t, ref_b)  # a series without its times


def test_score_against_a_time_series_truth():
    # 100 s at 10 Hz; the truth ramps on x; the estimate tracks it with an offset that vanishes at 30 s
    t = np.arange(0.0, 100.0, 0.1) + 500.0
    ref_t = np.array([500.0, 600.0])
    ref_b = np.array([[0.0, 1.0, 4.0], [1.0, 1.0, 4.0]])
    truth, unc = reference_on(t, ref_b, [0.05, 0.05, 0.05], ref_t)
    err = np.zeros_like(truth)
    err[:, 0] = np.where(t - 500.0 < 30.0, 0.5, 0.02)  # x: converges at 30 s, then 0.02 off
    err[:, 1] = 0.25                                     # y: always 0.25 off: never inside the 0.2 band
    err[:, 2] = np.where(t - 500.0 < 10.0, -1.0, 0.0)    # z: exact from 10 s
    sigma = np.full_like(truth, 0.03)
    pub = np.zeros_like(truth, bool)
    pub[t - 500.0 >= 50.0] = True
    pb = truth + err
    pb[:, 1] = truth[:, 1] + 0.3                         # y publishes 0.3 off: > 0.2 and > 3 unc
    s = score_against_truth(t, truth + err, truth, unc, sigma=sigma, published=pub, published_bias=pb, t_start=500.0)
    ax = s["axes"]
    assert ax["x"]["rms_last"] == pytest.approx(0.02) and ax["x"]["pass"]
    assert ax["x"]["conv_time_s"] == pytest.approx(30.0, abs=1e-6)
    assert math.isnan(ax["y"]["conv_time_s"]) and ax["y"]["rms_last"] == pytest.approx(0.25)
    assert not ax["y"]["pass"]                           # 0.25 > 0.10 + 2 * 0.05
    assert ax["z"]["conv_time_s"] == pytest.approx(10.0, abs=1e-6) and ax["z"]["rms_last"] == 0.0
    assert ax["x"]["unc"] == pytest.approx(0.05)
    # coverage after 20 s: bound 3 sqrt(0.03^2 + 0.05^2) = 0.175; x is outside (0.5) from 20 to 30 s,
    # y (0.25) is outside always: all-axes coverage 0, per axis x = 70/80, z = 1
    assert s["coverage"] == 0.0
    assert ax["x"]["coverage"] == pytest.approx(70 / 80) and ax["z"]["coverage"] == 1.0
    # NEES over the same epochs, error^2 / (sigma^2 + unc^2): x 0.5 for 10 s and 0.02 for 70 s, y 0.25
    var = 0.03**2 + 0.05**2
    assert ax["x"]["nees"] == pytest.approx((10 * 0.5**2 + 70 * 0.02**2) / 80 / var)
    assert ax["y"]["nees"] == pytest.approx(0.25**2 / var) and ax["z"]["nees"] == 0.0
    assert s["nees"] == pytest.approx(ax["x"]["nees"] + ax["y"]["nees"])
    assert ax["y"]["false_publish_epochs"] == 500 and ax["x"]["false_publish_epochs"] == 0
    assert s["false_publish_epochs"] == 500 and s["n_epochs"] == 1000
    assert ax["x"]["published_end"] is True
    summ = summarise_truth_scores([s, s])
    assert summ["axes_pass"] == 2 * sum(a["pass"] for a in ax.values()) and summ["axes"] == 6
    assert summ["false_publish_share"] == pytest.approx(0.5) and summ["coverage_ge_095"] == 0
    assert summ["worst_rms"] == pytest.approx(0.25)
    assert summ["nees_median"] == pytest.approx(s["nees"]) and summ["nees_range"] == pytest.approx((s["nees"],) * 2)


def test_a_larger_truth_uncertainty_widens_the_pass_mark_and_coverage():
    t = np.arange(0.0, 80.0, 0.1)
    truth = np.tile([0.5, -0.2, 4.0], (t.size, 1))
    est = truth + [0.15, 0.0, 0.0]
    tight = score_against_truth(t, est, truth, np.full_like(truth, 0.01), sigma=np.full_like(truth, 0.02))
    loose = score_against_truth(t, est, truth, np.full_like(truth, 0.06), sigma=np.full_like(truth, 0.02))
    assert not tight["axes"]["x"]["pass"] and loose["axes"]["x"]["pass"]
    assert tight["coverage"] == 0.0 and loose["coverage"] == 1.0
    assert tight["false_publish_epochs"] is None  # no publish flags given


def test_bias_reference_describe_series():
    r = BiasReference(bias_rad_s=np.array([[0.01, 0.0, 0.07], [0.03, 0.0, 0.07]]), sigma_rad_s=np.zeros(3),
                      source="x.csv", path="x.csv", t_s=np.array([0.0, 1.0]))
    assert "time series of 2 points" in r.describe()
    np.testing.assert_allclose(r.mean_bias_rad_s(), [0.02, 0.0, 0.07])
