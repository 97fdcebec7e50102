"""The boom/pump co-simulation (issue 4): coupling, reference results, forces sanity, files, robustness."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from boompump.boom import modal
from boompump.cosim.analysis import fit_ring_down, steady_rms, stroke_frequency_hz, weight_moment_cylinder_forces
from boompump.cosim.simulation import CoSimulation, run_scenario
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.coupling.linear_response import harmonic_response
from boompump.boom.physics import BoomPhysics
from boompump.pump.config import load_pump
from boompump.pump.model import Pump
from boompump.cosim.results import dominant_frequency_hz, read_netcdf, write_results
from boompump.cosim.scenario import load_scenario, parse_scenario, pumping_scenario, resolve_pump_file


@pytest.fixture(scope="module")
def ringdown():
    return run_scenario(load_scenario("movement"), progress=False)


def test_movement_ring_down_at_the_first_natural_frequency_and_damping(ringdown, boom40):
    """The ring-down after the `movement` scenario (two-mode fit of the tip-5 height, pump stopped) has the modal
    analysis's first frequency and damping ratio: measured f1 +0.035 %, ζ1 -0.012 % (0.4702 Hz, 1.483 %), checked
    to 0.2 % and 0.5 % (a 10 % weaker α M term moves ζ1 by -8 %)."""
    md = modal.modes(BoomPhysics(boom40, "long-span"), 2)
    t = ringdown.time_s
    w = t >= 12.0  # the movement ends at 9 s
    z = ringdown.signals["tip5_position"][w, 1]
    f1, zeta1, _, _ = fit_ring_down(t[w], z - z[-500:].mean(), md.frequencies_hz, md.damping_ratios)
    assert abs(f1 / md.frequencies_hz[0] - 1) < 0.002, (f1, md.frequencies_hz[0])
    assert abs(zeta1 / md.damping_ratios[0] - 1) < 0.005, (zeta1, md.damping_ratios[0])


def test_movement_stays_within_cylinder_force_limits(ringdown):
    f = ringdown.signals["cylinder_force"]
    push = np.array([j.cylinder.max_force_n for j in ringdown.boom.joints])
    assert np.all(f.max(axis=0) < 0.9 * push)


@pytest.mark.parametrize("config,line", [("long-span", "rigid-column"), ("m-fold", "rigid-column"),
                                         ("long-span", None)])
def test_pump_stopped_cylinder_forces_equal_statics(config, line):
    """With the pump stopped and the line full, the cylinders carry the boom's weight: moment balance per joint.
    Measured within 1.6e-7 (long-span) and 1.4e-6 (m-fold, on its smallest force, 2.2 kN at joint 4), checked to
    1e-5: the pipe forces at rest (pressure = the column's hydrostatics, carried as the boom's mass) must add
    nothing. The compressible line (the default, None) at rest in long-span too, to 5e-5: its cells (1.2 m) are
    longer than the swivels' drops to the pins (0.45 m), and at the pins its interpolated rest pressure is 9-14 Pa
    off the exact hydrostatics, 0.33 N of thrust at most, which with the cylinders' short levers is 2.7e-5 of their
    force (1e-10 on the chord path, which has no such drops); in m-fold its top lies 12 m above the outlet, where a
    full column would hang in tension, so the line holds a void there (docs/pump.md) and the premise "line full"
    does not hold."""
    sc = parse_scenario({"name": "rest", "config": config, "duration_s": 1.0})
    if line is not None:
        sc = dataclasses.replace(sc, pump_file=resolve_pump_file(line, "--pump"))
    sim = CoSimulation(sc)
    r = sim.run(progress=False)
    expected = weight_moment_cylinder_forces(sim.physics)
    np.testing.assert_allclose(r.signals["cylinder_force"][-1], expected, rtol=1e-5 if line else 5e-5)


BAND_HZ = 4.0  # the time-vs-frequency comparison's band (below it: the first three modes, 0.47 / 1.51 / 3.25 Hz)


def band_rms(time_s, acc, band_hz: float = BAND_HZ) -> float:
    """RMS of the (x, z) tip acceleration magnitude below band_hz (zero-phase 4th-order Butterworth), m/s²."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / float(time_s[1] - time_s[0])
    a = sosfiltfilt(butter(4, band_hz, fs=fs, output="sos"), acc, axis=0)
    return float(np.sqrt(np.mean(np.sum(a**2, axis=1))))


