"""The command-line contract of replay and validate (design.md): estimates CSV columns and rate,
determinism, and a one-line message with exit status 2 on each kind of bad input."""

import csv
import math

import numpy as np
import pytest

from app.cli import main
from app.io.gyrocal_csv import write_gyrocal_csv
from estimator.sim import simulate_walk

CONTRACT = ["t", "bias_x", "bias_y", "bias_z", "sigma_x", "sigma_y", "sigma_z"]


@pytest.fixture(scope="module")
def walk_csv(tmp_path_factory):
    w = simulate_walk("hold", 40.0, 21)
    p = tmp_path_factory.mktemp("walk") / "walk.csv"
    write_gyrocal_csv(p, w.t_s, w.gyro_rad_s, w.accel_m_s2, w.mag_uT, w.temp_C)
    return p, w


def test_replay_writes_the_estimates_contract_and_is_deterministic(walk_csv, tmp_path, capsys):
    path, w = walk_csv
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["replay", str(path), "--estimates", str(a), "--inject-gyro-bias-dps", "3,-3,3",
                 "--report", str(tmp_path / "r.json"), "--no-progress"]) == 0
    assert main(["replay", str(path), "--estimates", str(b), "--inject-gyro-bias-dps", "3,-3,3",
                 "--no-progress"]) == 0
    assert a.read_bytes() == b.read_bytes()  # same input, identical output
    rows = list(csv.DictReader(a.open()))
    assert set(CONTRACT) <= set(rows[0])
    t = np.array([float(r["t"]) for r in rows])
    assert len(rows) >= 10 * (w.t_s[-1] - w.t_s[0]) * 0.95  # >= 10 rows per second of data
    assert np.all(np.diff(t) > 0)
    bias = np.array([[float(r[f"bias_{a}"]) for a in "xyz"] for r in rows])
    truth = w.gyro_bias_rad_s[-1] + np.radians([3, -3, 3])
    assert np.all(np.abs(bias[-1] - truth) < math.radians(0.1))  # rad/s, the sign convention


def test_replay_gyro_scale_option_reaches_the_filter(walk_csv, tmp_path):
    import argparse
    import json

    from app.commands.args import DEFAULT_GYRO_SCALE, add_calibrator_arguments
    from estimator.calibrator import SCALE_MODES, CalibratorConfig

    parser = argparse.ArgumentParser()
    add_calibrator_arguments(parser)
    choices = next(a.choices for a in parser._actions if a.dest == "gyro_scale")
    assert tuple(choices) == SCALE_MODES  # the CLI offers exactly the estimator's modes
    assert DEFAULT_GYRO_SCALE == CalibratorConfig().gyro_scale  # and defaults to the estimator's default
    path, _ = walk_csv
    reports = {}
    for mode in SCALE_MODES:
        out = tmp_path / f"{mode}.json"
        assert main(["replay", str(path), "--gyro-scale", mode, "--report", str(out), "--no-progress"]) == 0
        reports[mode] = json.loads(out.read_text())
    assert reports["consider"]["gyro_scale"] == [0.0, 0.0, 0.0]  # carried, never corrected
    assert reports["off"]["gyro_scale"] == [0.0, 0.0, 0.0]
    assert any(v != 0.0 for v in reports["learn"]["gyro_scale"])  # estimated once the bias settled
    with pytest.raises(SystemExit) as err:  # argparse: usage line and exit status 2
        main(["replay", str(path), "--gyro-scale", "bogus", "--no-progress"])
    assert err.value.code == 2


def write_rows(path, header, rows, meta=()):
    with open(path, "w") as f:
        for m in meta:
            f.write(m + "\n")
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(str(v) for v in r) + "\n")


def good_rows(n=200, rate=100.0, gyro=0.01, accel=9.81):
    return [[i / rate, gyro, 0.0, 0.0, 0.0, 0.0, accel] for i in range(n)]


H = ["t", "gx", "gy", "gz", "ax", "ay", "az"]


@pytest.mark.parametrize("case", ["nan", "backwards", "repeated", "missing_column", "deg_s", "in_g",
                                  "not_a_number", "empty_file", "no_such_file"])
