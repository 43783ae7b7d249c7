"""``simulate_walk``: truth kinematics of a carried device plus a phone-grade sensor error model.

Truth is exactly consistent by construction: the motion gives smooth position p_n(t) and attitude
C_nb(t); velocity, acceleration and body rate are their derivatives (5-point central differences,
step 1 ms, truncation ~1e-9 in m/s^2 and rad/s); then, in local-level NED with earth rate and
transport rate,

    f_b = C_bn (dv_n/dt + (2 omega_ie + omega_en) x v_n - g_n),   g_n = (0, 0, g(lat, h)),
    omega_ib_b = omega_nb_b + C_bn (omega_ie + omega_en),

which is the mechanization a strapdown INS integrates. Sensor outputs are truth plus errors
(bias = measured - true rate). Randomness flows only through generators spawned from ``seed``:
motion, error values, noise and timing draw from independent streams, so ``SensorErrors.none()``
gives exactly the same motion as the default errors. ``realism`` (``Realism``, default legacy: the
original walks bit for bit) adds the effects that make a walk as hard as a real one, each from its own
stream spawned from the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _earth
from ._math import continuous_quat, dcm_to_quat
from .errors import DrawnErrors, SensorErrors, draw_errors
from .motion import LABELS, build_motion
from .realism import Realism, log_uniform, signed, uniform

__all__ = ["CONTEXTS", "SimWalk", "simulate_walk", "SIM_VERSION", "truth_kinematics"]

SIM_VERSION = "1.0"
CONTEXTS = ("hold", "ear", "dangling", "pocket", "backpack", "mixed", "bench")

_FD_STEP_S = 1e-3
_D1 = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
_D2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0


@dataclass(frozen=True, eq=False)
class SimWalk:
    """One simulated session: sensor outputs and the exact truth, N samples at the gyro rate.

    Sensor outputs: ``t_s`` (N,) s, strictly increasing (jitter, dropouts); ``gyro_rad_s`` (N, 3);
    ``accel_m_s2`` (N, 3) specific force; ``mag_uT`` (N, 3) with NaN rows where no magnetometer
    sample (None without magnetometer); ``temp_C`` (N,).
    Truth: ``gyro_bias_rad_s`` (N, 3) additive bias (turn-on + Gauss-Markov + temperature; bias =
    measured - (1 + scale) * true rate - noise); ``gyro_scale_error`` (3,); ``accel_bias_m_s2``
    (N, 3); ``accel_scale_error`` (3,); ``q_nb`` (N, 4) wxyz body -> NED; ``pos_n_m`` (N, 3) NED from
    the start (origin on the ground below the walker); ``vel_n_m_s``; ``omega_ib_b_rad_s`` (N, 3)
    true inertial rate incl. earth rate; ``f_b_m_s2`` (N, 3) true specific force; ``label`` (N,)
    motion truth (static / quasi_static / walking / high_dynamics); ``static_start_s``: start of the
    final quasi-static hand-held period; magnetometer model ``mag_uT = soft @ C_bn @ (m_n + d_n) +
    hard + noise`` with ``mag_earth_n_uT``, ``mag_disturbance_n_uT`` (N, 3, the indoor anomalies),
    ``mag_hard_iron_uT``, ``mag_soft_iron``. With ``Realism.scale_errors`` the gyro also has
    cross-axis sensitivity ``gyro_misalignment`` (3, 3, zero diagonal): measured = (I + diag(scale) +
    misalignment) @ true rate + bias + noise; likewise ``accel_misalignment`` for the accelerometer.
    ``realism`` is the ``Realism`` the walk was made with; ``pauses_s`` the (start, end) of the
    standing part of each mid-walk pause; ``mag_lag_s`` how late the magnetometer's readings are
    (``Realism.mag_lag``: each shows the field as it was that long before its time stamp).
    """

    t_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_uT: np.ndarray | None
    temp_C: np.ndarray
    gyro_bias_rad_s: np.ndarray
    gyro_scale_error: np.ndarray
    accel_bias_m_s2: np.ndarray
    q_nb: np.ndarray
    pos_n_m: np.ndarray
    vel_n_m_s: np.ndarray
    omega_ib_b_rad_s: np.ndarray
    f_b_m_s2: np.ndarray
    label: np.ndarray
    context: str
    static_start_s: float
    mag_hard_iron_uT: np.ndarray
    mag_soft_iron: np.ndarray
    mag_earth_n_uT: np.ndarray
    seed: int
    rate_hz: float
    accel_scale_error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mag_disturbance_n_uT: np.ndarray | None = None
    temp_true_C: np.ndarray | None = None
    latitude_deg: float = 45.0
    duration_s: float = 0.0
    sim_version: str = SIM_VERSION
    gyro_misalignment: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    accel_misalignment: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    realism: Realism = field(default_factory=Realism)
    pauses_s: tuple = ()
    mag_lag_s: float = 0.0

    def __len__(self) -> int:
        return len(self.t_s)

    def to_feed_arrays(self):
        """(t_s, gyro_rad_s, accel_m_s2, mag_uT, temp_C), the arguments of ``drivers.feed.ArrayFeed``."""
        return self.t_s, self.gyro_rad_s, self.accel_m_s2, self.mag_uT, self.temp_C

    def meta(self) -> dict[str, object]:
        """Metadata for file headers."""
        out = {"simulator": f"gyrocal.estimator.sim {self.sim_version}", "context": self.context,
               "seed": self.seed, "rate_hz": self.rate_hz, "duration_s": self.duration_s,
               "static_start_s": round(self.static_start_s, 6), "latitude_deg": self.latitude_deg}
        if self.realism.any:
            out["realism"] = self.realism.name
        return out


def truth_kinematics(motion, t: np.ndarray, lat0_rad: float) -> dict[str, np.ndarray]:
    """Position, velocity, attitude, body rate and specific force of ``motion`` at times ``t``."""
    t = np.asarray(t, float)
    n = len(t)
    offs = _FD_STEP_S * np.arange(-2, 3)
    tt = (t[None, :] + offs[:, None]).ravel()
    p_rel, c = motion.pose(tt)
    p_rel = p_rel.reshape(5, n, 3)
    c = c.reshape(5, n, 3, 3)
    vw = motion.walker_vel(tt).reshape(5, n, 3)
    h = _FD_STEP_S
    pos = motion.walker_pos(t) + p_rel[2]
    vel = vw[2] + np.einsum("k,knd->nd", _D1, p_rel) / h
    acc = np.einsum("k,knd->nd", _D1, vw) / h + np.einsum("k,knd->nd", _D2, p_rel) / (h * h)
    c_nb = c[2]
    c_dot = np.einsum("k,knij->nij", _D1, c) / h
    om = np.swapaxes(c_nb, 1, 2) @ c_dot  # skew(omega_nb_b) up to O(h^4)
    omega_nb_b = 0.5 * np.stack([om[:, 2, 1] - om[:, 1, 2], om[:, 0, 2] - om[:, 2, 0],
                                 om[:, 1, 0] - om[:, 0, 1]], axis=-1)
    lat = _earth.latitude_rad(lat0_rad, pos)
    hgt = -pos[:, 2]
    w_ie = _earth.earth_rate_n(lat)
    w_en = _earth.transport_rate_n(vel, lat, hgt)
    g_n = np.zeros((n, 3))
    g_n[:, 2] = _earth.gravity_m_s2(lat, hgt)
    f_n = acc + np.cross(2.0 * w_ie + w_en, vel) - g_n
    c_bn = np.swapaxes(c_nb, 1, 2)
    f_b = np.einsum("nij,nj->ni", c_bn, f_n)
    omega_ib_b = omega_nb_b + np.einsum("nij,nj->ni", c_bn, w_ie + w_en)
    return {"pos_n_m": pos, "vel_n_m_s": vel, "acc_n_m_s2": acc, "C_nb": c_nb,
            "omega_nb_b_rad_s": omega_nb_b, "omega_ib_b_rad_s": omega_ib_b, "f_b_m_s2": f_b}


def _sample_times(duration_s, rate_hz, e: SensorErrors, rng: np.random.Generator) -> np.ndarray:
    n = int(np.floor(duration_s * rate_hz + 1e-9))
    k = np.arange(n)
    jitter = np.clip(rng.standard_normal(n) * e.timestamp_jitter_s, -0.3 / rate_hz, 0.3 / rate_hz)
    jitter[0] = abs(jitter[0])
    t = k / rate_hz + jitter
    n_drop = int(rng.poisson(e.dropouts_per_min * duration_s / 60.0)) if e.dropouts_per_min > 0 else 0
    keep = np.ones(n, bool)
    for _ in range(n_drop):
        start = int(rng.integers(1, max(2, n - e.dropout_max_samples - 1)))
        keep[start:start + int(rng.integers(1, e.dropout_max_samples + 1))] = False
    return t[keep]


def _gauss_markov(t: np.ndarray, sigma: np.ndarray, tau: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Exact discretisation of first-order Gauss-Markov processes (one per column) at times ``t``."""
    n = len(t)
    w = rng.standard_normal((n, len(sigma)))
    out = np.empty((n, len(sigma)))
    dt = np.diff(t, prepend=t[0])
    for j in range(len(sigma)):
        if sigma[j] == 0.0:
            out[:, j] = 0.0
            continue
        phi = np.exp(-dt / tau[j])
        u = sigma[j] * np.sqrt(1.0 - phi * phi) * w[:, j]
        u[0] = sigma[j] * w[0, j]  # stationary start
        # x_k = phi_k x_{k-1} + u_k  =>  x_k = A_k (x_s + sum_{j<=k} u_j / A_j) with A_k the product of
        # phi over the block; blocks span ~5 tau so that 1 / A_j stays well conditioned.
        x_prev = 0.0
        block = max(1, int(5.0 * tau[j] / max(float(np.median(dt[1:])) if n > 1 else 1.0, 1e-9)))
        for s in range(0, n, block):
            ph = phi[s:s + block].copy()
            if s == 0:
                ph[0] = 0.0  # u[0] already is the stationary start
            a = np.cumprod(np.concatenate([[1.0], ph[1:]]))
            x = a * (ph[0] * x_prev + np.cumsum(u[s:s + block] / a))
            out[s:s + block, j] = x
            x_prev = x[-1]
    return out


