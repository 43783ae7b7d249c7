"""``gyrocal validate``: report folder (Markdown, PNG plots, JSON), batch over a folder (Table IV),
reference from other recordings, one-line errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.cli import main

DEG = math.pi / 180.0
TYREX = Path("/work/shared/data/real/tyrex-attitude-smartphones/android")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _simulate(path: Path, context: str, seed: int, duration: float = 36.0, final_static: float = 10.0) -> Path:
    assert main(["simulate", "--context", context, "--duration", str(duration), "--seed", str(seed),
                 "-o", str(path), "--final-static", str(final_static)]) == 0
    return path


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    return _simulate(tmp_path_factory.mktemp("walk") / "walk.csv", "hold", 3)


def test_report_folder_has_tables_plots_and_json(walk, tmp_path, capsys, monkeypatch):
    from app.commands.inputs import load_input
    from estimator.reference import final_reference_period, reference_bias

    monkeypatch.chdir(tmp_path)  # the default report folder is reports/<input name>/ under the cwd
    j = tmp_path / "out.json"
    assert main(["validate", str(walk), "--no-progress", "--json", str(j)]) == 0
    out = capsys.readouterr().out
    assert "Reference (deg/s)" in out and "Convergence (s)" in out  # Table III on stdout, as before
    folder = tmp_path / "reports" / "walk"
    assert f"report: {Path('reports') / 'walk' / 'report.md'}" in out
    for name in ("report.md", "report.json", "bias.png", "timeline.png"):
        assert (folder / name).stat().st_size > 0, name
    for name in ("bias.png", "timeline.png"):
        assert (folder / name).read_bytes()[:8] == PNG_MAGIC

    # The reference is the mean gyro over the detected final quasi-static period of the input.
    rec = load_input(walk)
    a, b = final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2)
    ref_dps = reference_bias(rec.t_s, rec.gyro_rad_s, a, b)[0] / DEG
    rep = json.loads((folder / "report.json").read_text())
    np.testing.assert_allclose(rep["reference"]["bias_dps"], ref_dps, atol=1e-9)
    assert rep["reference"]["period_s"] == pytest.approx([a - rec.t_s[0], b - rec.t_s[0]])
    assert rep["scored_until_s"] == pytest.approx(a - rec.t_s[0])
    assert set(rep["axes"]) == {"x", "y", "z"}
    assert set(rep["axes"]["x"]) == {"conv_time_s", "rms_after_conv_deg_s", "rms_last_deg_s", "final_err_deg_s"}
    assert rep["files"] == {"markdown": "report.md", "json": "report.json", "bias_plot": "bias.png",
                            "timeline_plot": "timeline.png"}
    assert sum(rep["motion_fraction"].values()) == pytest.approx(1.0)
    assert 0.0 < rep["constraint_fraction"]["zero_rate"] < 1.0  # the still end, not the walk
    # --json keeps its former content; report.json and it agree on the figures.
    old = json.loads(j.read_text())
    assert set(old) == {"reference_dps", "reference", "scored_until_s", "band_dps", "axes", "samples_per_s"}
    np.testing.assert_allclose(old["reference_dps"], ref_dps, atol=1e-9)
    for ax in "xyz":
        assert rep["axes"][ax]["final_err_deg_s"] == pytest.approx(old["axes"][ax]["final_err"])
    md = (folder / "report.md").read_text()
    assert "## Table III" in md and "![bias estimate per axis](bias.png)" in md
    ref_row = next(line for line in md.splitlines() if line.startswith("| Reference (deg/s)"))
    assert ref_row == "| Reference (deg/s) | " + " | ".join(f"{v:+.3f}" for v in ref_dps) + " |"


def test_no_report_and_no_plots(walk, tmp_path, capsys):
    d = tmp_path / "rep"
    assert main(["validate", str(walk), "--no-progress", "--report-dir", str(d), "--no-plots"]) == 0
    assert sorted(p.name for p in d.iterdir()) == ["report.json", "report.md"]
    assert "![" not in (d / "report.md").read_text()
    d2 = tmp_path / "none"
    assert main(["validate", str(walk), "--no-progress", "--report-dir", str(d2), "--no-report"]) == 0
    assert not d2.exists()
    assert "report:" not in capsys.readouterr().out.splitlines()[-1]


def test_batch_over_a_folder_lists_bad_files_and_prints_table_iv(tmp_path, capsys):
    folder = tmp_path / "recs"
    folder.mkdir()
    _simulate(folder / "a_hold.csv", "hold", 5, duration=30.0, final_static=8.0)
    _simulate(folder / "b_pocket.csv", "pocket", 6, duration=30.0, final_static=8.0)
    (folder / "broken.csv").write_text("time,foo\n1,2\n")
    rep, j = tmp_path / "rep", tmp_path / "batch.json"
    assert main(["validate", str(folder), "--jobs", "2", "--no-progress", "--no-plots",
                 "--report-dir", str(rep), "--json", str(j)]) == 0
    out = capsys.readouterr().out
    assert "2 recording(s) validated, 3 skipped" in out  # broken.csv and the two truth files
    skipped = [line for line in out.splitlines() if line.strip().startswith("skipped")]
    assert len(skipped) == 3 and any("broken.csv" in s and "format not recognised" in s for s in skipped)
    assert "Table IV" in out
    table = out[out.index("Table IV"):].splitlines()
    assert any(line.startswith("hold ") for line in table) and any(line.startswith("pocket ") for line in table)

    summary = json.loads((rep / "summary.json").read_text())
    assert json.loads(j.read_text()) == summary
    assert set(summary["contexts"]) == {"hold", "pocket"}
    assert [r["name"] for r in summary["recordings"]] == ["a_hold.csv", "b_pocket.csv"]
    assert {Path(s["path"]).name for s in summary["skipped"]} == {"broken.csv", "a_hold.truth.csv",
                                                                  "b_pocket.truth.csv"}
    for r in summary["recordings"]:
        per = json.loads((rep / Path(r["name"]).stem / "report.json").read_text())
        assert per["axes"] == r["axes"]  # one recording per context: Table IV row = its figures
        row = summary["contexts"][r["context"]]
        for ax in "xyz":
            assert row["rms_last_deg_s"][ax] == pytest.approx(abs(r["axes"][ax]["rms_last_deg_s"]))
    md = (rep / "summary.md").read_text()
    assert "## Table IV" in md and "[a_hold.csv](a_hold/report.md)" in md and "broken.csv" in md


def test_batch_with_nothing_readable_fails_with_one_line(tmp_path, capsys):
    folder = tmp_path / "junk"
    folder.mkdir()
    (folder / "x.txt").write_text("hello\n")
    assert main(["validate", str(folder), "--no-progress", "--no-report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(folder) in err[0] and "no recording could be validated" in err[0]


def test_context_summary_pools_recordings_and_skips_unconverged():
    from app.report import context_summary

    def rec(ctx, conv, last):
        return {"context": ctx, "axes": {a: {"rms_after_conv_deg_s": conv[i], "rms_last_deg_s": last[i]}
                                         for i, a in enumerate("xyz")}}

    s = context_summary([rec("ear", [0.3, math.nan, 0.1], [0.3, 0.5, 0.1]),
                         rec("ear", [0.4, math.nan, 0.1], [0.4, 0.6, 0.1]),
                         rec(None, [0.2, 0.2, 0.2], [0.2, 0.2, 0.2])])
    assert set(s) == {"ear", "unlabelled"}
    ear = s["ear"]
    assert ear["recordings"] == 2 and ear["converged"] == {"x": 2, "y": 0, "z": 2}
    assert ear["rms_after_conv_deg_s"]["x"] == pytest.approx(math.sqrt((0.09 + 0.16) / 2))
    assert math.isnan(ear["rms_after_conv_deg_s"]["y"])
    assert ear["rms_last_deg_s"]["y"] == pytest.approx(math.sqrt((0.25 + 0.36) / 2))


@pytest.mark.skipif(not TYREX.is_dir(), reason="shared Tyrex data not present")
def test_reference_from_two_static_recordings_matches_source_md(tmp_path, capsys):
    """SOURCE.md: the walks' reference is the mean of the two static recordings, [+0.696, +0.030,
    +4.211] deg/s (its per-file means come from hand-picked segments; ours from the detector)."""
    j = tmp_path / "v.json"
    assert main(["validate", str(TYREX / "calib_gyr_Nexus5_d1"), "--no-progress", "--no-report",
                 "--reference-file", str(TYREX / "calib_gyr_Nexus5_d1"),
                 "--reference-file", str(TYREX / "calib_acc_Nexus5_d1"), "--json", str(j)]) == 0
    ref = json.loads(j.read_text())["reference_dps"]
    np.testing.assert_allclose(ref, [0.696, 0.030, 4.211], atol=0.03)
    assert "calib_gyr_Nexus5_d1 + " in capsys.readouterr().out


def test_bad_arguments_give_one_line_errors(walk, tmp_path, capsys):
    assert main(["validate", str(walk), "--no-progress", "--no-report", "--reference", "10:900"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(walk) in err[0] and "outside the recording" in err[0]
    assert main(["validate", str(tmp_path / "missing.csv"), "--no-report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.csv" in err[0]
    assert main(["validate", str(walk), "--no-report", "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err


@pytest.mark.skipif(not TYREX.is_dir(), reason="shared Tyrex data not present")
def test_static_throughout_recording_is_scored_over_all_of_it(tmp_path, capsys):
    j = tmp_path / "s.json"
    assert main(["validate", str(TYREX / "calib_gyr_Nexus5_d1"), "--no-progress", "--no-report",
                 "--json", str(j)]) == 0
    out = json.loads(j.read_text())
    assert "static throughout" in out["reference"]
    assert out["scored_until_s"] > 20.0  # the whole 21.3 s file, not the 0.5 s before its reference
    np.testing.assert_allclose(out["reference_dps"], [0.667, 0.006, 4.287], atol=0.02)  # SOURCE.md
