"""Running a sweep: `run_sweep` computes the missing points of a `SweepSpec` (the linear engine's spectra per
frequency and head node, then one task per configuration; or one time-engine task per point), persists every
finished point at once in ``DIR/points/`` (one JSON file each, written atomically, named by the point's hash, the
error of a failed point included), and assembles the grid from the point files into `SweepResults`: the
quantities per (configuration, frequency) in their units (m s-2, N, Hz; NaN where a point failed) and the
natural frequencies per configuration (Hz).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from boompump.boom.boomfile import load_boom
from boompump.progress import ProgressBar

from .executors import _imap, _map
from .linear_engine import _linear_row
from .spec import N_MODES, QUANTITIES, SweepSpec
from .spectra import PumpSpectrum, _spectrum_task, head_nodes, pipe_head_m
from .time_engine import _time_task

# ------------------------------------------------------------------------------------------------ running
def _point_path(out_dir: Path, spec: SweepSpec, ci: int, fi: int) -> Path:
    return out_dir / "points" / f"c{ci:04d}-f{fi:05d}-{spec.point_key(ci, fi)}.json"


def _load_point(path: Path, key: str) -> dict | None:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if rec.get("key") == key else None


@dataclass
class SweepResults:
    spec: SweepSpec
    values: dict[str, np.ndarray]  # quantity -> (n_config, n_freq), NaN where a point failed
    natural_frequencies_hz: np.ndarray  # (n_config, N_MODES)
    errors: dict[tuple[int, int], str]
    computed: int  # points computed in this run (the others were loaded)
    wall_time_s: float


def run_sweep(spec: SweepSpec, out_dir, workers: int | None = None, scheduler: str | None = None,
              progress: bool = False) -> SweepResults:
    """Compute the missing points of ``spec`` (persisting each in ``out_dir/points/``) and assemble the grid from
    the point files: a rerun with the same spec recomputes nothing and returns the same grid."""
    from boompump.io import atomic_write_text

    out_dir = Path(out_dir)
    (out_dir / "points").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    nc, nf = len(spec.configurations), len(spec.frequencies_hz)
    records: dict[tuple[int, int], dict] = {}
    missing: dict[int, list[int]] = {}
    for ci in range(nc):
        for fi in range(nf):
            rec = _load_point(_point_path(out_dir, spec, ci, fi), spec.point_key(ci, fi))
            if rec is None:
                missing.setdefault(ci, []).append(fi)
            else:
                records[ci, fi] = rec
    total = spec.n_points
    bar = ProgressBar(total, progress, lambda done, rate, eta: f"{int(done)}/{total} points  {rate:7.1f} points/s  "
                                                               f"ETA {eta:6.1f} s", start=len(records))
    computed = 0

    def store(ci: int, fis: list[int], recs: list[dict]) -> None:
        nonlocal computed
        for fi, r in zip(fis, recs):
            r = {"key": spec.point_key(ci, fi), "configuration": spec.configurations[ci].label,
                 "frequency_hz": spec.frequencies_hz[fi], "engine": spec.engine, **r}
            atomic_write_text(_point_path(out_dir, spec, ci, fi), json.dumps(r, indent=1))
            records[ci, fi] = json.loads(json.dumps(r))  # exactly what a rerun reads back
            computed += 1
        bar.update(bar.done + len(fis))

    tasks = []  # (ci, fis, function, args)
    if missing and spec.engine == "linear":
        boom = load_boom(spec.boom_path)
        nodes = sorted({n for ci in missing
                        for n in head_nodes(pipe_head_m(boom, spec.configurations[ci].angles_deg, spec.pump_file))})
        freq_needed = sorted({fi for fis in missing.values() for fi in fis})
        jobs = [(fi, h) for fi in freq_needed for h in nodes]
        got = _map(_spectrum_task, [(spec.boom_path, spec.frequencies_hz[fi], h, spec.pump_file) for fi, h in jobs],
                   workers, scheduler)
        tables: dict[int, dict[float, PumpSpectrum]] = {}
        for (fi, h), sp in zip(jobs, got):
            tables.setdefault(fi, {})[h] = sp
        for ci, fis in missing.items():
            tasks.append((ci, fis, _linear_row, (spec.boom_path, spec.configurations[ci], [tables[f] for f in fis], fis,
                                                  spec.pump_file)))
    else:
        for ci, fis in missing.items():
            for fi in fis:
                tasks.append((ci, [fi], _time_task, (spec.boom_path, spec.configurations[ci], spec.frequencies_hz[fi],
                                                      spec.duration_s, spec.pump_file)))
    try:
        for (ci, fis, _, _), recs in _imap(tasks, workers, scheduler):
            store(ci, fis, recs)
    finally:
        bar.close()
    values = {q: np.full((nc, nf), np.nan) for q in QUANTITIES}
    fn = np.full((nc, N_MODES), np.nan)
    errors = {}
    for (ci, fi), r in sorted(records.items()):
        if "error" in r:
            errors[ci, fi] = r["error"]
            continue
        for q in QUANTITIES:
            values[q][ci, fi] = r[q]
        nat = r.get("natural_frequencies_hz") or []
        if nat and np.isnan(fn[ci]).all():
            fn[ci, : min(len(nat), N_MODES)] = nat[:N_MODES]
    return SweepResults(spec, values, fn, errors, computed, time.perf_counter() - t0)