@pytest.mark.slow
def test_pumping_resonance_and_linear_prediction(boom40):
    """Long-span pumping at 0.40 and 0.45 Hz on the rigid column: the time domain and the frequency domain (the
    linearised boom times the pump force spectrum) agree on which stroke harmonic dominates the tip acceleration and,
    below 4 Hz, on the steady RMS within 5 %; the fundamental's and the dominant harmonic's amplitudes within 10 %;
    and closer to resonance the fundamental's response is larger.

    Measured (swivel crossing, issue 15): RMS below 4 Hz +4.8 % / +3.1 % (0.40 / 0.45 Hz). The dominant line is
    the 8th / 7th harmonic (3.21 / 3.15 Hz) on mode 3 (3.25 Hz), where the swivels' elbow pairs put the column's
    momentum and the changeover's pressure fronts. The broadband RMS is +11 % / +11 % above the 30 harmonics' sum:
    the time domain also carries the changeover's 8-25 Hz content, which lies beyond them. (On the first rounds' chord path the
    fundamental dominated at 0.45 Hz and the broadband RMS agreed within 4 %.)"""
    out = {}
    rigid = resolve_pump_file("rigid-column", "--pump")  # the linear prediction is the rigid column's
    for f in (0.40, 0.45):
        res = run_scenario(dataclasses.replace(pumping_scenario("long-span", f, 130.0), pump_file=rigid),
                           progress=False)
        assert res.status == "complete"
        w = res.time_s >= 70.0
        t = res.time_s
        p = BoomPhysics(boom40, "long-span")
        c = PipeCoupling(p, load_pump(rigid))
        lin = harmonic_response(p, c, Pump(c.pump_params, stroke_frequency_hz=f), f)
        fs = lin.stroke_frequency_hz
        a = res.signals["tip5_acceleration"][w]
        # each harmonic's complex amplitude in the time domain (a projection over the steady window)
        phase = np.exp(-2j * np.pi * np.outer(lin.harmonics_hz / lin.harmonics_hz[0] * fs, t[w]))
        amp_time = 2 * (phase @ a) / len(a)  # (N, 2)
        amp_lin = lin.tip_acceleration
        for k in (0, int(np.argmax(np.abs(amp_lin[:, 1])))):  # the fundamental and the dominant harmonic
            assert abs(amp_time[k, 1]) == pytest.approx(abs(amp_lin[k, 1]), rel=0.10), (f, k + 1)
        # the same band on the harmonics: the zero-phase Butterworth's gain |H|^2 on each
        gain = 1.0 / (1.0 + (lin.harmonics_hz / BAND_HZ) ** 8)
        lin_band = float(np.sqrt(0.5 * np.sum(gain[:, None] ** 2 * np.abs(amp_lin) ** 2)))
        a_band = band_rms(t[w], a)
        out[f] = (a_band, lin_band, np.abs(amp_lin[:, 1]), np.abs(amp_time[:, 1]))
        print(f, a_band, lin_band, steady_rms(res, 70.0), lin.rms_m_s2)
        dom_lin = int(np.argmax(np.abs(amp_lin[:, 1])))
        dom = dominant_frequency_hz(t[w], a[:, 1])
        assert abs(dom / (lin.harmonics_hz[dom_lin] / lin.harmonics_hz[0] * fs) - 1) < 0.01, (dom, dom_lin + 1)
        assert abs(a_band / lin_band - 1) < 0.05, (a_band, lin_band)  # time domain vs frequency domain
    assert out[0.45][2][0] > out[0.40][2][0] and out[0.45][3][0] > out[0.40][3][0]  # the fundamental: nearer f1


