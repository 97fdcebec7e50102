"""Fatigue of welded steel details: rainflow counting (ASTM E1049-85), the EN 1993-1-9 S-N curves, Palmgren-Miner.

A pure, self-contained module (numpy, the ``rainflow`` library and `boompump.errors` only) that every study calls:
the co-simulation's stress histories (`assess`), the sweep's periodic steady states (`assess_periodic`, and
`assess_periodic_many` for a whole batch of sections and frequencies at once) and the controller evaluation.
Stresses are in MPa here (the unit of EN 1993-1-9's detail categories); time in s, life in hours.

Rainflow counting is the ``rainflow`` library (3.3.0, MIT, pure Python, no dependencies), ASTM E1049-85 section
5.4.4 with half cycles of the residue counted 0.5. It was chosen over ``fatpack`` (0.7.8) because
- it counts the exact ranges: fatpack's ``find_reversals`` quantises the signal to k = 64 levels by default (the ASTM
  example's range 4 comes out as 4.08), which would bias damage ~ range^3-5;
- it implements the standard's half-cycle rule itself (``extract_cycles`` yields count 0.5 for residue ranges), where
  fatpack returns the residue for the caller to close or count;
- it is lighter (no dependency at all; fatpack needs numpy) and is maintained (3.3.0 supports Python 3.11-3.15);
- it was faster on the signals that matter here (one stroke period, 96 samples: ~30 us against ~55 us for fatpack's
  reversals + cycles), and both are pure Python, so the speed comes from the reduction below anyway.
Only the reversals (turning points) are handed to the library: they are found with numpy first (`_reversal_mask`,
the same points as the library's own ``reversals``, plateaus included), which makes a call ~10x cheaper.

S-N curve (EN 1993-1-9 section 7.1, Figure 7.1, direct stress ranges; γFf = 1.0, γMf on the resistance side, i.e.
the factored range Δσ' = γMf·Δσ is set against the curve of the detail category ΔσC)::

    N = NC·(ΔσC/Δσ')^3   for Δσ' >= ΔσD                  NC = 2e6,  eq. 7.1 (m = 3)
    N = ND·(ΔσD/Δσ')^5   for ΔσL <= Δσ' < ΔσD            ND = 5e6,  eq. 7.2 (m = 5)
    N = inf              for Δσ' < ΔσL (cut-off)          NL = 1e8
    ΔσD = (NC/ND)^(1/3)·ΔσC = 0.737·ΔσC,   ΔσL = (ND/NL)^(1/5)·ΔσD = 0.549·ΔσD

Palmgren-Miner: D = Σ n_i/N_i over the counted cycles of an analysis window of T s; damage per hour
d_h = D·3600/T (1/h); life L = 1/d_h (h of the analysed condition; inf when d_h = 0).

Equivalent constant-amplitude range at 2e6 cycles, Δσ_E,2e6 (MPa): the constant range that, applied NC = 2e6
times, does the damage of 2e6 cycles of the analysed condition, on the same (factored) curve::

    N(γMf·Δσ_E,2e6) = n_tot/D          n_tot = Σ n_i, the counted cycles (half cycles 0.5)

so for a stationary condition it does not depend on the window's length, a constant-amplitude stress of range Δσ
gives Δσ_E,2e6 = Δσ on either slope, and γMf·Δσ_E,2e6 <= ΔσC exactly when 2e6 cycles of the condition leave
D <= 1 (EN 1993-1-9 eq. 8.2's check with the number of cycles fixed at NC instead of a design life). When
n_tot/D > NL (most cycles below the cut-off) the m = 5 line is extended below ΔσL for this inversion; D = 0 gives 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import rainflow

from boompump.errors import InputError

DETAIL_CATEGORIES_MPA = (160, 140, 125, 112, 100, 90, 80, 71, 63, 56, 50, 45, 40, 36)
"""The detail categories ΔσC of EN 1993-1-9 Tables 8.1-8.10 (direct stress ranges), MPa at NC cycles."""
N_C = 2.0e6  # cycles at the detail category ΔσC
N_D = 5.0e6  # constant-amplitude fatigue limit: slope 3 -> 5
N_L = 1.0e8  # cut-off limit: no damage below ΔσL
SLOPE_1 = 3.0
SLOPE_2 = 5.0
D_RATIO = (N_C / N_D) ** (1.0 / SLOPE_1)  # ΔσD/ΔσC = 0.7368
L_RATIO = (N_D / N_L) ** (1.0 / SLOPE_2)  # ΔσL/ΔσD = 0.5493
SECONDS_PER_HOUR = 3600.0
_CATEGORY_SET = frozenset(float(c) for c in DETAIL_CATEGORIES_MPA)


# ---------------------------------------------------------------------------------------------- input checks
def check_detail_category(value: object, field_name: str = "detail_category_mpa") -> float:
    """The detail category ΔσC (MPa) as a float, or `InputError` naming ``field_name`` if it is not in the tables."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not ok or float(value) not in _CATEGORY_SET:
        allowed = ", ".join(str(c) for c in DETAIL_CATEGORIES_MPA)
        raise InputError(f"{field_name}: must be an EN 1993-1-9 detail category ({allowed} MPa), got {value!r}")
    return float(value)


