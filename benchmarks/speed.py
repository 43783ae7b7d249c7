"""make bench, speed table: the full filter beside VQF (batch and per sample) and imufusion on the same
walk in the same run, as ratios; the first-call cost; the 1 kHz live CPU share.

    python -m benchmarks.speed [--no-live] [--live-s S]

Rates are CPU samples/s (``time.process_time``, best of two) on one core. The cores: ``compiled``
(estimator/_c through estimator/_core.py) and ``python`` (the reference), when the calibrator has the
``core`` switch; the baselines only estimate (VQF: 9-D orientation with its bias estimator; imufusion:
its AHRS plus its gyroscope bias algorithm), so the ratios say what the constraints cost.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TYREX = ROOT.parent / "shared" / "data" / "real" / "tyrex-attitude-smartphones" / "android"
TYREX_WALK = "Thibaud_Nexus5_NoDist_Texting"

__all__ = ["cores", "filter_rates", "baseline_rates", "first_call_cost", "live_share", "speed_section"]


def cores() -> tuple[str, ...]:
    """The calibrator's cores: ('compiled', 'python') once the switch is wired in, else ('default',)."""
    from estimator.calibrator import CalibratorConfig

    if "core" in {f.name for f in dataclasses.fields(CalibratorConfig)}:
        return ("compiled", "python")
    return ("default",)


def _best_cpu(fn, repeat: int = 2) -> float:
    best = math.inf
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return max(best, 1e-9)


def filter_rates(t, g, a, m, repeat: int = 2) -> dict[str, float]:
    """Full filter (all constraints of the default configuration, with the magnetometer when given)."""
    from estimator.calibrator import CalibratorConfig, run_calibrator

    out = {}
    for core in cores():
        cfg = CalibratorConfig() if core == "default" else CalibratorConfig(core=core)
        out[core] = len(t) / _best_cpu(lambda: run_calibrator(t, g, a, m, cfg), repeat)
    return out


