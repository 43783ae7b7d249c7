"""gyrocal convert IN OUT: between the gyrocal CSV, gyrocal MCAP recordings and (as input) any supported
published format. The output format follows OUT's suffix (.csv or .mcap); values are copied exactly."""

from __future__ import annotations

import argparse
from pathlib import Path

from drivers.errors import GyrocalError

from .inputs import load_input


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="gyrocal CSV, gyrocal MCAP, or a supported published format")
    p.add_argument("output", help="OUT.csv (gyrocal CSV) or OUT.mcap (gyrocal recording)")


def run(args) -> int:
    out = Path(args.output)
    suffix = out.suffix.lower()
    if suffix not in (".csv", ".mcap"):
        raise GyrocalError(f"{out}: the output must end in .csv or .mcap")
    if out.resolve() == Path(args.input).resolve():
        raise GyrocalError(f"{out}: the output would overwrite the input")
    rec = load_input(args.input)
    try:
        if suffix == ".csv":
            from ..io.gyrocal_csv import write_gyrocal_csv

            meta = {k: v for k, v in rec.meta.items() if isinstance(v, (str, int, float))}
            write_gyrocal_csv(out, rec.t_s, rec.gyro_rad_s, rec.accel_m_s2, rec.mag_uT, rec.temp_C, meta)
        else:
            from ..recorder import write_recording_mcap

            write_recording_mcap(out, rec)
    except OSError as err:
        raise GyrocalError(f"{out}: cannot write ({err.strerror or err})") from err
    print(f"{args.input} -> {out}: {len(rec)} samples, {rec.duration_s:.1f} s")
    return 0
