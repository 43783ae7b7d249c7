"""make bench: accuracy and speed tables (printed; targets live here, not in timing assertions).

    python -m benchmarks [--quick]
"""

from __future__ import annotations

import argparse
import importlib
import math
import time
from pathlib import Path

import numpy as np

from .accuracy import SIM_CONTEXTS, print_sim_table, sim_table

DEG = math.pi / 180.0
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"


def mocap_section(jobs: int = 2) -> None:
    """The 20 Tyrex walks against their motion-capture bias (benchmarks/mocap.py; alone:
    ``python -m benchmarks.mocap``)."""
    from .mocap import MOCAP_TRUTH, mocap_rows, table_lines

    if not MOCAP_TRUTH.is_file():
        print(f"(Tyrex motion-capture truth not found at {MOCAP_TRUTH})")
        return
    print("\nReal Tyrex walks against motion capture: RMS over the last 60 s (deg/s, x/y/z)")
    txt, lines = table_lines(mocap_rows(jobs=jobs))
    print("\n".join(txt))
    for line in lines:
        md(line)


def robustness_section(jobs: int = 2) -> None:
    """The 20 Tyrex walks recorded as other phones would (benchmarks/robustness.py; alone:
    ``python -m benchmarks.robustness``)."""
    from .mocap import MOCAP_TRUTH
    from .robustness import robustness_rows, table_lines

    if not MOCAP_TRUTH.is_file():
        return
    print("\nOther phones, played on the real walks")
    lines = table_lines(robustness_rows(jobs=jobs))
    print("\n".join(lines))
    md("**Other phones, played on the real walks** (`python -m benchmarks.robustness`): the same 20 walks "
       "changed as another phone or logging app would record them, scored against the same truth. 100 / 50 Hz: "
       "the mean of each 2 / 4 samples (a sensor's output rate with its low-pass); no low-pass: every other "
       "sample dropped; scale: rate += s (rate - bias), the Nexus 5's own being within 0.4 %; bias: added to "
       "the rates and the truth; noise: white, seeded, on top of the Nexus 5's (and the same with the calibrator "
       "told the part's noise, `--gyro-noise 0.054`).")
    md()
    for line in lines:
        md(line)
    md()


def hard_sim_section(quick: bool = False) -> None:
    """The hard simulator, with and without the magnetometer (benchmarks/hard_sim.py)."""
    from .hard_sim import (CONTEXTS, DURATION_S, HOLDOUT_SEEDS, SEEDS, hard_sim_rows, holdout_lines, summary_line,
                           table_lines)

    seeds = SEEDS[:1] if quick else SEEDS
    print(f"\nHard simulator: {len(CONTEXTS)} contexts x {len(seeds)} seeds, every realism switch on")
    lines = table_lines(hard_sim_rows(True, seeds=seeds), hard_sim_rows(False, seeds=seeds))
    print("\n".join(lines))
    md(f"**Hard simulator** ({len(CONTEXTS)} contexts x seeds {seeds[0]}-{seeds[-1]}, {DURATION_S:.0f} s walks, "
       "`Realism.hard()`: a swaying standing start (never lying still), gait randomness, heel strikes, pauses, "
       "turns, gyro scale 1-3 % plus cross-axis, accelerometer errors, magnetic disturbances like the Tyrex Dist "
       "walks on every walk, a magnetometer 20-40 ms late; +3/-3/+3 deg/s injected; scored until the final rest). Convergence = time after which "
       "|error| stays < 0.2 deg/s ('-': not by the end); coverage = share of epochs after 20 s with |error| <= "
       "3 sigma on all axes.")
    md()
    for line in lines:
        md(line)
    # the same walks in a field without the dipole sources: every hard walk is as disturbed as a Dist
    # walk, and this shows what the calibrator does where the field is closer to the NoDist walks'
    clean = summary_line(hard_sim_rows(True, seeds=seeds, clean_field=True),
                         "with the magnetometer, the dipole disturbances off (legacy 5-20 uT anomalies)")
    print(clean)
    md(clean)
    # switched on mid-walk: the standing start and the first steps left out (the Tyrex Swinging
    # walks swing from their first sample); this is where the in-motion levelling shows
    mid = summary_line(hard_sim_rows(True, seeds=seeds, start_s=20.0),
                       "with the magnetometer, switched on mid-walk (the first 20 s left out)")
    print(mid)
    md(mid)
    if not quick:
        # the same summary on seeds 7-24 (the table's 1-6 are the set the calibrator was tuned on)
        held = holdout_lines(hard_sim_rows(True, seeds=HOLDOUT_SEEDS), hard_sim_rows(False, seeds=HOLDOUT_SEEDS))
        print("\n".join(held))
        for line in held:
            md(line)
    md()


