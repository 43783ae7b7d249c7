"""A live session put together from parsed command-line arguments: the device's source, the pipeline
and its listeners (estimates CSV, MCAP recorder, the device's saved calibration as the prior), the
Ctrl-C flag the main loop polls, and the summary printed at the end.

Used by ``gyrocal live`` and ``gyrocal record`` (``app.commands``) and by ``app.view.run_view_app``
(live with the view, and the demo); the replay view uses ``StopFlag``. The arguments are those of
``app.commands.args.add_device_arguments`` plus the live options (``estimates``, ``no_prior``,
``inject_gyro_bias_dps``, ``notes``), read with defaults where a command does not have them.
"""

from __future__ import annotations

import math
import signal
import threading

from .estimates import EstimatesCsvWriter
from .listener import ThreadedListener
from .pipeline import Pipeline, open_device

__all__ = ["StopFlag", "build_pipeline", "make_recorder", "summary_lines"]

DEG = math.pi / 180.0


class StopFlag:
    """SIGINT/SIGTERM -> a flag the main loop polls (the pipeline then stops cleanly)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self.event.set())

    def __call__(self) -> bool:
        return self.event.is_set()


def config_overrides(args) -> dict:
    """The ``CalibratorConfig`` fields that the options every command shares set (``--latitude``,
    ``--gyro-noise``); the replay commands add theirs (app.commands.args.config_from_args)."""
    out = {"latitude_deg": float(getattr(args, "latitude", 45.0))}
    if getattr(args, "gyro_noise", None) is not None:
        out["gyro_arw_dps_sqrt_hz"] = float(args.gyro_noise)
    return out


def build_pipeline(args, *, record_path=None):
    """Source + pipeline (+ estimates writer, + recorder) from parsed arguments.

    Returns (pipeline, recorder_or_None, estimates_writer_or_None, sim_meta)."""
    from estimator.calibrator import CalibratorConfig

    source, sim_meta = open_device(args.device, context=args.context, duration_s=args.duration,
                                   seed=getattr(args, "seed", 1))
    config = CalibratorConfig(**config_overrides(args))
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
    """The end-of-run summary: sample and epoch counts, link counters, the final bias per axis."""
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