def check_gamma_mf(value: object, field_name: str = "gamma_mf") -> float:
    """The partial factor γMf as a float, or `InputError` naming ``field_name`` unless it is a finite number > 0."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or float(value) <= 0.0:
        raise InputError(f"{field_name}: must be a finite number > 0 (EN 1993-1-9 Table 3.1: 1.0-1.35), got {value!r}")
    return float(value)


def _check_positive(value: float, field_name: str) -> float:
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool) \
            or not math.isfinite(float(value)) or float(value) <= 0.0:
        raise InputError(f"{field_name}: must be a finite number of seconds > 0, got {value!r}")
    return float(value)


def _check_history(stress: object, field_name: str, ndim: int = 1) -> np.ndarray:
    x = np.asarray(stress, dtype=float)
    if x.ndim != ndim:
        shape = "a 1-D array (one time history)" if ndim == 1 else "a 2-D array (one period per row)"
        raise InputError(f"{field_name}: must be {shape}, got shape {x.shape}")
    if not np.isfinite(x).all():
        bad = np.argwhere(~np.isfinite(x))[0]
        where = f"sample {bad[0]}" if ndim == 1 else f"row {bad[0]}, sample {bad[1]}"
        raise InputError(f"{field_name}: must be finite, got {x[tuple(bad)]} at {where}")
    return x


# ---------------------------------------------------------------------------------------------- rainflow counting
def _reversal_mask(x: np.ndarray) -> np.ndarray:
    """The reversals of each row of ``x`` (n_rows, n_samples): the first and last samples and the samples where the
    slope changes sign, a plateau marked at its last sample (the same values as ``rainflow.reversals``)."""
    n = x.shape[1]
    mask = np.zeros(x.shape, dtype=bool)
    if n == 0:
        return mask
    mask[:, 0] = True
    mask[:, -1] = True
    if n < 3:
        return mask
    s = np.sign(np.diff(x, axis=1))  # slope leaving sample j, j = 0 .. n-2
    # the last nonzero slope at or before j (0 until the first one): forward fill through plateaus
    idx = np.where(s != 0, np.arange(n - 1), 0)
    np.maximum.accumulate(idx, axis=1, out=idx)
    s_in = np.take_along_axis(s, idx, axis=1)  # slope arriving at sample j+1 (0 before the first change)
    mask[:, 1:-1] = (s[:, 1:] != 0) & (s_in[:, :-1] != 0) & (s[:, 1:] != s_in[:, :-1])
    return mask


def _aggregate(cycles) -> tuple[np.ndarray, np.ndarray]:
    """Sum the counts of equal ranges, drop zero ranges: (ranges ascending, counts)."""
    acc: dict[float, float] = {}
    for rng, _mean, count, _i0, _i1 in cycles:
        if rng > 0.0:
            acc[rng] = acc.get(rng, 0.0) + count
    if not acc:
        return np.zeros(0), np.zeros(0)
    keys = sorted(acc)
    return np.array(keys), np.array([acc[k] for k in keys])


def rainflow_cycles(stress: object, field_name: str = "stress_mpa") -> tuple[np.ndarray, np.ndarray]:
    """Rainflow count of a time history per ASTM E1049-85 section 5.4.4 (residue ranges count 0.5).

    Parameters
    ----------
    stress : array_like, shape (n,)
        The history (any unit; MPa where it feeds the S-N curve). NaN or inf is refused.
    field_name : str
        The name the error message gives the history.

    Returns
    -------
    ranges, counts : ndarray
        The distinct nonzero ranges ascending (the history's unit) and their cycle counts (multiples of 0.5).
    """
    x = _check_history(stress, field_name)
    if x.size < 2:
        return np.zeros(0), np.zeros(0)
    return _aggregate(rainflow.extract_cycles(_reversals_1d(x)))


def _reversals_1d(x: np.ndarray) -> list[float]:
    """The reversals of a 1-D history (`_reversal_mask`'s values, fewer numpy calls: the single-signal path)."""
    d = np.diff(x)
    y = np.concatenate((x[:1], x[1:][d != 0]))  # plateaus merged
    dy = np.diff(y)
    if dy.size < 2:
        return y[[0, -1]].tolist()
    inner = y[1:-1][dy[:-1] * dy[1:] < 0]
    return [float(y[0])] + inner.tolist() + [float(y[-1])]


def _rotate_closed(x: np.ndarray) -> np.ndarray:
    """Each row (one period) rotated to start at its maximum and closed by repeating that sample: (n_rows, n + 1)."""
    n = x.shape[1]
    start = np.argmax(x, axis=1)
    take = (start[:, None] + np.arange(n + 1)[None, :]) % n
    return np.take_along_axis(x, take, axis=1)


def _periodic_reversals(x: np.ndarray) -> list[list[float]]:
    """The reversals of each row of ``x`` (one period per row), rotated to start at the row's maximum and closed."""
    closed = _rotate_closed(x)
    mask = _reversal_mask(closed)
    flat = closed[mask].tolist()
    ends = np.cumsum(mask.sum(axis=1)).tolist()
    out, start = [], 0
    for end in ends:
        out.append(flat[start:end])
        start = end
    return out


def periodic_cycles(stress_one_period: object, field_name: str = "stress_mpa") -> tuple[np.ndarray, np.ndarray]:
    """Exact rainflow count of one period of a periodic signal repeated forever (ASTM E1049-85 section 5.4.5).

    The period (n samples, the sample at n would equal sample 0) is rotated to start at its maximum and closed by
    that sample; the library then counts it. Every range of a period is a full cycle (the residue is the closing
    maximum-minimum range, counted as two equal halves by the library and summed here), so the counts are whole
    numbers: per period, what a long repetition counts once its start-up residue is left aside.

    Returns
    -------
    ranges, counts : ndarray
        The distinct nonzero ranges ascending and their cycles per period (whole numbers).
    """
    x = _check_history(stress_one_period, field_name)
    if x.size < 2:
        return np.zeros(0), np.zeros(0)
    i = int(np.argmax(x))
    closed = np.concatenate((x[i:], x[:i + 1]))  # starts and ends at the maximum
    return _aggregate(rainflow.extract_cycles(_reversals_1d(closed)))


# ---------------------------------------------------------------------------------------------- S-N curve, Miner
def _cycles_to_failure(range_mpa: np.ndarray, category: float, gamma_mf: float) -> np.ndarray:
    r = gamma_mf * np.abs(range_mpa)
    d_mpa = D_RATIO * category
    l_mpa = L_RATIO * d_mpa
    with np.errstate(divide="ignore"):
        n = np.where(r >= d_mpa, N_C * (category / r) ** SLOPE_1, N_D * (d_mpa / r) ** SLOPE_2)
    return np.where(r >= l_mpa, n, np.inf)


def cycles_to_failure(range_mpa: object, category: float, gamma_mf: float) -> np.ndarray | float:
    """Endurance N(Δσ) of EN 1993-1-9 Figure 7.1, eq. 7.1-7.2 (see the module docstring), vectorised.

    Parameters
    ----------
    range_mpa : array_like
        Stress ranges Δσ, MPa (γFf = 1.0).
    category : float
        Detail category ΔσC, MPa at NC = 2e6 (one of `DETAIL_CATEGORIES_MPA`).
    gamma_mf : float
        Partial factor γMf > 0: the range γMf·Δσ is set against the curve.

    Returns
    -------
    ndarray or float
        Cycles to failure, inf below the cut-off γMf·Δσ < ΔσL; a float for a scalar range.
    """
    c = check_detail_category(category)
    g = check_gamma_mf(gamma_mf)
    n = _cycles_to_failure(np.asarray(range_mpa, dtype=float), c, g)
    return float(n) if n.ndim == 0 else n


def _damage(ranges: np.ndarray, counts: np.ndarray, category: float, gamma_mf: float) -> float:
    return float(np.sum(counts / _cycles_to_failure(ranges, category, gamma_mf)))


def miner_damage(ranges_mpa: object, counts: object, category: float, gamma_mf: float) -> float:
    """Palmgren-Miner damage D = Σ n_i/N(Δσ_i) of counted cycles (ranges in MPa, counts in cycles), dimensionless."""
    return _damage(np.asarray(ranges_mpa, float), np.asarray(counts, float), check_detail_category(category),
                   check_gamma_mf(gamma_mf))


def _equivalent_range(damage: float, n_cycles: float, category: float, gamma_mf: float) -> float:
    if damage <= 0.0 or n_cycles <= 0.0:
        return 0.0
    n_eq = n_cycles / damage
    if n_eq <= N_D:
        return category * (N_C / n_eq) ** (1.0 / SLOPE_1) / gamma_mf
    return D_RATIO * category * (N_D / n_eq) ** (1.0 / SLOPE_2) / gamma_mf


def equivalent_stress_range(ranges_mpa: object, counts: object, category: float, gamma_mf: float) -> float:
    """Δσ_E,2e6 (MPa): the constant range whose 2e6 cycles do the damage of 2e6 cycles of the counted spectrum,
    N(γMf·Δσ_E,2e6) = Σn_i / Σ(n_i/N_i) on the curve of ``category`` (module docstring); 0 when the damage is 0."""
    c, g = check_detail_category(category), check_gamma_mf(gamma_mf)
    r, n = np.asarray(ranges_mpa, float), np.asarray(counts, float)
    return _equivalent_range(_damage(r, n, c, g), float(n.sum()), c, g)


def stress_range_histogram(ranges_mpa: object, counts: object, n_bins: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Histogram of counted cycles: ``n_bins`` equal bins from 0 to the largest range (edges in MPa, n_bins + 1
    of them; [0, 1] MPa when nothing was counted) and the cycles in each bin (the counts' unit)."""
    r, n = np.asarray(ranges_mpa, float), np.asarray(counts, float)
    top = float(r.max()) if r.size else 0.0
    top = top if top > 0.0 else 1.0
    k = np.minimum((r * (n_bins / top)).astype(np.intp), n_bins - 1)  # bin i: [i, i + 1)·top/n_bins, last closed
    return np.linspace(0.0, top, n_bins + 1), np.bincount(k, weights=n, minlength=n_bins).astype(float)


# ---------------------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class FatigueResult:
    """The fatigue of one detail under one analysed condition (EN 1993-1-9, Palmgren-Miner).

    Attributes
    ----------
    damage_per_hour : float
        Miner damage per hour of the condition, d_h = D·3600/T, 1/h.
    life_hours : float
        1/d_h, hours of the condition to D = 1 (inf when nothing is above the cut-off).
    equivalent_stress_range_mpa : float
        Δσ_E,2e6, MPa (module docstring: N(γMf·Δσ_E) = n_tot/D).
    max_stress_range_mpa : float
        The largest counted range, MPa (0 if none).
    detail_category_mpa : float
        ΔσC, MPa.
    gamma_mf : float
        γMf.
    cycles_per_hour : float
        Counted cycles per hour of the condition (half cycles 0.5).
    histogram_edges_mpa, histogram_cycles_per_hour : ndarray
        The stress-range histogram: bin edges in MPa and counted cycles per hour of the condition in each bin.
    """

    damage_per_hour: float
    life_hours: float
    equivalent_stress_range_mpa: float
    max_stress_range_mpa: float
    detail_category_mpa: float
    gamma_mf: float
    cycles_per_hour: float
    histogram_edges_mpa: np.ndarray = field(repr=False)
    histogram_cycles_per_hour: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, float | None]:
        """The JSON record (summary.json's ``fatigue`` entry of a section); an infinite life is null (JSON has no
        infinity), meaning no counted range reaches the cut-off."""
        life = self.life_hours if math.isfinite(self.life_hours) else None
        return {"damage_per_hour": self.damage_per_hour, "life_hours": life,
                "equivalent_stress_range_mpa": self.equivalent_stress_range_mpa,
                "max_stress_range_mpa": self.max_stress_range_mpa, "detail_category_mpa": self.detail_category_mpa}


def _result(ranges: np.ndarray, counts: np.ndarray, duration_s: float, category: float, gamma_mf: float,
            n_bins: int) -> FatigueResult:
    per_hour = SECONDS_PER_HOUR / duration_s
    damage = _damage(ranges, counts, category, gamma_mf)
    d_h = damage * per_hour
    edges, hist = stress_range_histogram(ranges, counts * per_hour, n_bins)
    return FatigueResult(
        damage_per_hour=d_h, life_hours=1.0 / d_h if d_h > 0.0 else math.inf,
        equivalent_stress_range_mpa=_equivalent_range(damage, float(counts.sum()), category, gamma_mf),
        max_stress_range_mpa=float(ranges.max()) if ranges.size else 0.0, detail_category_mpa=category,
        gamma_mf=gamma_mf, cycles_per_hour=float(counts.sum()) * per_hour,
        histogram_edges_mpa=edges, histogram_cycles_per_hour=hist)


def assess(stress_mpa: object, duration_s: float, category: float, gamma_mf: float,
           n_bins: int = 20) -> FatigueResult:
    """Fatigue of a stress time history ``stress_mpa`` (MPa, shape (n,)) lasting ``duration_s`` (s): rainflow
    (`rainflow_cycles`, half cycles 0.5), Miner on the curve of ``category`` (ΔσC, MPa) with ``gamma_mf``, scaled
    to an hour (d_h = D·3600/duration_s)."""
    c, g = check_detail_category(category), check_gamma_mf(gamma_mf)
    t = _check_positive(duration_s, "duration_s")
    ranges, counts = rainflow_cycles(stress_mpa)
    return _result(ranges, counts, t, c, g, n_bins)


def assess_periodic(stress_one_period_mpa: object, period_s: float, category: float, gamma_mf: float,
                    n_bins: int = 20) -> FatigueResult:
    """Fatigue of a periodic steady state given by one period ``stress_one_period_mpa`` (MPa, n samples, the
    sample at n equal to sample 0) of ``period_s`` (s): exact counting (`periodic_cycles`), d_h = D_period·3600/T."""
    c, g = check_detail_category(category), check_gamma_mf(gamma_mf)
    t = _check_positive(period_s, "period_s")
    ranges, counts = periodic_cycles(stress_one_period_mpa)
    return _result(ranges, counts, t, c, g, n_bins)


@dataclass(frozen=True, eq=False)
class PeriodicFatigue:
    """`assess_periodic_many`'s figures, one entry per row: damage_per_hour (1/h), life_hours (h, inf for none),
    equivalent_stress_range_mpa (Δσ_E,2e6, MPa), max_stress_range_mpa (MPa)."""

    damage_per_hour: np.ndarray
    life_hours: np.ndarray
    equivalent_stress_range_mpa: np.ndarray
    max_stress_range_mpa: np.ndarray


def assess_periodic_many(stress_periods_mpa: object, period_s: object, category: object,
                         gamma_mf: object) -> PeriodicFatigue:
    """`assess_periodic` for many periodic signals at once (the sweep's sections x frequencies), without histograms.

    Parameters
    ----------
    stress_periods_mpa : array_like, shape (n_rows, n_samples)
        One period per row, MPa.
    period_s, category, gamma_mf : float or array_like, shape (n_rows,)
        The period (s), detail category ΔσC (MPa) and γMf of each row (scalars broadcast).

    The reversals of all rows are found in one numpy pass, the library counts each row's reversals, and the curve
    is evaluated once over every counted range: the same figures as `assess_periodic` row by row (tested exactly).
    """
    x = _check_history(stress_periods_mpa, "stress_periods_mpa", ndim=2)
    rows = x.shape[0]
    t = np.broadcast_to(np.asarray(period_s, dtype=float), (rows,))
    for v in np.unique(t):
        _check_positive(float(v), "period_s")
    cats = np.broadcast_to(np.asarray(category, dtype=float), (rows,))
    gams = np.broadcast_to(np.asarray(gamma_mf, dtype=float), (rows,))
    for v in np.unique(cats):
        check_detail_category(float(v), "category")
    for v in np.unique(gams):
        check_gamma_mf(float(v), "gamma_mf")
    row_of, rng, cnt = [], [], []
    if x.shape[1] >= 2:
        for i, rev in enumerate(_periodic_reversals(x)):
            for r, _m, c, _i0, _i1 in rainflow.extract_cycles(rev):
                if r > 0.0:
                    row_of.append(i)
                    rng.append(r)
                    cnt.append(c)
    row_of, rng, cnt = np.array(row_of, dtype=np.intp), np.array(rng, float), np.array(cnt, float)
    c_i, g_i = cats[row_of], gams[row_of]
    r_f = g_i * rng  # the curve of _cycles_to_failure, with per-cycle category and γMf
    d_i = D_RATIO * c_i
    with np.errstate(divide="ignore"):
        n_i = np.where(r_f >= d_i, N_C * (c_i / r_f) ** SLOPE_1, N_D * (d_i / r_f) ** SLOPE_2)
    n_i = np.where(r_f >= L_RATIO * d_i, n_i, np.inf)
    damage = np.bincount(row_of, weights=cnt / n_i, minlength=rows)
    n_tot = np.bincount(row_of, weights=cnt, minlength=rows)
    max_r = np.zeros(rows)
    np.maximum.at(max_r, row_of, rng)
    d_h = damage * SECONDS_PER_HOUR / t
    with np.errstate(divide="ignore"):
        life = np.where(d_h > 0.0, 1.0 / d_h, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        n_eq = n_tot / damage
        eq = np.where(n_eq <= N_D, cats * (N_C / n_eq) ** (1.0 / SLOPE_1),
                      D_RATIO * cats * (N_D / n_eq) ** (1.0 / SLOPE_2)) / gams
    eq = np.where((damage > 0.0) & (n_tot > 0.0), eq, 0.0)
    return PeriodicFatigue(damage_per_hour=d_h, life_hours=life, equivalent_stress_range_mpa=eq,
                           max_stress_range_mpa=max_r)
