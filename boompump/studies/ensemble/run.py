"""An ensemble around a co-simulation scenario: plan it (validate everything, run nothing), run its members on a
process pool, and reduce them to bands and ranks.

* `plan_ensemble`: the registry, the nominal boom and pump, the members' parameter values (`members.sample`) and
  the calibration target, checked before any run: every parameter at its low and at its high end must give a boom and
  pump the files allow (one `InputError` line otherwise).
* `run_ensemble`: the members (`members.run_member`) on the sweep's `Executor` (a pool of worker processes started
  once, forked on Linux when this process runs no other thread, one BLAS thread each), with a progress bar on stderr;
  results are kept by member index, so the statistics do not depend on the order the workers finish in or on how
  many there are. Ctrl-C stops the ensemble and keeps the members finished so far (status "interrupted").
* `statistics`: for each headline number (`members.OUTPUTS`), the 5/50/95 % values over the complete members,
  the nominal, whether the nominal lies in the 5-95 % band, and the parameters ranked by the magnitude of their
  Spearman rank correlation with it (`scipy.stats.spearmanr`, signed); and the 5/50/95 % band of the tip
  spectrum bin by bin.
"""

from __future__ import annotations

import math
import os
import re
import time
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.errors import InputError
from boompump.progress import ProgressBar
from boompump.pump.config import PumpParameters, load_pump

from . import members as mb
from .registry import Registry, load_registry

MIN_MEMBERS, MAX_MEMBERS = 2, 4096  # one member has no band
PERCENTILES = (5.0, 50.0, 95.0)
SAMPLER = "scrambled Sobol' sequence (scipy.stats.qmc.Sobol), first N points of 2^ceil(log2 N)"


def _integer(value) -> int | None:
    """An int, or the decimal digits of one (ASCII), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    text = str(value).strip()
    return int(text) if isinstance(value, str) and re.fullmatch(r"[0-9]+", text) else None


def check_members(value, option: str = "--ensemble") -> int:
    """The number of members: an integer from `MIN_MEMBERS` (one member has no band) to `MAX_MEMBERS` (an int or
    its decimal text), or one `InputError` line."""
    n = _integer(value)
    if n is None or not MIN_MEMBERS <= n <= MAX_MEMBERS:
        raise InputError(f"{option}: must be an integer number of members from {MIN_MEMBERS} to {MAX_MEMBERS}, "
                         f"got {value!r}")
    return n


def check_seed(value, option: str = "--seed") -> int:
    """The members' seed: an integer from 0 to 2^63 - 1 (an int or its decimal text), or one `InputError` line."""
    s = _integer(value)
    if s is None or not 0 <= s < 2**63:
        raise InputError(f"{option}: must be an integer from 0 to 2^63 - 1, got {value!r}")
    return s


def check_workers(value, option: str = "--workers") -> int | None:
    """Worker processes: None (all cores) or an integer of at least 1 (an int or its decimal text)."""
    if value is None:
        return None
    w = _integer(value)
    if w is None or w < 1:
        raise InputError(f"{option}: must be an integer of at least 1, got {value!r}")
    return w


@dataclass(frozen=True)
class Plan:
    """A validated ensemble, not run: the scenario, registry, nominal boom and pump, the (n, d) parameter values in
    the registry's order, the seed, and the first natural frequency each member is calibrated to (None: no
    calibration)."""

    scenario: object
    registry: Registry
    boom: Boom
    pump: PumpParameters
    samples: np.ndarray
    seed: int
    f1_target_hz: float | None
    #: a `boompump.cosim.steady.SteadyStop`: each member starts on its periodic steady state and stops when
    #: converged (steady pumping only); None: the scenario's fixed duration from rest
    steady: object = None

    @property
    def n(self) -> int:
        return len(self.samples)