def real_recordings():
    """(label, path, reference_rad_s) for every shared real recording with a reference in its own
    static periods (found by the reference detector, as `gyrocal validate` does). The Tyrex walks have
    none: they are scored against motion capture (``mocap_section``)."""
    from app.io import load_recording
    from estimator.reference import detect_static_periods, reference_bias

    def own_reference(rec):
        periods = detect_static_periods(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2)
        if not periods:
            return None
        w = [(b - a) for a, b in periods]
        means = [reference_bias(rec.t_s, rec.gyro_rad_s, a, b)[0] for a, b in periods]
        return np.average(means, axis=0, weights=w)

    out = []  # the Tyrex walks are scored against motion capture in mocap_section
    others = [p for p in sorted(SHARED.glob("xio-*/*")) + sorted(SHARED.glob("mobgap-*/*/*/*.csv"))
              if p.is_dir() or p.suffix.lower() == ".csv"]
    for p in others:
        try:
            rec = load_recording(p)
        except Exception:  # not a recording (e.g. metadata): skip
            continue
        ref = own_reference(rec)
        if ref is not None:
            rel = p.relative_to(SHARED)
            dataset = rel.parts[0].split("-")[0]
            if dataset == "mobgap":
                label = f"mobgap {'/'.join(rel.parts[1:-1])}"
            elif len(list(p.parent.glob("*.csv"))) > 1:
                label = f"{rel.parts[0]} {p.stem}"
            else:
                label = rel.parts[0]
            out.append((label, p, ref))
    return out


def anchors_table() -> None:
    from app.commands.compare import compare_recording
    from app.io import load_recording

    print("\nReal recordings: RMS of each method's estimate over the last 60 s against the reference "
          "(deg/s, x/y/z; from zero initial bias)")
    rows = real_recordings()
    methods = None
    md("**Against the anchors on every shared real recording with a reference**: RMS over the last 60 s, "
       "x/y/z deg/s, every method from zero bias (`gyrocal compare`; VQF/Fusion at defaults and with their "
       "limits raised). Best = lowest worst-axis RMS.")
    md()
    for label, path, ref in rows:
        rec = load_recording(path)
        res = compare_recording(rec, ref)
        if methods is None:
            methods = list(res)
            print(f"{'recording':28s} " + " ".join(f"{m:>20s}" for m in methods) + "   best")
            md("| recording | " + " | ".join(methods) + " | best |")
            md("|---" * (len(methods) + 2) + "|")
        cells, worst = [], {}
        for m in methods:
            ax = res.get(m)
            if ax is None:
                cells.append(f"{'-':>20s}")
                continue
            v = [ax[a]["rms_last_deg_s"] for a in "xyz"]
            worst[m] = max(v)
            cells.append(f"{v[0]:6.2f}/{v[1]:4.2f}/{v[2]:4.2f}".rjust(20))
        best = min(worst, key=worst.get)
        print(f"{label:28s} " + " ".join(cells) + f"   {best}")
        md(f"| {label} | " + " | ".join(c.strip() for c in cells) + f" | {best} |")
    md()


