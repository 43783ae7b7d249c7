"""Builds and runs the reference firmware's C unit tests with the system compiler (make test)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

C_DIR = Path(__file__).resolve().parents[1] / "firmware_bridge" / "c"


@pytest.mark.skipif(shutil.which("cc") is None or shutil.which("make") is None,
                    reason="needs cc and make")
def test_c_unit_tests_pass_against_the_shared_vectors():
    proc = subprocess.run(["make", "-s", "-C", str(C_DIR), "test"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "all C tests passed" in proc.stdout


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_cross_target_names_the_missing_compiler():
    missing = "arm-none-eabi-gcc-not-installed-here"
    proc = subprocess.run(["make", "-s", "-C", str(C_DIR), "cross", f"ARM_CC={missing}"],
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "MAKEFLAGS": ""})
    assert proc.returncode != 0
    assert f"{missing} not found" in proc.stderr and "gcc-arm-none-eabi" in proc.stderr