@pytest.mark.slow
def test_halving_the_coupling_step_changes_tip_rms_less_than_2_percent():
    base = pumping_scenario("long-span", 0.45, 60.0)
    rms = []
    for step in (0.02, 0.01):
        r = run_scenario(dataclasses.replace(base, coupling_step_s=step, sample_rate_hz=50.0), progress=False)
        rms.append(steady_rms(r, 20.0))
    assert abs(rms[1] / rms[0] - 1) < 0.02, rms


def test_results_files_are_complete_self_describing_and_deterministic(tmp_path):
    sc = pumping_scenario("long-span", 0.45, 8.0)
    a = run_scenario(sc, progress=False)
    b = run_scenario(sc, progress=False)
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name])  # bit for bit
    s = write_results(a, tmp_path)
    for key in ("tip_acceleration_rms_m_s2", "tip_acceleration_peak_m_s2", "dominant_frequency_hz",
                "max_cylinder_force_n", "real_time_factor"):
        assert key in s and np.isfinite(s[key])
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "complete"
    data = read_netcdf(tmp_path / "results.nc")
    assert data["units"]["tip5_acceleration"] == "m s-2" and data["units"]["cylinder_force"] == "N"
    assert "[pump]" in data["attrs"]["scenario_toml"] and "[[links]]" in data["attrs"]["boom_toml"]
    np.testing.assert_array_equal(data["tip5_acceleration"], a.signals["tip5_acceleration"])
    for png in ("tip_acceleration.png", "tip_acceleration_spectrum.png", "pump.png", "envelope.png"):
        assert (tmp_path / png).stat().st_size > 5000
    assert not list(tmp_path.glob(".*.part"))


def test_xfrc_applied_is_rewritten_not_accumulated():
    sc = dataclasses.replace(pumping_scenario("long-span", 0.45, 1.0),
                             pump_file=resolve_pump_file("rigid-column", "--pump"))
    sim = CoSimulation(sc)
    sim.coupling.update_path()
    sim.pump.advance(0.01, sim.coupling.head_m())
    sim.coupling.apply(sim.pump)
    once = sim.physics.data.xfrc_applied.copy()
    sim.coupling.apply(sim.pump)
    np.testing.assert_array_equal(sim.physics.data.xfrc_applied, once)
    assert np.abs(once).max() > 0


def test_divergence_stops_with_time_and_keeps_results(tmp_path, repo):
    text = (repo / "models" / "boom40.toml").read_text().replace("timestep_s = 0.001", "timestep_s = 0.01")
    boom_file = tmp_path / "unstable.toml"
    boom_file.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "boompump", "simulate", "--boom", str(boom_file), "--duration", "5",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    assert "diverged at t =" in proc.stderr and "smaller time step" in proc.stderr
    assert "Traceback" not in proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"].startswith("diverged")
    assert (out / "results.nc").exists()


@pytest.mark.parametrize("argv,message", [
    (["--pump-frequency", "-1"], "--pump-frequency: must be a positive number"),
    (["--pump-frequency", "3"], "stroke frequency"),
    (["--scenario", "nope"], "--scenario: no such scenario file"),
    (["--duration", "nan"], "--duration: must be a positive number"),
])
def test_simulate_bad_input(argv, message, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "boompump", "simulate", "--out", str(tmp_path), *argv],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