def speed_table(live: bool = True) -> None:
    """The speed table (benchmarks/speed.py; alone: ``python -m benchmarks.speed``): the full filter
    (compiled and Python cores) beside VQF batch / per sample and imufusion on the same walks, the
    first-call cost, and the 1 kHz live CPU share with the view open. Memory is flat in the input
    length (the calibrator keeps fixed-size buffers; replay streams in chunks)."""
    from .speed import speed_section

    speed_section(md, live=live)


def decoder_table() -> None:
    print("\nDecoders (samples/s, target >= 50000)")
    md("**Decoders** (samples/s, target >= 50000): " )
    dec = []
    for mod in ("drivers.i2c.bench", "drivers.hid.bench", "drivers.serial.bench", "drivers.serial.bridge_bench"):
        try:
            m = importlib.import_module(mod)
        except ImportError as err:
            print(f"  {mod}: not available ({err})")
            continue
        fn = getattr(m, "bench_decoders", None) or getattr(m, "bench_decoder", None)
        if fn is None:
            continue
        res = fn()
        items = res.items() if isinstance(res, dict) else [(mod, res)]
        for k, v in items:
            if isinstance(v, (int, float)):
                label = "bridge" if mod == "drivers.serial.bridge_bench" else mod.split(".")[1]
                print(f"  {label:16s} {k:22s} {v:12.0f}")
                if mod == "drivers.serial.bridge_bench":
                    if k == "decode_and_scale_samples_per_s":
                        dec.append(f"bridge {v / 1000:.0f}k")
                else:
                    dec.append(f"{k.split('.')[-1]} {v / 1000:.0f}k")
    MD[-1] += ", ".join(dec) + "."
    md()


MD: list[str] = []
README = Path(__file__).resolve().parents[1] / "README.md"
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def md(line: str = "") -> None:
    MD.append(line)


def write_readme_block() -> None:
    text = README.read_text(encoding="utf-8")
    if START not in text or END not in text:
        print(f"(README has no {START} block; not updated)")
        return
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    README.write_text(head + START + "\n" + "\n".join(MD) + "\n" + END + tail, encoding="utf-8")
    print(f"README accuracy block updated ({len(MD)} lines)")


def view_section() -> None:
    from .view_bench import bench_view

    print("\nLive view")
    r = bench_view()
    wire = (f"sample-to-wire latency (a websocket client on the viser protocol: everything the server "
            f"does) median {r['wire_latency_ms_median']:.1f} ms, p99 {r['wire_latency_ms_p99']:.1f} ms "
            "(target <= 50 ms)" if "wire_latency_ms_median" in r else "wire latency not measured")
    lat = (f"sample-to-screen in one headless Chromium page median {r['latency_ms_median']:.0f} ms "
           f"(p90 {r['latency_ms_p90']:.0f} ms), bound by the page's {r['page_frames_per_s']:.1f} frames/s "
           "under software WebGL (no GPU here)" if "latency_ms_median" in r else "page latency not measured (no chromium)")
    md(f"**Live view** (emu:bridge at {r['input_samples_per_s']:.0f} samples/s): {wire}; {lat}; "
       f"the view costs {100 * r['view_cpu_fraction']:.1f} % of one core (target <= 10 %); RSS "
       f"{r['rss_mb_start']:.0f} -> {r['rss_mb_end']:.0f} MB over a 30 s max-speed run "
       "(`python -m benchmarks.view_bench --long` for the hour).")
    md()


