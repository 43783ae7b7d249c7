"""Hatchling build hook: compiles the estimator's C core (estimator/_c/gyrocore.c) with cffi when
the project is built, so ``make install`` (uv sync from the lock file) builds it on a fresh machine
with the C compiler Python was built with and its flags; nothing to set by hand.

Editable install (what ``make install`` does): the module is copied next to its sources
(estimator/_c/_gyrocore.*.so, ignored by git). Wheel: it is included in the wheel, which is then
tagged for this interpreter and platform.
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


class CoreBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        root = Path(self.root)
        spec = importlib.util.spec_from_file_location("_gyrocore_build", root / "estimator" / "_c" / "build.py")
        builder = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(builder)
        with tempfile.TemporaryDirectory() as tmp:
            so = Path(builder.build(tmp))
            if version == "editable":
                for old in (root / "estimator" / "_c").glob("_gyrocore.*"):
                    old.unlink()
                shutil.copy2(so, root / "estimator" / "_c" / so.name)
            else:
                keep = Path(tempfile.mkdtemp(prefix="gyrocore-"))
                shutil.copy2(so, keep / so.name)
                build_data["force_include"][str(keep / so.name)] = f"estimator/_c/{so.name}"
                build_data["pure_python"] = False
                build_data["infer_tag"] = True
