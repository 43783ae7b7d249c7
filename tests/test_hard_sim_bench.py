"""The hard-simulator benchmark's summary (benchmarks/hard_sim.py): what `make bench` prints and writes."""

import math

from benchmarks.hard_sim import summary, summary_line


def _row(conv, rms, coverage, nees, published, fp, epochs=100):
    return {"context": "hold", "seed": 1, "mag": True, "conv_s": conv, "rms_dps": rms, "coverage": coverage,
            "nees": nees, "published": published, "false_publish_epochs": fp, "epochs": epochs}


def test_summary_counts_late_and_never_converged_axes_and_false_publishes():
    rows = [_row([10.0, 70.0, math.nan], [0.05, 0.08, math.nan], 0.99, 2.0, [True, True, False], 3),
            _row([5.0, 20.0, 59.0], [0.02, 0.04, 0.12], 0.90, 4.0, [True, False, False], 1)]
    s = summary(rows)
    assert s["axes_over_60s"] == 2            # 70 s and never
    assert s["worst_conv_s"] == 70.0 and s["worst_rms"] == 0.12
    assert s["coverage_ok"] == 1 and s["n"] == 2
    assert s["median_nees"] == 3.0
    assert s["published"] == 0.5 and s["false_publish"] == 4 / 200
    line = summary_line(rows, "clean field")
    assert line.startswith("- clean field: worst convergence 70 s, 2 of 6 walk-axes")
    assert "coverage >= 0.95 on 1 of 2 walks" in line and "2.0% of epochs" in line


def test_a_walk_switched_on_mid_walk_is_scored_from_its_own_start():
    """score_walk with start_s: the calibrator sees the walk from start_s on, and convergence and
    the 20 s coverage cut count from there (a 150 s walk started 20 s in has 120 s to the rest)."""
    from benchmarks.hard_sim import score_walk

    full = score_walk(("pocket", 1, False, False, 0.0))
    mid = score_walk(("pocket", 1, False, False, 20.0))
    assert full["epochs"] - mid["epochs"] == 200  # 20 s of 10 Hz output epochs fewer
    assert all(c <= 120.0 for c in mid["conv_s"] if c == c)
