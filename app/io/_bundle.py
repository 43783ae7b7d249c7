"""A folder or a zip archive of per-sensor files, addressed by base name (Sensor Logger, phyphox).

Errors name the file as ``archive.zip!/member.csv`` for members of an archive.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from drivers.errors import InputFormatError

__all__ = ["Bundle"]


class Bundle:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._zip: zipfile.ZipFile | None = None
        self.members: dict[str, str] = {}  # lower-case relative name -> real name
        if path.is_dir():
            for p in sorted(path.rglob("*")):
                if p.is_file():
                    self.members[str(p.relative_to(path)).replace("\\", "/").lower()] = str(p.relative_to(path))
        else:
            try:
                self._zip = zipfile.ZipFile(path)
            except (zipfile.BadZipFile, OSError) as err:
                raise InputFormatError(path, f"not a readable zip archive: {err}") from None
            for info in self._zip.infolist():
                if not info.is_dir():
                    self.members[info.filename.lower()] = info.filename
            # An archive with a single top folder: address members relative to it.
            tops = {n.split("/", 1)[0] for n in self.members}
            if len(tops) == 1 and all("/" in n for n in self.members):
                top = next(iter(tops)) + "/"
                self.members = {k[len(top):]: v for k, v in self.members.items()}

    @staticmethod
    def open(path: Path) -> Bundle | None:
        """A Bundle when ``path`` is a folder or a zip archive, else None."""
        if path.is_dir() or (path.is_file() and zipfile.is_zipfile(path)):
            try:
                return Bundle(path)
            except InputFormatError:
                return None
        return None

    def find(self, *names: str) -> str | None:
        """First of ``names`` (case-insensitive, relative) present."""
        for n in names:
            if n.lower() in self.members:
                return n.lower()
        return None

    def display(self, name: str) -> Path:
        real = self.members[name]
        if self._zip is None:
            return self.path / real
        return Path(f"{self.path}!/{real}")

    def head(self, name: str, n: int = 4096) -> bytes:
        real = self.members[name]
        if self._zip is None:
            with open(self.path / real, "rb") as f:
                return f.read(n)
        with self._zip.open(real) as f:
            return f.read(n)

    def text(self, name: str) -> str:
        real = self.members[name]
        where = self.display(name)
        try:
            raw = (self.path / real).read_bytes() if self._zip is None else self._zip.read(real)
        except (OSError, KeyError, zipfile.BadZipFile) as err:
            raise InputFormatError(where, f"cannot read: {err}") from None
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise InputFormatError(where, f"not a text file (byte {err.start}: {err.reason})") from None
        return text.replace("\r\n", "\n").replace("\r", "\n")
