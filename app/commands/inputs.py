"""What the commands read: an input recording (``load_input``) and its static reference
(``resolve_reference``: a START:END span, the period marked in the view, the detected final
quasi-static period, the static periods of other recordings, or a ground-truth file), for validate
and compare."""

from __future__ import annotations

import math

import numpy as np

from drivers.errors import GyrocalError

__all__ = ["load_input", "reference_from", "reference_from_files", "resolve_reference", "STATIC_THROUGHOUT_S"]

DEG = math.pi / 180.0
STATIC_THROUGHOUT_S = 5.0  # a final reference period starting this close to the start covers it all


def load_input(path: str):
    """The recording at ``path``: a gyrocal MCAP recording, or anything ``app.io`` reads."""
    from ..io import load_recording

    if str(path).lower().endswith(".mcap"):
        try:
            from ..recorder import read_recording_mcap
        except ImportError as err:  # pragma: no cover - recorder not installed
            raise GyrocalError(f"{path}: MCAP support unavailable ({err})") from err
        return read_recording_mcap(path)
    return load_recording(path)


def reference_from(rec, span_s=None, path=""):
    from estimator.reference import detect_static_periods, final_reference_period, reference_bias

    t0 = float(rec.t_s[0])
    if span_s is not None:
        a, b = t0 + span_s[0], t0 + span_s[1]
        if b > rec.t_s[-1] + 1e-9 or a < t0:
            raise GyrocalError(f"{path}: reference {span_s[0]}:{span_s[1]} s is outside the recording "
                               f"(0:{rec.duration_s:.1f} s)")
        periods = [(a, b)]
    elif (rec.meta or {}).get("marked_reference_s") is not None:  # marked in the view while recording
        a, b = rec.meta["marked_reference_s"]
        periods = [(max(float(a), t0), min(float(b), float(rec.t_s[-1])))]
    else:
        p = final_reference_period(rec.t_s, rec.gyro_rad_s, rec.accel_m_s2)
        periods = [p] if p is not None else []
    return periods, (lambda a, b: reference_bias(rec.t_s, rec.gyro_rad_s, a, b)), detect_static_periods


def reference_from_files(files) -> tuple[np.ndarray, str]:
    """Mean gyro over the static periods of each file, averaged over the files (rad/s), and a label."""
    from estimator.reference import detect_static_periods, reference_bias

    means = []
    for f in files:
        ref_rec = load_input(f)
        periods = detect_static_periods(ref_rec.t_s, ref_rec.gyro_rad_s, ref_rec.accel_m_s2)
        if not periods:
            raise GyrocalError(f"{f}: no static period found for a reference")
        means.append(np.mean([reference_bias(ref_rec.t_s, ref_rec.gyro_rad_s, a, b)[0] for a, b in periods],
                             axis=0))
    return np.mean(means, axis=0), "static periods of " + " + ".join(str(f) for f in files)


def resolve_reference(rec, path, span_s=None, ref_files=None, inject_dps=None, *, file_ref=None, truth=None):
    """(reference rad/s incl. any injected bias, end of the scored span, description, reference period
    on the input's time base or None). ``file_ref`` = a precomputed reference_from_files() result;
    ``truth`` = a ground truth (``app.io.reference_file.BiasReference``): its mean, the whole input scored."""
    inj = np.asarray(inject_dps or (0.0, 0.0, 0.0), float) * DEG
    if truth is not None:
        return truth.mean_bias_rad_s() + inj, float(rec.t_s[-1]), truth.describe(), None
    if ref_files or file_ref is not None:
        ref, desc = file_ref if file_ref is not None else reference_from_files(ref_files)
        return ref + inj, float(rec.t_s[-1]), desc, None
    periods, ref_of, _ = reference_from(rec, span_s, path)
    if not periods:
        raise GyrocalError(f"{path}: no quasi-static reference period found at the end; "
                           "give one with --reference START:END or --reference-file F")
    a, b = periods[0]
    desc = f"{a - rec.t_s[0]:.1f}-{b - rec.t_s[0]:.1f} s"
    if span_s is None and (rec.meta or {}).get("marked_reference_s") is not None:
        desc += " (marked in the view)"
    t_end = a
    if span_s is None and a - rec.t_s[0] < STATIC_THROUGHOUT_S:
        # Static from (almost) the start: nothing precedes the reference; score the whole recording
        # against it, as a static calibration recording is checked.
        t_end = float(rec.t_s[-1])
        desc += " (static throughout: scored over the whole recording)"
    return ref_of(a, b)[0] + inj, t_end, desc, (a, b)