def baseline_rates(t, g, a, m, repeat: int = 2) -> dict[str, float]:
    """VQF batch (``updateBatch``), VQF per sample (``update`` in a Python loop), imufusion per sample
    (``Bias.update`` + ``Ahrs.update_no_magnetometer``, the way its Python users call it)."""
    out: dict[str, float] = {}
    dt = float(np.median(np.diff(t)))
    g = np.ascontiguousarray(g, dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    try:
        from vqf import VQF

        def vqf_batch():
            VQF(dt).updateBatch(g, a)

        def vqf_each():
            f = VQF(dt)
            for k in range(len(t)):
                f.update(g[k], a[k])

        out["vqf_batch"] = len(t) / _best_cpu(vqf_batch, repeat)
        out["vqf_per_sample"] = len(t) / _best_cpu(vqf_each, repeat)
    except ImportError:
        pass
    try:
        import imufusion

        gd = np.degrees(g)
        ag = a / 9.80665

        def fusion_each():
            ahrs = imufusion.Ahrs()
            ahrs.set_sample_period(dt)
            bias = imufusion.Bias()
            bias.set_settings(imufusion.BiasSettings(sample_rate=1.0 / dt, stationary_threshold=3.0,
                                                     stationary_period=3.0))
            for k in range(len(t)):
                bias.update(gd[k])
                ahrs.update_no_magnetometer(gd[k] - bias.get_offset(), ag[k])

        out["imufusion_per_sample"] = len(t) / _best_cpu(fusion_each, repeat)
    except ImportError:
        pass
    return out


_FIRST_CALL = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
t1 = time.perf_counter()
from estimator.calibrator import Calibrator, CalibratorConfig
from estimator.sim import simulate_walk
w = simulate_walk("hold", 40.0, 1)
n = 100  # the first second at 100 Hz: the alignment and the first epochs
t2 = time.perf_counter()
cfg = CalibratorConfig() if sys.argv[1] == "default" else CalibratorConfig(core=sys.argv[1])
cal = Calibrator(cfg)
out = cal.push(w.t_s[:n], w.gyro_rad_s[:n], w.accel_m_s2[:n], w.mag_uT[:n])
t3 = time.perf_counter()
print(json.dumps({"import_s": t2 - t1, "first_push_s": t3 - t2, "epochs": len(out),
                  "core_loaded": "estimator._c._gyrocore" in sys.modules}))
"""

_HELP = r"""
import sys, time, io, contextlib
t0 = time.perf_counter()
import app.cli
try:
    with contextlib.redirect_stdout(io.StringIO()):
        app.cli.main(["--help"])
except SystemExit:
    pass
print(time.perf_counter() - t0, "estimator._c._gyrocore" in sys.modules)
"""


def first_call_cost(repeat: int = 3) -> dict:
    """In a fresh interpreter: the calibrator's import, then its construction and the first second of
    samples (the compiled core is loaded there); ``gyrocal --help`` in-process time and whether it
    loads the core. Medians of ``repeat`` runs."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res: dict = {}
    for core in cores():
        runs = [json.loads(subprocess.run([sys.executable, "-c", _FIRST_CALL, core], capture_output=True, text=True,
                                          check=True, cwd=ROOT, env=env).stdout) for _ in range(repeat)]
        res[core] = {k: float(np.median([r[k] for r in runs])) for k in ("import_s", "first_push_s")}
        res[core]["core_loaded"] = runs[0]["core_loaded"]
    helps = []
    for _ in range(repeat):
        s = subprocess.run([sys.executable, "-c", _HELP], capture_output=True, text=True, check=True, cwd=ROOT,
                           env=env).stdout.split()
        helps.append((float(s[0]), s[1] == "True"))
    res["help_s"] = float(np.median([h[0] for h in helps]))
    res["help_loads_core"] = any(h[1] for h in helps)
    return res


def _thread_cpu_s(native_id: int) -> float:
    """CPU time (user + system) of one thread of this process (Linux /proc)."""
    with open(f"/proc/self/task/{native_id}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def live_share(device: str = "emu:icm42688?odr=1000", seconds: float = 20.0, view: bool = True,
               core: str = "default") -> dict:
    """A live run of an emulator at its real rate, the view open: samples/s delivered, drops, and the
    CPU share of the calibrator's thread and of the whole process (one core = 1.0)."""
    from app.pipeline import Pipeline, open_device
    from estimator.calibrator import CalibratorConfig

    src, _ = open_device(device, duration_s=seconds + 10.0)
    pipe = Pipeline(src, config=None if core == "default" else CalibratorConfig(core=core))
    bench_view = None
    if view:
        from app.view import BenchView

        bench_view = BenchView(pipe, port=0)
    pipe.start()
    cal_thread = next(th for th in pipe._threads if th.name == "gyrocal-calibrator")
    time.sleep(3.0)  # past the start (alignment, view connection)
    s0, c0, p0, w0 = pipe.stats.calibrator_samples, _thread_cpu_s(cal_thread.native_id), time.process_time(), \
        time.monotonic()
    time.sleep(seconds)
    s1, c1, p1, w1 = pipe.stats.calibrator_samples, _thread_cpu_s(cal_thread.native_id), time.process_time(), \
        time.monotonic()
    st = pipe.stats
    out = {"device": device, "view": view, "core": core, "samples_per_s": (s1 - s0) / (w1 - w0),
           "calibrator_cpu_share": (c1 - c0) / (w1 - w0), "process_cpu_share": (p1 - p0) / (w1 - w0),
           "calibrator_dropped_batches": st.calibrator_dropped_batches, "dropped_before": st.dropped_before,
           "non_increasing": st.non_increasing, "samples": st.samples, "calibrator_samples": st.calibrator_samples}
    pipe.stop()
    if bench_view is not None:
        bench_view.close()
    return out


def _walks():
    """(label, t, gyro, accel, mag): the 600 s 100 Hz simulated walk and one real Tyrex walk (~200 Hz)."""
    from estimator.sim import simulate_walk

    w = simulate_walk("mixed", 600.0, 7)
    yield "600 s simulated mixed walk, 100 Hz", w.t_s, w.gyro_rad_s, w.accel_m_s2, w.mag_uT
    if (TYREX / TYREX_WALK).is_dir():
        from app.io.tyrex import read_tyrex_android

        r = read_tyrex_android(TYREX / TYREX_WALK)
        yield f"Tyrex {TYREX_WALK}, {r.duration_s:.0f} s at {r.rate_hz:.0f} Hz", r.t_s, r.gyro_rad_s, r.accel_m_s2, \
            r.mag_uT


def speed_section(md=lambda line="": None, live: bool = True, live_s: float = 20.0) -> dict:
    """Print the speed table (and add its Markdown lines through ``md``); returns the figures."""
    figures: dict = {"walks": []}
    md("**Speed** (CPU samples/s on one core of this 2-core machine, measured in the same run on the same walk; "
       "ratio = the full filter's rate over the baseline's. The machine is a shared virtual host: on the same code "
       "the rates of every method have varied by up to 2x between runs, the ratios less):")
    md()
    md("| walk | " + " | ".join(f"gyrocal {c}" for c in cores()) + " | VQF batch | VQF per sample | imufusion per sample "
       "| compiled / VQF batch | compiled / VQF per sample | compiled / imufusion |")
    md("|---" * (len(cores()) + 7) + "|")
    for label, t, g, a, m in _walks():
        f = filter_rates(t, g, a, m)
        b = baseline_rates(t, g, a, m)
        main = f.get("compiled", f.get("default"))
        figures["walks"].append({"walk": label, "n": len(t), **f, **b})
        print(f"\nSpeed on the {label} ({len(t)} samples), CPU samples/s:")
        for k, v in {**{f"gyrocal {c}": f[c] for c in f}, **b}.items():
            print(f"  {k:24s} {v:10.0f}   ({v / (len(t) / (t[-1] - t[0])):.0f}x real time)")
        if "python" in f:
            print(f"  compiled / python      {f['compiled'] / f['python']:10.2f}")
        ratio = {k: main / v for k, v in b.items()}
        print("  gyrocal / " + ", ".join(f"{k} {v:.2f}" for k, v in ratio.items()))

        def cell(k):
            return f"{b[k]:.0f}" if k in b else "-"

        def rcell(k):
            return f"{ratio[k]:.2f}" if k in ratio else "-"

        md(f"| {label} | " + " | ".join(f"{f[c]:.0f}" for c in cores()) + f" | {cell('vqf_batch')} | "
           f"{cell('vqf_per_sample')} | {cell('imufusion_per_sample')} | {rcell('vqf_batch')} | "
           f"{rcell('vqf_per_sample')} | {rcell('imufusion_per_sample')} |")
    md()
    fc = first_call_cost()
    figures["first_call"] = fc
    print("\nFirst call (fresh interpreter, medians of 3): " + "; ".join(
        f"{c}: import {fc[c]['import_s'] * 1e3:.0f} ms, construction + first 1 s of samples "
        f"{fc[c]['first_push_s'] * 1e3:.0f} ms" for c in cores())
          + f"; gyrocal --help {fc['help_s'] * 1e3:.0f} ms (loads the core: {fc['help_loads_core']})")
    md("**First call**: " + "; ".join(
        f"{c} core: calibrator import {fc[c]['import_s'] * 1e3:.0f} ms, construction + first second of samples "
        f"{fc[c]['first_push_s'] * 1e3:.0f} ms" for c in cores())
       + f" (target < 1 s; the C module is built at install, nothing compiles at run time); `gyrocal --help` "
       f"{fc['help_s'] * 1e3:.0f} ms in-process, {'loading' if fc['help_loads_core'] else 'not loading'} the core.")
    md()
    if live:
        figures["live"] = []
        for core in cores():
            r = live_share(seconds=live_s, core=core)
            figures["live"].append(r)
            print(f"\nLive {r['device']} with the view open, {core} core, {live_s:.0f} s: {r['samples_per_s']:.0f} "
                  f"samples/s into the calibrator, calibrator thread {100 * r['calibrator_cpu_share']:.1f} % of one "
                  f"core (target <= 10 %), whole process {100 * r['process_cpu_share']:.1f} %; calibrator batches "
                  f"skipped {r['calibrator_dropped_batches']}, device-side gaps {r['dropped_before']}")
            md(f"**1 kHz live** ({r['device']}, real rate, view open, {core} core, {live_s:.0f} s): "
               f"{r['samples_per_s']:.0f} samples/s through the calibrator; its thread uses "
               f"{100 * r['calibrator_cpu_share']:.1f} % of one core (target <= 10 %), the whole process "
               f"{100 * r['process_cpu_share']:.1f} %; {r['calibrator_dropped_batches']} calibrator batches skipped, "
               f"{r['dropped_before']} samples lost device-side.")
            md()
    return figures


if __name__ == "__main__":  # pragma: no cover - benchmark entry point
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-live", action="store_true")
    ap.add_argument("--live-s", type=float, default=20.0)
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args()
    figs = speed_section(live=not args.no_live, live_s=args.live_s)
    if args.json:
        Path(args.json).write_text(json.dumps(figs, indent=1))
