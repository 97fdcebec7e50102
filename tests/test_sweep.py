"""Sweeps: grid validation, the linear engine's factorisation, linear vs time engine, resume after a kill,
failed points, the labelled grid file and plots, the command line, and a Dask cluster."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from boompump.studies import sweep
from boompump.coupling.linear_response import force_patterns
from boompump.boom.boomfile import load_boom
from boompump.cli import main
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.errors import InputError, SimulationDiverged
from boompump.coupling.linear_response import harmonic_response
from boompump.boom.physics import BoomPhysics
from boompump.pump import concrete_side
from boompump.pump.config import load_pump
from boompump.pump.model import Pump


# ------------------------------------------------------------------------------------------------ the grid
@pytest.mark.parametrize("kwargs, message", [
    ({"configs": "long-span", "frequencies": "0.2:0.6:0.1"}, "beyond the pump's maximum stroke frequency"),
    ({"configs": "long-span", "frequencies": "0.2:0.4"}, "START:STOP:STEP"),
    ({"configs": "long-span", "frequencies": "0.4:0.2:0.1"}, "START <= STOP"),
    ({"configs": "nowhere", "frequencies": "0.2:0.4:0.1"}, "unknown configuration 'nowhere'"),
    ({"family": "joint0:0:95:4", "frequencies": "0.2:0.4:0.1"}, "outside its limits [-5.0, 90.0] deg"),
    ({"family": "reach:0:1.5:4", "frequencies": "0.2:0.4:0.1"}, "within [0, 1]"),
    ({"family": "elbow:0:1:4", "frequencies": "0.2:0.4:0.1"}, "unknown parameter 'elbow'"),
    ({"family": "reach:0:1:1", "frequencies": "0.2:0.4:0.1"}, "N must be an integer from 2"),
    ({"configs": "long-span", "family": "reach:0:1:3"}, "exactly one"),
    ({"configs": "long-span", "engine": "fem"}, "--engine"),
])
def test_bad_grids_are_one_line_input_errors(kwargs, message):
    with pytest.raises(InputError) as exc:
        sweep.make_spec(**kwargs)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_families_interpolate_reach_and_vary_one_joint():
    boom = load_boom()
    spec = sweep.make_spec(family="reach:0:1:5", frequencies="0.3:0.4:0.05")
    q0, q1 = np.degrees(boom.configurations["m-fold"]), np.degrees(boom.configurations["long-span"])
    np.testing.assert_allclose(spec.configurations[0].angles_deg, q0)
    np.testing.assert_allclose(spec.configurations[-1].angles_deg, q1)
    np.testing.assert_allclose(spec.configurations[2].angles_deg, 0.5 * (q0 + q1))
    assert spec.frequencies_hz == (0.3, 0.35, 0.4)
    spec = sweep.make_spec(family="joint0:0:85:10", frequencies="0.3:0.3:0.1")
    assert [c.angles_deg[0] for c in spec.configurations] == pytest.approx(np.linspace(0, 85, 10))
    assert all(c.angles_deg[1:] == (0.0,) * 4 for c in spec.configurations)


# ------------------------------------------------------------------------------------------------ linear engine
def test_pipe_forces_are_three_signals_times_three_patterns():
    """The factorisation the linear engine rests on, against PipelineForces itself (high-reach: head 42 m)."""
    p = BoomPhysics(load_boom(), "high-reach")
    c = PipeCoupling(p, load_pump())
    patterns = force_patterns(c)
    pp = c.pump_params
    rho, g = pp.concrete_density_kg_m3, pp.gravity_m_s2
    for pin, v, a in ((60e5, 2.0, 0.5), (10e5, -0.3, -4.0), (0.0, 0.0, 0.0)):
        f, _, _ = c.forces.update(c.update_path(), pin, v, a)
        fr = concrete_side.friction_gradient_pa_m(v, pp.friction_k1_pa_m, pp.friction_k2_pa_s_m2,
                                                  pp.yield_regularisation_m_s)
        sig = (fr, pin - rho * g * c.head_m() + rho * v * v, fr + rho * a)
        np.testing.assert_allclose(np.tensordot(sig, patterns, 1), f, atol=1e-9 * max(1.0, np.abs(f).max()))


@pytest.mark.parametrize("config", ["long-span", "m-fold"])
def test_linear_point_at_the_exact_head_equals_harmonic_response(config):
    """Modal superposition of the factored model == linear_response's direct solve, to rounding."""
    boom = load_boom()
    p = BoomPhysics(boom, config)
    c = PipeCoupling(p, load_pump())
    f = 0.45
    ref = harmonic_response(p, c, Pump(c.pump_params, stroke_frequency_hz=f), f)
    model = sweep.configuration_model(boom, np.degrees(boom.angles(config)))
    r = sweep.linear_point(model, sweep.pump_spectrum(f, model.head_m, pump_params=c.pump_params))
    assert r["tip5_acceleration_rms"] == pytest.approx(ref.rms_m_s2, rel=1e-6)
    assert r["stroke_frequency_measured"] == pytest.approx(ref.stroke_frequency_hz, rel=1e-9)
    assert r["tip5_acceleration_peak"] >= r["tip5_acceleration_rms"]


