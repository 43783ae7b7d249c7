"""The compiled core (estimator/_c/gyrocore.c through cffi): thin, allocation-light wrappers with the
same inputs and outputs as the Python reference they replace, selected by
``CalibratorConfig(core="compiled" | "python")``:

- ``mechanize``: the per-sample loop of ``Calibrator._mechanize`` (strapdown, epoch integrals,
  earth-rate turn, normalisation, Coriolis), bit-for-bit the Python's floating-point operations;
- ``propagate``: ``sym(Phi P Phi^T + diag(Q))`` of ``Calibrator._propagate``, visiting only the
  non-zeros of Phi (identity plus a few 3x3 blocks);
- ``update``: the gain, NIS gate and covariance update of ``ErrorStateFilter.update`` with the
  Schmidt consider states, visiting only the non-zeros of H.

The module is built at install time (``hatch_build.py``). Importing this file does not load it:
``load()`` does, on first use, so ``gyrocal --help`` does not pay for it (it costs a few ms).
Pure: no I/O besides loading the extension module, no globals written after loading.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CORES", "load", "available", "mechanize", "propagate", "update"]

CORES = ("compiled", "python")
_ffi = None
_lib = None


def load():
    """The cffi (ffi, lib) pair; a clear error when the module was not built."""
    global _ffi, _lib
    if _lib is None:
        try:
            from ._c._gyrocore import ffi, lib
        except ImportError as e:
            raise RuntimeError(
                "the estimator's compiled core is not built (estimator/_c/_gyrocore*.so): run `make install` "
                "(after deleting it: `.tools/bin/uv sync --frozen --all-extras --reinstall-package gyrocal`), "
                f"or use CalibratorConfig(core='python') ({e})") from None
        _ffi, _lib = ffi, lib
    return _ffi, _lib


def available() -> bool:
    try:
        load()
    except RuntimeError:
        return False
    return True


def _dptr(a: np.ndarray):
    return _ffi.from_buffer("double[]", a)


def mechanize(blk: np.ndarray, bg, sg, ba, sa, w_ie_n, g: float, nominal_dt: float, scale_g: bool,
              scale_a: bool, q_nb, v_n, r_n, last_t: float):
    """One epoch's strapdown over ``blk`` (rows t, gyro 3, accel 3, mag 3).

    Returns (q_nb, v_n, r_n, last_t, C, Cw, Cf, fn, T, yaw, v_end, mag_row, q_at_mag, gaps): the new
    attitude (tuple), velocity and position (lists; velocity with the epoch's Coriolis), the last
    sample time, the epoch integrals (3x3 arrays, fn (3,)), their duration, the yaw integral, the
    velocity before Coriolis (for the window statistics), the index of the last row with a
    magnetometer reading (-1: none) and the attitude then, and the gaps' dt in order."""
    if _lib is None:
        load()
    blk = np.ascontiguousarray(blk, dtype=float)
    n = blk.shape[0]
    if blk.ndim != 2 or blk.shape[1] != 10:
        raise ValueError("mechanize: blk must be (n, 10)")
    par = np.empty(19)
    par[0:3] = bg
    par[3:6] = sg
    par[6:9] = ba
    par[9:12] = sa
    par[12:15] = w_ie_n
    par[15] = g
    par[16] = nominal_dt
    par[17] = 1.0 if scale_g else 0.0
    par[18] = 1.0 if scale_a else 0.0
    st = np.empty(11)
    st[0:4] = q_nb
    st[4:7] = v_n
    st[7:10] = r_n
    st[10] = last_t
    out = np.empty(40)
    gaps = np.empty(max(n, 1))
    n_gaps = _lib.gc_mechanize(_dptr(blk), n, _dptr(par), _dptr(st), _dptr(out), _dptr(gaps))
    s = st.tolist()
    o = out.tolist()
    mag_row = int(o[35])
    return ((s[0], s[1], s[2], s[3]), s[4:7], s[7:10], s[10],
            out[0:9].reshape(3, 3), out[9:18].reshape(3, 3), out[18:27].reshape(3, 3), out[27:30],
            o[30], o[31], (o[32], o[33], o[34]), mag_row,
            (o[36], o[37], o[38], o[39]) if mag_row >= 0 else None, gaps[:n_gaps].tolist())


def propagate(P: np.ndarray, Phi: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """A new ``0.5 (A + A^T)`` with ``A = Phi P Phi^T + diag(Q)``."""
    if _lib is None:
        load()
    n = P.shape[0]
    P = np.ascontiguousarray(P, dtype=float)
    Phi = np.ascontiguousarray(Phi, dtype=float)
    Q = np.ascontiguousarray(Q, dtype=float)
    if P.shape != (n, n) or Phi.shape != (n, n) or Q.shape != (n,):
        raise ValueError("propagate: P and Phi must be (n, n), Q (n,)")
    out = np.empty((n, n))
    work = np.empty(2 * n * n)
    idx = np.empty(n * n, dtype=np.intc)
    cnt = np.empty(n, dtype=np.intc)
    _lib.gc_propagate(_dptr(P), _dptr(Phi), _dptr(Q), n, _dptr(out), _dptr(work),
                      _ffi.from_buffer("int[]", idx), _ffi.from_buffer("int[]", cnt))
    return out


def update(P: np.ndarray, H: np.ndarray, R, z, consider: np.ndarray, gate: bool, limit: float):
    """The Kalman update of ``ErrorStateFilter.update``.

    Returns (status, nis, S_diag, dx, P_new): status 0 accepted (dx, P_new arrays), 1 singular
    innovation covariance (nis = inf), 2 refused by the gate (dx, P_new None); S_diag a tuple."""
    if _lib is None:
        load()
    n = P.shape[0]
    z = np.ascontiguousarray(z, dtype=float).reshape(-1)
    m = z.shape[0]
    H = np.ascontiguousarray(H, dtype=float)
    R = np.ascontiguousarray(R, dtype=float)
    P = np.ascontiguousarray(P, dtype=float)
    if H.shape != (m, n) or m > n:
        raise ValueError(f"update: H must be ({m}, {n})")
    r_full = R.ndim == 2
    if R.shape != ((m, m) if r_full else (m,)):
        raise ValueError(f"update: R must be ({m},) or ({m}, {m})")
    cons = np.ascontiguousarray(consider, dtype=np.bool_).view(np.uint8)
    P_new = np.empty((n, n))
    dx = np.empty(n)
    s_diag = np.empty(m)
    nis = _ffi.new("double *")
    work = np.empty(2 * n * m + 2 * m * m + m)
    hidx = np.empty(m * n, dtype=np.intc)
    hcnt = np.empty(m, dtype=np.intc)
    status = _lib.gc_update(_dptr(P), n, _dptr(H), m, _dptr(R), 1 if r_full else 0, _dptr(z),
                            _ffi.from_buffer("unsigned char[]", cons), 1 if gate else 0, float(limit),
                            _dptr(P_new), _dptr(dx), _dptr(s_diag), nis, _dptr(work),
                            _ffi.from_buffer("int[]", hidx), _ffi.from_buffer("int[]", hcnt))
    if status != 0:
        return status, float(nis[0]), tuple(s_diag.tolist()), None, None
    return 0, float(nis[0]), tuple(s_diag.tolist()), dx, P_new
