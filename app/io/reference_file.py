"""Ground-truth gyro-bias files for ``--reference-file`` (validate, compare, the report).

Three kinds, told apart by their content:

- the shared ``mocap-truth.json`` of the Tyrex walks (``{"walks": {NAME: {...}}}``): one walk's
  ``bias_deg_s`` with its 1-sigma ``bias_unc_deg_s`` (the walk's mean in-walk bias from motion
  capture, what its SOURCE.md says to score against). The walk is named by ``walk=`` or taken from
  the input folder's name. Its 20 s windows (``bias_windows_20s``, t in s since the first sample of
  ``gyroscope.txt``) are kept in ``windows_t_s`` / ``windows_bias_rad_s`` for reports, not scored:
  the windows are +-0.1-0.3 deg/s in pockets, wider than the mean's uncertainty;
- a small JSON of one's own: ``{"bias_deg_s": [x, y, z], "sigma_deg_s": [x, y, z]}`` (constant) or
  ``{"t_s": [...], "bias_deg_s": [[x, y, z], ...], "sigma_deg_s": [x, y, z] or [[...], ...]}``
  (a time series; ``bias_rad_s`` / ``sigma_rad_s`` in rad/s instead). ``t_s`` is on the input's time
  base unless ``"time_base": "since_start"`` (s from the input's first sample);
- a CSV in rad/s, the estimates-CSV convention of design.md: header
  ``t,bias_x,bias_y,bias_z[,sigma_x,sigma_y,sigma_z]`` (``t`` on the input's time base; one data row
  = a constant), or ``bias_x,bias_y,bias_z[,sigma_...]`` with exactly one row. ``#`` lines before the
  header are comments.

Anything else raises :class:`InputFormatError` naming the file (and line): one line, exit status 2.
A file that is none of these (e.g. a static recording) is what ``is_bias_reference_file`` says no to.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drivers.errors import InputFormatError

from .tyrex import tyrex_folder

__all__ = ["BiasReference", "ReferenceSource", "open_reference_file", "read_reference_file", "is_bias_reference_file", "tyrex_walk_name",
           "BIAS_MAX_RAD_S"]

DEG = math.pi / 180.0
BIAS_MAX_RAD_S = 0.5  # ~29 deg/s: no MEMS gyro bias is that large; a value above it is in deg/s
TIME_BASES = ("input", "since_start")


@dataclass(frozen=True)
class BiasReference:
    """A ground-truth gyro bias in rad/s: constant (``t_s`` None; bias and sigma (3,)) or a time series
    (``t_s`` (M,), bias (M, 3), sigma (3,) or (M, 3)); ``sigma_rad_s`` is 1 sigma (zeros if not given).
    ``time_base``: "input" (``t_s`` on the input's clock) or "since_start" (s from its first sample)."""

    bias_rad_s: np.ndarray
    sigma_rad_s: np.ndarray
    source: str
    path: str
    t_s: np.ndarray | None = None
    time_base: str = "input"
    walk: str | None = None
    quality: str | None = None
    windows_t_s: np.ndarray | None = None          # mocap: 20 s windows, s since gyroscope.txt's start
    windows_bias_rad_s: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def is_series(self) -> bool:
        return self.t_s is not None

    def times_on_input(self, t0_input: float) -> np.ndarray | None:
        """``t_s`` on the input's time base, given the input's first sample time."""
        if self.t_s is None:
            return None
        return self.t_s + (t0_input if self.time_base == "since_start" else 0.0)

    def mean_bias_rad_s(self) -> np.ndarray:
        b = np.asarray(self.bias_rad_s, float)
        return b if b.ndim == 1 else b.mean(axis=0)

    def mean_sigma_rad_s(self) -> np.ndarray:
        s = np.asarray(self.sigma_rad_s, float)
        return s if s.ndim == 1 else s.mean(axis=0)

    def describe(self) -> str:
        """One line: where the truth comes from and what it is (deg/s)."""
        b, s = self.mean_bias_rad_s() / DEG, self.mean_sigma_rad_s() / DEG
        vals = " / ".join(f"{b[i]:+.3f}+-{s[i]:.3f}" for i in range(3))
        kind = (f"time series of {len(self.t_s)} points, mean" if self.is_series else "constant")
        return f"{self.source}: {kind} {vals} deg/s (1 sigma)"


def tyrex_walk_name(input_path) -> str | None:
    """The walk name of a Tyrex recording path (the folder, or a file inside it), or None."""
    if input_path is None:
        return None
    return tyrex_folder(input_path).name or None


def is_bias_reference_file(path) -> bool:
    """True for a JSON file, or a CSV whose header (after ``#`` lines) has bias_x, bias_y, bias_z: the
    files ``read_reference_file`` reads (a static recording given to --reference-file is not one)."""
    p = Path(path)
    if not p.is_file():
        return False
    try:
        with open(p, encoding="utf-8-sig", errors="replace") as f:
            head = f.read(4096)
    except OSError:
        return False
    body = head.lstrip()
    if p.suffix.lower() == ".json" or body.startswith("{"):
        return True
    for line in head.splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cols = {c.strip().lower() for c in s.split(",")}
        return {"bias_x", "bias_y", "bias_z"} <= cols
    return False


@dataclass(frozen=True)
class ReferenceSource:
    """A parsed reference file: one ``reference`` (small JSON, CSV) or the ``walks`` of a
    mocap-truth.json, from which ``select`` picks one (picklable, for validate's process pool)."""

    path: str
    reference: BiasReference | None = None
    walks: dict | None = None

    def select(self, walk: str | None = None, input_path=None) -> BiasReference:
        """The reference for the input at ``input_path`` (a mocap walk: ``walk``, or the name of the
        input's folder; a small file: itself, and ``walk`` is an error)."""
        p = Path(self.path)
        if self.walks is None:
            if walk is not None:
                raise InputFormatError(p, f"--reference-walk {walk!r} given, but the file has no 'walks' "
                                          "(it is not a mocap-truth.json)")
            assert self.reference is not None
            return self.reference
        return _read_mocap(p, self.walks, walk, input_path)


def open_reference_file(path) -> ReferenceSource:
    """Read and check ``path`` (see the module docstring) without choosing a mocap walk yet."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputFormatError(p, f"cannot read the reference file: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputFormatError(p, "the reference file is not UTF-8 text (expected JSON or CSV)") from None
    if not text.strip():
        raise InputFormatError(p, "the reference file is empty")
    if p.suffix.lower() == ".json" or text.lstrip().startswith(("{", "[")):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as err:
            raise InputFormatError(p, f"not valid JSON: {err.msg} (column {err.colno})", line=err.lineno) from None
        if not isinstance(doc, dict):
            raise InputFormatError(p, "expected a JSON object with bias_deg_s (or a mocap-truth.json with walks)")
        if "walks" in doc:
            if not isinstance(doc["walks"], dict) or not doc["walks"]:
                raise InputFormatError(p, "'walks' must be a non-empty object of walk name -> entry")
            return ReferenceSource(str(p), walks=doc["walks"])
        return ReferenceSource(str(p), reference=_read_small_json(p, doc))
    return ReferenceSource(str(p), reference=_read_csv(p, text))


def read_reference_file(path, *, walk: str | None = None, input_path=None) -> BiasReference:
    """The ground truth in ``path`` (see the module docstring). ``walk`` picks the entry of a
    ``mocap-truth.json`` (default: the name of ``input_path``'s folder); ``input_path`` also puts the
    mocap windows on a Tyrex input's time base (its ``gyroscope.txt``'s first timestamp)."""
    return open_reference_file(path).select(walk, input_path)


# --- JSON -------------------------------------------------------------------------------------------

def _read_mocap(p: Path, walks: dict, walk, input_path) -> BiasReference:
    name = walk if walk is not None else tyrex_walk_name(input_path)
    if name is None:
        raise InputFormatError(p, "a mocap-truth.json holds several walks: name one with --reference-walk NAME")
    if name not in walks:
        how = "--reference-walk" if walk is not None else "the input folder's name"
        raise InputFormatError(p, f"no walk {name!r} (from {how}) among its {len(walks)} walks (e.g. "
                                  f"{sorted(walks)[0]}): name one with --reference-walk NAME")
    e = walks[name]
    if not isinstance(e, dict):
        raise InputFormatError(p, f"walks[{name!r}] is not an object")
    where = f"walks[{name!r}]"
    bias = _triplet(p, e.get("bias_deg_s"), f"{where}.bias_deg_s") * DEG
    if e.get("bias_unc_deg_s") is None:
        raise InputFormatError(p, f"{where} has no bias_unc_deg_s (the truth's 1 sigma)")
    unc = _triplet(p, e.get("bias_unc_deg_s"), f"{where}.bias_unc_deg_s", nonneg=True) * DEG
    win_t = win_b = None
    win = e.get("bias_windows_20s")
    t_gyro0 = _tyrex_gyro_t0(input_path)
    if win is not None:
        arr = _matrix(p, win, f"{where}.bias_windows_20s", 4)
        win_t, win_b = arr[:, 0], arr[:, 1:] * DEG
        if t_gyro0 is not None:
            win_t = win_t + t_gyro0
    q = e.get("quality")
    src = f"{p.name} walk {name}" + (f" (quality {q})" if q else "")
    base = "input" if t_gyro0 is not None else "since gyroscope.txt start"
    return BiasReference(bias_rad_s=bias, sigma_rad_s=unc, source=src, path=str(p), walk=name,
                         quality=str(q) if q is not None else None, windows_t_s=win_t, windows_bias_rad_s=win_b,
                         extra={"windows_time_base": base})


def _tyrex_gyro_t0(input_path) -> float | None:
    """First timestamp of a Tyrex folder's gyroscope.txt (the mocap windows' time origin), or None."""
    if input_path is None:
        return None
    g = tyrex_folder(input_path) / "gyroscope.txt"
    try:
        with open(g, encoding="utf-8") as f:
            return float(f.readline().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _read_small_json(p: Path, doc: dict) -> BiasReference:
    keys_b = [k for k in ("bias_deg_s", "bias_rad_s") if k in doc]
    if len(keys_b) != 1:
        raise InputFormatError(p, "expected exactly one of bias_deg_s or bias_rad_s"
                                  + (" (both given)" if keys_b else " (neither given)"))
    kb = keys_b[0]
    scale_b = DEG if kb.endswith("deg_s") else 1.0
    keys_s = [k for k in ("sigma_deg_s", "sigma_rad_s") if k in doc]
    if len(keys_s) > 1:
        raise InputFormatError(p, "give sigma_deg_s or sigma_rad_s, not both")
    tb = doc.get("time_base", "input")
    if tb not in TIME_BASES:
        raise InputFormatError(p, f"time_base {tb!r}: expected one of {', '.join(TIME_BASES)}")
    t = None
    if "t_s" in doc:
        t = _vector(p, doc["t_s"], "t_s")
        bias = _matrix(p, doc[kb], kb, 3) * scale_b
        if bias.shape[0] != t.size:
            raise InputFormatError(p, f"{kb} has {bias.shape[0]} rows but t_s has {t.size} times")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            raise InputFormatError(p, f"t_s must be strictly increasing: t_s[{bad[0] + 1}] = "
                                      f"{float(t[bad[0] + 1])!r} after {float(t[bad[0]])!r}")
    else:
        bias = _triplet(p, doc[kb], kb) * scale_b
    sigma = np.zeros(3)
    if keys_s:
        ks = keys_s[0]
        scale_s = DEG if ks.endswith("deg_s") else 1.0
        v = doc[ks]
        if t is not None and isinstance(v, list) and v and isinstance(v[0], list):
            sigma = _matrix(p, v, ks, 3, nonneg=True) * scale_s
            if sigma.shape[0] != t.size:
                raise InputFormatError(p, f"{ks} has {sigma.shape[0]} rows but t_s has {t.size} times")
        else:
            sigma = _triplet(p, v, ks, nonneg=True) * scale_s
    _plausible(p, bias, kb if scale_b == 1.0 else None)
    return BiasReference(bias_rad_s=bias, sigma_rad_s=sigma, source=p.name, path=str(p), t_s=t,
                         time_base=tb if t is not None else "input")


def _num(p: Path, v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputFormatError(p, f"{what}: expected a number, got {json.dumps(v)[:40]}")
    x = float(v)
    if not math.isfinite(x):
        raise InputFormatError(p, f"{what}: not a finite number")
    return x


def _triplet(p: Path, v, what: str, nonneg: bool = False) -> np.ndarray:
    if not isinstance(v, list) or len(v) != 3:
        raise InputFormatError(p, f"{what}: expected [x, y, z], got {json.dumps(v)[:60]}")
    out = np.array([_num(p, x, f"{what}[{i}]") for i, x in enumerate(v)])
    if nonneg and (out < 0).any():
        raise InputFormatError(p, f"{what}: a 1-sigma uncertainty cannot be negative")
    return out


def _vector(p: Path, v, what: str) -> np.ndarray:
    if not isinstance(v, list) or not v:
        raise InputFormatError(p, f"{what}: expected a non-empty list of numbers")
    return np.array([_num(p, x, f"{what}[{i}]") for i, x in enumerate(v)])


def _matrix(p: Path, v, what: str, ncol: int, nonneg: bool = False) -> np.ndarray:
    if not isinstance(v, list) or not v:
        raise InputFormatError(p, f"{what}: expected a non-empty list of rows of {ncol} numbers")
    rows = []
    for i, r in enumerate(v):
        if not isinstance(r, list) or len(r) != ncol:
            raise InputFormatError(p, f"{what}[{i}]: expected {ncol} numbers, got {json.dumps(r)[:60]}")
        rows.append([_num(p, x, f"{what}[{i}][{j}]") for j, x in enumerate(r)])
    out = np.array(rows)
    if nonneg and (out < 0).any():
        raise InputFormatError(p, f"{what}: a 1-sigma uncertainty cannot be negative")
    return out


def _plausible(p: Path, bias_rad_s: np.ndarray, what: str | None, line: int | None = None) -> None:
    """A bias above BIAS_MAX_RAD_S where rad/s is expected is a file written in deg/s."""
    if what is None:
        return
    big = np.abs(bias_rad_s) > BIAS_MAX_RAD_S
    if big.any():
        v = float(np.asarray(bias_rad_s)[big][0])
        raise InputFormatError(p, f"{what} {v:g} rad/s ({v / DEG:.0f} deg/s) is not a plausible gyro bias: "
                                  "the values must be in rad/s (were they written in deg/s?)", line=line)


# --- CSV --------------------------------------------------------------------------------------------

_BIAS = ("bias_x", "bias_y", "bias_z")
_SIGMA = ("sigma_x", "sigma_y", "sigma_z")


def _read_csv(p: Path, text: str) -> BiasReference:
    lines = text.splitlines()
    k = 0
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        k += 1
    if k == len(lines):
        raise InputFormatError(p, "no header row (expected t,bias_x,bias_y,bias_z[,sigma_x,sigma_y,sigma_z])")
    header = [c.strip().lower() for c in next(csv.reader([lines[k]]))]
    head_line = k + 1
    missing = [c for c in _BIAS if c not in header]
    if missing:
        raise InputFormatError(p, f"header has no {', '.join(missing)} (expected "
                                  "t,bias_x,bias_y,bias_z[,sigma_x,sigma_y,sigma_z], rad/s)", line=head_line)
    dup = sorted({c for c in header if c and header.count(c) > 1})
    if dup:
        raise InputFormatError(p, f"column {dup[0]} appears twice in the header", line=head_line)
    sig_given = [c for c in _SIGMA if c in header]
    if sig_given and len(sig_given) != 3:
        raise InputFormatError(p, f"header has {', '.join(sig_given)} but not all of sigma_x, sigma_y, sigma_z",
                               line=head_line)
    has_t = "t" in header
    want = (["t"] if has_t else []) + list(_BIAS) + (list(_SIGMA) if sig_given else [])
    idx = [header.index(c) for c in want]
    rows, row_lines = [], []
    for n, line in enumerate(lines[k + 1:], start=k + 2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = next(csv.reader([line]))
        if len(cells) < len(header):
            raise InputFormatError(p, f"row has {len(cells)} cells, the header {len(header)}", line=n)
        vals = []
        for c, i in zip(want, idx):
            s = cells[i].strip()
            try:
                x = float(s)
            except ValueError:
                raise InputFormatError(p, f"{c}: {s[:40]!r} is not a number", line=n) from None
            if not math.isfinite(x):
                raise InputFormatError(p, f"{c}: {s[:40]!r} is not a finite number", line=n)
            if c in _SIGMA and x < 0:
                raise InputFormatError(p, f"{c}: a 1-sigma uncertainty cannot be negative", line=n)
            vals.append(x)
        _plausible(p, np.array(vals[1:4] if has_t else vals[0:3]), "bias", line=n)
        rows.append(vals)
        row_lines.append(n)
    if not rows:
        raise InputFormatError(p, "no data rows after the header", line=head_line)
    a = np.array(rows)
    off = 1 if has_t else 0
    bias, sigma = a[:, off:off + 3], (a[:, off + 3:off + 6] if sig_given else np.zeros_like(a[:, off:off + 3]))
    if not has_t:
        if len(rows) != 1:
            raise InputFormatError(p, f"{len(rows)} rows without a t column: a constant reference has one row "
                                      "(add a t column for a time series)", line=row_lines[1])
        return BiasReference(bias_rad_s=bias[0], sigma_rad_s=sigma[0], source=p.name, path=str(p))
    t = a[:, 0]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise InputFormatError(p, f"t must be strictly increasing ({float(t[bad[0] + 1])!r} after "
                                  f"{float(t[bad[0]])!r})",
                               line=row_lines[bad[0] + 1])
    if len(rows) == 1:
        return BiasReference(bias_rad_s=bias[0], sigma_rad_s=sigma[0], source=p.name, path=str(p))
    return BiasReference(bias_rad_s=bias, sigma_rad_s=sigma, source=p.name, path=str(p), t_s=t)
