"""gyrocal's version, as written into recordings and saved calibrations."""

from __future__ import annotations

__all__ = ["gyrocal_version"]


def gyrocal_version() -> str:
    """The installed distribution's version ("0.1.0" when run from a source tree)."""
    try:
        from importlib.metadata import version

        return version("gyrocal")
    except Exception:  # noqa: BLE001 - not installed as a distribution
        return "0.1.0"
