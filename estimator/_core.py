"""The compiled core (estimator/_c/gyrocore.c through cffi): thin, allocation-light wrappers with the
same inputs and outputs as the Python reference they replace, selected by
``CalibratorConfig(core="compiled" | "python")``:

- ``mechanize``: the per-sample loop of ``Calibrator._mechanize`` (strapdown, epoch integrals,
  earth-rate turn, normalisation, Coriolis), bit-for-bit the Python's floating-point operations;
- ``propagate``: ``sym(Phi P Phi^T + diag(Q))`` of ``Calibrator._propagate``, visiting only the
  non-zeros of Phi (identity plus a few 3x3 blocks);
- ``update``: the gain, NIS gate and covariance update of ``ErrorStateFilter.update`` with the
  Schmidt consider states, visiting only the non-zeros of H;
- the same with their buffers allocated once, for the calibrator's per-epoch calls: ``Workspace``
  (``epochs``: ``Calibrator._drain``'s epoch cutting and mechanization of every output epoch up to the
  next filter epoch in one call; ``propagate_epoch``), ``UpdateWorkspace`` and ``MotionWorkspace``
  (``MotionDetector``'s steps around its FFT).

The module is built at install time (``hatch_build.py``). Importing this file does not load it:
``load()`` does, on first use, so ``gyrocal --help`` does not pay for it (it costs a few ms).
Pure: no I/O besides loading the extension module, no globals written after loading.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CORES", "load", "available", "mechanize", "propagate", "update", "Workspace", "UpdateWorkspace",
           "MotionWorkspace"]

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
    """The Kalman update of ``ErrorStateFilter.update``, with buffers of its own for this call (a
    filter keeps an ``UpdateWorkspace``).

    Returns (status, nis, S_diag, dx, P_new): status 0 accepted (dx, P_new arrays), 1 singular
    innovation covariance (nis = inf), 2 refused by the gate (dx, P_new None); S_diag a tuple."""
    return UpdateWorkspace(P.shape[0]).update(P, H, R, z, np.ascontiguousarray(consider, dtype=np.bool_), gate,
                                               limit)


class Workspace:
    """One calibrator's preallocated buffers and their cffi pointers, for the per-epoch calls
    (``epoch``, ``propagate_epoch``): the functions above allocate theirs on every call, which cost
    more than the C they wrap. Not shared between calibrators.

    ``acc`` holds the integrals of the current filter epoch (C[9] W[9] F[9] fn[3] T yaw), summed in C
    epoch by epoch exactly as the Python core sums its ``_Epoch``s."""

    def __init__(self, n_states: int, lay, Qrate: np.ndarray, par_const) -> None:
        self.n = n_states
        self.par = np.empty(19)
        self.par[12:19] = par_const  # w_ie_n (3), g, nominal_dt, scale_g, scale_a
        self.st = np.empty(11)
        self.out = np.empty(40)
        self.gaps = np.empty(256)
        self.acc = np.zeros(32)
        self.ep = np.empty((8, 13))  # gc_epochs' per-epoch results
        self.ctl = np.zeros(3, dtype=np.intc)  # gc_epochs' first, the store's end, the number of gaps
        self.mag = np.empty(5)
        self.first = True  # the next epoch starts a filter epoch: acc = its integrals
        self.lay = np.array(lay, dtype=np.intc)
        self.prm = np.zeros(34)
        self.prm[0:3] = par_const[0:3]  # w_ie_n
        self.Qrate = np.ascontiguousarray(Qrate, dtype=float).copy()
        self.Phi = np.empty((n_states, n_states))
        self.Q = np.empty(n_states)
        self.work = np.empty(2 * n_states * n_states)
        self.idx = np.empty(n_states * n_states, dtype=np.intc)
        self.cnt = np.empty(n_states, dtype=np.intc)
        self._pointers()

    def _pointers(self) -> None:
        """The cffi pointers of the buffers and numpy views of ``acc`` (rebuilt after unpickling)."""
        self._ffi, self._lib = load()
        fb = self._ffi.from_buffer
        self._p = {k: fb("double[]", getattr(self, k)) for k in
                   ("par", "st", "out", "gaps", "acc", "ep", "mag", "prm", "Qrate", "Phi", "Q", "work")}
        self._p["ctl"] = fb("int[]", self.ctl)
        self._bound = (None,) * 10  # epochs' arrays (data, cut, v_sum, v_sq, store), each with its pointer
        self._p["lay"] = fb("int[]", self.lay)
        self._p["idx"] = fb("int[]", self.idx)
        self._p["cnt"] = fb("int[]", self.cnt)
        acc = self.acc
        # the filter epoch's integrals C, C diag(omega), C diag(f) (3x3) and f_n (3,), views of acc
        self.acc_views = (acc[0:9].reshape(3, 3), acc[9:18].reshape(3, 3), acc[18:27].reshape(3, 3), acc[27:30])

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("_ffi", "_lib", "_p", "_bound", "acc_views")}

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        self._pointers()

    def _load(self, bg, sg, ba, sa, q_nb, v_n, r_n, last_t) -> None:
        """The sensor corrections into ``par`` and the navigation state into ``st`` (``epoch``, ``epochs``)."""
        par = self.par
        par[0:3] = bg
        par[3:6] = sg
        par[6:9] = ba
        par[9:12] = sa
        self.st[:] = (*q_nb, *v_n, *r_n, last_t)

    def epoch(self, blk: np.ndarray, bg, sg, ba, sa, q_nb, v_n, r_n, last_t: float, v_sum: np.ndarray,
              v_sq: np.ndarray):
        """``mechanize`` over one output epoch, the integrals added into ``acc`` and the velocity
        statistics into ``v_sum``, ``v_sq`` (float64 (3,) arrays, in place).

        Returns (q_nb, v_n, r_n, last_t, mag_row, q_at_mag, gaps)."""
        blk = np.ascontiguousarray(blk, dtype=float)
        n = blk.shape[0]
        if blk.ndim != 2 or blk.shape[1] != 10:
            raise ValueError("epoch: blk must be (n, 10)")
        for a in (v_sum, v_sq):
            if a.dtype != np.float64 or a.shape != (3,) or not a.flags.c_contiguous:
                raise ValueError("epoch: v_sum and v_sq must be contiguous float64 (3,) arrays")
        if n > self.gaps.shape[0]:
            self.gaps = np.empty(n)
            self._p["gaps"] = self._ffi.from_buffer("double[]", self.gaps)
        self._load(bg, sg, ba, sa, q_nb, v_n, r_n, last_t)
        p = self._p
        fb = self._ffi.from_buffer
        n_gaps = self._lib.gc_epoch(fb("double[]", blk), n, p["par"], p["st"], p["out"], p["gaps"], p["acc"],
                                    1 if self.first else 0, fb("double[]", v_sum), fb("double[]", v_sq),
                                    self._ffi.NULL, 0)
        self.first = False
        s = self.st.tolist()
        o = self.out[35:40].tolist()
        mag_row = int(o[0])
        return ((s[0], s[1], s[2], s[3]), s[4:7], s[7:10], s[10], mag_row,
                (o[1], o[2], o[3], o[4]) if mag_row >= 0 else None,
                self.gaps[:n_gaps].tolist() if n_gaps else ())

    def epochs(self, data: np.ndarray, i: int, final: bool, max_ep: int, cut: np.ndarray, bg, sg, ba, sa, q_nb, v_n,
               r_n, last_t: float, v_sum: np.ndarray, v_sq: np.ndarray, store: np.ndarray, end: int, win: int):
        """``Calibrator._drain``'s loop from row ``i`` of ``data`` over at most ``max_ep`` output epochs:
        each cut by its rule (``cut``: the float64 (3,) array t_epoch_end, half a sample period, epoch_s;
        its first element updated in place), then ``epoch`` on it with ``MotionDetector.reserve``'s
        rows in the detector's ``store`` (its end ``end``, window length ``win``).

        Returns (epochs, gaps, end, mag): epochs a list with per epoch [its end row, its number of gaps,
        q_nb (4), v_n (3), r_n (3), last_t] (plain floats); gaps every epoch's gaps' dt in order; end the
        store's new end; mag (row of data, q_at_mag) of the last magnetometer reading, or None."""
        n = data.shape[0]
        b = self._bound
        if data is not b[0]:  # a new push's data: the next calls (one per filter epoch) pass the same array
            if data.dtype != np.float64 or data.ndim != 2 or data.shape[1] != 10 or not data.flags.c_contiguous:
                raise ValueError("epochs: data must be a contiguous float64 (n, 10) array")
            if n > self.gaps.shape[0]:  # room for a gap at every row
                self.gaps = np.empty(n)
                self._p["gaps"] = self._ffi.from_buffer("double[]", self.gaps)
            self._bound = b = (data, self._ffi.from_buffer("double[]", data), *b[2:])
        if cut is not b[2] or v_sum is not b[4] or v_sq is not b[6] or store is not b[8]:
            for a in (cut, v_sum, v_sq):
                if a.dtype != np.float64 or a.shape != (3,) or not a.flags.c_contiguous:
                    raise ValueError("epochs: cut, v_sum and v_sq must be contiguous float64 (3,) arrays")
            if store.dtype != np.float64 or store.shape[1:] != (4,) or not store.flags.c_contiguous:
                raise ValueError("epochs: store must be a contiguous float64 (rows, 4) array")
            fb = self._ffi.from_buffer
            self._bound = b = (*b[:2], cut, fb("double[]", cut), v_sum, fb("double[]", v_sum), v_sq,
                               fb("double[]", v_sq), store, fb("double[]", store))
        if not (0 <= i < n and max_ep >= 1 and 0 < win <= store.shape[0] and 0 <= end <= store.shape[0]):
            raise ValueError("epochs: 0 <= i < n, max_ep >= 1, 0 < win <= rows and 0 <= end <= rows required")
        if max_ep > self.ep.shape[0]:
            self.ep = np.empty((max_ep, 13))
            self._p["ep"] = self._ffi.from_buffer("double[]", self.ep)
        self._load(bg, sg, ba, sa, q_nb, v_n, r_n, last_t)
        ctl = self.ctl
        ctl[0] = 1 if self.first else 0
        ctl[1] = end
        self.mag[0] = -1.0
        p = self._p
        k = self._lib.gc_epochs(b[1], n, i, 1 if final else 0, max_ep, b[3], p["par"], p["st"], p["out"], p["gaps"],
                                p["acc"], p["ctl"], b[5], b[7], b[9], store.shape[0], win, p["ep"], p["mag"])
        if k:
            self.first = False
        ng = int(ctl[2])
        m = self.mag.tolist()
        return (self.ep[:k].tolist(), self.gaps[:ng].tolist() if ng else (), int(ctl[1]),
                (int(m[0]), (m[1], m[2], m[3], m[4])) if m[0] >= 0.0 else None)

    def propagate_epoch(self, P: np.ndarray, decouple: bool, scale_g: bool, scale_a: bool, decay_bg: float,
                        decay_ba: float, decay_s: float, rz_c: float, rz_s: float, qvw: float, mag_ready: bool,
                        q_h: float, FnC: np.ndarray, FnCw: np.ndarray | None) -> np.ndarray:
        """A new ``sym(Phi P Phi^T + diag(Q))`` with Phi and Q built in C from ``acc`` (the filter
        epoch's integrals) and these parameters (``Calibrator._propagate``)."""
        n = self.n
        P = np.ascontiguousarray(P, dtype=float)
        if P.shape != (n, n):
            raise ValueError(f"propagate_epoch: P must be ({n}, {n})")
        prm = self.prm
        prm[3:16] = (1.0 if decouple else 0.0, 1.0 if scale_g else 0.0, 1.0 if scale_a else 0.0, decay_bg,
                     decay_ba, decay_s, rz_c, rz_s, qvw, 1.0 if mag_ready else 0.0, q_h, 0.0, 0.0)
        prm[16:25] = FnC.reshape(-1)
        if FnCw is not None:
            prm[25:34] = FnCw.reshape(-1)
        out = np.empty((n, n))
        p = self._p
        fb = self._ffi.from_buffer
        self._lib.gc_propagate_epoch(fb("double[]", P), n, p["acc"], p["lay"], p["prm"], p["Qrate"], p["Phi"],
                                     p["Q"], fb("double[]", out), p["work"], p["idx"], p["cnt"])
        return out


