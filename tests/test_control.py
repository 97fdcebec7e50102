"""Active vibration control: linear models against MuJoCo, closed-loop damping, robustness, the loop's noise and
limits, and the closed-loop co-simulation (issue 7)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import control
import mujoco
from pathlib import Path

import numpy as np
import pytest

from boompump.controllers import make_controller
from boompump.boom.cylinders import ActuatorLimits
from boompump.boom.sensors import SensorNoise
from boompump.controllers.base import closed_loop_poles, first_mode_damping
from boompump.controllers.decentralized import design_decentralized
from boompump.controllers.imsc import design_imsc
from boompump.controllers.lqg import design_lqg
from boompump.coupling.linear_model import linear_model, linearize, modal_truncation
from boompump.boom.physics import BoomPhysics
from boompump.boom.sensors import SensorBus

warnings.filterwarnings("ignore", category=UserWarning)


def open_frequencies(lin):
    from boompump.controllers.base import natural_frequencies_hz

    return natural_frequencies_hz(lin.A)


@pytest.fixture(scope="module")
def scheduled_lqg(boom40):
    return make_controller("lqg", boom40)


@pytest.fixture(scope="module")
def nominal_f1(boom40):
    """The first natural frequency of the nominal linear model in every configuration, Hz."""
    return {config: open_frequencies(linear_model(config, boom=boom40))[0] for config in boom40.configurations}


# ---------------------------------------------------------------------------------------------- linear models

def test_statespace_named_and_consistent_with_modal_analysis(boom40):
    sys_c = linearize("long-span")
    assert isinstance(sys_c, control.StateSpace) and sys_c.isctime()
    assert sys_c.input_labels[:5] == [f"cylinder{j}_command_m" for j in range(5)]
    assert "link5_tip_acceleration_z_m_s2" in sys_c.output_labels and "cylinder0_force_n" in sys_c.output_labels
    from boompump.boom.modal import modes

    f_modal = modes(BoomPhysics(boom40, "long-span"), 3).frequencies_hz
    lam = np.linalg.eigvals(sys_c.A)
    f_ss = np.sort(np.abs(lam[lam.imag > 1e-9]))[:3] / (2 * np.pi)
    np.testing.assert_allclose(f_ss, f_modal, rtol=1e-6)
    sys_d = linearize("long-span", dt_s=0.01)
    assert sys_d.dt == 0.01
    # the reduced model keeps the static gain from the commands exactly and the first modes' frequencies
    red = modal_truncation(sys_c, 3)
    assert red.nstates == 6 + 5
    static = [i for i, n in enumerate(sys_c.output_labels) if "acceleration" not in n]  # (accelerations: 0 at DC)
    np.testing.assert_allclose(red.dcgain()[static, :5], sys_c.dcgain()[static, :5], rtol=1e-6, atol=1e-12)
    lam_r = np.linalg.eigvals(red.A)
    np.testing.assert_allclose(np.sort(np.abs(lam_r[lam_r.imag > 1e-9]))[:3] / (2 * np.pi), f_ss, rtol=1e-6)


@pytest.mark.parametrize("config, cylinder", [("long-span", 0), ("long-span", 3), ("m-fold", 1)])
def test_linear_step_matches_nonlinear_mujoco(boom40, config, cylinder):
    """A 2 mm stroke-command step: the linear model's response equals MuJoCo's within 5 % of its peak."""
    physics = BoomPhysics(boom40, config)
    lin = linear_model(config, boom=boom40)
    bus = SensorBus(physics)
    m, d = physics.model, physics.data
    du = 0.002
    d.ctrl[physics.actuators[cylinder]] += du
    n = 500
    y = np.zeros((n + 1, bus.n))
    mujoco.mj_forward(m, d)
    y[0] = bus.read()
    for k in range(n):
        physics.step(10)
        mujoco.mj_forward(m, d)
        y[k + 1] = bus.read()
    y -= lin.y0
    t = np.arange(n + 1) * 0.01
    u = np.zeros((5, n + 1))
    u[cylinder] = du
    y_lin = control.forced_response(lin.statespace(commands_only=True), t, u).outputs.T
    for name in ("link5_inclination_rad", f"cylinder{cylinder}_force_n", f"cylinder{cylinder}_stroke_m",
                 "link5_tip_acceleration_z_m_s2"):
        i = bus.index(name)
        err = np.abs(y[:, i] - y_lin[:, i]).max() / np.abs(y[:, i]).max()
        assert err < 0.05, (name, err)


# ---------------------------------------------------------------------------------------------- designs

@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
def test_scheduled_lqg_damps_first_mode_in_every_configuration(boom40, scheduled_lqg, config):
    lin = linear_model(config, boom=boom40)
    scheduled_lqg.reset(lin.y0)
    assert scheduled_lqg.weights.max() == 1.0  # exactly the local design at a grid pose
    poles = closed_loop_poles(lin, scheduled_lqg)
    assert poles.real.max() < 0
    assert first_mode_damping(poles, *open_frequencies(lin)) >= 0.15


@pytest.mark.parametrize("a, b", [("long-span", "high-reach"), ("long-span", "m-fold"), ("high-reach", "m-fold")])
def test_scheduled_lqg_between_poses(boom40, scheduled_lqg, a, b):
    """Half-way between two design poses the blended controller is stable and still damps the first mode."""
    angles = 0.5 * (boom40.angles(a) + boom40.angles(b))
    lin = linear_model(boom=boom40, angles_deg=list(np.degrees(angles)))
    scheduled_lqg.reset(lin.y0)
    assert 0.05 < scheduled_lqg.weights.max() < 1.0
    poles = closed_loop_poles(lin, scheduled_lqg)
    assert poles.real.max() < 0
    assert first_mode_damping(poles, *open_frequencies(lin)) >= 0.15


def _error_factors(case):
    """The links' structural mass and EI factors of a model-error case (1, 1 for the empty pipe)."""
    mass = 1.3 if "mass+30" in case else 0.7 if "mass-30" in case else 1.0
    stiff = 1.3 if "stiffness+30" in case else 0.7 if "stiffness-30" in case else 1.0
    return mass, stiff


