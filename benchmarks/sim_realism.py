"""How real are the simulated walks? The hard simulator against the real Tyrex walks, per context.

    python -m benchmarks.sim_realism [--seeds N] [--legacy]

For every carrying context that the Tyrex Android walks cover (Texting = hold, Phoning = ear,
Swinging = dangling, Front/BackPocket = pocket; 4 walks each, pocket 8; LG Nexus 5 at 199 Hz) and
the same number of simulated walks (``Realism.hard()``, 200 Hz, 120 s), it compares the walk proper
(real: from 8 s, when the phone has reached its carrying pose, to 3 s before the end; simulated: from
8 s to the stop) and prints and writes to ``benchmarks/out/sim_realism.md``:

- RMS of the gyro rate per axis about its mean (deg/s; the sorted per-axis values, since a context's
  axes differ between the real phone's pose and the simulated one);
- band power (variance) of the rate and of the specific force in 0-0.5, 0.5-3, 3-10 and 10-40 Hz,
  summed over the axes (deg^2/s^2, (m/s^2)^2);
- step cadence (Hz) from the autocorrelation of the accelerometer norm;
- the magnetometer norm and dip spread: 5-95 % range and standard deviation of |m| (uT) and of the
  dip angle between m and the 1 s mean of the specific force (deg), after removing the hard iron
  (the phone's own estimate for the real walks, the truth for the simulated ones). The real
  ``NoDist`` and ``Dist`` walks are listed separately; the simulated walks have the disturbances on.
  How much of the walk is disturbed: the share of readings whose |m| is more than 5 and 12 uT off the
  walk's median (12 uT is about where the calibrator refuses a reading as disturbed), and the median
  and longest run of readings more than 5 uT off (s).
- the standing start: per-axis rate std in the first 2 s (the real walks have none: they start
  walking at the first sample).

Each cell is the median over the walks, with the min-max range in brackets.

With ``--innovations`` (on by default; ``--no-innovations`` to skip) it also runs the calibrator
(``estimator.calibrator.run_calibrator``, default config) on every real walk, the hard simulated walks
and the legacy ones (up to the stop: the final hand-held period is left out, the real walks have
none), and compares the filter's innovation statistics per constraint: updates per minute, accepted
fraction, median and 95th percentile of NIS per degree of freedom, and the fraction of epochs the
calibrator's motion detector spends in each state.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from benchmarks.inwalk import stride_period_s

__all__ = ["walk_metrics", "real_metrics", "sim_metrics", "realism_table", "main"]

TYREX = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "tyrex-attitude-smartphones" / "android"
OUT = Path(__file__).resolve().parent / "out" / "sim_realism.md"
BANDS_HZ = ((0.0, 0.5), (0.5, 3.0), (3.0, 10.0), (10.0, 40.0))
CONTEXTS = ("hold", "ear", "dangling", "pocket")
DEG = math.pi / 180.0
SKIP_START_S = 8.0

NOTES = """
## Where the hard simulator still differs from the real walks

Measured with the tables above (hard simulated walks against the Tyrex walks of each context).

- **Standing start.** The Tyrex walks have none: the phone moves from the first sample (rate std
  2-72 deg/s per axis in the first 2 s). The hard start (body sway, hand sway, 8-12 Hz tremor:
  0.9-1.5 deg/s RMS of the rate norm, never `static` for the motion detector) follows the issue's
  sizes from the posture literature; these walks cannot check it. Neither can they check the
  pauses: the Tyrex walkers never stop (0-2 % quasi-static epochs against 6-11 %).
- **Step band, 0.5-3 Hz: too strong.** The simulated specific force there is 5-7x the real one for
  hold, ear and dangling, 3x for pocket, and the rate 2-4x for dangling and pocket; the
  highest-axis rate RMS of dangling and pocket is 1.5-2x real. The base walk's limb amplitudes
  (torso surge 1-2 cm, arm swing 30-45 deg, thigh 25-35 deg) are larger than these walkers'. Harder
  rather than easier, and left alone because `Realism.legacy()` must keep the base walk.
