"""A band on the resonance map: `sweep --ensemble N` on the sweep's linear engine.

Each member (the registry's members: `members.sample`, `members.member_inputs`, f1 recalibrated as for `simulate`) is
one worker task that computes the whole grid. This is the cache the members need: per member, its boom is compiled
once, each configuration's modal model (`sweep.linear_engine.configuration_model`) is built once and serves every
frequency, and its pump spectra (`sweep.spectra.pump_spectrum`, one per frequency and head node, as the nominal
sweep has) serve every configuration. Then all its points are computed at once (`linear_engine._points_task`, a
configuration's row at a time). The arithmetic is the nominal sweep's, so a member whose parameters are the nominal
values gives the nominal grid bit for bit (tested).

The pump's pipeline length is the boom's path length. It depends only on the link lengths, which no registry
parameter changes, so the nominal's is used for every member. The members' spectra are not written to the
on-disk spectrum cache: N x frequencies x head nodes small files, each used once. A member whose pump parameters
are the nominal's (a registry whose parameters touch the boom only) reads the nominal sweep's spectra from that
cache instead of recomputing them: its cost is then its calibration, its modal models and its points.

Reduced to:

* per (configuration, frequency) and quantity of `sweep.spec.QUANTITIES`: the 5/50/95 % values over the members
  (`numpy.nanpercentile`; a member's failed point is left out of that point), and the Spearman rank correlation
  of each parameter with it (`point_rank_correlations`);
* per configuration, the headline numbers of `HEADLINES` (the largest tip response over the frequencies, where it
  lies, the natural frequencies, the safe band), each with its band, the nominal and the ranked parameters
  (`run.band_of`, the statistics of `simulate --ensemble`).
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from boompump.errors import InputError
from boompump.progress import ProgressBar

from . import members as mb
from .run import PERCENTILES, SAMPLER, Plan, _finite, _ignore_sigint, band_of, check_workers

#: headline -> (unit, label): the numbers of one configuration's row that the ensemble reports.
HEADLINES: dict[str, tuple[str, str]] = {
    "peak_tip5_acceleration_rms": ("m s-2", "largest tip-5 acceleration RMS over the stroke frequencies"),
    "peak_frequency": ("Hz", "stroke frequency of the largest tip-5 acceleration RMS"),
    "peak_tip5_acceleration_peak": ("m s-2", "largest tip-5 acceleration peak over the stroke frequencies"),
    "peak_cylinder_force_amplitude": ("N", "largest cylinder force amplitude over the stroke frequencies"),
    "first_natural_frequency": ("Hz", "first natural frequency"),
    "second_natural_frequency": ("Hz", "second natural frequency"),
    "safe_band_low": ("Hz", "lower end of the widest safe stroke-frequency band"),
    "safe_band_high": ("Hz", "upper end of the widest safe stroke-frequency band"),
}


def _quantities() -> tuple[str, ...]:
    from boompump.studies.sweep.spec import QUANTITIES

    return tuple(QUANTITIES)


def warm_up() -> None:
    """A worker's start: Ctrl-C is the parent's, then the linear engine's imports and kernels."""
    from boompump.studies.sweep.linear_engine import warm_up as linear_warm_up

    _ignore_sigint()
    linear_warm_up()


def sweep_member(index: int, boom, pump, registry, values, f1_target_hz, configurations, frequencies_hz,
                 pipeline_length_m: float, nominal_spectra=None) -> dict:
    """One member over the whole grid (a worker task): {"member", "status", "values" (C, F, Q) in `QUANTITIES`
    order, NaN where a point failed; "natural_frequencies_hz" (C, N_MODES); "failed_points"; "ei_scale";
    "wall_time_s"}. ``nominal_spectra``: (the nominal sweep's pump parameters, its pump file's text): a member whose
    pump parameters are those (no registry parameter touches the pump) reads its spectra from the nominal sweep's
    spectra cache (`spectra.SpectrumCache`), computing only those not there."""
    from boompump.studies.sweep import linear_engine, spectra
    from boompump.studies.sweep.spec import N_MODES

    t0 = time.perf_counter()
    q = _quantities()
    out = np.full((len(configurations), len(frequencies_hz), len(q)), np.nan)
    nat = np.full((len(configurations), N_MODES), np.nan)
    try:
        inputs = mb.member_inputs(boom, pump, registry, values, f1_target_hz)
        params = inputs.pump.replace(pipeline_length_m=pipeline_length_m)
    except InputError as exc:
        return {"member": index, "status": mb.input_status(exc), "values": out, "natural_frequencies_hz": nat,
                "failed_points": out.shape[0] * out.shape[1], "ei_scale": float("nan"),
                "wall_time_s": time.perf_counter() - t0}
    models = linear_engine._model_task(inputs.boom, list(configurations), params)
    nodes = {h for m in models if not isinstance(m, str) for h in spectra.head_nodes(m.head_m)}
    jobs = [(fi, h) for fi in range(len(frequencies_hz)) for h in sorted(nodes)]
    table = _member_spectra(jobs, frequencies_hz, params, nominal_spectra)
    failed = 0
    for ci, m in enumerate(models):
        if isinstance(m, str):
            failed += len(frequencies_hz)
            continue
        heads = spectra.head_nodes(m.head_m)
        tables = []
        for fi in range(len(frequencies_hz)):
            pair = [table[fi, h] for h in heads]
            err = next((s for s in pair if isinstance(s, str)), None)
            tables.append(err if err is not None else dict(zip(heads, pair)))
        for fi, r in enumerate(linear_engine._points_task(m, tables)):
            if "error" in r:
                failed += 1
            else:
                out[ci, fi] = [r[k] for k in q]
        f_n = m.natural_frequencies_hz[:N_MODES]
        nat[ci, : len(f_n)] = f_n
    return {"member": index, "status": "complete", "values": out, "natural_frequencies_hz": nat,
            "failed_points": failed, "ei_scale": inputs.ei_scale, "wall_time_s": time.perf_counter() - t0}