def _scenario_value(p, boom: Boom, pump: PumpParameters) -> float | None:
    """The value a parameter has in the nominal run's files (a scale factor: 1), None when its keys disagree."""
    if p.mode == "scale":
        return 1.0
    seen = set()
    for key in p.boom_keys:
        obj = [boom]
        for seg in key.split("."):
            name = seg[:-2] if seg.endswith("[]") else seg
            nxt = []
            for o in obj:
                v = getattr(o, name)
                if v is not None:
                    nxt.extend(v if seg.endswith("[]") else [v])
            obj = nxt
        seen.update(float(v) for v in obj)
    seen.update(float(getattr(pump, key)) for key in p.pump_keys)
    return seen.pop() if len(seen) == 1 else None


def plan_ensemble(scenario, n, seed=0, registry: Registry | str | None = None, steady=None) -> Plan:
    """Validate an ensemble of ``n`` members around ``scenario`` (a `boompump.cosim.scenario.Scenario`) and draw its
    parameters; nothing is simulated. ``registry``: a `Registry`, a registry file, or None for the shipped one;
    ``steady``: a `boompump.cosim.steady.SteadyStop` for steady members (the scenario must be steady pumping)."""
    if steady is not None:
        from boompump.cosim.steady import check_steady_scenario

        check_steady_scenario(scenario)
        steady = steady.check()
    plan = plan_members(load_boom(scenario.boom), load_pump(scenario.pump_file), n, seed, registry, scenario)
    return dataclasses.replace(plan, steady=steady)


def plan_members(boom: Boom, pump: PumpParameters, n, seed=0, registry: Registry | str | None = None,
                 scenario=None) -> Plan:
    """`plan_ensemble` around a nominal ``boom`` and ``pump`` (what `sweep` and `control-eval` ensembles start
    from); ``scenario``: kept in the plan (None: none)."""
    n, seed = check_members(n), check_seed(seed)
    try:
        reg = registry if isinstance(registry, Registry) else load_registry(registry)
    except InputError as exc:  # a registry file's problem names the option that gave it
        if registry is None or str(exc).startswith("--uncertainty"):
            raise
        raise InputError(f"--uncertainty: {exc}") from None
    for end, values in (("low", [p.low for p in reg.parameters]), ("high", [p.high for p in reg.parameters])):
        try:
            mb.member_inputs(boom, pump, reg, values)
        except InputError as exc:
            raise InputError(f"{exc} (every parameter at its {end} end)") from None
    f1 = None
    if reg.hold_first_frequency:
        if reg.calibration_config not in boom.configurations:
            raise InputError(f"uncertainty: calibration.config: the boom {boom.name!r} has no configuration "
                             f"{reg.calibration_config!r}; known: {', '.join(sorted(boom.configurations))}")
        f1 = mb.first_frequency_hz(boom, reg.calibration_config)
    return Plan(scenario, reg, boom, pump, mb.sample(reg, n, seed), seed, f1)


@dataclass
class Ensemble(mb.MemberStatuses):
    """A run ensemble: its plan, the members' records by index (`members.run_member`; None: not run), the nominal
    run's headline numbers and tip spectrum, and how the run went."""

    plan: Plan
    members: list
    nominal: dict[str, float]
    nominal_spectrum: np.ndarray
    frequency_hz: np.ndarray
    status: str = "complete"
    workers: int = 1
    wall_time_s: float = 0.0
    stats: dict = field(default_factory=dict)


