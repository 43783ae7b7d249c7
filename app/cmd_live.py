"""gyrocal live --device URI [--duration S] [--headless] [--estimates OUT.csv] [--record OUT.mcap] ...

Headless: source -> calibrator -> estimates CSV (and recording), then a summary. Otherwise the same
pipeline plus the viser bench view (``app.view``) on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import math
import signal
import threading


from .cmd_replay import dps_triplet
from .pipeline import EstimatesCsvWriter, Pipeline, ThreadedListener, open_device

DEG = math.pi / 180.0


def add_device_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--device", required=True, metavar="URI",
                   help="serial:PORT[?...], i2c:BUS:CHIP[+MAG][@ADDR], hid:NAME|VID:PID or emu:NAME")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--context", default="mixed",
                   help="emulators: the simulated walk (hold, ear, dangling, pocket, backpack, mixed, bench); "
                        "also the recording's context label")
    p.add_argument("--seed", type=int, default=1, help="emulators: simulator seed")
    from .cmd_replay import add_latitude_argument

    add_latitude_argument(p)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_arguments(p)
    p.add_argument("--headless", action="store_true", help="no view: print a summary at the end")
    p.add_argument("--estimates", metavar="OUT.csv", help="write the bias estimates (rad/s) per epoch")
    p.add_argument("--record", metavar="OUT.mcap", help="record to this MCAP file")
    p.add_argument("--notes", default="", help="free text stored in the recording's metadata")
    p.add_argument("--inject-gyro-bias-dps", metavar="X,Y,Z", type=dps_triplet,
                   help="add this bias (deg/s) to the gyro given to the calibrator")
    p.add_argument("--port", type=int, default=8080, help="view port (0 = a free one)")
    p.add_argument("--host", default="127.0.0.1", help="view address (default loopback only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--no-prior", action="store_true", help="do not start from this device's saved calibration")


class _StopFlag:
    """SIGINT/SIGTERM -> a flag the main loop polls (the pipeline then stops cleanly)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self.event.set())

    def __call__(self) -> bool:
        return self.event.is_set()


def build_pipeline(args, *, record_path=None):
    """Source + pipeline (+ estimates writer, + recorder) from parsed arguments.

    Returns (pipeline, recorder_or_None, estimates_writer_or_None, sim_meta)."""
    from estimator.calibrator import CalibratorConfig

    source, sim_meta = open_device(args.device, context=args.context, duration_s=args.duration,
                                   seed=getattr(args, "seed", 1))
    config = CalibratorConfig(latitude_deg=float(getattr(args, "latitude", 45.0)))
    configure = None if getattr(args, "no_prior", True) else _with_prior
    inject = getattr(args, "inject_gyro_bias_dps", None)
    pipe = Pipeline(source, config=config, inject_gyro_bias_dps=inject, configure=configure)
    est = None
    if getattr(args, "estimates", None):
        est = EstimatesCsvWriter(args.estimates)
        pipe.add_listener(ThreadedListener(est, "estimates"))
    rec = None
    if record_path is not None:
        rec = make_recorder(record_path, pipe, args, sim_meta)
    return pipe, rec, est, sim_meta


def _with_prior(config, info):
    from .calibration_store import CalibrationStore

    new = CalibrationStore().apply_prior(config, info)
    if new is not config:
        b = [f"{v / DEG:+.3f}" for v in new.prior_gyro_bias_rad_s]
        print(f"live: starting from the saved calibration of this device (bias {', '.join(b)} deg/s)", flush=True)
    return new


def make_recorder(path, pipe: Pipeline, args, sim_meta):
    from .recorder import McapRecorder

    meta = {"injected_gyro_bias_dps": list(pipe.inject_gyro_bias_dps), "context": args.context,
            "device_uri": args.device, "notes": getattr(args, "notes", "") or ""}
    if sim_meta:
        meta["simulation"] = sim_meta
    rec = McapRecorder(path, device_info=pipe.source.info, metadata=meta, source=pipe.source)
    pipe.add_listener(ThreadedListener(rec, "recorder"))
    return rec


def summary_lines(pipe: Pipeline) -> list[str]:
    st, src = pipe.stats, pipe.source
    s = pipe.last_state
    lines = [f"{pipe.source.info.uri}: {st.samples} samples in {st.elapsed_s:.1f} s "
             f"({st.samples_per_s:.1f} samples/s), {st.epochs} epochs"]
    ls = src.stats
    lines.append(f"link: dropped {max(ls.dropped_samples, st.dropped_before)}"
                 f" samples, CRC errors {ls.crc_errors}, framing errors {ls.framing_errors}, "
                 f"FIFO overflows {ls.fifo_overflows}, reconnects {ls.reconnects}, "
                 f"calibrator-skipped batches {st.calibrator_dropped_batches}")
    if s is None:
        lines.append("no calibrator output (too little data)")
        return lines
    inj = pipe.inject_gyro_bias_dps
    lines.append(f"final epoch t = {s.t_s:.2f} s, motion {s.motion}")
    lines.append("axis   bias (deg/s)   sigma (deg/s)   status")
    for i, ax in enumerate("xyz"):
        status = "calibrated" if s.published[i] else "not yet calibrated"
        lines.append(f"  {ax}   {s.gyro_bias_rad_s[i] / DEG - inj[i]:+10.4f}   "
                     f"{s.gyro_bias_sigma_rad_s[i] / DEG:10.4f}      {status}")
    if any(inj):
        lines.append(f"(bias shown without the injected {inj[0]:g},{inj[1]:g},{inj[2]:g} deg/s)")
    return lines


def run_headless(args) -> int:
    pipe, rec, est, _ = build_pipeline(args, record_path=args.record)
    stop = _StopFlag()
    pipe.start()
    print(f"live: {pipe.source.info.uri} ({pipe.source.info.chip}) running"
          + (f", recording to {rec.path}" if rec else ""), flush=True)
    pipe.run_for(args.duration, stop)
    for line in summary_lines(pipe):
        print(line)
    if est is not None:
        print(f"estimates: {est.rows} rows -> {args.estimates}")
    if rec is not None:
        if rec.error is not None:
            raise rec.error
        print(f"recording: {rec.samples_written} samples -> {rec.path}")
    return 0


def run(args) -> int:
    if args.headless:
        return run_headless(args)
    from .view import run_view_app

    return run_view_app(args)