def _member_spectra(jobs: list, frequencies_hz, params, nominal_spectra) -> dict:
    """(frequency index, head node) -> the member's `PumpSpectrum` (or its error): from the nominal sweep's cache
    when the member's pump is the nominal's (``nominal_spectra``, `sweep_member`), else computed."""
    from boompump.studies.sweep import spectra
    from boompump.studies.sweep.spec import DamagedRecord

    table: dict = {}
    if nominal_spectra is not None and params == nominal_spectra[0]:
        cache = spectra.SpectrumCache(params, nominal_spectra[1])
        for fi, h in jobs:
            try:
                s = cache.load(frequencies_hz[fi], h)
            except DamagedRecord:
                s = None  # recomputed below (the nominal sweep has said so on stderr)
            if s is not None:
                table[fi, h] = s
    todo = [j for j in jobs if j not in table]
    table.update(zip(todo, spectra._spectra_task([(frequencies_hz[fi], h) for fi, h in todo], params)))
    return table


def headlines(values: np.ndarray, natural_hz: np.ndarray, frequencies_hz, threshold_m_s2: float) -> np.ndarray:
    """The `HEADLINES` of one grid (values (C, F, Q), natural frequencies (C, modes)): (C, len(HEADLINES)), NaN
    where a row has no finite point (or no safe band)."""
    from boompump.studies.sweep.outputs import safe_band

    q = _quantities()
    f = np.asarray(frequencies_hz, dtype=float)
    rms = values[:, :, q.index("tip5_acceleration_rms")]
    out = np.full((values.shape[0], len(HEADLINES)), np.nan)
    _, lo, hi = safe_band(SimpleNamespace(values={"tip5_acceleration_rms": rms},
                                          spec=SimpleNamespace(frequencies_hz=f)), threshold_m_s2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN row: NaN
        for ci in range(values.shape[0]):
            row = rms[ci]
            if np.isfinite(row).any():
                out[ci, 0] = np.nanmax(row)
                out[ci, 1] = f[int(np.nanargmax(row))]
                out[ci, 2] = np.nanmax(values[ci, :, q.index("tip5_acceleration_peak")])
                out[ci, 3] = np.nanmax(values[ci, :, q.index("max_cylinder_force_amplitude")])
    out[:, 4], out[:, 5] = natural_hz[:, 0], natural_hz[:, 1]
    out[:, 6], out[:, 7] = lo, hi
    return out


def nan_percentiles(y: np.ndarray) -> np.ndarray:
    """``numpy.nanpercentile(y, PERCENTILES, axis=0)``, bit for bit, in one vectorised ``numpy.percentile`` over the
    points every member computed (nanpercentile runs a Python-level loop over the points: 1 s for a 3000-point map),
    nanpercentile at the others."""
    out = np.full((len(PERCENTILES),) + y.shape[1:], np.nan)
    flat, res = y.reshape(len(y), -1), out.reshape(len(PERCENTILES), -1)
    full = np.isfinite(flat).all(axis=0)
    if full.any():
        res[:, full] = np.percentile(flat[:, full], PERCENTILES, axis=0)
    if not full.all():
        res[:, ~full] = np.nanpercentile(flat[:, ~full], PERCENTILES, axis=0)
    return out


def _ranks(a: np.ndarray) -> np.ndarray:
    """Average ranks along axis 0 (ties share their mean rank, as `scipy.stats.rankdata`)."""
    from scipy.stats import rankdata

    return rankdata(a, axis=0)


def point_rank_correlations(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's ρ of each parameter (columns of ``x``, (n, d)) with ``y`` (n, ...) at every point: (d, ...).
    Points where a member is not finite use only the finite members; ρ is NaN with fewer than 3 or when ``y`` is
    constant there (as `run.rank_correlations`)."""
    n, d = x.shape
    flat = y.reshape(n, -1)
    rho = np.full((d, flat.shape[1]), np.nan)
    full = np.isfinite(flat).all(axis=0)

    def corr(rx: np.ndarray, ry: np.ndarray) -> np.ndarray:  # Pearson of ranks, (d, k)
        rx = rx - rx.mean(axis=0)
        ry = ry - ry.mean(axis=0)
        den = np.sqrt((rx**2).sum(axis=0))[:, None] * np.sqrt((ry**2).sum(axis=0))[None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, (rx.T @ ry) / np.where(den > 0, den, 1.0), np.nan)

    if n >= 3 and full.any():
        rho[:, full] = corr(_ranks(x), _ranks(flat[:, full]))
    for k in np.nonzero(~full)[0]:
        ok = np.isfinite(flat[:, k])
        if ok.sum() >= 3:
            rho[:, k] = corr(_ranks(x[ok]), _ranks(flat[ok, k][:, None]))[:, 0]
    return np.clip(rho, -1.0, 1.0).reshape((d,) + y.shape[1:])


@dataclass
class SweepEnsemble(mb.MemberStatuses):
    """The members of a sweep ensemble and their reduction. ``values``: (N, C, F, Q) in `QUANTITIES` order;
    ``natural_frequencies_hz``: (N, C, modes); ``headlines``: (N, C, H) in `HEADLINES` order; the nominal's the
    same without N; ``band``: quantity -> (3, C, F) at `PERCENTILES`; ``point_ranks``: quantity -> (d, C, F);
    ``results``: per configuration label, headline -> `run.band_of`."""

    plan: Plan
    nominal: object  # the nominal SweepResults
    threshold_m_s2: float
    members: list
    values: np.ndarray
    natural_frequencies_hz: np.ndarray
    headlines: np.ndarray
    nominal_headlines: np.ndarray
    status: str = "complete"
    workers: int = 1
    wall_time_s: float = 0.0
    band: dict = field(default_factory=dict)
    point_ranks: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)


def sweep_ensemble(plan: Plan, nominal, threshold_m_s2: float = 1.0, workers: int | None = None,
                   scheduler: str | None = None, progress: bool = False) -> SweepEnsemble:
    """Run the plan's members over the nominal sweep's grid (``nominal``: its `SweepResults`, linear engine) on the
    sweep's `Executor` (a process pool, or the Dask cluster at ``scheduler``), and reduce them. Results are kept by
    member index: the same numbers whatever the workers. Ctrl-C keeps the members finished (status
    "interrupted")."""
    from boompump.studies.sweep.executors import Executor
    from boompump.studies.sweep.linear_engine import pump_parameters_for
    from boompump.studies.sweep.spec import N_MODES

    spec = nominal.spec
    if spec.engine != "linear":
        raise InputError("--ensemble: sweep ensembles run on the linear engine only (--engine linear)")
    if scheduler is None:
        workers = min(check_workers(workers) or os.cpu_count() or 1, plan.n)
    nominal_params = pump_parameters_for(plan.boom, spec.pump_file)
    length = nominal_params.pipeline_length_m
    shared = (nominal_params, spec.pump_source if spec.pump_file is not None else "")
    nc, nf, nq = len(spec.configurations), len(spec.frequencies_hz), len(_quantities())
    tasks = [(i, sweep_member, (i, plan.boom, plan.pump, plan.registry, plan.samples[i], plan.f1_target_hz,
                                spec.configurations, spec.frequencies_hz, length, shared)) for i in range(plan.n)]
    ens = SweepEnsemble(plan, nominal, float(threshold_m_s2), [None] * plan.n,
                        np.full((plan.n, nc, nf, nq), np.nan), np.full((plan.n, nc, N_MODES), np.nan),
                        np.full((plan.n, nc, len(HEADLINES)), np.nan), np.zeros(0))
    bar = ProgressBar(plan.n, progress, lambda done, rate, eta: f"member {done:.0f} / {plan.n}  "
                                                                  f"{rate:5.2f} members/s  ETA {eta:5.0f} s")
    t0, done = time.perf_counter(), 0
    try:
        with Executor(workers, scheduler, warm=warm_up) as ex:
            ens.workers = ex.workers
            for _, rec in ex.imap(tasks):
                i = rec["member"]
                ens.members[i] = rec
                if rec["status"] == "complete":
                    ens.values[i] = rec["values"]
                    ens.natural_frequencies_hz[i] = rec["natural_frequencies_hz"]
                done += 1
                bar.update(done)
    except KeyboardInterrupt:
        ens.status = f"interrupted: {done} of {plan.n} members"
    finally:
        bar.close()
    ens.wall_time_s = time.perf_counter() - t0
    reduce(ens)
    return ens


def nominal_grid(results) -> tuple[np.ndarray, np.ndarray]:
    """A `SweepResults`' values as (C, F, Q) in `QUANTITIES` order, and its natural frequencies."""
    return (np.stack([results.values[k] for k in _quantities()], axis=-1),
            np.asarray(results.natural_frequencies_hz, dtype=float))


def reduce(ens: SweepEnsemble) -> None:
    """Fill the bands, the point ranks, the headlines and their bands and ranks (from the complete members)."""
    spec = ens.nominal.spec
    f = spec.frequencies_hz
    nom_values, nom_nat = nominal_grid(ens.nominal)
    ens.nominal_headlines = headlines(nom_values, nom_nat, f, ens.threshold_m_s2)
    for i in ens.complete:
        ens.headlines[i] = headlines(ens.values[i], ens.natural_frequencies_hz[i], f, ens.threshold_m_s2)
    ok = ens.complete
    x = ens.plan.samples[ok]
    names = ens.plan.registry.names
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a point no member computed: NaN
        for j, k in enumerate(_quantities()):
            y = ens.values[ok][..., j]
            ens.band[k] = (nan_percentiles(y) if len(ok) else np.full((len(PERCENTILES),) + y.shape[1:], np.nan))
            ens.point_ranks[k] = point_rank_correlations(x, y)
    ens.results = {}
    for ci, c in enumerate(spec.configurations):
        ens.results[c.label] = {
            h: {"unit": unit, "label": label,
                **band_of(x, ens.headlines[ok, ci, k], names, float(ens.nominal_headlines[ci, k]))}
            for k, (h, (unit, label)) in enumerate(HEADLINES.items())}


def map_summary(ens: SweepEnsemble) -> dict:
    """The banded map in a few numbers: points, how many the nominal lies inside the 5-95 % band at (tip-5 RMS),
    the median and largest band width (dB, 20 log10 p95/p5)."""
    band = ens.band["tip5_acceleration_rms"]
    nom = nominal_grid(ens.nominal)[0][..., _quantities().index("tip5_acceleration_rms")]
    fin = np.isfinite(band).all(axis=0) & np.isfinite(nom) & (band[0] > 0)
    inside = fin & (band[0] <= nom) & (nom <= band[2])
    width = 20 * np.log10(band[2][fin] / band[0][fin]) if fin.any() else np.zeros(0)
    return {"points": int(band[0].size), "points_banded": int(fin.sum()), "nominal_inside_band": int(inside.sum()),
            "band_width_db_median": _finite(np.median(width)) if width.size else None,
            "band_width_db_max": _finite(width.max()) if width.size else None}


def summary_of(ens: SweepEnsemble) -> dict:
    """The short summary (the ``ensemble`` key of ``sweep --json``): counts, seed, the map in numbers, and per
    configuration the band and ranks of every headline."""
    reg = ens.plan.registry
    return {"status": ens.status, "engine": "linear", "members": ens.plan.n, "complete": len(ens.complete),
            "failed": len(ens.failed), "rejected": len(ens.rejected), "seed": ens.plan.seed, "sampler": SAMPLER,
            "registry": reg.path,
            "parameters": list(reg.names), "hold_first_frequency": reg.hold_first_frequency,
            "workers": ens.workers, "wall_time_s": ens.wall_time_s,
            "member_evaluations_per_s": (len(ens.complete) * ens.nominal.spec.n_points / ens.wall_time_s
                                         if ens.wall_time_s > 0 else None),
            # the map's own rate: a point with all its members (what "points/s" of a banded map means)
            "banded_points_per_s": ens.nominal.spec.n_points / ens.wall_time_s if ens.wall_time_s > 0 else None,
            "percentiles": list(PERCENTILES), "threshold_m_s2": ens.threshold_m_s2, "map": map_summary(ens),
            "configurations": [{"label": label, "results": res} for label, res in ens.results.items()]}


def to_json(ens: SweepEnsemble) -> dict:
    """ensemble.json: the summary, the parameters with their ranges and sources, and every member's values, EI
    factor and status (its grid is in ensemble.nc)."""
    from .run import member_rows, registry_json

    plan = ens.plan
    params, planned = registry_json(plan)
    members = member_rows(plan, ens.members, lambda m: {"failed_points": m["failed_points"]})
    return {**summary_of(ens), "first_frequency_target_hz": plan.f1_target_hz,
            "calibration_config": plan.registry.calibration_config, "parameter_ranges": params,
            "planned": planned, "member_runs": members}