# ------------------------------------------------------------------------------------------------ pump_file key
def test_scenario_pump_file_relative_to_the_scenario_file_or_a_shipped_name(tmp_path):
    from boompump.errors import InputError

    (tmp_path / "pumps").mkdir()
    (tmp_path / "pumps" / "big.toml").write_text("[delivery]\nmax_output_m3_per_h = 250.0\n")
    sc_file = tmp_path / "run.scenario.toml"
    sc_file.write_text('duration_s = 1.0\npump_file = "pumps/big.toml"\n[pump]\nstroke_frequency_hz = 0.7\n')
    sc = load_scenario(sc_file)
    assert sc.pump_file == str((tmp_path / "pumps" / "big.toml").resolve())
    assert CoSimulation(sc).coupling.pump_params.max_output_m3_per_h == 250.0  # 0.7 Hz: within its rating
    shipped = parse_scenario({"duration_s": 1.0, "pump_file": "high-output"})
    assert shipped.pump_file.endswith("high-output.toml") and load_pump(shipped.pump_file).max_output_m3_per_h == 260
    assert parse_scenario({"duration_s": 1.0}).pump_file is None
    for value, message in (("pumps/none.toml", "pump_file: no such pump parameter file 'pumps/none.toml'"),
                           (3, "pump_file: must be a pump parameter file")):
        sc_file.write_text(f"duration_s = 1.0\npump_file = {json.dumps(value)}\n")
        with pytest.raises(InputError) as exc:
            load_scenario(sc_file)
        assert str(exc.value).startswith(f"run.scenario.toml: {message}") and "\n" not in str(exc.value)
    (tmp_path / "pumps" / "bad.toml").write_text("[delivery]\nbore = 0.2\n")
    sc_file.write_text('duration_s = 1.0\npump_file = "pumps/bad.toml"\n')
    with pytest.raises(InputError, match=r"^run.scenario.toml: pump_file: .*unknown pump parameter delivery.bore$"):
        load_scenario(sc_file)


def test_simulate_scenario_with_a_bad_pump_file_is_one_line_exit_2(tmp_path, capsys):
    from boompump.cli import main

    sc_file = tmp_path / "s.scenario.toml"
    sc_file.write_text('duration_s = 1.0\npump_file = "missing.toml"\n')
    assert main(["simulate", "--scenario", str(sc_file), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "pump_file: no such pump parameter file 'missing.toml'" in err and err.count("\n") == 1


def test_tip_moves_are_carried_out_by_simulate_and_refused_by_the_plain_cosimulation(tmp_path):
    """A scenario's [[tip_moves]]: `boompump simulate` plans them (boompump.motion) and the tip moves by them; the
    plain CoSimulation, which has no planner, refuses them in one line rather than ignore them."""
    from boompump.cli import main
    from boompump.errors import InputError

    path = tmp_path / "tip.scenario.toml"
    path.write_text('name = "tip"\nconfig = "m-fold"\nduration_s = 12.0\n[[tip_moves]]\nstart_s = 1.0\n'
                    'duration_s = 4.0\nby_m = [2.0, 0.0]\n', encoding="utf-8")
    with pytest.raises(InputError, match="^tip_moves: "):
        CoSimulation(load_scenario(str(path)))
    assert main(["simulate", "--scenario", str(path), "--out", str(tmp_path / "out"), "--json"]) == 0
    import xarray as xr

    with xr.open_dataset(tmp_path / "out" / "results.nc") as ds:
        tip = ds["tip5_position"].values
    moved = tip[-1] - tip[0]
    assert abs(moved[0] - 2.0) < 0.05 and abs(moved[1]) < 0.05, moved


def test_force_step_must_divide_the_coupling_step():
    """`force_step_s` (the pipe forces' hold interval, 5 ms by default) is checked at the edge, in one line; the
    co-simulation cuts each coupling step into that many blocks."""
    from boompump.errors import InputError

    base = {"name": "fs", "config": "long-span", "duration_s": 1.0}
    for bad in (0.003, 0.03, -0.005):
        with pytest.raises(InputError, match=r"^force_step_s: "):
            parse_scenario(dict(base, force_step_s=bad))
    sc = parse_scenario(dict(base, force_step_s=0.01))
    assert CoSimulation(sc).coupling.force_blocks == 2
    assert CoSimulation(parse_scenario(base)).coupling.force_blocks == 4  # the default 5 ms of a 20 ms step
    assert CoSimulation(parse_scenario(dict(base, coupling_step_s=0.002))).coupling.force_blocks == 1
