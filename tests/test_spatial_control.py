"""The vertical controllers on the spatial boom (issue 16): the LQG through the five cylinders alone.

On a spatial boom the linear model has the slew command as a sixth input and the lateral tip accelerometers as two
more outputs; the vertical LQG designs on `linear_model.vertical_submodel` (the cylinders' commands, the sensors of
the co-simulation's `SensorBus`, the in-plane states), so it runs in `ControlLoop` and leaves the slew drive to the
lateral LQG (tests/test_lateral_loop.py). boom40-spatial's in-plane part is boom40 (models/boom40-spatial.toml), and
its in-plane states are exactly decoupled from the lateral and torsion hinges and the slew: the truth here is the
planar boom, an independent model file and MJCF, and the energy-share mode kinds of `boompump.boom.modal`.

Measured on this machine (long-span; the command that reproduces each is the test named):

* designed closed loop (`closed_loop_poles` on the vertical submodel): ζ1 = 0.289 on both booms (0.014 open loop),
  equal to 1e-9; stable;
* resonant pumping at the first vertical mode (0.470 Hz from `modes`, the default pump), 60 s, tip-5 vertical
  acceleration RMS over the second half, open over closed loop: 6.47 dB broadband and 10.01 dB below 4 Hz on
  boom40-spatial, the same on boom40 to 1e-9 (the test asserts floors 3 dB under: 3.5 dB and 7 dB, and the two booms
  within 0.5 dB); slewing 30 deg while pumping 6.42 and 9.98 dB; with the harmonic cancellation 7.76 dB and
  16.20 dB on both booms.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from boompump.boom.boomfile import load_boom
from boompump.boom.physics import BoomPhysics
from boompump.boom.sensors import SensorBus
from boompump.controllers import make_controller
from boompump.controllers.base import closed_loop_poles, first_mode_damping, natural_frequencies_hz
from boompump.coupling.linear_model import SLEW_INPUT, linear_model, out_of_plane, vertical_submodel

SPATIAL = "models/boom40-spatial.toml"
PLANAR = "models/boom40.toml"
CONFIG = "long-span"


@pytest.fixture(scope="module")
def booms(repo):
    return load_boom(repo / SPATIAL), load_boom(repo / PLANAR)


@pytest.fixture(scope="module")
def models(booms):
    spatial, planar = booms
    return linear_model(CONFIG, boom=spatial), linear_model(CONFIG, boom=planar)


def first_vertical_mode_hz(boom, config=CONFIG) -> float:
    """The lowest mode `modes` calls vertical (kinetic-energy share in-plane above 80 %)."""
    from boompump.boom.modal import modes

    md = modes(BoomPhysics(boom, config), 8)
    return float(md.frequencies_hz[[k == "vertical" for k in md.kinds]][0])


def test_the_vertical_submodel_is_the_cylinders_view_of_the_spatial_boom(booms, models):
    spatial, planar = booms
    full, flat = models
    sub = vertical_submodel(full)
    # inputs: the five stroke commands and the disturbances, no slew; outputs: the bus's sensors, no lateral ones
    assert SLEW_INPUT in full.input_names and SLEW_INPUT not in sub.input_names
    assert sub.n_commands == 5 and sub.input_names[:5] == flat.input_names[:5]
    assert sub.output_names == tuple(SensorBus(BoomPhysics(spatial, CONFIG)).names) == flat.output_names
    assert not any(out_of_plane(n) for n in sub.state_names)
    assert len(sub.state_names) == 2 * sub.n_q + 5
    # the restriction is exact: the dropped states neither drive nor are driven by the kept ones
    keep = [full.state_names.index(n) for n in sub.state_names]
    drop = sorted(set(range(len(full.state_names))) - set(keep))
    assert np.abs(full.A[np.ix_(keep, drop)]).max() == 0.0 and np.abs(full.A[np.ix_(drop, keep)]).max() == 0.0
    # ... and it is the planar boom: its vertical frequencies are boom40's and `modes`' vertical ones
    np.testing.assert_allclose(natural_frequencies_hz(sub.A, 4), natural_frequencies_hz(flat.A, 4), rtol=1e-7)
    assert natural_frequencies_hz(sub.A, 1)[0] == pytest.approx(first_vertical_mode_hz(spatial), rel=1e-6)
    # the full model's first mode is lateral (0.28 Hz)
    assert natural_frequencies_hz(full.A, 1)[0] < 0.7 * natural_frequencies_hz(sub.A, 1)[0]
    # a planar boom's model is returned as it is (its controllers bit-identical)
    assert vertical_submodel(flat) is flat


def test_a_pipe_beside_the_axis_drives_the_lateral_states_but_not_the_cylinder_loop(repo, models):
    # a pipe 0.35 m aside twists the links (tests/test_spatial_pipe.py): the disturbances' columns of B reach the
    # out-of-plane states, but neither A, the cylinders' columns nor the sensors' rows couple them, so the vertical
    # model stays the in-plane one (and boom40's)
    import tomllib

    from boompump.boom.boomfile import parse_boom

    data = tomllib.loads((repo / SPATIAL).read_text())
    data["pipeline"]["lateral_offset_m"] = 0.35
    full = linear_model(CONFIG, boom=parse_boom(data))
    out = [i for i, n in enumerate(full.state_names) if out_of_plane(n)]
    w = [full.input_index(n) for n in full.input_names[full.n_commands:]]
    assert np.abs(full.B[np.ix_(out, w)]).max() > 0.0  # the offset pipe's forces twist the boom
    sub = vertical_submodel(full)
    assert not any(out_of_plane(n) for n in sub.state_names)
    np.testing.assert_allclose(natural_frequencies_hz(sub.A, 4), natural_frequencies_hz(models[1].A, 4), rtol=1e-7)


def test_a_model_that_couples_the_planes_keeps_every_state(models):
    import dataclasses

    full = models[0]
    i = full.state_names.index("slew_rad")
    j = full.state_names.index(next(n for n in full.state_names if n.startswith("cylinder0")))
    A = full.A.copy()
    A[j, i] = 1e-3 * np.abs(A).max()  # an in-plane state driven by an out-of-plane one
    sub = vertical_submodel(dataclasses.replace(full, A=A))
    assert sub.state_names == full.state_names and sub.n_q == full.n_q
    assert SLEW_INPUT not in sub.input_names and sub.n_commands == 5
    assert not any("lateral" in n for n in sub.output_names)


def test_the_vertical_lqg_runs_on_the_bus_through_the_cylinders_and_damps_the_first_vertical_mode(booms, models):
    spatial, planar = booms
    zetas = {}
    for boom, lin in zip(booms, models):
        sub = vertical_submodel(lin)
        c = make_controller("lqg", boom, CONFIG, scheduled=False)
        assert c.n_commands == 5
        assert tuple(c.sensor_names) == tuple(SensorBus(BoomPhysics(boom, CONFIG)).names)
        poles = closed_loop_poles(sub, c)
        assert poles.real.max() < 0.0
        f = natural_frequencies_hz(sub.A)
        zetas[boom.name] = (first_mode_damping(np.linalg.eigvals(sub.A), *f), first_mode_damping(poles, *f))
    print("zeta1 open -> closed:", zetas)
    (z_open, z_spatial), (_, z_planar) = zetas[spatial.name], zetas[planar.name]
    assert z_open < 0.03
    assert z_spatial >= 0.15  # the planar LQG's design floor (docs/control.md)
    assert z_spatial == pytest.approx(z_planar, abs=1e-6)  # the same in-plane boom, the same design


def test_the_cylinder_loop_refuses_a_controller_that_is_not_on_the_bus(booms, models):
    from boompump.controllers.base import LinearController
    from boompump.cosim.control_loop import ControlLoop

    spatial, _ = booms
    full, _ = models
    physics = BoomPhysics(spatial, CONFIG)
    bus = SensorBus(physics)
    ny, nu = len(full.output_names), full.n_commands
    on_full = LinearController("x", 0.01, np.zeros((1, 1)), np.zeros((1, ny)), np.zeros((1, nu)), np.zeros((nu, 1)),
                               np.zeros((nu, ny)), full.y0.copy(), full.output_names)
    with pytest.raises(ValueError, match="not on the bus: link3_tip_acceleration_lateral_m_s2"):
        ControlLoop(on_full, bus, physics)
    nb = bus.n
    six = LinearController("x", 0.01, np.zeros((1, 1)), np.zeros((1, nb)), np.zeros((1, 6)), np.zeros((6, 1)),
                           np.zeros((6, nb)), np.zeros(nb), tuple(bus.names))
    with pytest.raises(ValueError, match="6 commands for the boom's 5 cylinders"):
        ControlLoop(six, bus, physics)


def _resonant_reduction_db(boom, controller, duration_s=60.0, slew_to_deg=None):
    """(broadband, below 4 Hz) reduction of the tip-5 vertical acceleration RMS (second half), open over closed loop,
    pumping at the boom's first vertical mode (`modes`) with the default pump; ``slew_to_deg``: slewing there
    (trapezoidal, from 0.5 to 7.5 s) while pumping."""
    import dataclasses

    from boompump.cosim.analysis import lowpass_tip_acceleration
    from boompump.cosim.scenario import scenario_from_options
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.slew import SlewMove

    sc = scenario_from_options(None, CONFIG, first_vertical_mode_hz(boom), duration_s)
    if slew_to_deg is not None:
        sc = dataclasses.replace(sc, slews=(SlewMove(start_s=0.5, duration_s=7.0, to_deg=slew_to_deg, by_deg=None,
                                                     profile="trapezoidal"),))
    rms = []
    for c in (None, controller):
        res = CoSimulation(sc, boom=boom, controller=c).run(progress=False)
        assert res.status == "complete"
        if slew_to_deg is not None:  # the slew schedule drives the turret while the cylinder loop runs
            # the turret swings about its target with the lateral ring-down (0.2 deg std 30 s after the stop, the
            # first lateral mode's 2.5 % damping): its mean over the last 10 s, not one sample, is where it went
            last = res.time_s >= res.time_s[-1] - 10.0
            assert math.degrees(np.mean(res.signals["slew_angle"][last])) == pytest.approx(slew_to_deg, abs=0.05)
        keep = res.time_s >= 0.5 * res.time_s[-1]
        az = res.signals["tip5_acceleration"][keep, 1]
        az_band = lowpass_tip_acceleration(res, 4.0)[keep, 1]
        rms.append((math.sqrt(np.mean(az**2)), math.sqrt(np.mean(az_band**2))))
    (o, ob), (c_, cb) = rms
    return 20 * math.log10(o / c_), 20 * math.log10(ob / cb)


@pytest.mark.slow
def test_the_vertical_lqg_in_the_cosimulation_cuts_resonant_vertical_acceleration_as_on_the_planar_boom(booms):
    # the API of the issue: CoSimulation(scenario, controller=make_controller("lqg", boom, "long-span")), scheduled
    spatial, planar = booms
    db_spatial = _resonant_reduction_db(spatial, make_controller("lqg", spatial, CONFIG))
    db_planar = _resonant_reduction_db(planar, make_controller("lqg", planar, CONFIG))
    print(f"resonant pumping, tip-5 vertical RMS reduction (broadband, below 4 Hz): boom40-spatial "
          f"{db_spatial[0]:.2f}, {db_spatial[1]:.2f} dB; boom40 {db_planar[0]:.2f}, {db_planar[1]:.2f} dB")
    # measured 6.47 and 10.01 dB on both booms (module doc): floors 3 dB under, and the planar boom's margin
    assert db_spatial[0] >= 3.5 and db_spatial[1] >= 7.0
    assert db_spatial == pytest.approx(db_planar, abs=0.5)
    # slewing 30 deg while pumping: the slew schedule writes the slew control while the loop corrects the cylinders'
    # commands, and the bus reads in the turret's plane, so the slewed boom is the unslewed one turned. Measured
    # 6.42 / 9.98 dB. (Not a check of the turret-plane read-out itself: with the bus forced to the world x-z plane it
    # was 6.46 / 10.17 dB, the estimator's biases absorbing the inclinometers' offsets; tests/test_slewed_sensors.py
    # checks the read-out.)
    db_slewed = _resonant_reduction_db(spatial, make_controller("lqg", spatial, CONFIG), slew_to_deg=30.0)
    print(f"... while slewing 30 deg: {db_slewed[0]:.2f}, {db_slewed[1]:.2f} dB")
    assert db_slewed == pytest.approx(db_spatial, abs=0.3)


@pytest.mark.slow
def test_the_harmonic_cancellation_runs_on_the_spatial_boom(booms):
    spatial, planar = booms
    c = make_controller("lqg", spatial, CONFIG, reject_harmonics=True)
    assert tuple(c.sensor_names) == tuple(SensorBus(BoomPhysics(spatial, CONFIG)).names) and c.n_commands == 5
    db = _resonant_reduction_db(spatial, c)
    db_planar = _resonant_reduction_db(planar, make_controller("lqg", planar, CONFIG, reject_harmonics=True))
    print(f"resonant pumping with the harmonic cancellation: {db[0]:.2f} dB broadband, {db[1]:.2f} dB below 4 Hz "
          f"(boom40 {db_planar[0]:.2f}, {db_planar[1]:.2f} dB)")
    assert db[0] >= 4.5 and db[1] >= 13.0  # measured 7.76 and 16.20 dB on both booms (module doc): 3 dB under
    assert db == pytest.approx(db_planar, abs=0.5)


def test_the_other_cylinder_designs_build_on_the_bus_of_the_spatial_boom(booms):
    spatial, _ = booms
    names = tuple(SensorBus(BoomPhysics(spatial, CONFIG)).names)
    for name in ("imsc", "decentralized"):
        c = make_controller(name, spatial, CONFIG, scheduled=False)
        assert tuple(c.sensor_names) == names and c.n_commands == 5, name


def test_control_eval_refuses_the_lateral_lqg_in_one_line(repo, tmp_path, capsys):
    from boompump.cli import main

    assert main(["control-eval", "--boom", str(repo / SPATIAL), "--controller", "lqg-lateral",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--controller lqg-lateral" in err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_control_eval_runs_the_vertical_lqg_on_the_spatial_boom_from_the_command_line(repo, tmp_path):
    r = subprocess.run([sys.executable, "-m", "boompump", "control-eval", "--boom", str(repo / SPATIAL),
                        "--controller", "lqg", "--config", CONFIG, "--duration", "20", "--json",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    rep = json.loads(r.stdout)
    assert rep["controller"] == "lqg" and rep["closed_loop_stable"]
    assert rep["natural_frequencies_hz"][0] == pytest.approx(0.470, abs=0.002)  # the first vertical mode
    assert rep["first_mode_damping_ratio"] >= 0.15
    assert (tmp_path / "control_eval.json").exists()


def _slew_stop_residual_m(controller) -> tuple[float, object]:
    """The built-in `slew` scenario (boom40-spatial, long-span, 30 deg, pump off): the lateral tip position's RMS
    about its mean after the stop (tests/test_lateral_loop.py's measure), and the simulation."""
    from boompump.cosim.scenario import load_scenario
    from boompump.cosim.simulation import CoSimulation

    sc = load_scenario("slew")
    sim = CoSimulation(sc, controller=controller)
    res = sim.run(progress=False)
    assert res.status == "complete"
    after = res.time_s > sc.slews[0].start_s + sc.slews[0].duration_s
    y = np.asarray(res.signals["tip5_lateral_position"])[after]
    return float(np.sqrt(np.mean((y - y.mean()) ** 2))), sim


@pytest.mark.slow
def test_the_vertical_and_the_lateral_lqg_run_together(booms):
    spatial, _ = booms
    vertical, lateral = make_controller("lqg", spatial, CONFIG), make_controller("lqg-lateral", spatial, CONFIG)
    open_rms, _ = _slew_stop_residual_m(None)
    alone, _ = _slew_stop_residual_m(lateral)
    both, sim = _slew_stop_residual_m((vertical, lateral))
    print(f"slew-stop residual: open {open_rms * 1e3:.1f} mm, lqg-lateral {alone * 1e3:.1f} mm, "
          f"with the vertical lqg {both * 1e3:.1f} mm")
    assert sim.control_loop.samples > 0 and sim.lateral_loop.samples > 0
    assert 20 * math.log10(both / open_rms) <= -15.0  # the lateral floor of issue 16 (tests/test_lateral_loop.py)
    assert 20 * math.log10(both / alone) == pytest.approx(0.0, abs=0.5)  # the planes decoupled: no worse together


@pytest.mark.slow
def test_the_lateral_lqg_holds_the_boom_still_while_pumping(booms):
    """lqg-lateral alone, pumping at the first vertical mode in long-span (default noise, no slew), 40 s: the boom
    stays laterally still. It used to grow a 1.5 m lateral limit cycle at 1.2 Hz (the second lateral mode), from
    the sensor noise or from a 0.3 deg slew kick, while the same kick decayed with the pump off. Two causes, both
    fixed: the pipe forces acted as dead loads in the turret's plane, so the pumping's pulsating kN forced every
    laterally deflected or twisted piece parametrically (`boompump.coupling.pipe_spatial`, "Forces that follow the
    pipe"), and the lateral design leaned on the stiff local hinges (controllers/lateral_schedule.py: the
    band-limited reduced design). Measured (noiseless 0.3 deg kick at 10 s, lateral tip std over 25-30 s): old
    design and dead loads 1.5 m; old design, following forces 0.14 m (a 2.6 Hz cycle); new design, dead loads
    1.5 mm; new design, following forces 0.21 mm (0.01 mm at 35-40 s)."""
    from boompump.cosim.scenario import scenario_from_options
    from boompump.cosim.simulation import CoSimulation

    spatial, _ = booms
    sc = scenario_from_options(None, CONFIG, first_vertical_mode_hz(spatial), 40.0)
    res = CoSimulation(sc, boom=spatial, controller=make_controller("lqg-lateral", spatial, CONFIG)).run(progress=False)
    assert res.status == "complete"
    last = res.time_s >= 30.0
    y = np.asarray(res.signals["tip5_lateral_position"])[last]
    psi = np.degrees(np.asarray(res.signals["slew_angle"])[last])
    print(f"lateral tip std {np.std(y) * 1e3:.0f} mm, slew angle std {np.std(psi):.3f} deg over the last 10 s")
    assert np.std(y) < 0.05 and np.std(psi) < 0.15  # the noise-driven stillness at rest (tests/test_lateral_loop.py)