def test_bad_input_gives_one_line_and_exit_2(case, tmp_path, capsys):
    p = tmp_path / f"{case}.csv"
    rows = good_rows()
    header = H
    if case == "nan":
        rows[50][2] = "nan"
    elif case == "backwards":
        rows[60][0] = rows[58][0]
    elif case == "repeated":
        rows[70][0] = rows[69][0]
    elif case == "missing_column":
        header = H[:-1]
        rows = [r[:-1] for r in rows]
    elif case == "deg_s":
        rows = good_rows(gyro=1.0)
        rows = [[r[0], 40.0 + (i % 3), 0.5, -0.3, r[4], r[5], r[6]] for i, r in enumerate(rows)]
    elif case == "in_g":
        rows = good_rows(accel=1.0)
    elif case == "not_a_number":
        rows[10][3] = "abc"
    if case == "empty_file":
        p.write_text("")
    elif case != "no_such_file":
        write_rows(p, header, rows)
    code = main(["replay", str(p), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert str(p.name) in err
    if case in ("nan", "backwards", "repeated", "not_a_number"):
        assert ":" in err.split(p.name, 1)[1][:8], err  # names the line


def test_validate_table_on_a_simulated_walk(walk_csv, capsys, tmp_path):
    path, w = walk_csv
    code = main(["validate", str(path), "--inject-gyro-bias-dps", "3,-3,3", "--no-progress",
                 "--report-dir", str(tmp_path / "rep"), "--json", str(tmp_path / "v.json")])
    out = capsys.readouterr().out
    assert code == 0
    assert "Reference" in out and "RMS after conv." in out and "Convergence" in out
    assert (tmp_path / "rep" / "report.md").stat().st_size > 0


def test_bad_reference_span_is_a_usage_error(walk_csv, capsys):
    path, _ = walk_csv
    with pytest.raises(SystemExit) as e:
        main(["validate", str(path), "--reference", "30:10"])
    assert e.value.code == 2
    assert main(["validate", str(path), "--reference", "10:900", "--no-progress"]) == 2
    assert "outside the recording" in capsys.readouterr().err


def test_convert_csv_mcap_round_trip_is_exact(walk_csv, tmp_path):
    from app.io import load_recording
    from app.recorder import read_recording_mcap

    path, w = walk_csv
    m, c = tmp_path / "w.mcap", tmp_path / "back.csv"
    assert main(["convert", str(path), str(m)]) == 0
    assert main(["convert", str(m), str(c)]) == 0
    a, b = load_recording(path), load_recording(c)
    assert np.array_equal(a.t_s, b.t_s) and np.array_equal(a.gyro_rad_s, b.gyro_rad_s)
    assert np.array_equal(a.accel_m_s2, b.accel_m_s2)
    assert np.array_equal(np.isnan(a.mag_uT), np.isnan(b.mag_uT))
    assert len(read_recording_mcap(m)) == len(a)


def test_convert_refuses_an_unknown_output_suffix(walk_csv, tmp_path, capsys):
    path, _ = walk_csv
    assert main(["convert", str(path), str(tmp_path / "x.txt")]) == 2
    assert "x.txt" in capsys.readouterr().err


def test_latitude_option_reaches_the_calibrator_and_is_checked(walk_csv, capsys):
    import argparse

    from app.commands.args import config_from_args

    cfg = config_from_args(argparse.Namespace(accel_coupling="tight", no_mag=False, latitude=-33.9))
    assert cfg.latitude_deg == -33.9
    path, _ = walk_csv
    for bad in ("95", "south"):
        with pytest.raises(SystemExit) as e:
            main(["replay", str(path), "--latitude", bad])
        assert e.value.code == 2
        assert "--latitude" in capsys.readouterr().err.strip().splitlines()[-1]


def test_gyro_noise_option_reaches_the_calibrator_and_is_checked(walk_csv, capsys, tmp_path):
    import argparse

    from app.commands.args import config_from_args
    from estimator.calibrator import CalibratorConfig

    ns = argparse.Namespace(accel_coupling="tight", no_mag=False, latitude=45.0)
    assert config_from_args(ns).gyro_arw_dps_sqrt_hz == CalibratorConfig().gyro_arw_dps_sqrt_hz
    ns.gyro_noise = 0.05
    assert config_from_args(ns).gyro_arw_dps_sqrt_hz == 0.05
    # the live commands (live, record: app.session.build_pipeline) map the shared options the same way
    from app.session import config_overrides

    live = argparse.Namespace(latitude=-33.9, gyro_noise=0.05)
    assert config_overrides(live) == {"latitude_deg": -33.9, "gyro_arw_dps_sqrt_hz": 0.05}
    assert config_overrides(argparse.Namespace()) == {"latitude_deg": 45.0}
    path, _ = walk_csv
    for bad in ("0", "-0.1", "noisy"):
        with pytest.raises(SystemExit) as e:
            main(["replay", str(path), "--gyro-noise", bad])
        assert e.value.code == 2
        assert "--gyro-noise" in capsys.readouterr().err.strip().splitlines()[-1]
    # a noisier model widens the sigma the replay reports
    outs = []
    for noise in ("0.02", "0.2"):
        est = tmp_path / f"e{noise}.csv"
        assert main(["replay", str(path), "--gyro-noise", noise, "--estimates", str(est), "--no-progress"]) == 0
        outs.append(np.genfromtxt(est, delimiter=",", names=True))
    assert all(outs[1][c][-1] > outs[0][c][-1] for c in ("sigma_x", "sigma_y", "sigma_z"))
