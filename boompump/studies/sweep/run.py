"""Running a sweep: `run_sweep` computes the missing points of a `SweepSpec` and assembles the grid into
`SweepResults`: the quantities per (configuration, frequency) in their units (m s-2, N, Hz; NaN where a point
failed) and the natural frequencies per configuration (Hz).

Bookkeeping: every finished point is a JSON file in ``DIR/points/`` named by the point's hash (the error of a
failed point included), written atomically as soon as its task ends, so a killed sweep rerun with the same spec
recomputes only what had not finished and ends with the same grid, bit for bit. A time-engine point (seconds of
work) is also fsynced; a linear-engine point (tens of microseconds of work) is not: its file costs ~40 us (written
relative to an open descriptor of the folder) instead of ~2.5 ms. A kill loses nothing that way, and a file a power
cut leaves empty or torn is caught on the rerun like any other damaged file (wrong shape, missing key, a string for
a number, a directory, truncated or non-UTF-8 bytes): it is recomputed, with one line on stderr. The folder is
listed once, and only the files of the spec's points are read; a killed run's temporary files are removed.

Linear engine: the configurations' models first (their static heads choose the head nodes), then the pump spectra
per frequency and head node (from the spectra cache, `spectra.SpectrumCache`, when they are there), then the points
per configuration. Time engine: one task per point.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from boompump.progress import ProgressBar

from . import spectra
from .executors import Executor, pool_starts_fast
from .linear_engine import _model_task, _points_task, pump_parameters_for, warm_up as _linear_warm_up
from .spec import (N_MODES, QUANTITIES, RUN_QUANTITIES, SECTION_QUANTITIES, DamagedRecord, SweepSpec, check_point_record,
                   is_number, parse_json_record)
from .spectra import SpectrumCache, head_nodes, write_atomic
from .time_engine import _time_task, warm_up as _time_warm_up

# In-process below this estimated linear-engine work (s), when the number of workers is not given: a pool of
# forked workers starts in milliseconds, one of spawned interpreters (their imports and kernels) in ~1.5 s.
_INLINE_BELOW_S = {True: 1.5, False: 4.0}


# ------------------------------------------------------------------------------------------------ running
def _point_name(ci: int, fi: int, key: str) -> str:
    return f"c{ci:04d}-f{fi:05d}-{key}.json"


def _point_path(out_dir: Path, spec: SweepSpec, ci: int, fi: int) -> Path:
    return out_dir / "points" / _point_name(ci, fi, spec.point_key(ci, fi))


def _read_record(path: Path, key: str, quantities=tuple(QUANTITIES)) -> dict:
    try:
        raw = path.read_bytes()
    except IsADirectoryError:
        raise DamagedRecord("a directory") from None
    except OSError as exc:
        raise DamagedRecord(f"unreadable: {exc.strerror}") from None
    return check_point_record(parse_json_record(raw), key, quantities)


def _remove_orphans(folder: Path, names: set[str]) -> None:
    """Remove the temporary files (``.NAME.PID.part``) that a killed sweep's process left behind (POSIX)."""
    if os.name != "posix":
        return
    for name in names:
        if not (name.startswith(".") and name.endswith(".part")):
            continue
        pid = name[: -len(".part")].rpartition(".")[2]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # still running
        except ProcessLookupError:
            pass
        except OSError:  # another user's, or no way to tell
            continue
        try:
            (folder / name).unlink()
        except OSError:
            pass


def _stderr_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


class _Folder:
    """The points folder, created on entry and written into by name (atomically; through an open descriptor of
    the folder where the platform allows it)."""

    def __init__(self, path: Path):
        self.path = path
        self.fd = None

    def __enter__(self) -> _Folder:
        self.path.mkdir(parents=True, exist_ok=True)
        if os.name == "posix" and os.open in os.supports_dir_fd and hasattr(os, "O_DIRECTORY"):
            self.fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def write(self, name: str, data: bytes, durable: bool) -> None:
        write_atomic(self.path, name, data, durable, self.fd)


@dataclass
class SweepResults:
    spec: SweepSpec
    values: dict[str, np.ndarray]  # quantity (`SweepSpec.quantities`) -> (n_config, n_freq), NaN where a point failed
    natural_frequencies_hz: np.ndarray  # (n_config, N_MODES)
    errors: dict[tuple[int, int], str]
    computed: int  # points computed in this run (the others were loaded)
    wall_time_s: float
    #: section quantity (`SECTION_QUANTITIES`) -> (n_config, n_freq, n_sections), NaN where a point failed
    section_values: dict[str, np.ndarray] = field(default_factory=dict)
    section_names: tuple[str, ...] = ()
    #: time engine: run quantity (`RUN_QUANTITIES`: simulated_time, strokes_simulated, converged) -> (n_config,
    #: n_freq), NaN where a point failed or its record predates them
    run_values: dict[str, np.ndarray] = field(default_factory=dict)


