"""Drivers: transports move bytes, devices decode registers/reports, sources yield ImuSamples."""

from .errors import DeviceError, GyrocalError
from .sample import ImuSample

__all__ = ["ImuSample", "GyrocalError", "DeviceError"]