def _plant_error(boom40, case):
    """The plant of a model-error case: the pipe empty, or the links' structural mass and EI scaled by ±30 %."""
    return boom40.with_pipe(False) if case == "empty" else boom40.with_structure_scaled(*_error_factors(case))


def _expected_f1_ratio(config, case):
    """f1(plant) / f1(nominal) of a model-error case from the independent FE code fed the boom file's raw data with
    the same error applied (links' mass per length and EI scaled, or the pipe empty; gravity off)."""
    import tomllib

    import fe_reference
    from boompump import models

    def f1(desc):  # 8 elements per link: the ratios are within 0.26 % of 24's
        return fe_reference.frequencies_hz(desc, elements_per_link=8, count=1)[0]

    data = tomllib.loads(models.path("boom40.toml").read_text())
    nominal = f1(fe_reference.description_from_boom_file(data, config))
    mass, stiff = _error_factors(case)
    for link in data["links"]:
        link["mass_per_length_kg_m"] *= mass
        link["EI_Nm2"] *= stiff
    return f1(fe_reference.description_from_boom_file(data, config, filled=case != "empty")) / nominal


# f1(plant) / f1(nominal) of the linear model against the FE's: within 1.1 % in every case and pose (largest in
# high-reach, where gravity's geometric stiffness, absent from the FE, weighs most); the errors move f1 by 3.9-16 %
# (the least: high-reach stiffness+30, where the low-pressure cylinder chambers carry much of f1).
F1_RATIO_TOLERANCE = 0.02


@pytest.mark.parametrize("case", ["empty", "mass+30", "mass-30", "stiffness+30", "stiffness-30", "mass+30 stiffness-30",
                                  "mass-30 stiffness+30"])
def test_lqg_robust_to_model_errors(boom40, scheduled_lqg, nominal_f1, case):
    """Designed for the full pipe and the nominal structure, evaluated on another plant: stable, damped. The error
    is really in the plant: its f1 moves from the nominal one as the independent FE code predicts."""
    plant = _plant_error(boom40, case)
    for config in boom40.configurations:
        lin = linear_model(config, boom=plant)
        ratio = open_frequencies(lin)[0] / nominal_f1[config]
        expected = _expected_f1_ratio(config, case)
        assert abs(expected - 1) > 0.03, (config, case)
        assert ratio == pytest.approx(expected, rel=F1_RATIO_TOLERANCE), (config, case, ratio, expected)
        scheduled_lqg.reset(lin.y0)
        poles = closed_loop_poles(lin, scheduled_lqg)
        assert poles.real.max() < 0, config
        assert first_mode_damping(poles, *open_frequencies(lin)) >= 0.15, config