@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
def test_head_interpolated_spectrum_within_2_percent(config):
    """The one approximation of the sweep's linear engine: spectra on a 10 m head grid, interpolated."""
    boom = load_boom()
    model = sweep.configuration_model(boom, np.degrees(boom.angles(config)))
    params = sweep.pump_parameters()
    for f in (0.40, 0.45):
        exact = sweep.linear_point(model, sweep.pump_spectrum(f, model.head_m, pump_params=params))
        table = {h: sweep.pump_spectrum(f, h, pump_params=params) for h in sweep.head_nodes(model.head_m)}
        approx = sweep.linear_point(model, sweep.interpolate_spectrum(table, model.head_m))
        assert approx["tip5_acceleration_rms"] == pytest.approx(exact["tip5_acceleration_rms"], rel=0.02)


@pytest.mark.slow
def test_linear_and_time_engines_agree_within_15_percent(tmp_path):
    """Long-span and high-reach at 0.40, 0.435 and 0.47 Hz: the long-span resonance (f1 = 0.47 Hz) and off-resonance.
    Both with the rigid column: the linear engine's pump spectra are the rigid column's (the compressible line's
    difference is a physics result, README "The forcing"). Below 4 Hz (``tip5_acceleration_rms_lowpass``) within 15 %;
    broadband within 25 %: through the swivels' elbows the changeover's pressure fronts put 8-25 Hz content into the
    time engine's tip acceleration that the linear engine's 30 harmonics do not reach (measured at long-span
    0.435 Hz: +18 % broadband; on the first rounds' chord path both agreed within 15 % broadband)."""
    kw = dict(configs="long-span,high-reach", frequencies="0.40:0.47:0.035", pump_file="rigid-column")
    lin = sweep.run_sweep(sweep.make_spec(engine="linear", **kw), tmp_path / "lin", workers=2)
    tim = sweep.run_sweep(sweep.make_spec(engine="time", duration_s=110.0, **kw), tmp_path / "time", workers=2)
    a_lin, a_time = lin.values["tip5_acceleration_rms"], tim.values["tip5_acceleration_rms"]
    b_lin, b_time = lin.values["tip5_acceleration_rms_lowpass"], tim.values["tip5_acceleration_rms_lowpass"]
    print(np.round(a_lin, 3), np.round(a_time, 3), np.round(b_lin, 3), np.round(b_time, 3))
    assert not lin.errors and not tim.errors
    assert a_time[0, 2] > 2 * a_time[0, 0]  # the resonant point is one
    np.testing.assert_allclose(b_lin, b_time, rtol=0.15)
    np.testing.assert_allclose(a_lin, a_time, rtol=0.25)
    assert np.all(b_lin < a_lin) and np.all(b_time < a_time)
    np.testing.assert_allclose(lin.natural_frequencies_hz[:, :2], tim.natural_frequencies_hz[:, :2], rtol=1e-6)


# ------------------------------------------------------------------------------------------------ running
def test_rerun_loads_every_point_and_gives_the_same_grid(tmp_path):
    spec = sweep.make_spec(configs="long-span,m-fold", frequencies="0.40:0.44:0.02")
    first = sweep.run_sweep(spec, tmp_path, workers=1)
    assert first.computed == 6 and len(list((tmp_path / "points").glob("*.json"))) == 6
    again = sweep.run_sweep(spec, tmp_path, workers=1)
    assert again.computed == 0
    for q in sweep.QUANTITIES:
        np.testing.assert_array_equal(first.values[q], again.values[q])
    other = sweep.run_sweep(sweep.make_spec(configs="long-span,m-fold", frequencies="0.40:0.46:0.02"), tmp_path,
                            workers=1)
    assert other.computed == 2  # only the new frequency


