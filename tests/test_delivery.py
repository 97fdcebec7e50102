"""The pump delivering into the compressible line (`boompump.pump.line.delivery`, issue 14 item 2): the stiff,
air-free limit against the rigid column of eqs. (10)-(11), the fill loss from the charge's compression against its
closed form, mass across the pump/line interface, the exchange step, and the co-simulation with the line."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from boompump.pump.config import load_pump
from boompump.pump.line import CompressibleLine, charge_compression_volume_m3
from boompump.pump.line.delivery import Delivery
from boompump.pump.model import Pump
from boompump.pump.pipeline import PipelineForces
from boompump.coupling.line_forces import line_properties

# a riser and a level boom line, 45 m: no downhill leg, so the rigid model's highest-point rule and the line's
# full-pipe hydrostatics agree
PATH = [np.array([[0.0, 0.0]]), np.array([[0.0, 5.0]]), np.array([[20.0, 5.0]]), np.array([[40.0, 5.0]])]
HEAD_M = 5.0


def _delivery(**changes):
    p = load_pump().replace(line_model="compressible", pipeline_length_m=45.0, **changes)
    line = CompressibleLine(PATH, p, line_properties(p), hydrostatic=False)
    return p, Delivery(Pump(p, into_line=True), line)


def _mid_stroke(pump, stroke_m):
    c = pump.s_valve_state()
    return c < 2 and 0.3 * stroke_m < pump.piston_positions_m()[c] < 0.7 * stroke_m


def test_stiff_air_free_limit_reproduces_the_rigid_column():
    """No air, no voids, a near-rigid concrete and wall: the mid-stroke inlet pressure, velocity and every pipe
    force (segments and bends) equal the rigid column's (replenishment 1: no slip) within 1 %."""
    p, d = _delivery(air_fraction=0.0, fill_void_fraction=0.0, matrix_bulk_modulus_pa=1e12, wall_modulus_pa=1e13)
    rigid_params = load_pump().replace(replenishment=1.0, pipeline_length_m=45.0)
    rigid = Pump(rigid_params)
    forces = PipelineForces([1] * len(PATH), rigid_params, hydrostatic=False)
    comp_rows, rigid_rows = [], []
    for k in range(600):  # 12 s, five strokes
        d.advance(0.02)
        rigid.advance(0.02, HEAD_M)
        if k < 150:
            continue
        if _mid_stroke(d.pump, p.stroke_m):
            comp_rows.append(np.r_[d.pump.inlet_pressure_pa(), d.pump.concrete_velocity_m_s(),
                                   d.line.forces_n.ravel()])
        if _mid_stroke(rigid, p.stroke_m):
            forces.update(PATH, rigid.inlet_pressure_pa(), rigid.concrete_velocity_m_s(),
                          rigid.concrete_acceleration_m_s2())
            rigid_rows.append(np.r_[rigid.inlet_pressure_pa(), rigid.concrete_velocity_m_s(), forces.forces_n.ravel()])
    comp, ref = np.mean(comp_rows, axis=0), np.mean(rigid_rows, axis=0)
    assert len(comp_rows) > 50 and len(rigid_rows) > 50
    assert comp[0] == pytest.approx(ref[0], rel=0.01)
    assert comp[1] == pytest.approx(ref[1], rel=0.01)
    scale = np.abs(ref[2:]).max()
    assert np.abs(comp[2:] - ref[2:]).max() < 0.01 * scale


def test_fill_loss_is_the_compression_of_the_charge():
    """The volume a stroke delivers at the line's pressure is the swept volume less the charge's compression from
    atmospheric to that pressure (`charge_compression_volume_m3` of the whole charge, its air and fill voids):
    within 2 % of the swept volume, and the equivalent replenishment is that of the pump file's eta = 0.9."""
    p, d = _delivery()
    pump = d.pump
    strokes, vols, pressures = [], [], []
    last = (pump.stroke_count(), pump.delivered_volume_m3())
    plateau = []
    for k in range(1500):  # 30 s
        d.advance(0.02)
        if _mid_stroke(pump, p.stroke_m):
            plateau.append(pump.inlet_pressure_pa())
        n = pump.stroke_count()
        if n != last[0]:
            if k > 300:
                vols.append(pump.delivered_volume_m3() - last[1])
                pressures.append(np.mean(plateau))
            last = (n, pump.delivered_volume_m3())
            plateau = []
    assert len(vols) >= 5
    swept = p.delivery_area_m2 * p.stroke_m
    charge = p.delivery_area_m2 * (p.stroke_m + p.end_clearance_m)
    alpha = p.fill_void_fraction + (1.0 - p.fill_void_fraction) * p.air_fraction
    for v, pl in zip(vols, pressures):
        expected = swept - charge_compression_volume_m3(pl, charge, alpha, p.matrix_bulk_modulus_pa)
        assert v == pytest.approx(expected, abs=0.02 * swept)
    eta = np.mean(vols) / swept
    assert eta == pytest.approx(load_pump().replenishment, abs=0.02)