def run_sweep(spec: SweepSpec, out_dir, workers: int | None = None, scheduler: str | None = None,
              progress: bool = False, warn=None) -> SweepResults:
    """Compute the missing points of ``spec`` (persisting each in ``out_dir/points/``) and assemble the grid from
    the point files: a rerun with the same spec recomputes nothing and returns the same grid. ``warn``: called with
    each one-line notice (a damaged file recomputed); default: printed on stderr. Nothing is created on disk before
    the executor is ready (a Dask scheduler that cannot be reached is an `InputError`, and no folder is left)."""
    warn = _stderr_line if warn is None else warn
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    nc, nf = len(spec.configurations), len(spec.frequencies_hz)
    keys = [[spec.point_key(ci, fi) for fi in range(nf)] for ci in range(nc)]
    records: dict[tuple[int, int], dict] = {}
    missing: dict[int, list[int]] = {}
    try:
        present = set(os.listdir(out_dir / "points"))
    except OSError:
        present = set()
    _remove_orphans(out_dir / "points", present)
    quantities = spec.quantities
    for ci in range(nc):
        for fi in range(nf):
            name = _point_name(ci, fi, keys[ci][fi])
            if name in present:
                try:
                    records[ci, fi] = _read_record(out_dir / "points" / name, keys[ci][fi], quantities)
                    continue
                except DamagedRecord as exc:
                    warn(f"sweep: point {spec.configurations[ci].label}@{spec.frequencies_hz[fi]:g} Hz: damaged point "
                         f"file ({exc}), recomputed")
            missing.setdefault(ci, []).append(fi)
    computed = 0
    if missing:
        if spec.engine == "linear" and workers is None and scheduler is None:
            n_missing = sum(len(v) for v in missing.values())
            n_freq = len({fi for v in missing.values() for fi in v})
            if 0.01 * len(missing) + 0.008 * n_freq + 5e-5 * n_missing < _INLINE_BELOW_S[pool_starts_fast()]:
                workers = 1
        warm = _linear_warm_up if spec.engine == "linear" else _time_warm_up
        with Executor(workers, scheduler, warm=warm) as ex, _Folder(out_dir / "points") as folder:
            # (the executor connects to a Dask scheduler before the folder is created)
            bar = ProgressBar(spec.n_points, progress, lambda done, rate, eta: f"{int(done)}/{spec.n_points} points  "
                              f"{rate:7.1f} points/s  ETA {eta:6.1f} s", start=len(records))
            durable = spec.engine == "time"

            def store(ci: int, fis: list[int], recs: list[dict]) -> None:
                nonlocal computed
                for fi, r in zip(fis, recs):
                    r = {"key": keys[ci][fi], "configuration": spec.configurations[ci].label,
                         "frequency_hz": spec.frequencies_hz[fi], "engine": spec.engine, **r}
                    data = json.dumps(r, indent=1) if durable else json.dumps(r, separators=(",", ":"))
                    folder.write(_point_name(ci, fi, keys[ci][fi]), data.encode(), durable)
                    records[ci, fi] = json.loads(data)  # exactly what a rerun reads back
                    computed += 1
                bar.update(bar.done + len(fis))

            try:
                if spec.engine == "linear":
                    _run_linear(spec, missing, ex, store, warn)
                else:
                    tasks = [((ci, [fi]), _time_task, (spec.boom_path, spec.configurations[ci], spec.frequencies_hz[fi],
                                                       spec.duration_s, spec.pump_file, spec.steady_tolerance))
                             for ci, fis in missing.items() for fi in fis]
                    for (ci, fis), recs in ex.imap(tasks):
                        store(ci, fis, recs)
            finally:
                bar.close()
    values = {q: np.full((nc, nf), np.nan) for q in quantities}
    runs = {q: np.full((nc, nf), np.nan) for q in RUN_QUANTITIES} if spec.engine == "time" else {}
    names = tuple(s.name for s in _boom_of(spec).sections.hot_spots)
    sections = {q: np.full((nc, nf, len(names)), np.nan) for q in SECTION_QUANTITIES}
    fn = np.full((nc, N_MODES), np.nan)
    errors = {}
    for (ci, fi), r in sorted(records.items()):
        if "error" in r:
            errors[ci, fi] = r["error"]
            continue
        for q in values:
            values[q][ci, fi] = r[q]
        for q in SECTION_QUANTITIES:
            sections[q][ci, fi] = r[q]
        for q in runs:
            if is_number(r.get(q)):
                runs[q][ci, fi] = r[q]
        nat = r.get("natural_frequencies_hz") or []
        if nat and np.isnan(fn[ci]).all():
            fn[ci, : min(len(nat), N_MODES)] = nat[:N_MODES]
    return SweepResults(spec, values, fn, errors, computed, time.perf_counter() - t0, sections, names, runs)