class UpdateWorkspace:
    """``update`` with the work buffers and their cffi pointers allocated once (for one filter)."""

    def __init__(self, n_states: int) -> None:
        n = self.n = n_states
        self.work = np.empty(2 * n * n + 2 * n * n + n)  # room for any m <= n
        self.s_diag = np.empty(n)
        self.hidx = np.empty(n * n, dtype=np.intc)
        self.hcnt = np.empty(n, dtype=np.intc)
        self._pointers()

    def _pointers(self) -> None:
        self._ffi, self._lib = ffi, _ = load()
        fb = ffi.from_buffer
        self._p = (fb("double[]", self.work), fb("double[]", self.s_diag), fb("int[]", self.hidx),
                   fb("int[]", self.hcnt), ffi.new("double *"))
        self._cons = (None, None)  # the consider flags and their pointer (the same array, edited in place)

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("_ffi", "_lib", "_p", "_cons")}

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        self._pointers()

    def update(self, P: np.ndarray, H: np.ndarray, R, z, consider: np.ndarray, gate: bool, limit: float):
        """``update`` (the same arguments and results)."""
        n = self.n
        z = np.ascontiguousarray(z, dtype=float).reshape(-1)
        m = z.shape[0]
        H = np.ascontiguousarray(H, dtype=float)
        R = np.ascontiguousarray(R, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        if P.shape != (n, n):
            raise ValueError(f"update: P must be ({n}, {n})")
        if H.shape != (m, n) or m > n:
            raise ValueError(f"update: H must be ({m}, {n})")
        r_full = R.ndim == 2
        if R.shape != ((m, m) if r_full else (m,)):
            raise ValueError(f"update: R must be ({m},) or ({m}, {m})")
        ffi = self._ffi
        cons = self._cons
        if consider is not cons[0]:
            if consider.dtype != np.bool_ or consider.shape != (n,) or not consider.flags.c_contiguous:
                raise ValueError(f"update: consider must be a contiguous bool ({n},) array")
            self._cons = cons = (consider, ffi.from_buffer("unsigned char[]", consider.view(np.uint8)))
        P_new = np.empty((n, n))
        dx = np.empty(n)
        work, s_diag, hidx, hcnt, nis = self._p
        fb = ffi.from_buffer
        status = self._lib.gc_update(fb("double[]", P), n, fb("double[]", H), m, fb("double[]", R),
                                     1 if r_full else 0, fb("double[]", z), cons[1], 1 if gate else 0,
                                     float(limit), fb("double[]", P_new), fb("double[]", dx), s_diag, nis, work,
                                     hidx, hcnt)
        sd = tuple(self.s_diag[:m].tolist())
        if status != 0:
            return status, float(nis[0]), sd, None, None
        return 0, float(nis[0]), sd, dx, P_new


class MotionWorkspace:
    """``MotionDetector``'s compiled steps on its window store (``store``: rows |f|, gyro xyz; the window
    its ``n`` rows before a given end), with their buffers and cffi pointers allocated once, for one
    detector; each result is a buffer of this workspace, valid until the next call. The window's
    standardisation, autocorrelation sum and lag search, and short-window statistics in C give
    numpy's bits (estimator/_c/gyrocore.c); the FFT between them stays numpy's (``spec``, ``ac_ch``:
    its output buffers). Buffers once instead of per call: a periodicity 37.4 -> 31.0 us (best of 3)."""

    def __init__(self, store: np.ndarray, n: int, nfft: int) -> None:
        if store.dtype != np.float64 or store.ndim != 2 or not store.flags.c_contiguous or store.shape[1] > 16:
            raise ValueError("MotionWorkspace: store must be a contiguous float64 (rows, <= 16) array")
        if not 0 < n <= store.shape[0] or nfft < n or nfft % 2:
            raise ValueError("MotionWorkspace: 0 < n <= rows and an even nfft >= n required")
        self.store = store
        self.n = n
        ch = store.shape[1]
        self.xt = np.empty((ch, n))                    # the standardised window, transposed
        self.spec = np.empty((ch, nfft // 2 + 1), complex)
        self.ac_ch = np.empty((ch, nfft))              # the channels' autocorrelations
        self.ac = np.empty(n)
        self.stats = np.empty(2 * ch)
        self._pointers()

    def _pointers(self) -> None:
        self._ffi, self._lib = load()
        fb = self._ffi.from_buffer
        self._p = tuple(fb("double[]", a) for a in (self.store, self.xt, self.ac_ch, self.ac, self.stats))

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("_ffi", "_lib", "_p")}

    def __setstate__(self, state) -> None:
        self.__dict__.update(state)
        self._pointers()

    def standardize(self, end: int) -> np.ndarray:
        """``xt`` = ``((b - b.mean(0)) / ((b - b.mean(0)).std(0) + 1e-9)).T`` of the window b =
        ``store[end - n:end]`` (MotionDetector._periodicity's normalisation, the same bits)."""
        n, ch = self.n, self.store.shape[1]
        if not n <= end <= self.store.shape[0]:
            raise ValueError("standardize: n <= end <= rows required")
        self._lib.gc_standardize(self._p[0] + ch * (end - n), n, ch, self._p[1])
        return self.xt

    def stride_lag(self, lo: int, hi: int):
        """(ac, k) from the autocorrelations ``ac_ch``: ac = the sum of their first n lags over the channels
        divided by (its lag 0 + 1e-12), and k the stride lag in [lo, hi) found in it (the same bits and
        the same lag as MotionDetector._periodicity's numpy code)."""
        if not 0 <= lo and lo + 3 <= hi <= self.n:
            raise ValueError("stride_lag: 0 <= lo, lo + 3 <= hi <= n required")
        ch, L = self.ac_ch.shape
        k = self._lib.gc_stride_lag(self._p[2], ch, L, self.n, lo, hi, self._p[3])
        return self.ac, k

    def short_stats(self, end: int, ns: int) -> list:
        """[mean (ch), max(mean of squares - mean^2, 0) (ch)] down ``store[end - ns:end]``, as
        MotionDetector.evaluate computes them with numpy (the same bits)."""
        ch = self.store.shape[1]
        if not 0 < ns <= end <= self.store.shape[0]:
            raise ValueError("short_stats: 0 < ns <= end <= rows required")
        self._lib.gc_short_stats(self._p[0] + ch * (end - ns), ns, ch, self._p[4])
        return self.stats.tolist()
