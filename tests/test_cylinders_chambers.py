"""The boom cylinders' chambers and proportional valves (issue 14 item 3, 'What it must show' 3).

* At rest, in every named pose and in explicit ones, the chamber pressures balance the cylinder force MuJoCo reports
  at the static equilibrium (gauge p_p A_p - p_r A_a, eq. 1 of boompump/boom/chambers.py) within 0.5 %; the rod
  side sits at its back pressure where the cylinder pushes.
* No absolute pressure below the vapour pressure (> 0) in any pose, pumping at the pump's maximum flow, at every
  recorded sample, with the pressures still balancing the recorded force.
* The effective bulk modulus of eq. (3) against the compressibility of the mixture's volume (Boyle air + oil),
  differentiated numerically; with no air and a constant modulus the chamber stiffness is today's
  beta (A_p^2/V_p + A_a^2/V_a) within 1e-9, in the formula and in the MuJoCo gains.
* The valve: at full spool and the rated pressure drop the set-point moves at Q_rated / A_p; a command inside the
  deadband moves nothing; a small step settles with the commissioned time constant.
* Bad values: one-line errors naming the key.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from boomfiles import boom40_data
from boompump.boom import chambers, cylinders
from boompump.boom.boomfile import load_boom, parse_boom
from boompump.boom.chambers import P_ATM_PA
from boompump.boom.physics import BoomPhysics
from boompump.boom.valves import ProportionalValves
from boompump.errors import InputError

POSES = [("long-span", None), ("high-reach", None), ("m-fold", None),
         (None, [30.0, -10.0, -20.0, -30.0, -60.0]), (None, [75.0, -60.0, 0.0, -90.0, 5.0])]


def _balance(physics, force_n, piston_pa, rod_pa):
    cyls = [physics.boom.joints[j].cylinder for j in physics.cylinder_joints]
    ap = np.array([c.piston_area_m2 for c in cyls])
    aa = np.array([c.annulus_area_m2 for c in cyls])
    return (piston_pa - P_ATM_PA) * ap - (rod_pa - P_ATM_PA) * aa, np.array([c.max_force_n for c in cyls])


@pytest.mark.parametrize("config,angles", POSES)
def test_chamber_pressures_balance_the_static_cylinder_forces(config, angles):
    boom = load_boom()
    physics = BoomPhysics(boom, config, angles_deg=angles)
    mujoco.mj_forward(physics.model, physics.data)
    force = physics.data.actuator_force[physics.actuators].copy()
    p_p, p_r = physics.chamber_pressures_pa()
    held, rating = _balance(physics, force, p_p, p_r)
    # within 0.5 % of the force (or of 0.5 % of the rating where the force is near zero, e.g. a hanging last link)
    assert np.all(np.abs(held - force) <= 0.005 * np.maximum(np.abs(force), 0.005 * rating)), (held, force)
    assert np.all(p_p >= boom.hydraulics.vapour_pressure_pa) and np.all(p_r >= boom.hydraulics.vapour_pressure_pa)
    pushing = force > 0
    np.testing.assert_allclose(p_r[pushing] - P_ATM_PA, boom.hydraulics.rod_back_pressure_pa, rtol=1e-9)
    # the stiffness MuJoCo uses is eq. (4) at those pressures and the held strokes
    held_stroke = physics.data.act[physics.model.actuator_actadr[physics.actuators]]
    for n, j in enumerate(physics.cylinder_joints):
        k_p, k_r = chambers.chamber_stiffness_n_per_m(boom.joints[j].cylinder, boom.hydraulics, held_stroke[n],
                                                      p_p[n], p_r[n])
        assert physics.model.actuator_gainprm[physics.actuators[n], 0] == pytest.approx(k_p + k_r, rel=1e-6)


def test_a_pulling_cylinder_carries_its_load_on_the_rod_side():
    boom = load_boom()
    cyl = boom.joints[4].cylinder
    hyd = boom.hydraulics
    pull = -50e3
    p_p, p_r = chambers.equilibrium_pressures_pa(hyd, cyl.piston_area_m2, cyl.annulus_area_m2, pull)
    assert float(p_p) == pytest.approx(hyd.vapour_pressure_pa)
    assert (p_p - P_ATM_PA) * cyl.piston_area_m2 - (p_r - P_ATM_PA) * cyl.annulus_area_m2 == pytest.approx(pull)


@pytest.mark.slow
@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
def test_no_negative_absolute_pressure_pumping_at_maximum_flow(config):
    from boompump.cosim.scenario import scenario_from_options
    from boompump.cosim.simulation import CoSimulation
    from boompump.pump.config import load_pump
    from boompump.pump.oil_side import max_stroke_frequency_hz

    f_max = max_stroke_frequency_hz(load_pump())
    sim = CoSimulation(scenario_from_options(None, config, f_max, 16.0))
    res = sim.run(progress=False)
    assert res.status == "complete"
    s = res.signals
    p_p, p_r, force = s["cylinder_piston_pressure"], s["cylinder_rod_pressure"], s["cylinder_force"]
    vapour = sim.boom.hydraulics.vapour_pressure_pa
    assert p_p.min() >= vapour * (1 - 1e-12) and p_r.min() >= vapour * (1 - 1e-12), (p_p.min(), p_r.min())
    held, rating = _balance(sim.physics, force, p_p, p_r)
    assert np.all(np.abs(held - force) <= 0.005 * np.maximum(np.abs(force), 0.005 * rating))
    # the pumping moves the pressures (the read-out is live, not the rest state)
    assert np.all(np.ptp(p_p[res.time_s > 8.0], axis=0) > 1e4)


def test_effective_bulk_modulus_is_the_compressibility_of_oil_with_boyle_air():
    """Eq. (3) against -V/(dV/dp) of the mixture volume V(p) = (1 - x0) exp(-(p - p_atm)/beta0) + x0 p_atm/p,
    differentiated numerically (eq. 3 neglects the oil's own compression in the air fraction: < 0.1 % here)."""
    beta0, x0 = 1.4e9, 0.01

    def volume(p):
        return (1 - x0) * np.exp(-(p - P_ATM_PA) / beta0) + x0 * P_ATM_PA / p

    for p in (2e5, 11e5, 50e5, 250e5):
        h = 1e-4 * p
        truth = -volume(p) / ((volume(p + h) - volume(p - h)) / (2 * h))
        assert float(chambers.effective_bulk_modulus_pa(beta0, x0, p)) == pytest.approx(truth, rel=1e-3), p
    assert float(chambers.effective_bulk_modulus_pa(beta0, x0, 11e5)) == pytest.approx(0.64e9, rel=0.01)
    assert float(chambers.effective_bulk_modulus_pa(beta0, 0.0, 11e5)) == beta0


def test_without_air_the_stiffness_is_the_constant_modulus_formula():
    data = boom40_data()
    data["hydraulics"]["air_content"] = 0.0
    boom = parse_boom(data)
    for j in range(5):
        cyl = boom.joints[j].cylinder
        for stroke in (0.05, 0.5 * cyl.stroke_m, cyl.stroke_m - 0.02):
            for force in (-3e4, 0.0, 0.5 * cyl.max_force_n):
                k = chambers.locked_stiffness_n_per_m(cyl, boom.hydraulics, stroke, force)
                assert k == pytest.approx(float(cylinders.oil_stiffness_n_per_m(cyl, stroke)), rel=1e-9)
    physics = BoomPhysics(boom, "m-fold")
    held = physics.data.act[physics.model.actuator_actadr[physics.actuators]]
    for n, j in enumerate(physics.cylinder_joints):
        want = float(cylinders.oil_stiffness_n_per_m(boom.joints[j].cylinder, held[n]))
        assert physics.model.actuator_gainprm[physics.actuators[n], 0] == pytest.approx(want, rel=1e-9)


def _valves_at_rated_drop(j: int):
    """Long-span with the supply set so that cylinder j's piston chamber sees exactly the rated pressure drop."""
    boom = load_boom()
    p_p0 = BoomPhysics(boom, "long-span").chambers.piston0_pa[j] - P_ATM_PA
    hyd = dataclasses.replace(boom.hydraulics, supply_pressure_pa=p_p0 + boom.hydraulics.valve_rated_pressure_drop_pa)
    boom = dataclasses.replace(boom, hydraulics=hyd)
    physics = BoomPhysics(boom, "long-span")
    return boom, physics, ProportionalValves(physics)


@pytest.mark.parametrize("j", [0, 4])
def test_full_spool_at_the_rated_drop_gives_the_rated_stroke_rate(j):
    boom, physics, valves = _valves_at_rated_drop(j)
    cyl = boom.joints[j].cylinder
    u = valves.command_m.copy()
    u[j] += 0.2  # a large step: the spool saturates
    for _ in range(100):  # 2 s of 20 ms intervals without stepping: the spool settles fully open
        valves.command(u, 0.02)
    rate = physics.data.ctrl[physics.actuators[j]]
    assert valves.spool[j] == pytest.approx(1.0, abs=1e-12)
    assert rate == pytest.approx(cyl.valve_rated_flow_m3_s / cyl.piston_area_m2, rel=1e-9)
    # and MuJoCo moves the set-point at that rate (its integrator dynamics)
    adr = physics.model.actuator_actadr[physics.actuators[j]]
    a0 = physics.data.act[adr]
    mujoco.mj_step(physics.model, physics.data, 50)
    assert physics.data.act[adr] - a0 == pytest.approx(50 * boom.simulation.timestep_s * rate, rel=1e-12)


def test_nothing_flows_inside_the_deadband_and_a_small_step_settles_with_the_loop_time_constant():
    boom, physics, valves = _valves_at_rated_drop(2)
    cyl = boom.joints[2].cylinder
    k_ext = valves.loop_gain_per_m(0.02)[2]
    u = valves.command_m.copy()
    u[2] += 0.9 * cyl.valve_deadband / k_ext  # a spool command of 90 % of the deadband
    for _ in range(50):
        valves.command(u, 0.02)
    assert valves.opening[2] == 0.0 and physics.data.ctrl[physics.actuators[2]] == 0.0
    # a small step (spool well below saturation) in the boom: the set-point settles as 1 - exp(-t/tau_v), delayed
    # by the spool lag and the 20 ms sampling
    boom, physics, valves = _valves_at_rated_drop(2)
    adr = physics.model.actuator_actadr[physics.actuators[2]]
    a0 = physics.data.act[adr]
    step = 2e-3
    u = valves.command_m.copy()
    u[2] += step
    t, moved = [], []
    for k in range(25):
        valves.command(u, 0.02)
        physics.step(20)
        t.append(0.02 * (k + 1))
        moved.append((physics.data.act[adr] - a0) / step)
    tau = cyl.valve_time_constant_s
    # the sampled loop has the pole exp(-h/tau); the spool lags it by about its time constant; the deadband leaves
    # d/K of the step (2 % here)
    lag = 1.0 / (2 * np.pi * cyl.valve_bandwidth_hz)
    residual = cyl.valve_deadband / k_ext / step
    for tk, m in zip(t, moved):
        low = min(1 - np.exp(-(tk - 1.5 * lag) / tau), 1 - residual) - 0.02
        assert low < m < 1 - np.exp(-tk / tau) + 0.01, (tk, m)
    assert abs(moved[-1] - (1 - residual)) < 0.01


def test_the_servo_model_is_the_first_order_stroke_servo_of_the_linear_models():
    boom = load_boom()
    boom = dataclasses.replace(boom, hydraulics=dataclasses.replace(boom.hydraulics, valve_model="servo"))
    physics = BoomPhysics(boom, "long-span")
    valves = ProportionalValves(physics)
    m, d = physics.model, physics.data
    assert all(m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_FILTEREXACT for a in physics.actuators)
    u = valves.command_m + 1e-3
    valves.command(u, 0.02)
    np.testing.assert_array_equal(d.ctrl[physics.actuators], u)
    adr = m.actuator_actadr[physics.actuators]
    a0 = d.act[adr].copy()
    physics.step(20)
    tau = boom.joints[0].cylinder.valve_time_constant_s
    np.testing.assert_allclose(d.act[adr] - a0, 1e-3 * (1 - np.exp(-0.02 / tau)), rtol=1e-9)


BAD = [
    (("hydraulics", "air_content", -0.01), r"hydraulics\.air_content: must be"),
    (("hydraulics", "rod_back_pressure_pa", 400e5), r"hydraulics\.rod_back_pressure_pa: must be"),
    (("hydraulics", "valve_rated_pressure_drop_pa", 0.0), r"hydraulics\.valve_rated_pressure_drop_pa: must be"),
    (("hydraulics", "vapour_pressure_pa", "low"), r"hydraulics\.vapour_pressure_pa: must be"),
    (("hydraulics", "air_contnet", 0.01), r"hydraulics\.air_contnet"),
    (("hydraulics", "valve_model", "ideal"), r"hydraulics\.valve_model: must be proportional or servo"),
    (("cylinder", "valve_deadband", 0.7), r"joints\[0\]\.cylinder\.valve_deadband: must be"),
    (("cylinder", "valve_bandwidth_hz", 0.0), r"joints\[0\]\.cylinder\.valve_bandwidth_hz: must be"),
    (("cylinder", "valve_rated_flow_m3_s", -1.0), r"joints\[0\]\.cylinder\.valve_rated_flow_m3_s: must be"),
]


@pytest.mark.parametrize("change,message", BAD)
def test_bad_values_name_the_key(change, message):
    table, key, value = change
    data = boom40_data()
    (data["hydraulics"] if table == "hydraulics" else data["joints"][0]["cylinder"])[key] = value
    with pytest.raises(InputError, match=message) as exc:
        parse_boom(data)
    assert "\n" not in str(exc.value)