def _chunks(items: list, n: int) -> list[list]:
    """``items`` in ``n`` nearly equal consecutive chunks (fewer if there are fewer items)."""
    n = max(1, min(n, len(items)))
    size, extra = divmod(len(items), n)
    out, i = [], 0
    for k in range(n):
        j = i + size + (k < extra)
        out.append(items[i:j])
        i = j
    return out


def _boom_of(spec: SweepSpec):
    """The spec's boom, parsed from the text its points' hashes were made of."""
    import tomllib

    from boompump.boom.boomfile import load_boom, parse_boom

    if not spec.boom_source:
        return load_boom(spec.boom_path)
    return parse_boom(tomllib.loads(spec.boom_source), name=Path(spec.boom_path).stem, source=spec.boom_source)


def _run_linear(spec: SweepSpec, missing: dict[int, list[int]], ex: Executor, store, warn) -> None:
    """The linear engine's missing points: models per configuration, spectra per (frequency, head node) from the
    cache or computed (and cached), then the points per configuration."""
    from boompump.pump.config import load_pump

    boom = _boom_of(spec)
    lanes = 2 * ex.workers if ex.parallel else 1  # tasks per phase: a few per worker, balanced
    confs = sorted(missing)
    raw = load_pump(spec.pump_file)
    models = {}
    for chunk, got in zip(_chunks(confs, lanes),
                          ex.map(_model_task, [(boom, [spec.configurations[ci] for ci in c], raw)
                                               for c in _chunks(confs, lanes)])):
        models.update(zip(chunk, got))
    failed = [ci for ci in confs if isinstance(models[ci], str)]
    rows = {ci: fis for ci, fis in missing.items() if not isinstance(models[ci], str)}
    if rows:
        _run_rows(spec, boom, rows, models, ex, lanes, store, warn)
    for ci in failed:
        store(ci, missing[ci], [{"error": models[ci]} for _ in missing[ci]])


def _run_rows(spec: SweepSpec, boom, rows: dict[int, list[int]], models: dict, ex: Executor, lanes: int, store,
              warn) -> None:
    """The spectra the rows need (cached or computed), then the rows' points."""
    params = pump_parameters_for(boom, spec.pump_file)
    cache = SpectrumCache(params, spec.pump_source if spec.pump_file is not None else "")
    needed = sorted({(fi, h) for ci, fis in rows.items() for fi in fis for h in head_nodes(models[ci].head_m)})
    table: dict[tuple[int, float], object] = {}
    for fi, h in needed:
        f = spec.frequencies_hz[fi]
        try:
            s = cache.load(f, h)
        except DamagedRecord as exc:
            warn(f"sweep: pump spectrum {f:g} Hz at head {h:g} m: damaged cache entry ({exc}), recomputed")
            s = None
        if s is not None:
            table[fi, h] = s
    todo = [j for j in needed if j not in table]
    if todo:
        jobs = [(spec.frequencies_hz[fi], h) for fi, h in todo]
        if ex.parallel:
            parts = _chunks(list(range(len(todo))), lanes)
            got = [s for part in ex.map(spectra._spectra_task, [([jobs[i] for i in p], params) for p in parts])
                   for s in part]
        else:
            got = spectra._spectra_task(jobs, params)
        for (fi, h), (f, _), s in zip(todo, jobs, got):
            table[fi, h] = s
            if not isinstance(s, str):
                cache.store(f, h, s)

    def tables(ci: int) -> list:
        out = []
        for fi in rows[ci]:
            pair = [table[fi, h] for h in head_nodes(models[ci].head_m)]
            err = next((s for s in pair if isinstance(s, str)), None)
            out.append(err if err is not None else dict(zip(head_nodes(models[ci].head_m), pair)))
        return out

    if ex.parallel:
        for ci, recs in ex.imap([(ci, _points_task, (models[ci], tables(ci))) for ci in rows]):
            store(ci, rows[ci], recs)
    else:
        for ci in rows:
            store(ci, rows[ci], _points_task(models[ci], tables(ci)))