# (m-fold was a strict xfail until issue 15: on the chamber model its IMSC of modes 1-2 had a pole at +0.45 1/s; the
# estimator's disturbance intensities retuned for the swivel crossing, controllers/lqg.py, make it stable)
@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
def test_imsc_and_baseline(boom40, config):
    lin = linear_model(config, boom=boom40)
    f = open_frequencies(lin)
    zeta_open = first_mode_damping(np.linalg.eigvals(lin.A), *f)
    imsc = closed_loop_poles(lin, design_imsc(lin))
    assert imsc.real.max() < 0 and first_mode_damping(imsc, *f) >= 0.15
    base = closed_loop_poles(lin, design_decentralized(lin))
    assert base.real.max() < 0 and first_mode_damping(base, *f) > 3 * zeta_open


def test_controller_sees_only_sensors_and_rejects_a_foreign_bus(boom40):
    from boompump.cosim.control_loop import ControlLoop

    lin = linear_model("long-span", boom=boom40)
    c = design_lqg(lin)
    physics = BoomPhysics(boom40, "long-span")
    bus = SensorBus(physics)
    assert c.sensor_names == bus.names
    foreign = dataclasses.replace(c, sensor_names=tuple(reversed(c.sensor_names)))
    with pytest.raises(ValueError, match="sensors"):
        ControlLoop(foreign, bus, physics)
    # a bumpless start away from the design point (offsets on every sensor) gives no correction at once
    offset = lin.y0 + 0.01 * np.abs(lin.y0) + 1e-3
    c.reset(offset)
    np.testing.assert_allclose(c.output(offset), 0.0, atol=1e-9)
    # while a start at rest sees the offset as a deviation and acts
    c.reset()
    for _ in range(2):  # (the estimate moves at the first update, the filtered command at the second)
        c.output(offset)
        c.advance(np.zeros(5))
    assert np.abs(c.output(offset)).max() > 1e-6


# ---------------------------------------------------------------------------------------------- closed-loop runs

def servo(boom):
    """The boom with the co-simulation's actuator the ideal first-order stroke servo the controllers are designed on
    (``[hydraulics] valve_model = "servo"``): the design's targets are checked on it; what the proportional valves
    leave of them is `test_closed_loop_through_the_proportional_valves`."""
    import dataclasses

    return dataclasses.replace(boom, hydraulics=dataclasses.replace(boom.hydraulics, valve_model="servo"))


@pytest.mark.slow
def test_closed_loop_pumping_at_resonance_long_span(boom40):
    """Long-span pumping at f1 = 0.47 Hz: LQG (scheduled) against open loop in the nonlinear co-simulation, through
    the design's actuator (the ideal stroke servo). The reduction is judged below 4 Hz (`rms_reduction_in_band_db`):
    measured 12.9 dB there, 7.6 dB broadband, where the swivels' 8-25 Hz changeover content, which no cylinder
    reaches, floors it (on the first rounds' chord path: 14.8 dB broadband, the floor was 13)."""
    from boompump.studies.control_eval import evaluate

    rep = evaluate("lqg", "long-span", resonant=True, duration_s=60.0, boom=servo(boom40))["report"]
    assert rep["closed_loop_stable"] and rep["first_mode_damping_ratio"] >= 0.15
    assert rep["first_mode_damping_ratio_free_decay_fit"] >= 0.15  # the nonlinear free decay agrees it is damped
    assert rep["rms_reduction_in_band_db"] >= 12.0  # by damping alone; tests/test_harmonic.py goes past 20
    assert rep["rms_reduction_db"] >= 6.0
    assert rep["settling_time_s"] < 0.25 * rep["settling_time_open_loop_s"]
    assert all(f < l for f, l in zip(rep["max_cylinder_force_n"], rep["cylinder_force_limit_n"]))
    assert max(rep["max_cylinder_flow_m3_s"]) < rep["valve_flow_limit_m3_s"]