def test_mass_crosses_the_interface_conserved():
    """What left the delivery cylinders' charges (their concrete content, atmospheric volume) is what entered the
    line (its inlet mass counter), and the line's mass balance closes: within 0.5 %."""
    p, d = _delivery()
    pump, line = d.pump, d.line
    rho0 = p.concrete_density_kg_m3
    left = 0.0
    state = pump._state
    start_content, c = state[21], state[11]
    stored0 = line.stored_mass_kg
    for k in range(1000):  # 20 s
        d.advance(0.02)
        s = pump._state
        if s[11] != c:  # a new charge: the old one's delivered content
            left += start_content - prev_end
            start_content, c = s[21], s[11]
        prev_end = s[21]
    left += start_content - pump._state[21]
    assert line.mass_in_kg == pytest.approx(left * rho0, rel=0.005)
    assert line.stored_mass_kg - stored0 == pytest.approx(line.mass_in_kg - line.mass_out_kg,
                                                         abs=0.005 * line.mass_in_kg)


def test_exchange_step_converged():
    """Halving the pump/line exchange step changes the mid-stroke inlet pressure and the inlet pressure's RMS
    about its mean by less than 1 %."""
    out = []
    for step in (1e-3, 0.5e-3):
        p, d = _delivery(exchange_step_s=step)
        ps, mid = [], []
        for k in range(1000):
            d.advance(0.02)
            if k >= 300:
                ps.append(d.pump.inlet_pressure_pa())
                if _mid_stroke(d.pump, p.stroke_m):
                    mid.append(ps[-1])
        out.append((np.mean(mid), np.std(ps)))
    assert out[1][0] == pytest.approx(out[0][0], rel=0.01)
    assert out[1][1] == pytest.approx(out[0][1], rel=0.01)


def test_cosimulation_with_the_compressible_line(tmp_path):
    """The co-simulation runs with line.model = "compressible": complete and finite, the line's pipe forces on the
    boom, and the mean inlet pressure over the steady window that of the rigid column within 5 % (the same oil
    flow delivers the same mean concrete flow through the same friction: eta 0.9 either way)."""
    from boompump.coupling.line_forces import LineCoupling
    from boompump.cosim.results import summary
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import load_scenario

    pump_file = tmp_path / "compressible.toml"
    pump_file.write_text('[line]\nmodel = "compressible"\n', encoding="utf-8")
    sc = dataclasses.replace(load_scenario("pumping"), duration_s=16.0)
    rigid = CoSimulation(dataclasses.replace(sc, pump_file=None)).run(progress=False)
    sim = CoSimulation(dataclasses.replace(sc, pump_file=str(pump_file)))
    assert isinstance(sim.coupling, LineCoupling)
    res = sim.run(progress=False)
    assert res.status == "complete"
    assert np.isfinite(summary(res)["tip_acceleration_rms_m_s2"])
    assert np.abs(sim.physics.data.xfrc_applied[sim.coupling.piece_bodies]).max() > 1e3
    window = res.time_s >= 8.0
    p_line = res.signals["pump_inlet_pressure"][window].mean()
    p_rigid = rigid.signals["pump_inlet_pressure"][window].mean()
    assert p_line == pytest.approx(p_rigid, rel=0.05)


def test_cells_converged_in_the_cosimulation(tmp_path):
    """Refining the line converges the steady tip-acceleration RMS of long-span pumping at 0.40 Hz and the peak inlet
    pressure: 80 against 160 cells within 1 % (measured +0.3 % / +0.6 % in RMS broadband / below 4 Hz). The default
    40 cells are within 3 % of 160 (measured -2.5 % / -1.8 %): since the pipe crosses the joints through swivels
    (issue 15), whose drops to the pins (0.45 m) are shorter than a 40-cell line's cells (1.1 m), the cells matter
    there; on the first rounds' chord path 40 cells were within 0.3 % of 80."""
    from boompump.cosim.results import summary
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import load_scenario
    from boompump.studies.control_eval import _steady_rms

    out = []
    for cells in (40, 80, 160):
        f = tmp_path / f"line{cells}.toml"
        f.write_text(f'[line]\nmodel = "compressible"\ncells = {cells}\n', encoding="utf-8")
        sc = dataclasses.replace(load_scenario("pumping"), duration_s=30.0, pump_file=str(f))
        r = CoSimulation(sc).run(progress=False)
        out.append(summary(r) | {"band": _steady_rms(r, 4.0)})
    for key in ("tip_acceleration_rms_m_s2", "band", "max_inlet_pressure_pa"):
        assert out[1][key] == pytest.approx(out[2][key], rel=0.01), key
        assert out[0][key] == pytest.approx(out[2][key], rel=0.03), key
