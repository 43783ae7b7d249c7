"""Where the tests find ``../shared`` (read in place, never copied into the repository)."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
TYREX_ROOT = SHARED_REAL / "tyrex-attitude-smartphones"
MOCAP = TYREX_ROOT / "mocap-truth.json"
needs_mocap = pytest.mark.skipif(not MOCAP.is_file(), reason=f"shared Tyrex data not found at {TYREX_ROOT}")