def test_a_failed_point_is_recorded_and_the_others_finish(tmp_path, monkeypatch):
    from boompump.cosim.simulation import CoSimulation

    real_run = CoSimulation.run

    def run(self, progress=None, **kw):
        if self.scenario.pump.stroke_frequency_hz == 0.42:
            raise SimulationDiverged(12.0, "non-finite state")
        return real_run(self, progress, **kw)

    monkeypatch.setattr(CoSimulation, "run", run)
    monkeypatch.setattr(sweep.time_engine, "STEADY_WINDOW_S", 4.0)
    spec = sweep.make_spec(configs="long-span", frequencies="0.40:0.44:0.02", engine="time", duration_s=60.0)
    spec = dataclasses.replace(spec, duration_s=8.0)  # short runs: the failure handling is the point here
    res = sweep.run_sweep(spec, tmp_path, workers=1)
    assert list(res.errors) == [(0, 1)] and "diverged" in res.errors[0, 1]
    assert np.isfinite(res.values["tip5_acceleration_rms"][0, [0, 2]]).all()
    assert np.isnan(res.values["tip5_acceleration_rms"][0, 1])
    summary = sweep.write_sweep(res, tmp_path)
    assert summary["failed"] == 1 and "long-span@0.42" in summary["errors"]


def _sweep_argv(out, workers=1):
    return [sys.executable, "-m", "boompump", "sweep", "--configs", "long-span,high-reach", "--frequencies",
            "0.40:0.43:0.01", "--engine", "time", "--duration", "60", "--workers", str(workers), "--out", str(out),
            "--json"]


@pytest.mark.slow
def test_killed_sweep_resumes_without_recomputing_and_matches_an_uninterrupted_run(tmp_path):
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_sweep_argv(killed), start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 100
    while time.time() < deadline and len(list((killed / "points").glob("*.json"))) < 2:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(p.name for p in (killed / "points").glob("*.json"))
    assert 2 <= len(done) < 8, done
    mtimes = {p: (killed / "points" / p).stat().st_mtime_ns for p in done}
    out = subprocess.run(_sweep_argv(killed, workers=2), capture_output=True, text=True, check=True)
    summary = json.loads(out.stdout)
    assert summary["loaded"] == len(done) and summary["computed"] == 8 - len(done)
    assert all((killed / "points" / p).stat().st_mtime_ns == t for p, t in mtimes.items())  # none recomputed
    whole = tmp_path / "whole"
    subprocess.run(_sweep_argv(whole, workers=2), capture_output=True, text=True, check=True)
    a, b = sweep.read_sweep(killed / "sweep.nc"), sweep.read_sweep(whole / "sweep.nc")
    for q in sweep.QUANTITIES:
        np.testing.assert_array_equal(a[q], b[q])


