"""``--reference-file`` with a ground truth on the command line (validate, compare, the report), and a
regression check of gyrocal on shared Tyrex walks against their motion-capture bias."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from app.cli import main

from .shared_data import MOCAP, TYREX_ROOT, needs_mocap

DEG = math.pi / 180.0
WALK = "Guillaume_Nexus5_NoDist_Phoning"


@needs_mocap
def test_validate_a_walk_against_its_mocap_truth(tmp_path, capsys):
    truth = json.loads(MOCAP.read_text())["walks"][WALK]
    out_dir, j = tmp_path / "rep", tmp_path / "v.json"
    assert main(["validate", str(TYREX_ROOT / "android" / WALK), "--reference-file", str(MOCAP), "--no-progress",
                 "--no-plots", "--report-dir", str(out_dir), "--json", str(j)]) == 0
    out = capsys.readouterr().out
    assert f"mocap-truth.json walk {WALK}" in out and "Truth +- (1 sigma)" in out and "coverage" in out
    v = json.loads(j.read_text())
    assert v["reference_dps"] == pytest.approx(truth["bias_deg_s"])
    t = v["truth"]
    assert t["walk"] == WALK and t["sigma_dps"] == pytest.approx(truth["bias_unc_deg_s"])
    assert 0.0 <= t["coverage"] <= 1.0 and t["n_epochs"] > 1000
    assert "NEES" in out and t["nees"] == pytest.approx(sum(t["axes"][a]["nees"] for a in "xyz")) and t["nees"] > 0
    for a in "xyz":  # Table III's RMS over the last 60 s is the truth's, on the same epochs
        assert v["axes"][a]["rms_last"] == pytest.approx(t["axes"][a]["rms_last"])
    rep = json.loads((out_dir / "report.json").read_text())
    assert rep["truth"]["source"].startswith("mocap-truth.json walk") and rep["reference"]["source"].endswith("(1 sigma)")
    md = (out_dir / "report.md").read_text()
    assert "## Against the ground truth" in md and "Truth +- (1 sigma, deg/s)" in md and "Coverage:" in md
    assert "| NEES (1 = consistent) |" in md
    # a different walk picked by name scores against that walk's figure
    j2 = tmp_path / "v2.json"
    assert main(["validate", str(TYREX_ROOT / "android" / WALK), "--reference-file", str(MOCAP), "--reference-walk",
                 "Jakob_Nexus5_NoDist_Texting", "--no-progress", "--no-report", "--json", str(j2)]) == 0
    other = json.loads(MOCAP.read_text())["walks"]["Jakob_Nexus5_NoDist_Texting"]["bias_deg_s"]
    assert json.loads(j2.read_text())["reference_dps"] == pytest.approx(other)


@pytest.fixture(scope="module")
def sim_walk(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("sim") / "walk.csv"
    assert main(["simulate", "--context", "hold", "--duration", "40", "--seed", "2", "-o", str(path)]) == 0
    return path


def _sim_truth_csv(walk: Path) -> Path:
    return walk.with_name(walk.stem + ".truth.csv")  # t, bias_x, bias_y, bias_z (rad/s), ... per sample


def test_compare_with_a_small_json_truth(sim_walk, tmp_path, capsys):
    from app.io.reference_file import read_reference_file

    mean_dps = (read_reference_file(_sim_truth_csv(sim_walk)).mean_bias_rad_s() / DEG).tolist()
    truth = tmp_path / "truth.json"
    truth.write_text(json.dumps({"bias_deg_s": mean_dps, "sigma_deg_s": [0.05, 0.05, 0.05]}))
    j = tmp_path / "c.json"
    assert main(["compare", str(sim_walk), "--reference-file", str(truth), "--inject-gyro-bias-dps", "2,-2,2",
                 "--json", str(j)]) == 0
    out = capsys.readouterr().out
    assert f"truth.json: constant {mean_dps[0]:+.3f}+-0.050" in out and "within 0.10 + 2 unc" in out
    data = json.loads(j.read_text())
    g = data["gyrocal"]
    for a in "xyz":
        assert g[a]["truth_unc_deg_s"] == pytest.approx(0.05) and isinstance(g[a]["pass"], bool)
        assert 0.0 <= g[a]["coverage"] <= 1.0
        assert abs(g[a]["final_err_deg_s"]) < 0.3  # the injected 2 deg/s is in the truth too
        assert data["static_only"][a]["coverage"] is None


def test_the_simulators_truth_csv_is_a_time_series_truth(sim_walk, tmp_path):
    j = tmp_path / "v.json"
    assert main(["validate", str(sim_walk), "--reference-file", str(_sim_truth_csv(sim_walk)), "--no-progress",
                 "--no-report", "--json", str(j)]) == 0
    v = json.loads(j.read_text())
    t = v["truth"]
    assert t["kind"] == "time series" and t["series_points"] > 3900 and t["sigma_dps"] == [0.0, 0.0, 0.0]
    for a in "xyz":
        assert v["axes"][a]["rms_last"] == pytest.approx(t["axes"][a]["rms_last"])
        assert t["axes"][a]["rms_last"] < 0.2  # a 40 s hold walk: converged within seconds


@pytest.mark.parametrize("cmd", ["validate", "compare"])
def test_bad_truth_file_exits_2_naming_file_and_line(sim_walk, tmp_path, capsys, cmd):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,bias_x,bias_y,bias_z\n0,0.01,0.0,0.07\n1,0.01,oops,0.07\n")
    assert main([cmd, str(sim_walk), "--reference-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"gyrocal {cmd}: {bad}:3: ") and "not a number" in err and "\n" not in err


def test_truth_options_that_do_not_fit_exit_2(sim_walk, tmp_path, capsys):
    truth = tmp_path / "t.json"
    truth.write_text('{"bias_deg_s": [0, 0, 0]}')
    assert main(["validate", str(sim_walk), "--reference-file", str(truth), "--reference-file", str(sim_walk)]) == 2
    assert "cannot be averaged with static recordings" in capsys.readouterr().err
    assert main(["validate", str(sim_walk), "--reference-walk", "X"]) == 2
    assert "--reference-walk needs --reference-file" in capsys.readouterr().err
    assert main(["compare", str(sim_walk), "--reference-file", str(truth), "--reference-walk", "X"]) == 2
    assert f"{truth}: --reference-walk 'X' given" in capsys.readouterr().err


# --- regression on shared walks: RMS over the last 60 s vs the truth, with honest margins ---------

# Margin on top of the pass mark 0.10 + 2 unc (deg/s). Measured while this was written, over three
# calibrator versions: every axis of these walks 0.02-0.16 deg/s below the mark (tightest: Jakob
# BackPocket z, 0.154 vs 0.178), coverage 1.00, no false publish. The lead tightens it later.
# Two walks past magnets joined later (heading check, 2026-12-22): Dist Swinging 0.091 / 0.028 /
# 0.069 against marks of 0.18 / 0.18 / 0.16, Dist Texting 0.036 / 0.085 / 0.086 against 0.17 /
# 0.17 / 0.14; its z is the sensitive one (the walker turns one way all along, so a scale error
# looks like bias: changes to the stop or heading handling have put it at 0.14-0.31)
MARGIN_DPS = 0.05
REGRESSION_WALKS = ("Thibaud_Nexus5_NoDist_FrontPocket", "Guillaume_Nexus5_NoDist_Phoning",
                    "Jakob_Nexus5_NoDist_BackPocket", "Thibaud_Nexus5_Dist_Swinging",
                    "Thibaud_Nexus5_Dist_Texting")


@pytest.mark.slow
@needs_mocap
@pytest.mark.parametrize("name", REGRESSION_WALKS)
def test_tyrex_walk_within_the_mocap_pass_mark(name):
    from benchmarks.mocap import score_walk

    r = score_walk(name, baselines=False)
    g = r["scores"]["gyrocal"]
    for i, a in enumerate("xyz"):
        limit = 0.10 + 2 * r["unc_dps"][i] + MARGIN_DPS
        assert g["axes"][a]["rms_last"] <= limit, (a, g["axes"][a]["rms_last"], limit)
    assert g["false_publish_epochs"] == 0
    assert g["coverage"] >= 0.9
