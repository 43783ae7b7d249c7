"""Fast, strict parsing of a delimited text table with one header row (numpy's C parser).

Shared by the gyrocal CSV reader and the CSV importers. ``#`` lines before the header become
metadata (``# key: value``); blank and ``#`` lines after it are skipped but line numbers stay those of
the file, so every error names the 1-based line. Only when the fast parse fails does a line-by-line
pass run, to find the offending row.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError

__all__ = ["CsvTable", "read_table", "read_text", "header_cells"]

_EMPTY = {",": re.compile(r"(^|,)[ \t]*(?=,|$)", re.M), ";": re.compile(r"(^|;)[ \t]*(?=;|$)", re.M),
          "\t": re.compile(r"(^|\t)[ ]*(?=\t|$)", re.M)}


def header_cells(head: bytes) -> list[str]:
    """Cells of the first non-blank, non-``#`` line of a file's first bytes (for format sniffing):
    split on the most frequent of , ; tab, stripped of blanks and quotes."""
    text = head.decode("utf-8-sig", errors="replace").replace("\r\n", "\n").replace("\r", "\n")
    for line in text.split("\n"):
        s = line.strip()
        if s and not s.startswith("#"):
            delim = max((",", ";", "\t"), key=s.count)
            return [c.strip().strip('"') for c in s.split(delim)]
    return []


def read_text(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputFormatError(path, f"not a text file (byte {err.start}: {err.reason})") from None
    except OSError as err:
        raise InputFormatError(path, f"cannot read: {err.strerror or err}") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


@dataclass
class CsvTable:
    path: Path
    header: list[str]  # stripped cell texts, original case
    header_line: int  # 1-based
    rows: list[str]
    lines: np.ndarray  # 1-based file line of each row
    delimiter: str
    meta: dict[str, Any] = field(default_factory=dict)

    def index(self) -> dict[str, int]:
        """Lower-cased header name -> first column index."""
        out: dict[str, int] = {}
        for j, name in enumerate(self.header):
            out.setdefault(name.lower(), j)
        return out

    def columns(self, use: list[int]) -> np.ndarray:
        """Float array (N, len(use)) of those columns; empty cells are NaN; other columns unparsed."""
        d = self.delimiter
        data = None
        for fill in (self._fill_fast, self._fill_regex):
            try:
                data = np.loadtxt(io.StringIO(fill()), delimiter=d, usecols=use, dtype=float, ndmin=2)
                break
            except ValueError:
                continue
        if data is None or data.shape[0] != len(self.rows) or {
            len(r.split(d)) for r in (self.rows[0], self.rows[-1])
        } != {len(self.header)}:
            self._find_bad_cell(use)
        return data

    def _fill_fast(self) -> str:
        d = self.delimiter
        text = "\n" + "\n".join(self.rows) + "\n"
        dd = d + d
        if dd in text:
            text = text.replace(dd, d + "nan" + d).replace(dd, d + "nan" + d)
        if "\n" + d in text:
            text = text.replace("\n" + d, "\nnan" + d)
        if d + "\n" in text:
            text = text.replace(d + "\n", d + "nan\n")
        return text

    def _fill_regex(self) -> str:
        return _EMPTY[self.delimiter].sub(r"\1nan", "\n".join(self.rows))

    def _find_bad_cell(self, use: list[int]) -> None:
        d = self.delimiter
        for row, line_no in zip(self.rows, self.lines):
            cells = row.split(d)
            if len(cells) != len(self.header):
                raise InputFormatError(
                    self.path, f"row has {len(cells)} fields, the header has {len(self.header)}", line=int(line_no)
                )
            for j in use:
                cell = cells[j].strip()
                if cell == "":
                    continue
                try:
                    float(cell)
                except ValueError:
                    raise InputFormatError(
                        self.path, f"non-numeric value {cell[:40]!r} in column {self.header[j]}", line=int(line_no)
                    ) from None
        raise InputFormatError(self.path, "cannot parse the data rows")


def _parse_meta(line: str, meta: dict[str, Any]) -> None:
    key, sep, value = line.lstrip("#").strip().partition(":")
    if sep and key.strip():
        meta[key.strip()] = value.strip()


def read_table(path: Path, delimiter: str | None = ",", text: str | None = None) -> CsvTable:
    """Header row and data rows of a delimited file. ``delimiter=None`` picks , ; or tab from the header."""
    text = read_text(path) if text is None else text
    all_lines = text.split("\n")
    meta: dict[str, Any] = {}
    h = None
    for i, line in enumerate(all_lines):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            _parse_meta(s, meta)
            continue
        h = i
        break
    if h is None:
        raise InputFormatError(path, "no header row")
    head = all_lines[h]
    if delimiter is None:
        counts = {d: head.count(d) for d in (",", ";", "\t")}
        delimiter = max(counts, key=counts.get)
    header = [c.strip().strip('"') for c in head.split(delimiter)]
    body = all_lines[h + 1 :]
    while body and not body[-1].strip():
        body.pop()
    rest = "\n".join(body)
    if "#" in rest or "\n\n" in rest or (body and not body[0].strip()) or "\n " in rest or "\n\t" in rest:
        keep = [i for i, ln in enumerate(body) if ln.strip() and not ln.lstrip().startswith("#")]
        rows = [body[i] for i in keep]
        lines = np.asarray(keep, dtype=np.int64) + h + 2
    else:  # the usual case: no blank or comment lines among the rows
        rows = body
        lines = np.arange(h + 2, h + 2 + len(body), dtype=np.int64)
    if not rows:
        raise InputFormatError(path, "no data rows after the header", line=h + 1)
    return CsvTable(path, header, h + 1, rows, lines, delimiter, meta)