@pytest.mark.slow
def test_closed_loop_through_the_proportional_valves(boom40):
    """The same run through the cylinders' proportional valves (boompump/boom/valves.py, the default actuator): still
    stable and damped, never better than through the ideal servo the design assumes. Measured below 4 Hz: 10.0 dB
    (6.5 broadband) against the servo's 12.9 (the valves' 1 % deadband, benchmarks/valve_sensitivity.py); the free
    decay's fitted first-mode damping 0.266 against the design's 0.289 (chord path: 16.3 dB broadband, fit >= 0.3)."""
    from boompump.studies.control_eval import evaluate

    rep = evaluate("lqg", "long-span", resonant=True, duration_s=60.0, boom=boom40)["report"]
    assert rep["closed_loop_stable"] and rep["first_mode_damping_ratio_free_decay_fit"] >= 0.2
    assert rep["rms_reduction_in_band_db"] >= 8.5, rep["rms_reduction_in_band_db"]
    assert rep["saturated_samples"] == 0
    ideal = evaluate("lqg", "long-span", resonant=True, duration_s=60.0, boom=servo(boom40))["report"]
    assert rep["rms_reduction_in_band_db"] <= ideal["rms_reduction_in_band_db"] + 0.5, (
        rep["rms_reduction_in_band_db"], ideal["rms_reduction_in_band_db"])


@pytest.mark.slow
def test_closed_loop_robust_empty_pipe_and_mass_error(boom40, nominal_f1):
    """Designed for the full pipe and nominal structure: ≥ 10 dB below 4 Hz (measured 13.2 / 13.2) with the pipe
    empty and with +30 % mass together with -30 % stiffness, each pumping at that plant's own f1 (moved by +10.2 % and -15.4 % from the nominal
    0.470 Hz, as the independent FE code predicts: the error is in the simulated plant)."""
    from boompump.studies.control_eval import evaluate

    f1 = nominal_f1["long-span"]
    for case in ("empty", "mass+30 stiffness-30"):
        plant = servo(_plant_error(boom40, case))
        rep = evaluate("lqg", "long-span", resonant=True, duration_s=60.0, boom=plant, design_boom=boom40)["report"]
        ratio = rep["natural_frequencies_hz"][0] / f1
        assert ratio == pytest.approx(_expected_f1_ratio("long-span", case), rel=F1_RATIO_TOLERANCE), (case, ratio)
        assert rep["pump_frequency_hz"] == rep["natural_frequencies_hz"][0]
        assert rep["rms_reduction_in_band_db"] >= 10.0, (case, rep["rms_reduction_in_band_db"])


@pytest.mark.slow
def test_noise_and_saturation_do_not_destabilise(boom40):
    """Ten times the default sensor noise and a 0.2 mm correction limit: the loop stays bounded and still helps
    (below 4 Hz). Unlimited, its corrections reach 0.27 mm (99 % under 0.23 mm); the limit was 0.3 mm until the
    estimator's retuning for the swivel crossing made it quieter under noise."""
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import pumping_scenario
    from boompump.studies.control_eval import _steady_rms

    c = make_controller("lqg", boom40)
    sc = pumping_scenario("long-span", 0.47, 40.0)
    sim = CoSimulation(sc, controller=c, noise=SensorNoise().scaled(10.0),
                       limits=ActuatorLimits(max_correction_m=2e-4))
    res = sim.run(progress=False)
    assert res.status == "complete"
    assert sim.control_loop.saturated_samples > 0  # the limit was active
    assert np.abs(res.signals["control_correction"]).max() <= 2e-4 + 1e-12
    ol = CoSimulation(sc).run(progress=False)
    assert _steady_rms(res, 4.0) < 0.5 * _steady_rms(ol, 4.0)  # below 4 Hz, over the second half
    # deterministic: the same seed gives the same run, with the same controller object reused
    res2 = CoSimulation(sc, controller=c, noise=SensorNoise().scaled(10.0),
                        limits=ActuatorLimits(max_correction_m=2e-4)).run(progress=False)
    np.testing.assert_array_equal(res.signals["tip5_acceleration"], res2.signals["tip5_acceleration"])