- **Slow band, 0-0.5 Hz: turning a little slower than real.** With `turns` the route turns nearly
  all the time, as the Tyrex walkers do (|rate about gravity| over 2 s from the gyro: median 13-23
  deg/s against 12-37, RMS 24-33 against 24-45), but a little slower: the 0-0.5 Hz rate power is
  0.4-1.0x real (dangling 0.4x, pocket 0.6x). The earlier straight legs between sharp turns at
  45-90 deg/s had 0.65-1.5x the power at a median rate of 1-7 deg/s. The 0-0.5 Hz specific force is
  larger than real for hold, dangling and pocket (tilt and turn accelerations) and about 0.7x at
  the ear (the real Phoning walks tilt the phone more).
- **3-40 Hz: comparable.** The heel-strike jolt and the limb ringing after it were fitted per pose
  to these bands: rate and specific force within about 0.9-1.7x of the real medians, except the
  dangling rate in 10-40 Hz (0.5x). There is no model of the sensor's own low-pass filter.
- **Magnetic disturbances.** Every hard walk has dipole sources of Dist-walk size: the largest
  |m| deviation is comparable (215-372 uT median against 232-460), the 5-95 % ranges of |m| and dip
  are comparable or larger for hold and dangling and about half for ear and pocket. The share of
  the walk spent in a disturbed field is that of the Dist walks: |m| is more than 5 uT off its
  median on 32-55 % of the readings (per-context medians; Dist walks 42-62 %), more than 12 uT off
  on 19-33 % (Dist 20-36 %; NoDist walks: never). Every simulated walk is a Dist walk in this
  sense, and the calibrator's heading-axis convergence there is that of the Dist walks. The
  episodes more than 5 uT off are about as long at the median (0.8-1.6 s against 1.1-1.8 s), but
  the longest real one is longer (8-12 s, the walker looping past the magnets, against 5-7.5 s).
  A hard walk without disturbances needs `mag_disturbances` off (then the legacy 5-20 uT Gaussian
  anomalies; the NoDist walks show 5-10 uT of |m| range).
- **Innovations.** Real and hard-simulated walks both never see a zero-rate update (legacy: about
  3 per minute, which is where its 1-2 s "convergence" comes from); the stride NIS/dof is about 2x
  real (gait randomness, pauses); the magnetometer acceptance (0.6-0.8) sits between the real
  NoDist (1.0) and Dist (0.55-0.65) walks; the real hand-held walks are more often `high_dynamics`
  (46-48 % of epochs against 28-43 %).
- **Not modelled at all:** gyro g-sensitivity, scale-factor nonlinearity and its temperature
  dependence, a gyro-accelerometer time offset, Android's timestamp jitter (the simulator's is
  0.2 ms), the phone's own magnetic interference, the pose change at the start of a recording
  (hand to ear on Phoning), and a backpack walk to compare with (Tyrex has none).