def _quantise(x: np.ndarray, full_scale: float, bits: int | None) -> np.ndarray:
    if bits is None:
        return x
    lsb = 2.0 * full_scale / (1 << bits)
    return np.clip(np.round(x / lsb), -(1 << (bits - 1)), (1 << (bits - 1)) - 1) * lsb


def _mag_rows(t: np.ndarray, rate_hz: float, mag_rate_hz: float) -> np.ndarray:
    """Rows that carry a magnetometer sample: the first gyro row at or after each magnetometer tick
    (on the nominal sample grid, so jitter does not merge or skip ticks)."""
    nominal = np.round(t * rate_hz).astype(np.int64)
    n_ticks = int(np.floor((nominal[-1] - nominal[0]) * mag_rate_hz / rate_hz + 1e-9)) + 1
    first = nominal[0] * mag_rate_hz / rate_hz
    ticks = np.ceil((np.arange(n_ticks) + np.ceil(first - 1e-9)) * rate_hz / mag_rate_hz - 1e-9)
    rows = np.unique(np.searchsorted(nominal, ticks.astype(np.int64), side="left"))
    return rows[rows < len(t)]


def _anomalies(motion, rng, e: SensorErrors, n_draws: int = 64):
    """Indoor disturbances placed beside the walking path: (centres_n, fields_n, radii)."""
    t0, t1 = motion.walking_span_s()
    minutes = max(0.0, t1 - t0) / 60.0
    k = int(rng.poisson(e.mag_anomalies_per_min * minutes)) if e.mag_anomalies_per_min > 0 and minutes > 0 else 0
    if k == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    ta = np.sort(rng.uniform(t0 + 2.0, max(t0 + 2.0, t1 - 2.0), k))
    kin = truth_kinematics(motion, ta, 0.0)
    psi = motion.heading(ta)
    side = rng.choice([-1.0, 1.0], k) * rng.uniform(0.3, 1.0, k)
    centres = kin["pos_n_m"] + np.stack([-np.sin(psi) * side, np.cos(psi) * side, np.zeros(k)], axis=-1)
    d = rng.standard_normal((k, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    fields = d * rng.uniform(*e.mag_anomaly_uT, k)[:, None]
    radii = rng.uniform(*e.mag_anomaly_radius_m, k)
    return centres, fields, radii


_DIPOLE_CORE_M = 0.15


def _dipole_sources(motion, rng, r: Realism):
    """Dipole field sources beside the path (positions_n, moments_n in uT m^3), each giving a peak
    field drawn from ``r.mag_source_peak_uT`` at the walker's closest approach."""
    t0, t1 = motion.walking_span_s()
    minutes = max(0.0, t1 - t0) / 60.0
    rate = float(uniform(rng, r.mag_sources_per_min))
    k = int(rng.poisson(rate * minutes)) if minutes > 0 else 0
    if k == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    ta = np.sort(rng.uniform(t0 + 2.0, max(t0 + 2.0, t1 - 2.0), k))
    kin = truth_kinematics(motion, ta, 0.0)
    psi = motion.heading(ta)
    side = rng.choice([-1.0, 1.0], k) * uniform(rng, r.mag_source_offset_m, k)
    dz = rng.uniform(-0.6, 0.6, k)  # above or below the device (walls, furniture, floor)
    rel = np.stack([-np.sin(psi) * side, np.cos(psi) * side, dz], axis=-1)
    centres = kin["pos_n_m"] + rel
    mh = rng.standard_normal((k, 3))
    mh /= np.linalg.norm(mh, axis=1, keepdims=True)
    peak = log_uniform(rng, r.mag_source_peak_uT, k)
    # scale each moment so that the largest field along the device's whole path is the drawn peak
    grid = np.arange(0.0, motion.duration_s, 0.02)
    path = truth_kinematics(motion, grid, 0.0)["pos_n_m"]
    top = np.array([np.linalg.norm(_dipole_field(path - c0[None], m0[None]), axis=1).max()
                    for c0, m0 in zip(centres, mh)])
    moments = mh * (peak / top)[:, None]
    return centres, moments


def _dipole_field(r_m: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Field (uT) at offsets ``r_m`` (N, 3) from a dipole of ``moment`` (N, 3 or 3,; uT m^3),
    softened by a core so that it stays smooth: (3 (m.r) r - m |r|^2) / (|r|^2 + a^2)^(5/2)."""
    r2 = np.sum(r_m * r_m, axis=-1, keepdims=True)
    mr = np.sum(r_m * moment, axis=-1, keepdims=True)
    return (3.0 * mr * r_m - moment * r2) / (r2 + _DIPOLE_CORE_M ** 2) ** 2.5


def _realism_errors(d: DrawnErrors, r: Realism, rng: np.random.Generator, rng_acc: np.random.Generator):
    """Gyro/accel scale, cross-axis, accel bias and noise of ``Realism`` (replacing the drawn ones)."""
    g_mis = a_mis = np.zeros((3, 3))
    changes = {}
    off = ~np.eye(3, dtype=bool)
    if r.scale_errors:
        changes["gyro_scale_error"] = signed(rng, r.gyro_scale, 3)
        g_mis = np.zeros((3, 3))
        g_mis[off] = signed(rng, r.gyro_cross_axis, 6)
    if r.accel_errors:
        changes["accel_bias_m_s2"] = signed(rng_acc, r.accel_bias_m_s2, 3)
        changes["accel_scale_error"] = signed(rng_acc, r.accel_scale, 3)
        a_mis = np.zeros((3, 3))
        a_mis[off] = signed(rng_acc, r.accel_cross_axis, 6)
        changes["accel_noise_m_s2_sqrt_hz"] = float(uniform(rng_acc, r.accel_noise_ug_sqrt_hz)) * 1e-6 * 9.80665
    if changes:
        from dataclasses import replace

        d = replace(d, **changes)
    return d, g_mis, a_mis


def simulate_walk(context: str, duration_s: float, seed: int, *, rate_hz: float = 100.0,
                  final_static_s: float = 20.0, with_mag: bool = True, mag_rate_hz: float = 50.0,
                  errors: SensorErrors | None = None, latitude_deg: float = 45.0,
                  realism: Realism | None = None) -> SimWalk:
    """Simulate one session of ``duration_s`` s (the last ``final_static_s`` s held still in the hand).

    ``context``: one of CONTEXTS. ``realism``: the ``Realism`` effects (default ``Realism.legacy()``,
    the original walks bit for bit; ``Realism.hard()`` for walks as hard as real ones). Raises
    ValueError on bad arguments (unknown context, non-positive duration or rate, a duration too short
    for the context).
    """
    if context not in CONTEXTS:
        raise ValueError(f"unknown context {context!r}; expected one of {', '.join(CONTEXTS)}")
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be positive, got {duration_s}")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    if with_mag and not (np.isfinite(mag_rate_hz) and mag_rate_hz > 0):
        raise ValueError(f"mag_rate_hz must be positive, got {mag_rate_hz}")
    if not (0 <= final_static_s < duration_s):
        raise ValueError(f"final_static_s must be in [0, duration_s), got {final_static_s}")
    min_active = 6.0 if context == "bench" else 12.0
    if duration_s - final_static_s < min_active:
        raise ValueError(f"{context}: duration_s - final_static_s must be at least {min_active:.0f} s, "
                         f"got {duration_s - final_static_s:g} s")
    seed = int(seed)
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    e = errors if errors is not None else SensorErrors()
    realism = realism if realism is not None else Realism()
    ss = np.random.SeedSequence([seed, CONTEXTS.index(context)])
    rng_motion, rng_err, rng_noise, rng_time, rng_mag = (np.random.default_rng(s) for s in ss.spawn(5))
    streams = realism.streams(ss.spawn(1)[0]) if realism.any else None

    motion = build_motion(context, duration_s, final_static_s, rng_motion, realism, streams)
    t = _sample_times(duration_s, rate_hz, e, rng_time)
    n = len(t)
    lat0 = float(latitude_deg) * np.pi / 180.0
    kin = truth_kinematics(motion, t, lat0)
    d: DrawnErrors = draw_errors(e, rng_err)
    g_mis = a_mis = None
    if realism.scale_errors or realism.accel_errors:
        d, g_mis, a_mis = _realism_errors(d, realism, streams["scale_errors"], streams["accel_errors"])

    # temperature and biases
    temp_true = d.temp_start_C + d.temp_rise_C * (1.0 - np.exp(-t / d.temp_tau_s))
    d_temp = (temp_true - d.temp_start_C)[:, None]
    gm = _gauss_markov(t, d.gyro_gm_sigma_rad_s, d.gyro_gm_tau_s, rng_noise)
    gyro_bias = d.gyro_turn_on_bias_rad_s[None] + gm + d_temp * d.gyro_temp_coeff_rad_s_per_C[None]
    accel_bias = d.accel_bias_m_s2[None] + d_temp * d.accel_temp_coeff_m_s2_per_C[None]

    w_true, f_true = kin["omega_ib_b_rad_s"], kin["f_b_m_s2"]
    g_noise = rng_noise.standard_normal((n, 3)) * d.gyro_noise_rad_s_sqrt_hz * np.sqrt(rate_hz)
    a_noise = rng_noise.standard_normal((n, 3)) * d.accel_noise_m_s2_sqrt_hz * np.sqrt(rate_hz)
    g_lin = (1.0 + d.gyro_scale_error) * w_true
    a_lin = (1.0 + d.accel_scale_error) * f_true
    if g_mis is not None:
        g_lin = g_lin + w_true @ g_mis.T
        a_lin = a_lin + f_true @ a_mis.T
    gyro = _quantise(g_lin + gyro_bias + g_noise, e.gyro_range_rad_s, e.gyro_bits)
    accel = _quantise(a_lin + accel_bias + a_noise, e.accel_range_m_s2, e.accel_bits)
    temp = temp_true + rng_noise.standard_normal(n) * e.temp_noise_C

    c_nb = kin["C_nb"]
    mag = disturbance = None
    lag_s = 0.0
    centres, fields, radii = _anomalies(motion, rng_mag, e)
    if realism.mag_disturbances:  # replace the Gaussian anomalies by dipole sources
        centres, fields, radii = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        sources = _dipole_sources(motion, streams["mag_disturbances"], realism)
    else:
        sources = (np.zeros((0, 3)), np.zeros((0, 3)))
    m_noise = rng_noise.standard_normal((n, 3)) * d.mag_noise_uT
    if with_mag:
        disturbance = np.zeros((n, 3))
        for c0, f0, r0 in zip(centres, fields, radii):
            dist2 = np.sum((kin["pos_n_m"] - c0) ** 2, axis=1)
            disturbance += np.exp(-0.5 * dist2 / (r0 * r0))[:, None] * f0[None]
        for c0, m0 in zip(*sources):
            disturbance += _dipole_field(kin["pos_n_m"] - c0[None], m0[None])
        m_b = np.einsum("nji,nj->ni", c_nb, d.mag_earth_n_uT[None] + disturbance)
        if realism.mag_lag:  # the reading at t shows the field (in the body) as it was at t - lag
            lag_s = float(streams["mag_lag"].uniform(*realism.mag_lag_s))
            m_b = np.column_stack([np.interp(t - lag_s, t, m_b[:, k]) for k in range(3)])
        m = np.einsum("ij,nj->ni", d.mag_soft_iron, m_b) + d.mag_hard_iron_uT[None] + m_noise
        if e.mag_lsb_uT:
            m = np.round(m / e.mag_lsb_uT) * e.mag_lsb_uT
        mag = np.full((n, 3), np.nan)
        rows = _mag_rows(t, rate_hz, mag_rate_hz)
        mag[rows] = m[rows]

    q = continuous_quat(dcm_to_quat(c_nb))
    return SimWalk(
        t_s=t, gyro_rad_s=gyro, accel_m_s2=accel, mag_uT=mag, temp_C=temp,
        gyro_bias_rad_s=gyro_bias, gyro_scale_error=d.gyro_scale_error.copy(), accel_bias_m_s2=accel_bias,
        q_nb=q, pos_n_m=kin["pos_n_m"], vel_n_m_s=kin["vel_n_m_s"], omega_ib_b_rad_s=w_true,
        f_b_m_s2=f_true, label=motion.labels(t), context=context,
        static_start_s=float(motion.static_start_s), mag_hard_iron_uT=d.mag_hard_iron_uT.copy(),
        mag_soft_iron=d.mag_soft_iron.copy(), mag_earth_n_uT=d.mag_earth_n_uT.copy(), seed=seed,
        rate_hz=float(rate_hz), accel_scale_error=d.accel_scale_error.copy(),
        mag_disturbance_n_uT=disturbance, temp_true_C=temp_true, latitude_deg=float(latitude_deg),
        duration_s=float(duration_s),
        gyro_misalignment=np.zeros((3, 3)) if g_mis is None else g_mis.copy(),
        accel_misalignment=np.zeros((3, 3)) if a_mis is None else a_mis.copy(),
        realism=realism, pauses_s=tuple((a + r, b) for a, b, r in getattr(motion, "pauses", ())),
        mag_lag_s=lag_s,
    )


assert set(LABELS) == {"static", "quasi_static", "walking", "high_dynamics"}
