"""Sweeps resumed: damaged point files and spectra cache entries recomputed (one stderr line each, the same grid),
a dead Dask scheduler (one line, status 2, nothing created), the pump-spectrum cache (hits, invalidation by the
pump file), byte-identical resumption of an interrupted or killed linear sweep, the pump-run kernel against the
pump's own loop, and the executor's pool started once per sweep."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from boompump.errors import InputError
from boompump.studies import sweep
from boompump.studies.sweep import linear_engine, run, spectra
from boompump.studies.sweep.executors import Executor

GRID = dict(configs="long-span,m-fold", frequencies="0.40:0.42:0.02")  # 2 x 2 points


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch) -> Path:
    """Every test on its own, empty spectra cache."""
    path = tmp_path / "cache"
    monkeypatch.setenv("BOOMPUMP_CACHE_DIR", str(path))
    return path


@pytest.fixture
def spectrum_calls(monkeypatch) -> list:
    """The (frequency, head) of every pump spectrum computed."""
    calls = []
    real = spectra.pump_spectrum

    def counted(f, h, *a, **kw):
        calls.append((f, h))
        return real(f, h, *a, **kw)

    monkeypatch.setattr(spectra, "pump_spectrum", counted)
    return calls


def _same_grid(a, b) -> None:
    for q in sweep.QUANTITIES:
        np.testing.assert_array_equal(a.values[q], b.values[q])
    np.testing.assert_array_equal(a.natural_frequencies_hz, b.natural_frequencies_hz)
    assert a.errors == b.errors


def _point_files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "points").iterdir())}


# ------------------------------------------------------------------------------------------------ damaged files
def _damage(path: Path, kind: str) -> str:
    """Damage a stored record in place; returns what the notice must say about it."""
    raw = path.read_bytes()
    rec = json.loads(raw)
    if kind == "wrong shape":
        path.write_text(json.dumps([rec]))
        return "a JSON array, not an object"
    if kind == "missing key":
        victim = "tip5_acceleration_rms" if "tip5_acceleration_rms" in rec else "omega_rad_s"
        del rec[victim]
        path.write_text(json.dumps(rec))
        return f"no '{victim}'"
    if kind == "string for a number":
        victim = "tip5_acceleration_rms" if "tip5_acceleration_rms" in rec else "stroke_frequency_hz"
        rec[victim] = str(rec[victim])
        path.write_text(json.dumps(rec))
        return f"'{victim}' is a string, not a number" if victim != "stroke_frequency_hz" else \
            "'stroke_frequency_hz' is not a finite number"
    if kind == "directory":
        path.unlink()
        path.mkdir()
        (path / "inside.txt").write_text("not a record")
        return "a directory"
    if kind == "truncated":
        path.write_bytes(raw[: len(raw) // 2])
        return "truncated or not JSON"
    if kind == "non-UTF-8":
        path.write_bytes(b"\xff\xfe\x00" + raw[3:])
        return "not UTF-8"
    if kind == "empty":
        path.write_bytes(b"")
        return "empty"
    if kind == "another key":
        rec["key"] = "0" * 16
        path.write_text(json.dumps(rec))
        return "another point's key" if "configuration" in rec else "another entry's key"
    raise AssertionError(kind)


KINDS = ["wrong shape", "missing key", "string for a number", "directory", "truncated", "non-UTF-8", "empty",
         "another key"]


@pytest.mark.parametrize("kind", KINDS)
def test_a_damaged_point_file_is_recomputed_with_one_line(kind, tmp_path, capsys):
    spec = sweep.make_spec(**GRID)
    first = sweep.run_sweep(spec, tmp_path / "out", workers=1)
    files = _point_files(tmp_path / "out")
    assert first.computed == 4 and len(files) == 4 and capsys.readouterr().err == ""
    victim = run._point_path(tmp_path / "out", spec, 1, 0)  # m-fold at 0.40 Hz
    what = _damage(victim, kind)
    again = sweep.run_sweep(spec, tmp_path / "out", workers=1)
    err = capsys.readouterr().err
    assert err == f"sweep: point m-fold@0.4 Hz: damaged point file ({what}), recomputed\n"
    assert again.computed == 1
    _same_grid(first, again)
    assert _point_files(tmp_path / "out") == files  # rewritten, byte for byte
    third = sweep.run_sweep(spec, tmp_path / "out", workers=1)
    assert third.computed == 0 and capsys.readouterr().err == ""


def test_a_damaged_time_engine_point_file_is_recomputed(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep.time_engine, "STEADY_WINDOW_S", 4.0)
    spec = sweep.make_spec(configs="long-span", frequencies="0.40:0.42:0.02", engine="time", duration_s=60.0)
    spec = dataclasses.replace(spec, duration_s=8.0)  # short runs: the bookkeeping is the point here
    first = sweep.run_sweep(spec, tmp_path, workers=1)
    files = _point_files(tmp_path)
    what = _damage(run._point_path(tmp_path, spec, 0, 1), "truncated")
    again = sweep.run_sweep(spec, tmp_path, workers=1)
    assert capsys.readouterr().err == f"sweep: point long-span@0.42 Hz: damaged point file ({what}), recomputed\n"
    assert again.computed == 1
    _same_grid(first, again)
    assert _point_files(tmp_path) == files


@pytest.mark.parametrize("kind", KINDS)
def test_a_damaged_spectra_cache_entry_is_recomputed_with_one_line(kind, tmp_path, cache, capsys, spectrum_calls):
    spec = sweep.make_spec(configs="long-span", frequencies="0.40:0.40:0.1")
    first = sweep.run_sweep(spec, tmp_path / "a", workers=1)
    entries = sorted((cache / "spectra").iterdir())
    assert len(entries) == len(spectrum_calls) == 2  # the two head nodes around long-span's head
    saved = {p.name: p.read_bytes() for p in entries}
    victim = min(entries, key=lambda p: json.loads(p.read_bytes())["head_m"])
    head = json.loads(victim.read_bytes())["head_m"]
    what = _damage(victim, kind)
    spectrum_calls.clear()
    again = sweep.run_sweep(spec, tmp_path / "b", workers=1)
    err = capsys.readouterr().err
    assert err == f"sweep: pump spectrum 0.4 Hz at head {head:g} m: damaged cache entry ({what}), recomputed\n"
    assert spectrum_calls == [(0.4, head)]
    _same_grid(first, again)
    assert {p.name: p.read_bytes() for p in (cache / "spectra").iterdir()} == saved  # rewritten
    sweep.run_sweep(spec, tmp_path / "c", workers=1)
    assert capsys.readouterr().err == "" and len(spectrum_calls) == 1


# ------------------------------------------------------------------------------------------------ the scheduler
def test_a_dead_scheduler_is_one_line_exit_2_and_creates_nothing(tmp_path):
    pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'boompump[cluster]')")
    out = tmp_path / "deep" / "er" / "out"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "boompump", "sweep", "--configs", "long-span", "--frequencies",
                           "0.40:0.42:0.02", "--scheduler", "tcp://127.0.0.1:1", "--out", str(out)],
                          capture_output=True, text=True, env={**os.environ, "BOOMPUMP_CACHE_DIR": str(tmp_path / "c")})
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "--scheduler: cannot connect to 'tcp://127.0.0.1:1'" in proc.stderr
    assert proc.stdout == ""
    assert list(tmp_path.iterdir()) == []  # neither the output folder nor its parents, nor a cache
    assert time.perf_counter() - t0 < 20


def test_run_sweep_with_a_dead_scheduler_raises_before_creating_anything(tmp_path):
    pytest.importorskip("distributed")
    with pytest.raises(InputError, match="cannot connect"):
        sweep.run_sweep(sweep.make_spec(**GRID), tmp_path / "out", scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------------ the spectra cache
def test_a_warm_cache_computes_no_spectrum_and_gives_the_same_grid(tmp_path, cache, spectrum_calls):
    spec = sweep.make_spec(**GRID)
    cold = sweep.run_sweep(spec, tmp_path / "cold", workers=1)
    assert len(spectrum_calls) == len(list((cache / "spectra").glob("*.json"))) > 0
    spectrum_calls.clear()
    warm = sweep.run_sweep(spec, tmp_path / "warm", workers=1)  # an empty output folder, the cache warm
    assert spectrum_calls == [] and warm.computed == 4
    _same_grid(cold, warm)
    assert _point_files(tmp_path / "cold") == _point_files(tmp_path / "warm")


def test_the_cache_folder_defaults_to_the_users_cache(monkeypatch, tmp_path):
    monkeypatch.delenv("BOOMPUMP_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert sweep.cache_dir() == tmp_path / "xdg" / "boompump"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert sweep.cache_dir() == Path.home() / ".cache" / "boompump"
    monkeypatch.setenv("BOOMPUMP_CACHE_DIR", str(tmp_path / "mine"))
    assert sweep.cache_dir() == tmp_path / "mine"


def test_a_changed_pump_file_invalidates_the_cache(tmp_path, cache, spectrum_calls):
    pump = tmp_path / "pump.toml"
    pump.write_text("[delivery]\nmax_output_m3_per_h = 200.0\n")
    kw = dict(configs="long-span", frequencies="0.40:0.42:0.02", pump_file=str(pump))
    first = sweep.run_sweep(sweep.make_spec(**kw), tmp_path / "a", workers=1)
    n = len(spectrum_calls)
    assert n == 4
    sweep.run_sweep(sweep.make_spec(**kw), tmp_path / "b", workers=1)
    assert len(spectrum_calls) == n  # the same file: all from the cache
    pump.write_text("[delivery]\nmax_output_m3_per_h = 200.0\nreplenishment = 0.85\n")
    changed = sweep.run_sweep(sweep.make_spec(**kw), tmp_path / "c", workers=1)
    assert len(spectrum_calls) == 2 * n  # every spectrum again
    assert len(list((cache / "spectra").glob("*.json"))) == 2 * n
    assert not np.array_equal(first.values["tip5_acceleration_rms"], changed.values["tip5_acceleration_rms"])
    # the defaults (no pump file) are other entries too
    sweep.run_sweep(sweep.make_spec(configs="long-span", frequencies="0.40:0.42:0.02"), tmp_path / "d", workers=1)
    assert len(spectrum_calls) == 3 * n


def test_an_unwritable_cache_folder_does_not_stop_the_sweep(tmp_path, monkeypatch, spectrum_calls):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv("BOOMPUMP_CACHE_DIR", str(blocker))
    res = sweep.run_sweep(sweep.make_spec(**GRID), tmp_path / "out", workers=1)
    assert res.computed == 4 and not res.errors


# ------------------------------------------------------------------------------------------------ resumption
def test_an_interrupted_linear_sweep_resumes_byte_identically(tmp_path, monkeypatch):
    spec = sweep.make_spec(family="reach:0:1:4", frequencies="0.40:0.44:0.02")
    whole = sweep.run_sweep(spec, tmp_path / "whole", workers=1)
    shutil.rmtree(os.environ["BOOMPUMP_CACHE_DIR"])  # the interrupted run starts cold too
    real, rows = run._points_task, []

    def interrupted(model, tables):
        if len(rows) == 2:
            raise KeyboardInterrupt
        rows.append(1)
        return real(model, tables)

    monkeypatch.setattr(run, "_points_task", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec, tmp_path / "cut", workers=1)
    assert len(list((tmp_path / "cut" / "points").iterdir())) == 6  # two rows finished
    monkeypatch.setattr(run, "_points_task", real)
    resumed = sweep.run_sweep(spec, tmp_path / "cut", workers=1)
    assert resumed.computed == 6
    _same_grid(whole, resumed)
    assert _point_files(tmp_path / "cut") == _point_files(tmp_path / "whole")


def _linear_argv(out: Path) -> list[str]:
    return [sys.executable, "-m", "boompump", "sweep", "--family", "reach:0:1:61", "--frequencies",
            "0.20:0.50:0.005", "--workers", "1", "--out", str(out), "--json"]


def test_a_killed_linear_sweep_resumes_byte_identically(tmp_path):
    env = {**os.environ, "BOOMPUMP_CACHE_DIR": str(tmp_path / "cache")}
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_linear_argv(killed), start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    deadline = time.time() + 120
    while time.time() < deadline and len(os.listdir(killed / "points") if (killed / "points").exists() else []) < 61:
        time.sleep(0.002)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = {p.name: p.stat().st_mtime_ns for p in (killed / "points").iterdir() if not p.name.startswith(".")}
    n = 61 * 61
    assert 61 <= len(done) < n, len(done)
    out = subprocess.run(_linear_argv(killed), capture_output=True, text=True, check=True, env=env)
    summary = json.loads(out.stdout)
    assert summary["loaded"] == len(done) and summary["computed"] == n - len(done)
    assert all((killed / "points" / p).stat().st_mtime_ns == t for p, t in done.items())  # none recomputed
    assert not [p for p in os.listdir(killed / "points") if p.startswith(".")]  # a torn write's temporary: gone
    assert out.stderr == ""
    whole = tmp_path / "whole"
    shutil.rmtree(tmp_path / "cache")
    subprocess.run(_linear_argv(whole), capture_output=True, text=True, check=True, env=env)
    assert _point_files(killed) == _point_files(whole)


# ------------------------------------------------------------------------------------------------ the engine's parts
def test_the_pump_run_kernel_is_the_pumps_own_loop():
    """The compiled pump run equals, bit for bit, the loop of Pump.advance calls it replaces; the harmonics by
    real FFT (`spectra._harmonics`) equal the direct transform to 1e-11."""
    from boompump.pump import concrete_side
    from boompump.pump.model import Pump

    params = sweep.pump_parameters()
    for f, head in ((0.2, 0.0), (0.43, 30.0)):
        pump = Pump(params, stroke_frequency_hz=f)
        q = pump.oil_flow_m3_s
        rho, g = params.concrete_density_kg_m3, params.gravity_m_s2
        n = int(round((spectra.SETTLE_S + (spectra.PERIODS + 3) / f) / spectra.STEP_S))
        ref, ref_strokes = np.zeros((n, 3)), np.zeros(n, dtype=np.int64)
        pump.advance(spectra.STEP_S, head)
        for i in range(n):
            t = i * spectra.STEP_S
            pump.set_oil_flow(q * (1.0 if t >= 5.0 else 0.5 - 0.5 * math.cos(math.pi * t / 5.0)))
            pump.advance(spectra.STEP_S, head)
            v, a = pump.concrete_velocity_m_s(), pump.concrete_acceleration_m_s2()
            fr = concrete_side.friction_gradient_pa_m(v, params.friction_k1_pa_m, params.friction_k2_pa_s_m2,
                                                      params.yield_regularisation_m_s)
            ref[i] = (fr, pump.inlet_pressure_pa() - rho * g * head + rho * v * v, fr + rho * a)
            ref_strokes[i] = pump.stroke_count()
        fresh = Pump(params, stroke_frequency_hz=f)
        sig, strokes = np.zeros((n, 3)), np.zeros(n, dtype=np.int64)
        spectra._signals_kernel()(fresh._kernel_k, fresh._state, float(q), float(head), spectra.STEP_S, n,
                                  spectra.RAMP_S, float(rho), float(g), float(params.friction_k1_pa_m),
                                  float(params.friction_k2_pa_s_m2), float(params.yield_regularisation_m_s),
                                  fresh._p_in, fresh._a_col, fresh._h_ad, fresh._relief, sig, strokes)
        np.testing.assert_array_equal(sig, ref)
        np.testing.assert_array_equal(strokes, ref_strokes)
        # the transform, directly
        t = (np.arange(n) + 1) * spectra.STEP_S
        ticks = np.nonzero(np.diff(ref_strokes) > 0)[0] + 1
        i0, i1 = ticks[-1 - spectra.PERIODS], ticks[-1]
        T = (i1 - i0) * spectra.STEP_S
        w = 2 * np.pi * np.arange(1, sweep.N_HARMONICS + 1) * spectra.PERIODS / T
        coef = 2.0 / (i1 - i0) * (ref[i0:i1].T @ np.exp(-1j * np.outer(t[i0:i1], w)))
        s = sweep.pump_spectrum(f, head, pump_params=params)
        assert s.stroke_frequency_hz == spectra.PERIODS / T
        np.testing.assert_array_equal(s.omega_rad_s, w)
        np.testing.assert_allclose(s.coefficients, coef, rtol=0, atol=1e-11 * np.abs(coef).max())


def test_the_sections_below_their_cut_off_are_not_counted_and_change_nothing():
    """The linear engine's section fatigue leaves out of the rainflow counting the fibres whose whole range is below
    their curve's cut-off: its damages and ranges equal, bit for bit, those of counting every fibre."""
    from boompump.boom.boomfile import load_boom
    from boompump.fatigue import assess_periodic_many

    boom = load_boom()
    params = sweep.pump_parameters()
    model = sweep.configuration_model(boom, np.degrees(boom.angles("long-span")), params)
    if model.stress_outputs is None:
        pytest.skip("the boom file monitors no section")
    specs = [spectra.interpolate_spectrum({h: sweep.pump_spectrum(f, h, pump_params=params)
                                           for h in sweep.head_nodes(model.head_m)}, model.head_m)
             for f in (0.25, 0.40, 0.47)]
    W, C = np.array([s.omega_rad_s for s in specs]), np.array([s.coefficients for s in specs])
    rhythm = np.array([s.stroke_frequency_hz for s in specs])
    Z = (model.inputs @ C) / (1j * W[:, None, :] - model.eigenvalues[:, None])
    got = linear_engine._section_fatigue(model, Z, C, rhythm)
    Ys = model.stress_outputs @ Z + model.stress_feedthrough @ C
    s_t = np.concatenate((Ys.real, Ys.imag), axis=-1) @ linear_engine._stacked_harmonic_grid(
        Ys.shape[-1], linear_engine.STRESS_SAMPLES)
    n, rows = s_t.shape[:2]
    every = assess_periodic_many(s_t.reshape(n * rows, -1), np.repeat(1.0 / rhythm, rows),
                                 np.tile(model.stress_category_mpa, n), np.tile(model.stress_gamma_mf, n))
    dmg = every.damage_per_hour.reshape(n, 2, rows // 2).max(axis=1)
    rng = np.ptp(s_t, axis=-1).reshape(n, 2, rows // 2).max(axis=1)
    assert (every.damage_per_hour == 0).mean() > 0.5  # most fibres are below the cut-off: the case this is for
    for g, d, r in zip(got, dmg, rng):
        assert g["section_damage_per_hour"] == d.tolist() and g["section_stress_range"] == r.tolist()
        assert g["max_damage_per_hour"] == float(d.max())


def test_the_shared_compiled_model_gives_the_fresh_models_configuration_model(monkeypatch):
    from boompump.boom.boomfile import load_boom

    boom = load_boom()
    angles = np.degrees(boom.angles("high-reach"))
    shared = [sweep.configuration_model(boom, np.degrees(boom.angles("m-fold"))),
              sweep.configuration_model(boom, angles)]  # the second after another pose on the shared model
    monkeypatch.setattr(linear_engine, "_model_for", lambda boom: None)  # BoomPhysics compiles its own
    fresh = sweep.configuration_model(boom, angles)
    for field in dataclasses.fields(fresh):
        np.testing.assert_array_equal(getattr(shared[1], field.name), getattr(fresh, field.name))
    # a variant of the boom (the same file's text) is another model
    stiff = boom.with_structure_scaled(stiffness=1.2)
    assert stiff.source == boom.source
    monkeypatch.undo()
    varied = sweep.configuration_model(stiff, angles)
    assert varied.natural_frequencies_hz[0] > 1.02 * fresh.natural_frequencies_hz[0]  # stiffer: higher f1
    monkeypatch.setattr(linear_engine, "_model_for", lambda boom: None)
    np.testing.assert_array_equal(varied.eigenvalues, sweep.configuration_model(stiff, angles).eigenvalues)
    # the natural frequencies are modal.modes_of's
    from boompump.boom.modal import linearize, modes_of
    from boompump.boom.physics import BoomPhysics

    lin = linearize(BoomPhysics(boom, angles_deg=list(angles)))
    np.testing.assert_allclose(fresh.natural_frequencies_hz, modes_of(lin.M, lin.R, lin.K, sweep.N_MODES).frequencies_hz,
                               rtol=1e-12)


def _pid() -> int:
    return os.getpid()


def test_the_pool_starts_once_per_executor_and_serves_every_phase():
    with Executor(workers=2) as ex:
        first = set(ex.map(_pid, [()] * 8))
        second = set(ex.map(_pid, [()] * 8))
    assert os.getpid() not in first and 1 <= len(first | second) <= 2


def test_two_workers_give_the_one_workers_grid(tmp_path):
    spec = sweep.make_spec(**GRID)
    one = sweep.run_sweep(spec, tmp_path / "one", workers=1)
    shutil.rmtree(os.environ["BOOMPUMP_CACHE_DIR"])
    two = sweep.run_sweep(spec, tmp_path / "two", workers=2)
    assert two.computed == 4
    _same_grid(one, two)


def test_a_small_linear_sweep_runs_in_process_by_default(tmp_path, monkeypatch):
    def no_pool(self, tasks):
        raise AssertionError("a pool was started")

    monkeypatch.setattr(Executor, "_imap_pool", no_pool)
    assert sweep.run_sweep(sweep.make_spec(**GRID), tmp_path).computed == 4