"""


def band_power(x: np.ndarray, rate_hz: float) -> list[float]:
    """Variance of ``x`` (N, k) in each band of BANDS_HZ, summed over the columns (Hann-windowed
    periodogram scaled so that all bands together give the variance)."""
    x = x - x.mean(axis=0)
    n = len(x)
    f = np.fft.rfftfreq(n, 1.0 / rate_hz)
    p = np.abs(np.fft.rfft(x * np.hanning(n)[:, None], axis=0)) ** 2
    p = p.sum(axis=1)
    p *= float(np.sum(x * x)) / n / max(float(p.sum()), 1e-300)
    return [float(p[(f >= a) & (f < b)].sum()) for a, b in BANDS_HZ]


def walk_metrics(t_s, gyro_rad_s, accel_m_s2, mag_uT, hard_iron_uT) -> dict[str, object]:
    """The realism metrics of one walk (arrays on one time base; mag rows NaN without a reading)."""
    rate = (len(t_s) - 1) / float(t_s[-1] - t_s[0])
    g = np.degrees(gyro_rad_s)
    out: dict[str, object] = {
        "rms_dps": sorted(np.sqrt(np.mean((g - g.mean(axis=0)) ** 2, axis=0)).tolist()),
        "gyro_bp": band_power(g, rate),
        "accel_bp": band_power(accel_m_s2, rate),
        "cadence_hz": 2.0 / stride_period_s(t_s, accel_m_s2),
    }
    if mag_uT is not None:
        rows = ~np.isnan(mag_uT[:, 0])
        m = mag_uT[rows] - np.asarray(hard_iron_uT)[None]
        k = max(1, int(round(rate)))
        kern = np.ones(k) / k
        a_lp = np.column_stack([np.convolve(accel_m_s2[:, i], kern, "same") for i in range(3)])[rows]
        mn = np.linalg.norm(m, axis=1)
        dip = np.degrees(np.arcsin(np.clip(-np.sum(m * a_lp, axis=1) / mn / np.linalg.norm(a_lp, axis=1),
                                           -1.0, 1.0)))
        p5, p95 = np.percentile(mn, [5, 95])
        d5, d95 = np.percentile(dip, [5, 95])
        out["mag_lag_ms"] = mag_lag_ms(t_s, gyro_rad_s, mag_uT, hard_iron_uT)
        dev = np.abs(mn - np.median(mn))
        out.update(mag_norm_range_uT=float(p95 - p5), mag_norm_std_uT=float(mn.std()),
                   mag_norm_max_dev_uT=float(dev.max()),
                   mag_disturbed_share=[float(np.mean(dev > 5.0)), float(np.mean(dev > 12.0))],
                   mag_episode_s=_episode_lengths_s(np.asarray(t_s)[rows], dev > 5.0),
                   dip_range_deg=float(d95 - d5), dip_std_deg=float(dip.std()))
    return out


def _episode_lengths_s(t_s: np.ndarray, on: np.ndarray, min_s: float = 0.3) -> list[float]:
    """Median and longest duration (s) of the runs where ``on`` holds (runs shorter than ``min_s``
    left out: single readings past a threshold are noise, not a disturbance walked past)."""
    edges = np.diff(np.r_[0, on.astype(np.int8), 0])
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    lengths = [float(t_s[min(b, len(t_s) - 1)] - t_s[a]) for a, b in zip(starts, stops)]
    lengths = [x for x in lengths if x >= min_s]
    return [float(np.median(lengths)), float(max(lengths))] if lengths else [0.0, 0.0]


def _boxcar(x: np.ndarray, k: int) -> np.ndarray:
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    return (c[k:] - c[:-k]) / k


def mag_lag_ms(t_s, gyro_rad_s, mag_uT, hard_iron_uT, lags_ms=range(-60, 101, 5)) -> float:
    """How late the magnetometer is against the gyro (ms, positive: the reading shows the field as
    it was before its time stamp). The field turns in the body at -omega x (m - h), so the rate
    perpendicular to the field follows from two readings, (m x dm/dt) / |m|^2 (both smoothed over
    five readings); the lag is the shift of the gyro's rate (smoothed the same) that fits it best,
    refined by a parabola through the three best shifts."""
    rows = np.all(np.isfinite(mag_uT), axis=1)
    tm, mm = t_s[rows], mag_uT[rows]
    new = np.r_[True, np.any(np.diff(mm, axis=0) != 0, axis=1)]  # held readings count once
    tm, mm = tm[new], mm[new] - np.asarray(hard_iron_uT)[None]
    k = 5
    m_s, t_m = _boxcar(mm, k), _boxcar(tm[:, None], k)[:, 0]
    dt = np.diff(t_m)
    mid = 0.5 * (t_m[1:] + t_m[:-1])
    m_mid = 0.5 * (m_s[1:] + m_s[:-1])
    w_mag = -np.cross(m_mid, np.diff(m_s, axis=0) / dt[:, None]) / np.sum(m_mid**2, axis=1)[:, None]
    u = m_mid / np.linalg.norm(m_mid, axis=1)[:, None]
    n_g = max(1, int(round(k * float(np.median(np.diff(tm))) / float(np.median(np.diff(t_s))))))
    g_s = _boxcar(np.asarray(gyro_rad_s, float), n_g)
    t_g = _boxcar(np.asarray(t_s, float)[:, None], n_g)[:, 0]
    lags = np.asarray(list(lags_ms), float)
    res = []
    for lag in lags:
        g = np.column_stack([np.interp(mid - lag / 1000.0, t_g, g_s[:, i]) for i in range(3)])
        g_perp = g - np.sum(g * u, axis=1)[:, None] * u
        res.append(float(np.mean(np.sum((w_mag - g_perp) ** 2, axis=1))))
    res = np.asarray(res)
    i = int(np.argmin(res))
    if 0 < i < len(res) - 1:
        a, b, c = res[i - 1], res[i], res[i + 1]
        den = a - 2 * b + c
        if den > 0:
            return float(lags[i] + 0.5 * (a - c) / den * (lags[1] - lags[0]))
    return float(lags[i])


def real_metrics(folder: Path) -> dict[str, object]:
    from app.io.tyrex import read_tyrex_android

    r = read_tyrex_android(folder)
    # the walk proper: the first seconds of the Tyrex walks bring the phone from the hand into its
    # carrying pose (Phoning: 4 s from screen-up to the ear), which the simulated walks do not have
    sel = (r.t_s >= r.t_s[0] + SKIP_START_S) & (r.t_s <= r.t_s[-1] - 3.0)
    mag = r.mag_uT[sel] if r.mag_uT is not None else None
    out = walk_metrics(r.t_s[sel], r.gyro_rad_s[sel], r.accel_m_s2[sel], mag,
                       r.meta.get("android_hard_iron_uT", np.zeros(3)))
    n2 = int(2.0 * r.rate_hz)
    out["start_std_dps"] = sorted(np.degrees(r.gyro_rad_s[:n2].std(axis=0)).tolist())
    return out


def sim_metrics(context: str, seed: int, realism=None, duration_s: float = 120.0) -> dict[str, object]:
    from estimator.sim import Realism, simulate_walk

    w = simulate_walk(context, duration_s, seed, rate_hz=200.0, final_static_s=10.0,
                      realism=Realism.hard() if realism is None else realism)
    # the walk proper: from the end of the start-up ramp to the stop (before the device goes to the hand)
    sel = (w.t_s >= SKIP_START_S) & (w.t_s < w.static_start_s - 3.0)
    mag = w.mag_uT[sel] if w.mag_uT is not None else None
    out = walk_metrics(w.t_s[sel], w.gyro_rad_s[sel], w.accel_m_s2[sel], mag, w.mag_hard_iron_uT)
    n2 = int(2.0 * w.rate_hz)
    out["start_std_dps"] = sorted(np.degrees(w.gyro_rad_s[:n2].std(axis=0)).tolist())
    return out


def innovation_metrics(t_s, gyro_rad_s, accel_m_s2, mag_uT) -> dict[str, object]:
    """The calibrator's innovation statistics on one walk: per constraint (updates/min, accepted
    fraction, NIS/dof median and 95th percentile) and the motion-state fractions of its epochs."""
    from estimator.calibrator import run_calibrator

    out = run_calibrator(t_s, gyro_rad_s, accel_m_s2, mag_uT)
    minutes = float(t_s[-1] - t_s[0]) / 60.0
    per: dict[str, list] = {}
    for o in out:
        for rec in o.records:
            per.setdefault(rec.constraint, []).append((rec.accepted, rec.nis / max(rec.dof, 1)))
    cons = {}
    for name, v in per.items():
        nis = np.array([x for _, x in v if np.isfinite(x)])
        cons[name] = {"per_min": len(v) / minutes, "accepted": float(np.mean([a for a, _ in v])),
                      "nis_med": float(np.median(nis)) if nis.size else float("nan"),
                      "nis_p95": float(np.percentile(nis, 95)) if nis.size else float("nan")}
    states = [o.motion for o in out]
    frac = {m: float(np.mean([s == m for s in states])) for m in ("static", "quasi_static", "walking", "high_dynamics")}
    return {"constraints": cons, "motion": frac}


def _innov_real(folder: Path) -> dict:
    from app.io.tyrex import read_tyrex_android

    r = read_tyrex_android(folder)
    return innovation_metrics(r.t_s, r.gyro_rad_s, r.accel_m_s2, r.mag_uT)


def _innov_sim(context: str, seed: int, realism) -> dict:
    from estimator.sim import simulate_walk

    w = simulate_walk(context, 120.0, seed, rate_hz=200.0, final_static_s=10.0, realism=realism)
    sel = w.t_s < w.static_start_s - 3.0
    return innovation_metrics(w.t_s[sel], w.gyro_rad_s[sel], w.accel_m_s2[sel], w.mag_uT[sel])


def _med(vals, fmt):
    v = np.asarray([x for x in vals if np.isfinite(x)], float)
    return "-" if v.size == 0 else f"{fmt.format(np.median(v))} [{fmt.format(v.min())}-{fmt.format(v.max())}]"


def innovation_table(seeds_per_context: int | None = None) -> str:
    """Markdown: the calibrator's innovation statistics, real vs hard vs legacy simulated walks."""
    from estimator.sim import Realism

    groups = _real_groups()
    lines = []
    for c in CONTEXTS:
        folders = groups[c]["NoDist"] + groups[c]["Dist"]
        n = seeds_per_context or len(folders)
        cols = {"real": [_innov_real(d) for d in folders],
                "sim hard": [_innov_sim(c, s, Realism.hard()) for s in range(1, n + 1)],
                "sim legacy": [_innov_sim(c, s, Realism.legacy()) for s in range(1, n + 1)]}
        lines.append(f"\n### {c}: calibrator innovations (real {len(cols['real'])} walks, simulated {n} each)\n")
        lines.append("| constraint: statistic | " + " | ".join(cols) + " |")
        lines.append("|---|" + "---|" * len(cols))
        names = sorted({k for ms in cols.values() for m in ms for k in m["constraints"]})
        for name in names:
            for key, label, fmt in (("per_min", "updates/min", "{:.0f}"), ("accepted", "accepted", "{:.2f}"),
                                    ("nis_med", "NIS/dof median", "{:.2f}"), ("nis_p95", "NIS/dof p95", "{:.1f}")):
                cells = [_med([m["constraints"][name][key] if name in m["constraints"] else
                               (0.0 if key == "per_min" else float("nan")) for m in ms], fmt) for ms in cols.values()]
                lines.append(f"| {name}: {label} | " + " | ".join(cells) + " |")
        for state in ("static", "quasi_static", "walking", "high_dynamics"):
            cells = [_med([m["motion"][state] for m in ms], "{:.2f}") for ms in cols.values()]
            lines.append(f"| epochs {state} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def ablation_lines(contexts=("hold", "pocket"), seeds=(1, 2), duration_s: float = 180.0) -> str:
    """Markdown: the calibrator's convergence with each realism switch alone (and all, and none), on
    180 s walks with +3/-3/+3 deg/s injected (the accuracy benchmark's protocol)."""
    from estimator.calibrator import run_calibrator
    from estimator.scoring import score_estimates
    from estimator.sim import SWITCHES, Realism, simulate_walk

    inj = np.array([3.0, -3.0, 3.0]) * DEG
    cases = [("none (legacy)", Realism.legacy())] + [(s, Realism.legacy().with_(**{s: True})) for s in SWITCHES]
    cases.append(("all (hard)", Realism.hard()))
    walks = [(c, s) for c in contexts for s in seeds]
    lines = ["| switch on | " + " | ".join(f"{c} {s}" for c, s in walks) + " |", "|---|" + "---|" * len(walks)]
    for label, r in cases:
        cells = []
        for c, seed in walks:
            w = simulate_walk(c, duration_s, seed, realism=r)
            out = run_calibrator(w.t_s, w.gyro_rad_s + inj, w.accel_m_s2, w.mag_uT)
            t = np.array([o.t_s for o in out])
            b = np.array([o.gyro_bias_rad_s for o in out])
            truth = np.column_stack([np.interp(t, w.t_s, w.gyro_bias_rad_s[:, i]) for i in range(3)]) + inj
            ax = score_estimates(t, b / DEG, truth / DEG, 0.2, t_end=w.static_start_s)
            conv = [ax[a]["conv_time_s"] for a in "xyz"]
            rms = [ax[a]["rms_after_conv"] for a in "xyz"]
            worst_c = "never" if not all(np.isfinite(conv)) else f"{max(conv):.0f} s"
            worst_r = max((x for x in rms if np.isfinite(x)), default=float("nan"))
            cells.append(f"{worst_c} / {worst_r:.2f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return ("Worst-axis convergence time (|error| < 0.2 deg/s for good, before the final rest) / worst-axis "
            "RMS after convergence (deg/s), `estimator.calibrator` default config:\n\n" + "\n".join(lines) + "\n")


def _real_groups() -> dict[str, dict[str, list[Path]]]:
    from app.io.tyrex import context_from_name

    groups: dict[str, dict[str, list[Path]]] = {c: {"NoDist": [], "Dist": []} for c in CONTEXTS}
    for d in sorted(TYREX.iterdir()):
        c = context_from_name(d.name)
        if c in groups:
            groups[c]["Dist" if "_Dist_" in d.name else "NoDist"].append(d)
    return groups


_ROWS = (  # (label, key, index or None, format)
    ("rate RMS, lowest axis (deg/s)", "rms_dps", 0, "{:.1f}"),
    ("rate RMS, middle axis (deg/s)", "rms_dps", 1, "{:.1f}"),
    ("rate RMS, highest axis (deg/s)", "rms_dps", 2, "{:.1f}"),
    *((f"rate power {a:g}-{b:g} Hz (deg/s)^2", "gyro_bp", i, "{:.0f}") for i, (a, b) in enumerate(BANDS_HZ)),
    *((f"force power {a:g}-{b:g} Hz (m/s^2)^2", "accel_bp", i, "{:.2f}") for i, (a, b) in enumerate(BANDS_HZ)),
    ("step cadence (Hz)", "cadence_hz", None, "{:.2f}"),
    ("start: rate std, lowest axis (deg/s)", "start_std_dps", 0, "{:.2f}"),
    ("|m| 5-95 % range (uT)", "mag_norm_range_uT", None, "{:.1f}"),
    ("|m| max deviation (uT)", "mag_norm_max_dev_uT", None, "{:.0f}"),
    ("share of readings with |m| > 5 uT off its median", "mag_disturbed_share", 0, "{:.2f}"),
    ("share of readings with |m| > 12 uT off its median", "mag_disturbed_share", 1, "{:.2f}"),
    ("|m| > 5 uT off: median episode (s)", "mag_episode_s", 0, "{:.1f}"),
    ("|m| > 5 uT off: longest episode (s)", "mag_episode_s", 1, "{:.1f}"),
    ("dip 5-95 % range (deg)", "dip_range_deg", None, "{:.1f}"),
    ("magnetometer lag behind the gyro (ms)", "mag_lag_ms", None, "{:.0f}"),
)


def _cell(ms: list[dict], key: str, idx, fmt: str) -> str:
    vals = [m[key] if idx is None else m[key][idx] for m in ms if key in m]
    if not vals:
        return "-"
    v = np.asarray(vals, float)
    return f"{fmt.format(np.median(v))} [{fmt.format(v.min())}-{fmt.format(v.max())}]"


def realism_table(seeds_per_context: int | None = None, realism=None) -> tuple[str, dict]:
    """The markdown table and the raw metrics ``{context: {"real": [...], "real_dist": [...], "sim": [...]}}``."""
    groups = _real_groups()
    raw: dict[str, dict[str, list[dict]]] = {}
    for c in CONTEXTS:
        real = [real_metrics(d) for d in groups[c]["NoDist"]]
        dist = [real_metrics(d) for d in groups[c]["Dist"]]
        n = seeds_per_context or (len(real) + len(dist))
        sim = [sim_metrics(c, s, realism) for s in range(1, n + 1)]
        raw[c] = {"real": real, "real_dist": dist, "sim": sim}
    lines = []
    for c in CONTEXTS:
        r = raw[c]
        lines.append(f"\n### {c} (real NoDist {len(r['real'])} walks, real Dist {len(r['real_dist'])}, "
                     f"simulated {len(r['sim'])})\n")
        lines.append("| metric | real NoDist | real Dist | simulated |")
        lines.append("|---|---|---|---|")
        for label, key, idx, fmt in _ROWS:
            lines.append(f"| {label} | {_cell(r['real'], key, idx, fmt)} | {_cell(r['real_dist'], key, idx, fmt)} "
                         f"| {_cell(r['sim'], key, idx, fmt)} |")
    return "\n".join(lines) + "\n", raw


def code_version() -> str:
    """The commit the tables were made with, and whether estimator/ had uncommitted changes."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "estimator"], cwd=root, capture_output=True,
                               text=True, timeout=10).stdout.rstrip("\n")
    except (OSError, subprocess.SubprocessError):
        return "unknown (no git)"
    if not head:
        return "unknown (no git)"
    return head + (" with uncommitted changes in estimator/ (" + ", ".join(line[3:] for line in dirty.splitlines())
                   + ")" if dirty else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.sim_realism", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None, help="simulated walks per context (default: as many as real)")
    ap.add_argument("--legacy", action="store_true", help="compare the legacy simulator instead of the hard one")
    ap.add_argument("-o", "--out", default=str(OUT), help=f"markdown file to write (default {OUT})")
    ap.add_argument("--no-innovations", dest="innovations", action="store_false",
                    help="skip the calibrator innovation statistics (the slow part)")
    ap.add_argument("--ablation", action="store_true",
                    help="also the calibrator's convergence with each switch alone (hold, pocket; seeds 1, 2)")
    args = ap.parse_args(argv)
    if not TYREX.is_dir():
        print(f"sim_realism: {TYREX}: the Tyrex Android walks are not there", file=sys.stderr)
        return 2
    from estimator.sim import Realism

    realism = Realism.legacy() if args.legacy else Realism.hard()
    table, _ = realism_table(args.seeds, realism)
    head = (f"# Simulated ({'legacy' if args.legacy else 'hard'}) vs real Tyrex walks\n\n"
            "Median over the walks [min-max]. Generated by `python -m benchmarks.sim_realism`"
            f"{' --ablation' if args.ablation else ''} at {code_version()}.\n\n"
            "## Signals\n")
    text = head + table
    if args.innovations:
        text += "\n## Calibrator innovations\n" + innovation_table(args.seeds)
    if args.ablation:
        text += "\n## What each switch costs the calibrator\n\n" + ablation_lines()
    text += NOTES
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
