"""``gyrocal simulate``: files written, round trip through the gyrocal CSV reader, bad arguments."""

from __future__ import annotations

import numpy as np
import pytest

from app.cli import main
from estimator.sim import simulate_walk


def _read_table(path):
    meta, rows, header = {}, [], None
    for line in open(path, encoding="utf-8"):
        line = line.rstrip("\n")
        if line.startswith("#"):
            k, _, v = line[1:].partition(":")
            meta[k.strip()] = v.strip()
        elif header is None:
            header = line.split(",")
        else:
            rows.append(line.split(","))
    return meta, header, rows


def test_simulate_writes_csv_and_truth(tmp_path, capsys):
    out = tmp_path / "walk.csv"
    assert main(["simulate", "--context", "pocket", "--duration", "30", "--seed", "4", "-o", str(out),
                 "--final-static", "8"]) == 0
    assert "wrote" in capsys.readouterr().out
    meta, header, rows = _read_table(out)
    assert header == ["t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz", "temp"]
    assert meta["context"] == "pocket" and meta["seed"] == "4" and float(meta["rate_hz"]) == 100.0
    assert float(meta["static_start_s"]) == pytest.approx(22.0)
    assert "simulator" in meta and meta["truth"] == "walk.truth.csv"
    ref = simulate_walk("pocket", 30.0, 4, final_static_s=8.0)
    data = np.array([[float(x) if x else np.nan for x in r] for r in rows])
    np.testing.assert_array_equal(data[:, 0], ref.t_s)
    np.testing.assert_array_equal(data[:, 1:4], ref.gyro_rad_s)
    np.testing.assert_array_equal(data[:, 7:10], ref.mag_uT)  # empty cells where no mag sample
    tmeta, theader, trows = _read_table(tmp_path / "walk.truth.csv")
    assert theader == ["t", "bias_x", "bias_y", "bias_z", "qw", "qx", "qy", "qz", "pn", "pe", "pd",
                       "vn", "ve", "vd", "label"]
    truth = np.array([[float(x) for x in r[:-1]] for r in trows])
    np.testing.assert_array_equal(truth[:, 1:4], ref.gyro_bias_rad_s)
    np.testing.assert_array_equal(truth[:, 4:8], ref.q_nb)
    assert [r[-1] for r in trows] == ref.label.tolist()


def test_simulate_output_is_read_by_the_gyrocal_reader(tmp_path):
    from app.io.gyrocal_csv import read_gyrocal_csv

    out = tmp_path / "b.csv"
    assert main(["simulate", "--context", "bench", "--duration", "20", "--seed", "1", "-o", str(out),
                 "--no-mag", "--rate-hz", "50", "--final-static", "5",
                 "--inject-gyro-bias-dps", "3,-3,3"]) == 0
    rec = read_gyrocal_csv(out)
    gyro = np.asarray(getattr(rec, "gyro_rad_s"))
    assert gyro.shape[1] == 3 and 950 < len(gyro) <= 1000
    meta, header, rows = _read_table(tmp_path / "b.truth.csv")
    bias0 = np.degrees([float(x) for x in rows[0][1:4]])
    assert np.all(np.abs(bias0 - [3, -3, 3]) < 1.1)
    assert "mx" not in header


@pytest.mark.parametrize("argv, message", [
    (["--context", "hold", "--duration", "-5", "--seed", "1"], "--duration must be a positive"),
    (["--context", "hold", "--duration", "0", "--seed", "1"], "--duration must be a positive"),
    (["--context", "hold", "--duration", "25", "--seed", "1"], "at least"),
    (["--context", "hold", "--duration", "15", "--seed", "1"], "--final-static"),
    (["--context", "hold", "--duration", "60", "--seed", "-2"], "--seed"),
    (["--context", "hold", "--duration", "60", "--seed", "1", "--rate-hz", "0"], "--rate-hz"),
])
def test_bad_arguments_give_one_line_and_status_2(tmp_path, capsys, argv, message):
    assert main(["simulate", *argv, "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("gyrocal simulate:")
    assert not (tmp_path / "x.csv").exists()


def test_unknown_context_and_missing_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as ex:
        main(["simulate", "--context", "running", "--duration", "60", "--seed", "1", "-o", str(tmp_path / "x.csv")])
    assert ex.value.code == 2
    assert "invalid choice: 'running'" in capsys.readouterr().err
    missing = tmp_path / "nope" / "x.csv"
    assert main(["simulate", "--context", "hold", "--duration", "30", "--seed", "1", "-o", str(missing),
                 "--final-static", "5"]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "does not exist" in err


def test_simulate_realism_hard(tmp_path):
    from estimator.sim import Realism

    out = tmp_path / "h.csv"
    assert main(["simulate", "--context", "ear", "--duration", "30", "--seed", "2", "-o", str(out),
                 "--final-static", "8", "--realism", "hard"]) == 0
    meta, header, rows = _read_table(out)
    assert meta["realism"] == "hard"
    ref = simulate_walk("ear", 30.0, 2, final_static_s=8.0, realism=Realism.hard())
    data = np.array([[float(x) if x else np.nan for x in r] for r in rows])
    np.testing.assert_array_equal(data[:, 1:4], ref.gyro_rad_s)
    assert not np.array_equal(data[:, 1:4], simulate_walk("ear", 30.0, 2, final_static_s=8.0).gyro_rad_s)
    meta, _, _ = _read_table(tmp_path / "h.truth.csv")
    assert meta["realism"] == "hard"
    np.testing.assert_array_equal([float(x) for x in meta["gyro_scale_error"].split(",")], ref.gyro_scale_error)
    np.testing.assert_array_equal(np.array([float(x) for x in meta["gyro_misalignment"].split(",")]).reshape(3, 3),
                                  ref.gyro_misalignment)
    with pytest.raises(SystemExit) as ex:
        main(["simulate", "--context", "ear", "--duration", "30", "--seed", "2", "-o", str(out), "--realism", "x"])
    assert ex.value.code == 2