# ------------------------------------------------------------------------------------------------ results and CLI
def test_cli_writes_a_labelled_grid_and_the_map(tmp_path, capsys):
    out = tmp_path / "s"
    rc = main(["sweep", "--family", "reach:0:1:3", "--frequencies", "0.40:0.46:0.03", "--out", str(out),
               "--workers", "1", "--threshold", "2.0", "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["points"] == 9 and summary["computed"] == 9 and summary["failed"] == 0
    nc = sweep.read_sweep(out / "sweep.nc")
    assert nc["labels"] == ["reach=0", "reach=0.5", "reach=1"]
    assert nc["tip5_acceleration_rms"].shape == (3, 3)
    assert nc["units"]["tip5_acceleration_rms"] == "m s-2" and nc["units"]["max_cylinder_force_amplitude"] == "N"
    assert nc["units"]["frequency"] == "Hz" and nc["natural_frequency"].shape == (3, sweep.N_MODES)
    assert nc["attrs"]["engine"] == "linear" and nc["attrs"]["boom_toml"] == load_boom().source
    assert nc["attrs"]["threshold_m_s2"] == 2.0
    safe = nc["tip5_acceleration_rms"] < 2.0
    np.testing.assert_array_equal(nc["safe"].astype(bool), safe)
    assert (out / "resonance_map.png").stat().st_size > 10_000
    # named configurations; the long-span row's largest response is at its first natural frequency (up to 0.49 Hz:
    # at 0.50 Hz the third stroke harmonic meets mode 2, 1.512 Hz = 3 x 0.504 Hz, and the row rises again)
    rc = main(["sweep", "--configs", "long-span,high-reach", "--frequencies", "0.44:0.49:0.01", "--out",
               str(tmp_path / "n"), "--workers", "1", "--json"])
    assert rc == 0
    nc = sweep.read_sweep(tmp_path / "n" / "sweep.nc")
    row = nc["tip5_acceleration_rms"][0]
    assert abs(nc["frequency"][np.argmax(row)] - nc["natural_frequency"][0, 0]) <= 0.01


@pytest.mark.parametrize("argv, message", [
    (["--configs", "long-span", "--frequencies", "0.2:0.9:0.1"], "beyond the pump's maximum"),
    (["--family", "joint1:-100:0:3"], "outside its limits"),
    (["--configs", "long-span", "--workers", "0"], "--workers: must be at least 1"),
    (["--configs", "long-span", "--threshold", "-1"], "--threshold"),
    (["--configs", "long-span", "--engine", "time", "--duration", "10"], "--duration"),
])
def test_cli_errors_are_one_line_exit_2(argv, message, tmp_path, capsys):
    assert main(["sweep", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


# ------------------------------------------------------------------------------------------------ Dask
def test_dask_local_cluster_gives_the_same_grid(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed "
                                                            "(pip install 'boompump[cluster]')")
    spec = sweep.make_spec(configs="long-span,m-fold", frequencies="0.40:0.44:0.02")
    local = sweep.run_sweep(spec, tmp_path / "local", workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = sweep.run_sweep(spec, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert remote.computed == 6
    for q in sweep.QUANTITIES:
        np.testing.assert_array_equal(local.values[q], remote.values[q])


# ------------------------------------------------------------------------------------------------ the pump file
def test_a_higher_rated_pump_file_lets_the_sweep_go_beyond_the_defaults_maximum(tmp_path, capsys):
    """The defaults stop at 0.509 Hz; the shipped what-if pump (high-output, up to 0.828 Hz) sweeps to 0.8 Hz, and
    sweep.nc records the pump it used."""
    with pytest.raises(InputError, match="beyond the pump's maximum stroke frequency 0.509 Hz"):
        sweep.make_spec(configs="long-span", frequencies="0.50:0.52:0.01")
    spec = sweep.make_spec(configs="long-span", frequencies="0.60:0.82:0.01", pump_file="high-output")
    assert spec.frequencies_hz[-1] == 0.82 and spec.pump_file.endswith("high-output.toml")
    with pytest.raises(InputError, match="maximum stroke frequency 0.828 Hz"):
        sweep.make_spec(configs="long-span", frequencies="0.80:0.83:0.01", pump_file="high-output")
    out = tmp_path / "s"
    rc = main(["sweep", "--configs", "long-span,m-fold", "--frequencies", "0.70:0.80:0.05", "--pump", "high-output",
               "--out", str(out), "--workers", "1", "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["failed"] == 0 and summary["pump_file"] == spec.pump_file
    nc = sweep.read_sweep(out / "sweep.nc")
    assert nc["attrs"]["pump_file"] == spec.pump_file
    assert "max_output_m3_per_h = 260.0" in nc["attrs"]["pump_toml"]
    used = json.loads(nc["attrs"]["pump_parameters"])
    # the path: the riser, the links and the swivels' drops to and from the pins (43.7 m on the chord path)
    assert used["max_output_m3_per_h"] == 260.0 and used["pipeline_length_m"] == pytest.approx(47.4, abs=0.1)
    assert nc["attrs"]["max_stroke_frequency_hz"] == pytest.approx(0.8278, abs=1e-4)
    # the linear engine's pump ran at the asked rhythm (its measured stroke frequency), 0.8 Hz included
    np.testing.assert_allclose(nc["stroke_frequency_measured"], np.broadcast_to([0.70, 0.75, 0.80], (2, 3)),
                               rtol=0.02)


def test_time_engine_with_the_pump_file_at_0_8_hz():
    """One time-engine point at 0.8 Hz with high-output (60 s): no failure, the stroke rhythm within 2 %."""
    spec = sweep.make_spec(configs="long-span", frequencies="0.8:0.8:0.1", engine="time", duration_s=60.0,
                           pump_file="high-output")
    r = sweep.time_point(spec.boom_path, spec.configurations[0], 0.8, 60.0, spec.pump_file)
    assert "error" not in r, r
    assert r["stroke_frequency_measured"] == pytest.approx(0.8, rel=0.02)
    assert np.isfinite(r["tip5_acceleration_rms"]) and r["tip5_acceleration_rms"] > 0


def test_simulate_goes_beyond_the_defaults_maximum_with_a_pump_file(tmp_path, capsys):
    assert main(["simulate", "--pump-frequency", "0.7", "--duration", "2", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert "--pump-frequency: 0.7 Hz is beyond the pump's maximum stroke frequency 0.509 Hz" in err
    assert err.count("\n") == 1
    rc = main(["simulate", "--pump", "high-output", "--pump-frequency", "0.7", "--duration", "2", "--out",
               str(tmp_path / "h"), "--json"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["simulated_time_s"] == pytest.approx(2.0)


@pytest.mark.parametrize("content, message", [
    (None, "--pump: no such pump parameter file"),
    ("[delivery]\nmax_output = 300.0\n", "--pump: pump.toml: unknown pump parameter delivery.max_output"),
    ("[delivery]\nmax_output_m3_per_h = -1.0\n", "--pump: delivery.max_output_m3_per_h must be in (0, 1000]"),
    ("[delivery\n", "--pump: pump parameter file"),
])
@pytest.mark.parametrize("command", ["sweep", "simulate"])
def test_a_bad_pump_file_is_one_line_exit_2(command, content, message, tmp_path, capsys):
    path = tmp_path / "pump.toml"
    if content is not None:
        path.write_text(content)
    argv = (["sweep", "--configs", "long-span", "--frequencies", "0.4:0.4:0.1"] if command == "sweep"
            else ["simulate", "--duration", "1"])
    assert main([*argv, "--pump", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message.replace("pump.toml", str(path)) in err and err.count("\n") == 1, err


def test_the_point_hash_changes_with_the_pump_file_content(tmp_path):
    kw = dict(configs="long-span", frequencies="0.40:0.42:0.02")
    default = sweep.make_spec(**kw)
    shipped = sweep.make_spec(pump_file="high-output", **kw)
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text("[delivery]\nmax_output_m3_per_h = 200.0\n")
    b.write_text("[delivery]\nmax_output_m3_per_h = 210.0\n")
    spec_a, spec_b = sweep.make_spec(pump_file=str(a), **kw), sweep.make_spec(pump_file=str(b), **kw)
    keys = {s.point_key(0, 0) for s in (default, shipped, spec_a, spec_b)}
    assert len(keys) == 4
    assert sweep.make_spec(pump_file=str(a), **kw).point_key(0, 1) == spec_a.point_key(0, 1)  # deterministic
    # without a pump file the hash is the one of the sweeps before pump files (their point files stay valid)
    c = default.configurations[0]
    old = {"boom": hashlib.sha256(default.boom_source.encode()).hexdigest(), "angles_deg": list(c.angles_deg),
           "frequency_hz": 0.40, "engine": "linear", "duration_s": None, "n_harmonics": sweep.N_HARMONICS,
           "head_step_m": sweep.HEAD_STEP_M}
    assert default.point_key(0, 0) == hashlib.sha256(json.dumps(old, sort_keys=True).encode()).hexdigest()[:16]
    # the same file edited in place: a rerun in the same folder recomputes every point
    first = sweep.run_sweep(spec_a, tmp_path / "out", workers=1)
    assert first.computed == 2
    assert sweep.run_sweep(sweep.make_spec(pump_file=str(a), **kw), tmp_path / "out", workers=1).computed == 0
    a.write_text("[delivery]\nmax_output_m3_per_h = 200.0\nreplenishment = 0.85\n")
    assert sweep.run_sweep(sweep.make_spec(pump_file=str(a), **kw), tmp_path / "out", workers=1).computed == 2