def _ignore_sigint() -> None:
    """A worker's start: Ctrl-C is the parent's to handle (it cancels the members not started and waits for the
    running ones), so idle workers do not die noisily."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def member_records(fn, tasks: list, workers: int):
    """Yield ``fn(*args)`` for every args of ``tasks`` as they finish: inline for one worker, else on the sweep's
    `Executor` (a pool started once, one BLAS thread per worker)."""
    from boompump.studies.sweep.executors import Executor

    with Executor(workers, warm=_ignore_sigint) as ex:
        for _, record in ex.imap([(i, fn, args) for i, args in enumerate(tasks)]):
            yield record


def run_ensemble(plan: Plan, nominal, workers: int | None = None, progress: bool = False) -> Ensemble:
    """Run the plan's members beside the ``nominal`` run (its `Results`) and reduce them (`statistics`).
    ``workers``: processes (default: all cores, at most one per member); ``progress``: a bar on stderr."""
    workers = min(check_workers(workers) or os.cpu_count() or 1, plan.n)
    f, amp = mb.tip_spectrum(nominal)
    ens = Ensemble(plan, [None] * plan.n, mb.headline(nominal), amp, f, workers=workers)
    bar = ProgressBar(plan.n, progress, lambda done, rate, eta: f"member {done:.0f} / {plan.n}  "
                                                                  f"{rate:5.2f} members/s  ETA {eta:5.0f} s")
    tasks = [(i, plan.scenario, plan.boom, plan.pump, plan.registry, plan.samples[i], plan.f1_target_hz, plan.steady)
             for i in range(plan.n)]
    t0, done = time.perf_counter(), 0
    try:
        for record in member_records(mb.run_member, tasks, workers):
            ens.members[record["member"]] = record
            done += 1
            bar.update(done)
    except KeyboardInterrupt:
        ens.status = f"interrupted: {done} of {plan.n} members"
    finally:
        bar.close()
    ens.wall_time_s = time.perf_counter() - t0
    ens.stats = statistics(ens)
    return ens


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _band(values: np.ndarray) -> list[float | None]:
    if len(values) == 0:
        return [None] * len(PERCENTILES)
    return [_finite(v) for v in np.percentile(values, PERCENTILES)]


def partial_rank_correlations(x: np.ndarray, y: np.ndarray) -> list[float | None]:
    """Partial rank correlation (PRCC) of each parameter (columns of ``x``) with ``y``: the correlation of the
    ranks of x_j and of y once both are freed, by least squares, of the linear effect of the other parameters'
    ranks. It discounts what a parameter only borrows from another through the sample's own correlation between
    columns (a scrambled Sobol' set of 16-64 points in 8 dimensions has column rank correlations of up to 0.4-0.85;
    from 128 points on below 0.02). None with fewer than d + 3 members or a constant ``y``."""
    n, d = x.shape
    if n < d + 3 or np.ptp(y) == 0:
        return [None] * d
    from scipy.stats import rankdata

    ry = rankdata(y)
    out: list[float | None] = []
    for q, ex, exx in _partial_bases(x):
        ey = ry - q @ (q.T @ ry)
        den = math.sqrt(exx * float(ey @ ey))
        out.append(_finite(max(-1.0, min(1.0, float(ex @ ey) / den))) if den > 0 else None)
    return out


_BASES: dict = {}  # the last x's `_partial_bases` (a sweep ensemble asks them for every headline of every pose)


def _partial_bases(x: np.ndarray) -> list:
    """Per parameter j of ``x``: the orthonormal basis q of [1, the other columns' ranks], the residual ex of x_j's
    ranks and ex @ ex (what `partial_rank_correlations` needs of x alone, the same numbers for every y)."""
    key = (x.shape, x.tobytes())
    if key not in _BASES:
        from scipy.stats import rankdata

        n, d = x.shape
        r = rankdata(x, axis=0)
        bases = []
        for j in range(d):
            q, _ = np.linalg.qr(np.column_stack([np.ones(n), np.delete(r, j, axis=1)]))
            ex = r[:, j] - q @ (q.T @ r[:, j])
            bases.append((q, ex, float(ex @ ex)))
        _BASES.clear()
        _BASES[key] = bases
    return _BASES[key]


def spearman_rhos(x: np.ndarray, y: np.ndarray) -> list[float]:
    """Spearman's ρ of each column of ``x`` (n, d) with ``y`` (n,), all finite: bit for bit
    ``scipy.stats.spearmanr(x[:, j], y).statistic`` (Pearson's correlation of the average ranks, as
    ``numpy.corrcoef`` computes it: the ranks' deviations from their mean (n + 1) / 2 are multiples of 1/2, so every
    sum of their products is exact, in any order, and the two divisions are done in corrcoef's order), for all
    columns at once; NaN where a column or ``y`` is constant."""
    from scipy.stats import rankdata

    n = len(y)
    rx, ry = rankdata(x, axis=0), rankdata(y)
    rx -= rx.mean(axis=0)
    ry -= ry.mean()
    inv = np.true_divide(1, n - 1)
    sxy, sxx, syy = (rx.T @ ry) * inv, (rx * rx).sum(axis=0) * inv, float(ry @ ry) * inv
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = (sxy / np.sqrt(syy)) / np.sqrt(sxx)  # spearmanr returns corrcoef's [1, 0]: y's deviation first
    return np.clip(rho, -1.0, 1.0).tolist()


def rank_correlations(x: np.ndarray, y: np.ndarray, names) -> list[dict]:
    """The parameters (columns of ``x``) ranked by |Spearman ρ| with ``y``, signed, each with its partial rank
    correlation beside it (`partial_rank_correlations`); ρ is None when it is undefined (fewer than 3 members, or
    ``y`` or a column constant), ranked last."""
    out = []
    partial = partial_rank_correlations(x, y) if len(y) else [None] * len(names)
    rhos = spearman_rhos(x, y) if len(y) >= 3 and np.ptp(y) > 0 else []
    for j, name in enumerate(names):
        rho = None
        if rhos and np.ptp(x[:, j]) > 0:
            rho = _finite(rhos[j])
        out.append({"parameter": name, "spearman_rho": rho, "partial_rho": partial[j]})
    return sorted(out, key=lambda r: -abs(r["spearman_rho"]) if r["spearman_rho"] is not None else 1.0)


def band_of(x: np.ndarray, y: np.ndarray, names, nominal: float | None) -> dict:
    """One headline number over the members (``y``, with their parameter values ``x``): 5/50/95 %, the nominal,
    whether it lies in the 5-95 % band, and the ranks (`rank_correlations`); non-finite values left out."""
    fin = np.isfinite(y)
    p5, p50, p95 = _band(y[fin])
    nominal = None if nominal is None else _finite(nominal)
    inside = None if None in (p5, p95, nominal) else bool(p5 <= nominal <= p95)
    return {"nominal": nominal, "p5": p5, "p50": p50, "p95": p95, "nominal_inside_band": inside,
            "members": int(fin.sum()), "ranks": rank_correlations(x[fin], y[fin], names)}


def _on_grid(member: dict, f_hz: np.ndarray):
    """A member's tip spectrum on the nominal's frequencies (Hz): as it is when it has the nominal's length, else
    (steady members stop after different times: their windows differ) linearly interpolated from its own
    ``spectrum_frequency_hz``; None without one."""
    amp = member["spectrum"]
    if len(amp) == len(f_hz):
        return amp
    f = member.get("spectrum_frequency_hz")
    if f is None or len(f) != len(amp) or len(amp) < 2 or len(f_hz) == 0:
        return None
    return np.interp(f_hz, f, amp)


def statistics(ens: Ensemble) -> dict:
    """Bands and ranks of the complete members (with finite values): {"results": {output: {unit, label, nominal,
    p5, p50, p95, nominal_inside_band, ranks}}, "spectrum": {frequency_hz, p5, p50, p95, nominal}}."""
    ok = ens.complete
    x = ens.plan.samples[ok]
    names = ens.plan.registry.names
    results = {}
    for key, (unit, label) in mb.OUTPUTS.items():
        y = np.array([ens.members[i]["results"][key] for i in ok], dtype=float)
        results[key] = {"unit": unit, "label": label, **band_of(x, y, names, ens.nominal[key])}
    spectra = [_on_grid(ens.members[i], ens.frequency_hz) for i in ok]
    spectra = [a for a in spectra if a is not None]
    band = np.percentile(np.array(spectra), PERCENTILES, axis=0) if spectra else np.full((3, 0), np.nan)
    spectrum = {"frequency_hz": ens.frequency_hz.tolist(), "nominal": ens.nominal_spectrum.tolist(),
                **{f"p{p:g}": b.tolist() for p, b in zip(PERCENTILES, band)}, "members": len(spectra)}
    return {"results": results, "spectrum": spectrum}


def summary_of(ens: Ensemble) -> dict:
    """The ensemble's short summary (the ``ensemble`` key of ``simulate --json``): counts, seed, percentiles and
    ranks of every headline number."""
    reg = ens.plan.registry
    return {"status": ens.status, "members": ens.plan.n, "complete": len(ens.complete), "failed": len(ens.failed),
            "rejected": len(ens.rejected),
            "seed": ens.plan.seed, "sampler": SAMPLER, "registry": reg.path, "parameters": list(reg.names),
            "hold_first_frequency": reg.hold_first_frequency, "workers": ens.workers,
            "wall_time_s": ens.wall_time_s, "results": ens.stats["results"]}


def registry_json(plan: Plan) -> tuple[list[dict], list[dict]]:
    """The plan's parameters (range, distribution, source, their value in the nominal's files) and the planned
    ones, as ensemble.json lists them."""
    params = []
    for p in plan.registry.parameters:
        params.append({"name": p.name, "description": p.description, "unit": p.unit, "nominal": p.nominal,
                       "scenario_value": _scenario_value(p, plan.boom, plan.pump), "low": p.low, "high": p.high,
                       "distribution": p.distribution, "mode": p.mode, "applies_to": list(p.applies_to),
                       "source": p.source})
    planned = [{"name": q.name, "unit": q.unit, "low": q.low, "high": q.high, "needs": q.needs, "source": q.source}
               for q in plan.registry.planned]
    return params, planned


def member_rows(plan, members: list, details) -> list[dict]:
    """ensemble.json's member rows: index, parameter values, status ("not run" for None), EI factor, wall time and
    ``details(record)`` (a dict: what this kind of ensemble adds)."""
    rows = []
    for i, m in enumerate(members):
        rec = {"member": i, "parameters": dict(zip(plan.registry.names, map(float, plan.samples[i])))}
        if m is None:
            rec["status"] = "not run"
        else:
            rec.update(status=m["status"], ei_scale=_finite(m["ei_scale"]), wall_time_s=m["wall_time_s"],
                       **details(m))
        rows.append(rec)
    return rows


def _unconverged(ens: Ensemble) -> list[int]:
    """The steady members that ran to the cap without converging (never silently)."""
    return [m["member"] for m in ens.members if m is not None and m.get("converged") is False]


def to_json(ens: Ensemble) -> dict:
    """Everything ensemble.json holds: the summary, the parameters with their ranges, sources and values in the
    nominal run's files, the planned parameters, the spectrum band, and every member's values and numbers."""
    plan = ens.plan
    params, planned = registry_json(plan)
    members = member_rows(plan, ens.members, lambda m: {"results": {k: _finite(v) for k, v in m["results"].items()}}
                          | {k: m[k] for k in ("strokes_simulated", "converged", "simulated_time_s") if k in m})
    return {**summary_of(ens), "scenario": getattr(plan.scenario, "name", ""),
            "duration_s": getattr(plan.scenario, "duration_s", None), "first_frequency_target_hz": plan.f1_target_hz,
            "steady": None if plan.steady is None else {"tolerance": plan.steady.tolerance,
                                                        "max_duration_s": plan.steady.max_duration_s,
                                                        "unconverged_members": _unconverged(ens)},
            "calibration_config": plan.registry.calibration_config, "percentiles": list(PERCENTILES),
            "parameter_ranges": params, "planned": planned, "spectrum": ens.stats["spectrum"], "member_runs": members}
