"""The cffi builder of ``estimator._c._gyrocore`` (API mode, out of line), used by ``hatch_build.py``
at install time (``make install``: uv builds the project with hatchling). The compiler and its
flags are Python's own (sysconfig, through setuptools), none set by hand.

    python estimator/_c/build.py DIR   builds the module into DIR (a development check)
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODULE = "estimator._c._gyrocore"


def make_ffi():
    import cffi

    ffi = cffi.FFI()
    ffi.cdef((HERE / "gyrocore.h").read_text().split("*/", 1)[1])
    ffi.set_source(MODULE, '#include "gyrocore.h"', sources=[str(HERE / "gyrocore.c")],
                   include_dirs=[str(HERE)], libraries=["m"])
    return ffi


def build(tmpdir: str) -> str:
    """Compile into ``tmpdir``; returns the path of the extension module."""
    return make_ffi().compile(tmpdir=tmpdir, verbose=False)


if __name__ == "__main__":  # pragma: no cover - development helper
    print(build(sys.argv[1] if len(sys.argv) > 1 else "."))
