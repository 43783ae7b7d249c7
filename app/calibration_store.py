"""Saved calibrations: one JSON file per device in the user's config folder (platformdirs).

A device is identified by its driver, chip and serial number (or USB VID:PID, or, for devices that
report neither, its URI). The saved gyro bias becomes the filter's prior at the next start, with its
sigma grown by the bias random walk over the time since it was saved (``config.gyro_bias_rw_dps_sqrt_s``)
and never below ``min_sigma_dps``: turn-on bias changes between power cycles, so an old calibration is
a starting point, not a fact.

File ``<config>/calibrations/<device id>.json``::

    {"format": "gyrocal-calibration", "version": 1, "device_id": ..., "device": {DeviceInfo fields},
     "saved_at": ISO time, "saved_unix_s": float, "gyrocal": version, "t_s": epoch time,
     "gyro_bias_rad_s": [x, y, z], "gyro_bias_sigma_rad_s": [...], "gyro_scale": [...],
     "published": [bool, bool, bool], "motion": str}

The bias stored excludes any bias injected for testing.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import re
import time
from pathlib import Path
from typing import Any

from drivers.errors import InputFormatError, RecordingError

from .version import gyrocal_version

__all__ = ["CalibrationStore", "device_id"]

DEG = math.pi / 180.0


def device_id(info) -> str:
    """A stable, filesystem-safe id: ``<driver>_<chip>_<serial | vid:pid | uri>``."""
    extra = getattr(info, "extra", {}) or {}
    ident = info.serial
    if not ident and "vendor_id" in extra and "product_id" in extra:
        ident = f"{int(extra['vendor_id']):04x}-{int(extra['product_id']):04x}"
    if not ident:
        ident = info.uri
    raw = f"{info.driver}_{info.chip}_{ident}"
    return re.sub(r"[^A-Za-z0-9._+-]+", "-", raw).strip("-")


class CalibrationStore:
    """Save and load per-device calibrations. ``root`` defaults to platformdirs' user config dir
    for "gyrocal" (``$GYROCAL_CONFIG_DIR`` overrides it)."""

    def __init__(self, root: str | Path | None = None) -> None:
        if root is None:
            root = os.environ.get("GYROCAL_CONFIG_DIR")
        if root is None:
            import platformdirs

            root = platformdirs.user_config_dir("gyrocal", appauthor=False)
        self.root = Path(root) / "calibrations"

    def path_for(self, info) -> Path:
        return self.root / f"{device_id(info)}.json"

    def save(self, info, state, inject_dps=(0.0, 0.0, 0.0)) -> Path:
        """Store ``state``'s bias (minus ``inject_dps``) for the device ``info``; returns the file."""
        bias = [float(b) - float(i) * DEG for b, i in zip(state.gyro_bias_rad_s, inject_dps)]
        doc = {
            "format": "gyrocal-calibration", "version": 1, "device_id": device_id(info),
            "device": json.loads(json.dumps(dataclasses.asdict(info), default=str)),
            "saved_at": _dt.datetime.now().isoformat(timespec="seconds"), "saved_unix_s": time.time(),
            "gyrocal": gyrocal_version(), "t_s": float(state.t_s),
            "gyro_bias_rad_s": bias,
            "gyro_bias_sigma_rad_s": [float(v) for v in state.gyro_bias_sigma_rad_s],
            "gyro_scale": [float(v) for v in state.gyro_scale],
            "published": [bool(v) for v in state.published], "motion": state.motion,
        }
        path = self.path_for(info)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
            os.replace(tmp, path)  # never leave a half-written calibration
        except OSError as err:
            raise RecordingError(f"{path}: cannot save calibration ({err.strerror or err})") from err
        return path

    def load(self, info) -> dict[str, Any] | None:
        """The saved calibration of ``info``, or None. A damaged file raises InputFormatError."""
        path = self.path_for(info)
        if not path.exists():
            return None
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise InputFormatError(path, f"not a readable calibration ({err})") from err
        if not isinstance(doc, dict) or doc.get("format") != "gyrocal-calibration":
            raise InputFormatError(path, "not a gyrocal calibration (format field)")
        for key in ("gyro_bias_rad_s", "gyro_bias_sigma_rad_s"):
            v = doc.get(key)
            if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) and math.isfinite(x)
                                                                for x in v)):
                raise InputFormatError(path, f"{key}: expected 3 finite numbers")
        return doc

    def prior(self, info, config, *, now_unix_s: float | None = None,
              min_sigma_dps: float = 0.05) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """(bias rad/s, sigma rad/s) to start the filter from, or None when nothing is saved."""
        doc = self.load(info)
        if doc is None:
            return None
        age = max(0.0, (now_unix_s if now_unix_s is not None else time.time()) - float(doc.get("saved_unix_s", 0)))
        rw = config.gyro_bias_rw_dps_sqrt_s * DEG * math.sqrt(age)
        floor = min_sigma_dps * DEG
        sig = tuple(max(floor, math.hypot(float(s), rw)) for s in doc["gyro_bias_sigma_rad_s"])
        return tuple(float(b) for b in doc["gyro_bias_rad_s"]), sig

    def apply_prior(self, config, info):
        """``config`` with the saved calibration of ``info`` (an opened device's) as its gyro-bias
        prior; ``config`` itself when nothing is saved."""
        p = self.prior(info, config)
        if p is None:
            return config
        return dataclasses.replace(config, prior_gyro_bias_rad_s=p[0], prior_gyro_bias_sigma_rad_s=p[1])