def devices_section() -> None:
    try:
        from .devices import device_accuracy_table
    except ImportError as err:
        print(f"(device table unavailable: {err})")
        return
    print("\nEmulated devices end to end (60 s hold walk) vs replaying the simulator directly")
    rows = device_accuracy_table()
    if not rows:
        return
    md("**Every emulated device end to end** (the simulator's 60 s hold walk, +3/-3/+3 deg/s injected, through "
       "the device's emulator, its real driver and the live pipeline, against replaying the same simulator "
       "samples directly; target: the two agree within 0.02 deg/s on every observed axis):")
    md()
    md("| device | rate (Hz) | samples/s delivered | dropped | mag | final error device x/y/z (deg/s) | "
       "direct x/y/z | difference x/y/z | agree |")
    md("|---|---|---|---|---|---|---|---|---|")

    def trip(v):
        return "/".join(f"{float(x):.3f}" for x in np.asarray(v).ravel())

    for r in rows:
        md(f"| {r['name']} | {r['rate_hz']:.0f} | {r['wall_samples_per_s']:.0f} | {r['dropped']} | "
           f"{'yes' if r['has_mag'] else 'no'} | {trip(r['err_device_dps'])} | {trip(r['err_direct_dps'])} | "
           f"{trip(r['diff_dps'])} | {'yes' if r['agree'] else 'NO'} |")
    md()


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks")
    ap.add_argument("--quick", action="store_true", help="one seed, 120 s walks")
    ap.add_argument("--write-readme", action="store_true", help="replace the README's bench block")
    ap.add_argument("--no-view", action="store_true",
                    help="skip the browser/view benchmark (~80 s) and the 1 kHz live run with the view (~25 s)")
    ap.add_argument("--no-devices", action="store_true", help="skip the emulated-device accuracy table")
    args = ap.parse_args()
    hard_sim_section(quick=args.quick)
    seeds = (1,) if args.quick else (1, 2)
    dur = 120.0 if args.quick else 180.0
    print(f"Simulator: {len(SIM_CONTEXTS)} contexts x {len(seeds)} seeds, {dur:.0f} s walks, +3/-3/+3 deg/s "
          "injected, scored up to the final static period (convergence band 0.2 deg/s; times in s, RMS in deg/s)")
    rows = sim_table(seeds=seeds, duration_s=dur)
    print_sim_table(rows)
    conv = np.array([[r.axes[a]["conv_time_s"] for a in "xyz"] for r in rows])
    rms = np.array([[r.axes[a]["rms_after_conv"] for a in "xyz"] for r in rows])
    nconv = int(np.isnan(conv).sum())
    print(f"worst convergence {np.nanmax(conv):.1f} s (target <= 60), {nconv} axis(es) not converged; "
          f"worst RMS {np.nanmax(rms):.3f} deg/s (target <= 0.10), mean {np.nanmean(rms):.3f}")
    md(f"**Legacy simulator** (the earlier rounds' walks: {len(SIM_CONTEXTS)} contexts x {len(seeds)} seeds, "
       f"{dur:.0f} s, +3/-3/+3 deg/s injected). They open with the device lying still, so the zero-rate update "
       "fixes the biases in about a second: kept to show that case, not as evidence of learning while walking. "
       "Convergence = time after which |error| stays < 0.2 deg/s; RMS after convergence; 3-sigma coverage = "
       "share of epochs after 10 s with |error| <= 3 sigma on all axes.")
    md()
    md("| context | seed | conv x (s) | conv y | conv z | RMS x (deg/s) | RMS y | RMS z | 3-sigma coverage |")
    md("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = [r.axes[a]["conv_time_s"] for a in "xyz"]
        e = [r.axes[a]["rms_after_conv"] for a in "xyz"]
        md(f"| {r.context} | {r.seed} | " + " | ".join(f"{v:.1f}" for v in c) + " | "
           + " | ".join(f"{v:.3f}" for v in e) + f" | {r.coverage:.2f} |")
    md()
    md(f"Worst convergence {np.nanmax(conv):.1f} s (target <= 60 s), worst RMS {np.nanmax(rms):.3f} deg/s "
       f"(target <= 0.10), mean RMS {np.nanmean(rms):.3f} deg/s; {nconv} axis(es) not converged.")
    md()
    mocap_section()
    robustness_section()
    anchors_table()
    speed_table(live=not args.no_view)
    decoder_table()
    if not args.no_devices:
        devices_section()
    if not args.no_view:
        view_section()
    if args.write_readme:
        write_readme_block()


if __name__ == "__main__":
    main()