def test_control_eval_cli_bad_input():
    r = subprocess.run([sys.executable, "-m", "boompump", "control-eval", "--controller", "lqg", "--config", "nowhere"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--config" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "boompump", "control-eval", "--controller", "pid"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_scenario_file_names_a_controller(tmp_path):
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import load_scenario

    f = tmp_path / "controlled.toml"
    f.write_text('name = "controlled"\nconfig = "long-span"\nduration_s = 4.0\n[pump]\nstroke_frequency_hz = 0.47\n'
                 '[controller]\nname = "lqg"\nscheduled = false\nsample_rate_hz = 50.0\n')
    sc = load_scenario(f)
    assert sc.controller == ("lqg", (("sample_rate_hz", 50.0), ("scheduled", False)))
    sim = CoSimulation(sc)
    assert sim.controller.sample_time_s == 0.02 and sim.control_steps == 20
    res = sim.run(progress=False)
    assert res.status == "complete" and sim.control_loop.samples == 201
    f.write_text('name = "x"\nduration_s = 4.0\n[controller]\nname = "lqg"\neffort = "high"\n')
    with pytest.raises(Exception, match="controller.effort"):
        load_scenario(f)


def test_stroke_frequency_selector_leaves_the_resonant_band(boom40):
    from boompump.studies.pump_side import select_stroke_frequency

    c = select_stroke_frequency(boom40, "long-span", 0.47, threshold_m_s2=1.0, step_hz=0.02, low_hz=0.3)
    asked = float(np.interp(0.47, c.frequencies_hz, c.tip_acceleration_rms_m_s2))
    assert asked > 1.0  # f1 = 0.47 Hz is resonant
    assert c.chosen_hz != 0.47 and c.predicted_rms_m_s2 <= 1.0 < asked
    # nearest safe frequency: nothing safe lies closer to the asked one
    safe = c.frequencies_hz[c.tip_acceleration_rms_m_s2 <= 1.0]
    assert abs(c.chosen_hz - 0.47) == pytest.approx(np.abs(safe - 0.47).min())
    with pytest.raises(Exception, match="stroke frequency"):
        select_stroke_frequency(boom40, "long-span", 0.9)


@pytest.mark.slow
def test_changeover_shaping_lowers_the_response(boom40, tmp_path):
    """The pump-side study finds a softer changeover; the co-simulation confirms the predicted reduction. Both with
    the rigid column: the study's pump spectra are the rigid column's (with the compressible line the co-simulation
    measures 1.2 dB instead of 5.7: README, "The forcing")."""
    import dataclasses

    from boompump.cosim.analysis import stroke_frequency_hz
    from boompump.studies.pump_side import changeover_shaping
    from boompump.cosim.simulation import CoSimulation
    from boompump.pump.config import load_pump
    from boompump.cosim.scenario import pumping_scenario, resolve_pump_file

    study = changeover_shaping(boom40, "long-span", 0.47, swing_times_s=(0.12, 0.18), closing_times_s=(0.0, 0.1))
    ts, tc, best = study.best()
    default = study.tip_acceleration_rms_m_s2[1, 0]  # the default pump: 0.18 s swing, no ramp
    assert (ts, tc) == (0.12, 0.1) and best < 0.6 * default
    shipped = load_pump(resolve_pump_file("shaped-changeover", "--pump"))
    assert (shipped.swing_time_s, shipped.valve_closing_time_s) == (ts, tc)
    from boompump.studies.control_eval import _steady_rms

    rms = lambda r: _steady_rms(r, 4.0)  # noqa: E731  (below 4 Hz, over the second half: the study's band)
    sc = dataclasses.replace(pumping_scenario("long-span", 0.47, 60.0),
                             pump_file=resolve_pump_file("rigid-column", "--pump"))
    a = CoSimulation(sc).run(progress=False)
    shaped = tmp_path / "shaped-rigid.toml"
    shaped.write_text(Path(resolve_pump_file("shaped-changeover", "--pump")).read_text(encoding="utf-8")
                      + '\n[line]\nmodel = "rigid"\n', encoding="utf-8")
    b = CoSimulation(dataclasses.replace(sc, pump_file=str(shaped))).run(progress=False)
    assert 20 * np.log10(rms(a) / rms(b)) >= 4.0
    assert abs(stroke_frequency_hz(b) / stroke_frequency_hz(a) - 1) < 0.015  # the same pumping rhythm
    # the time domain agrees with the prediction's ratio within 10 % (measured below 4 Hz 0.576 against 0.568, 1.4 %,
    # and 4.8 dB; broadband 0.637 and 3.9 dB: the swivels' 8-25 Hz content lies beyond the study's harmonics; on the
    # chord path, broadband, 0.520 against 0.450)
    assert rms(b) / rms(a) == pytest.approx(best / default, rel=0.10)
