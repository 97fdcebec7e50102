"""The compressible concrete line (`boompump.pump.line`) against theory and against today's rigid column.

Every check compares the simulated line with a formula written out here, independently of the package: the wave
speed c(p) of air (isothermal, Boyle) + concrete matrix + thin steel wall (Korteweg), the quarter-wave frequency
c / 4L, Joukowsky's rho c dv, the mass budget from the cell pressures through the hand material law, the rigid
column's `PipelineForces` and inlet-pressure formula, and Boyle's law for the cylinder charge. Wall friction
(and gravity) are off in the acoustic tests 1-3, on in 4-5.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from boompump.pump import PipelineForces, concrete_side, head_from_path, load_pump
from boompump.pump.line import CompressibleLine, LineProperties, charge_compression_volume_m3, charge_fill_efficiency

PATM = 101325.0
RHO0 = 2400.0
K_MATRIX = 1.0e10
WALL = 0.125 / (210e9 * 4.5e-3)  # D / (E e), DN125 steel, 4.5 mm wall
L = 44.0
# The co-simulation's pipe path in long-span (PipeCoupling.update_path at commit 774374a): the pump outlet, the
# riser top, then one point per boom piece; 43.74 m.
LONG_SPAN = np.array([
    [-2.5, 1.6], [0.0, 4.35], [1.6, 4.35], [4.803, 4.329], [8.005, 4.291], [9.607, 4.266], [11.007, 4.243],
    [13.808, 4.184], [16.609, 4.113], [18.01, 4.073], [19.343, 4.035], [22.01, 3.947], [24.676, 3.851],
    [26.01, 3.799], [27.276, 3.751], [29.808, 3.645], [32.34, 3.534], [33.606, 3.477], [34.671, 3.429],
    [36.803, 3.33], [38.934, 3.231], [40.0, 3.181]])


def hand_volume_ratio(p, air):
    """V(p) / V(atm) of concrete with air fraction ``air`` at atmospheric pressure: Boyle for the air, the
    matrix linear in p."""
    return (1 - air) * (1 - p / K_MATRIX) + air * PATM / (PATM + p)


def hand_wave_speed(p, air, wall=WALL):
    """Korteweg: 1/K = -(1/V) dV/dp + (1/A) dA/dp, c = sqrt(K / rho), rho = rho0 / (V/V0); and rho."""
    vr = hand_volume_ratio(p, air)
    dv_dp = -(1 - air) / K_MATRIX - air * PATM / (PATM + p) ** 2
    compress = -dv_dp / vr + wall / (1 + p * wall)
    rho = RHO0 / vr
    return math.sqrt(1.0 / (compress * rho)), rho


def hand_linear_density(p, air, area, wall=WALL):
    """Mass per metre of full pipe at gauge p: rho(p) A(p), A(p) = A (1 + p D / (E e))."""
    return RHO0 / hand_volume_ratio(p, air) * area * (1 + p * wall)


def acoustic_params():
    return load_pump().replace(friction_k1_pa_m=0.0, friction_k2_pa_s_m2=0.0, gravity_m_s2=0.0)


def straight_line(air, p0, params=None, cells=40):
    return CompressibleLine([np.array([[0.0, 0.0], [L, 0.0]])], params or acoustic_params(),
                            LineProperties(air_fraction=air, outlet_pressure_pa=p0, cells=cells))


def raised_cosine(t, rise):
    return 0.5 * (1.0 - math.cos(math.pi * min(max(t / rise, 0.0), 1.0)))


def folded(angles_deg, lengths, per_link=4, start=(-2.5, 1.6)):
    """A polyline of straight links (angle from horizontal, length), ``per_link`` points on each."""
    pts = [np.array(start, dtype=float)]
    for a, length in zip(angles_deg, lengths):
        t = np.array([math.cos(math.radians(a)), math.sin(math.radians(a))])
        pts += [pts[-1] + t * length * (k + 1) / per_link for k in range(per_link)]
    return np.array(pts)


# ---------------------------------------------------------------------------------------------- 1. wave speed
@pytest.mark.parametrize("air", [0.0, 0.01, 0.02, 0.05])
@pytest.mark.parametrize("p0_bar", [2.0, 10.0, 50.0])
def test_front_travel_time_is_length_over_c(p0_bar, air):
    """A small, smooth pressure front (inlet velocity raised by 1 mm/s over half the travel time) crosses the
    line at rest at a uniform static pressure in L / c(p): the outlet, held at that pressure, doubles the
    incident velocity, so its velocity reaches the input's final value when the front's middle arrives."""
    p0 = p0_bar * 1e5
    c, _ = hand_wave_speed(p0, air)
    travel = L / c
    rise, dv = 0.5 * travel, 1e-3
    dt = travel / 400
    line = straight_line(air, p0)
    line.reset(0.0, p0)
    t, v_out = [], []
    for k in range(int(1.8 * travel / dt)):
        line.advance(dt, dv * raised_cosine((k + 0.5) * dt, rise))
        t.append(line.time_s)
        v_out.append(line.outlet_velocity_m_s)
    t, v_out = np.array(t), np.array(v_out)
    i = int(np.argmax(v_out >= dv))
    assert i > 0
    t_half = t[i - 1] + (dv - v_out[i - 1]) / (v_out[i] - v_out[i - 1]) * dt
    measured = t_half - 0.5 * rise  # the input's middle is at rise / 2
    assert measured == pytest.approx(travel, rel=0.02), (measured, travel, c)


# ---------------------------------------------------------------------------------------- 2. quarter-wave mode
@pytest.mark.parametrize("air", [0.0, 0.02, 0.05])
@pytest.mark.parametrize("p0_bar", [2.0, 10.0, 50.0])
def test_first_acoustic_frequency_is_quarter_wave(p0_bar, air):
    """Closed at the pump (inlet velocity 0), open at the outlet (held at p0): released from a small pressure
    perturbation of the first mode's shape, the inlet pressure oscillates at c / (4 L) (zero crossings over
    8 periods)."""
    p0 = p0_bar * 1e5
    c, _ = hand_wave_speed(p0, air)
    f_theory = c / (4 * L)
    line = straight_line(air, p0)
    line.reset(0.0, p0 + 1e-4 * p0 * np.cos(np.pi * line.cell_centres_m / (2 * L)))
    dt = 1.0 / f_theory / 200
    p = np.empty(1600)
    for k in range(p.size):
        line.advance(dt, 0.0)
        p[k] = line.inlet_pressure_pa - p0
    up = np.nonzero((p[:-1] < 0) & (p[1:] >= 0))[0]
    crossings = (up + 1 + (-p[up]) / (p[up + 1] - p[up])) * dt
    assert len(crossings) >= 7
    f_measured = (len(crossings) - 1) / (crossings[-1] - crossings[0])
    assert f_measured == pytest.approx(f_theory, rel=0.02), (f_measured, f_theory)


# ------------------------------------------------------------------------------------------------ 3. Joukowsky
@pytest.mark.parametrize("air, p0_bar, v0", [(0.0, 60.0, 1.0), (0.02, 50.0, 0.2), (0.02, 10.0, 0.02),
                                             (0.05, 2.0, 0.01)])
def test_sudden_stop_at_the_inlet_gives_joukowsky(air, p0_bar, v0):
    """Uniform flow v0 at uniform pressure p0 (no friction), inlet stopped in one step: until the wave returns
    from the outlet (2 L / c) the inlet pressure sits rho c v0 below p0 (mean over the middle of that window)."""
    p0 = p0_bar * 1e5
    c, rho = hand_wave_speed(p0, air)
    line = straight_line(air, p0)
    line.reset(v0, p0)
    window = 2 * L / c
    dt = window / 200
    t, p = [], []
    for _ in range(200):
        line.advance(dt, 0.0)
        t.append(line.time_s)
        p.append(line.inlet_pressure_pa)
    t, p = np.array(t), np.array(p)
    plateau = p0 - p[(t > 0.2 * window) & (t < 0.8 * window)].mean()
    assert plateau == pytest.approx(rho * c * v0, rel=0.05), (plateau, rho * c * v0)


# ------------------------------------------------------------------------------------------ 4. mass conserved
def test_mass_conserved_over_a_start_and_stop():
    """Long-span path, 2 % air, friction and gravity on: start 0 -> 3 m/s in 0.3 s, pump 2.5 s, stop in 0.2 s,
    1.5 s at rest. What entered (inlet velocity x rho(p_in) A(p_in)) minus what left (outlet velocity x the
    concrete's density at atmospheric pressure) equals the change of the mass the line holds, computed from the
    cell pressures with the hand material law: within 0.5 % of the mass the compression stores (~30 kg, 12 L) and
    of the throughput. The package's own counters agree to rounding."""
    params = load_pump()
    air = 0.02
    line = CompressibleLine([LONG_SPAN[k:k + 1] for k in range(len(LONG_SPAN))], params,
                            LineProperties(air_fraction=air))
    area, ds = params.pipe_area_m2, line.cell_length_m

    def held():
        return sum(hand_linear_density(p, air, area) * ds for p in line.cell_pressures_pa)

    def v_in(t):
        if t < 0.3:
            return 3.0 * raised_cosine(t, 0.3)
        if t < 2.8:
            return 3.0
        return 3.0 * (1.0 - raised_cosine(t - 2.8, 0.2))

    held0, dt = held(), 1e-3
    m_in = m_out = 0.0
    compression_stored = 0.0
    floor = line.properties.vapour_pressure_abs_pa - PATM
    for k in range(4500):
        v = v_in((k + 0.5) * dt)
        line.advance(dt, v)
        m_in += hand_linear_density(line.inlet_pressure_pa, air, area) * v * dt
        m_out += hand_linear_density(0.0, air, area) * line.outlet_velocity_m_s * dt
        assert line.cell_pressures_pa.min() > floor + 1e3  # no void: the hand law holds in every cell
        if k + 1 == 2500:  # steady pumping: the line holds its compression
            compression_stored = held() - held0
            assert m_in - m_out == pytest.approx(compression_stored, rel=0.005)
    assert compression_stored > 25.0  # kg: ~12 L of concrete at atmospheric density
    residual = m_in - m_out - (held() - held0)
    assert abs(residual) < 0.005 * compression_stored and abs(residual) < 0.005 * m_in, residual
    exact = line.mass_in_kg - line.mass_out_kg - (line.stored_mass_kg - held0)
    assert abs(exact) < 1e-9 * m_in


# ------------------------------------------------------------------------------- 5. the rigid-column limit
PATHS = {
    "long-span": LONG_SPAN,
    "rising": folded([90, 10, 40, 75, 30, 5], [2.75, 6, 9, 9, 9, 8]),
    "m-fold": folded([90, 0, 60, 30, -30, -45, -45], [2.75, 2.5, 9, 9, 9, 8, 6]),
}


@pytest.mark.parametrize("name, hydrostatic", [("long-span", False), ("rising", True), ("rising", False),
                                               ("m-fold", False)])
def test_no_air_stiff_wall_reproduces_pipeline_forces(name, hydrostatic):
    """No air, rigid wall: from steady flow at 1.5 m/s, the inlet velocity rises smoothly to 3 m/s over 4 s
    (up to 0.59 m/s2) and holds. Every 0.25 s every segment and bend force agrees with `PipelineForces` fed the
    same inlet velocity and acceleration within 1 % (plus 0.1 % of the largest force, for the near-zero bends of
    straight runs). hydrostatic=False (the co-simulation's case) gets the rigid inlet pressure
    rho g h + L (k1 s(v) + k2 v) + rho L a; hydrostatic=True (a path that only rises, where a full pipe and
    the highest-point rule agree) gets the line's own inlet pressure, which must equal that formula within 1 %."""
    pts = PATHS[name]
    path = [pts[k:k + 1] for k in range(len(pts))]
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    params = load_pump().replace(pipeline_length_m=length)
    head = head_from_path(path)
    line = CompressibleLine(path, params, LineProperties(air_fraction=0.0, wall_modulus_pa=math.inf),
                            hydrostatic=hydrostatic)
    rigid = PipelineForces([1] * len(pts), params, hydrostatic=hydrostatic)
    v0, v1, ramp, dt = 1.5, 3.0, 4.0, 1e-3

    def velocity(t):
        return v0 + (v1 - v0) * raised_cosine(t, ramp)

    def acceleration(t):
        return (v1 - v0) * 0.5 * math.pi / ramp * math.sin(math.pi * t / ramp) if t < ramp else 0.0

    line.reset(v0)
    checked = 0
    for k in range(5000):
        line.advance(dt, velocity((k + 0.5) * dt))
        t = (k + 1) * dt
        if (k + 1) % 250:
            continue
        v, a = velocity(t), acceleration(t)
        p_rigid = concrete_side.inlet_pressure_pa(params, head, v, a)
        if hydrostatic:
            assert line.inlet_pressure_pa == pytest.approx(p_rigid, rel=0.01)
        forces, points, links = rigid.update(path, line.inlet_pressure_pa if hydrostatic else p_rigid, v, a)
        err = np.hypot(*(line.forces_n - forces).T)
        size = np.hypot(*forces.T)
        assert np.all(err <= 0.01 * size + 1e-3 * size.max()), (t, err.max(), int(np.argmax(err / size)))
        checked += 1
    np.testing.assert_array_equal(line.points_m, points)
    np.testing.assert_array_equal(line.link_index, links)
    assert checked == 20


def test_rigid_limit_with_repeated_joint_points():
    """Links given as (n, 2) arrays that repeat each joint (zero-length segments): the same forces, points and
    owners as `PipelineForces`' general path (steady flow, a rising path, hydrostatic=True)."""
    pts = PATHS["rising"]
    links = [pts[0:5], pts[4:9], pts[8:13], pts[12:17], pts[16:21], pts[20:25]]  # each joint twice
    params = load_pump().replace(pipeline_length_m=float(np.hypot(*np.diff(pts, axis=0).T).sum()))
    line = CompressibleLine(links, params, LineProperties(air_fraction=0.0, wall_modulus_pa=math.inf))
    line.reset(2.0)
    for _ in range(500):
        line.advance(1e-3, 2.0)
    rigid = PipelineForces([len(a) for a in links], params)
    forces, points, owners = rigid.update(links, line.inlet_pressure_pa, 2.0, 0.0)
    np.testing.assert_array_equal(line.link_index, owners)
    np.testing.assert_allclose(line.points_m, points, atol=1e-12)
    err = np.hypot(*(line.forces_n - forces).T)
    assert np.all(err <= 0.01 * np.hypot(*forces.T) + 1e-3 * np.abs(forces).max())


def test_segment_forces_are_the_momentum_balance():
    """Straight horizontal line, 2 % air, friction on, during a hard start (0 -> 3 m/s in 0.2 s): the summed wall
    force of the segments equals the momentum balance of the column, (p_in - p_out) A - dP/dt, P the momentum
    of the concrete (face velocities x the mass around each face), within 1 % of the peak force."""
    params = load_pump().replace(gravity_m_s2=0.0)
    pts = np.column_stack([np.linspace(0.0, L, 12), np.zeros(12)])
    line = CompressibleLine([pts], params, LineProperties(air_fraction=0.02))
    area, ds, n = params.pipe_area_m2, line.cell_length_m, line.n_cells

    def momentum():
        m = line.cell_masses_kg
        around = np.concatenate([[0.5 * m[0]], 0.5 * (m[:-1] + m[1:]), [0.5 * m[-1]]])
        return float(around @ line.face_velocities_m_s)

    dt, previous, rows = 1e-4, momentum(), []
    for k in range(6000):
        p_in = line.inlet_pressure_pa  # the pressure that drives this step (symplectic Euler: faces first)
        line.advance(dt, 3.0 * raised_cosine((k + 0.5) * dt, 0.2))
        now = momentum()
        rows.append((line.forces_n[:, 0].sum(), p_in * area - (now - previous) / dt))
        previous = now
    rows = np.array(rows)[10:]
    assert ds * n == pytest.approx(L)
    assert np.abs(rows[:, 0] - rows[:, 1]).max() < 0.01 * np.abs(rows[:, 0]).max()
    assert rows[-1, 0] == pytest.approx(area * L * (3200.0 + 40000.0 * 3.0), rel=0.02)  # steady: A L f(v)


@pytest.mark.parametrize("air, u", [(0.01, 3.0), (0.02, 3.0), (0.02, 1.0), (0.05, 3.0)])
def test_start_into_a_line_at_rest_is_the_rankine_hugoniot_shock(air, u):
    """The pump starting at full speed into a frictionless line at atmospheric pressure: air makes the wave speed
    rise with pressure, so the compression front is a shock. Mass and momentum across it,
    mu1 U = mu2 (U - u) and (p2 - p1) A = mu1 U u (mu = rho A(p) the mass per metre), give the pressure behind
    it and its speed U; the inlet plateau (20-90 % of the transit) and the front's arrival at the outlet (the
    outlet velocity, 0 until then, passing u / 2) match them within 3 %."""
    params = acoustic_params()
    area = params.pipe_area_m2
    mu1 = hand_linear_density(0.0, air, area)

    def excess(p2):
        mu2 = hand_linear_density(p2, air, area)
        return p2 * area - mu1 * mu2 * u * u / (mu2 - mu1)

    lo, hi = 1e3, 1e8
    for _ in range(100):  # bisection: excess < 0 below the root
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) < 0 else (lo, mid)
    p2 = 0.5 * (lo + hi)
    mu2 = hand_linear_density(p2, air, area)
    speed = mu2 * u / (mu2 - mu1)
    transit = L / speed
    line = straight_line(air, 0.0)
    line.reset(0.0)
    dt = 1e-3
    t, p_in, v_out = [], [], []
    for _ in range(int(1.3 * transit / dt)):
        line.advance(dt, u)
        t.append(line.time_s)
        p_in.append(line.inlet_pressure_pa)
        v_out.append(line.outlet_velocity_m_s)
    t, p_in, v_out = np.array(t), np.array(p_in), np.array(v_out)
    plateau = p_in[(t > 0.2 * transit) & (t < 0.9 * transit)]
    assert plateau.mean() == pytest.approx(p2, rel=0.03), (plateau.mean(), p2)
    arrival = t[np.argmax(v_out > 0.5 * u)]
    assert arrival == pytest.approx(transit, rel=0.03), (arrival, transit)
    assert plateau.max() - plateau.min() < 0.05 * p2  # no ringing behind the front


def test_pressure_inlet_drives_the_flow_the_friction_law_gives():
    """Inlet pressure given instead of the flow (horizontal 44 m, 2 % air): the line settles at the velocity
    whose friction gradient k1 s(v) + k2 v carries that pressure over L: 2 m/s for p_in = L (k1 + 2 k2)."""
    params = load_pump().replace(gravity_m_s2=0.0)
    line = straight_line(0.02, 0.0, params)
    v = 2.0
    p_in = L * (params.friction_k1_pa_m * v / math.hypot(v, params.yield_regularisation_m_s)
                + params.friction_k2_pa_s_m2 * v)
    for _ in range(4000):
        line.advance_pressure(1e-3, p_in)
    assert line.inlet_pressure_pa == p_in
    assert line.inlet_velocity_m_s == pytest.approx(v, rel=0.01)
    assert line.outlet_velocity_m_s == pytest.approx(v * hand_linear_density(p_in, 0.02, params.pipe_area_m2)
                                                     / hand_linear_density(0.0, 0.02, params.pipe_area_m2), rel=0.01)


def test_column_at_rest_is_hydrostatic_and_puts_no_dynamic_force():
    """At rest on the rising path (full pipe, outlet open, 2 % air) every point holds the hydrostatic pressure of
    the compressed column, dp = rho(p) g dz from the outlet (integrated here in 1 cm steps; the air makes it
    1.3 % above rho0 g (z_out - z) at the foot), and with hydrostatic=False no force remains."""
    pts = PATHS["rising"]
    path = [pts[k:k + 1] for k in range(len(pts))]
    params = load_pump()
    for hydrostatic in (True, False):
        line = CompressibleLine(path, params, LineProperties(air_fraction=0.02), hydrostatic=hydrostatic)
        for _ in range(200):
            line.advance(1e-3, 0.0)
        static = []
        for z in pts[:, 1]:
            p, steps = 0.0, max(1, int((pts[-1, 1] - z) / 0.01))
            for _ in range(steps):
                p += RHO0 / hand_volume_ratio(p, 0.02) * params.gravity_m_s2 * (pts[-1, 1] - z) / steps
            static.append(p)
        np.testing.assert_allclose(line.pressures_pa, static, rtol=1e-3, atol=100.0)
        biggest = np.abs(line.forces_n).max()
        if hydrostatic:
            assert biggest > 3e3  # N: the bends carry the column's static pressure (6 kN at the riser top)
        else:
            assert biggest < 5.0  # N


def test_a_new_pose_is_used_from_the_next_step():
    """Built on the long-span path, then given a sagged one (tip 1 m lower, same length to 0.1 %) with the step:
    after 2 s of steady flow the forces are PipelineForces' on the new path (hydrostatic=False) within 1 %."""
    pts = LONG_SPAN.copy()
    sagged = pts.copy()
    sagged[2:, 1] -= np.linspace(0.0, 1.0, len(pts) - 2) ** 2
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    params = load_pump().replace(pipeline_length_m=length)
    line = CompressibleLine([pts[k:k + 1] for k in range(len(pts))], params,
                            LineProperties(air_fraction=0.0, wall_modulus_pa=math.inf), hydrostatic=False)
    line.reset(3.0)
    new_path = [sagged[k:k + 1] for k in range(len(sagged))]
    line.advance(1e-3, 3.0, new_path)
    for _ in range(2000):
        line.advance(1e-3, 3.0)
    rigid = PipelineForces([1] * len(pts), params, hydrostatic=False)
    forces, points, _ = rigid.update(new_path, concrete_side.inlet_pressure_pa(params, head_from_path(new_path),
                                                                                3.0, 0.0), 3.0, 0.0)
    np.testing.assert_allclose(line.points_m, points, atol=1e-12)
    err = np.hypot(*(line.forces_n - forces).T)
    assert np.all(err <= 0.01 * np.hypot(*forces.T) + 1e-3 * np.abs(forces).max())


# ---------------------------------------------------------------------------------- 6. charge compression
@pytest.mark.parametrize("p_bar", [10.0, 30.0, 56.0, 85.0])
@pytest.mark.parametrize("air", [0.02, 0.05, 0.10])
def test_charge_compression_is_boyle(p_bar, air):
    """The gas of the charge (air + voids, phi V at atmospheric pressure) compressed isothermally to the line
    pressure: p_atm phi V = (p_atm + p) V_gas, so the piston displaces phi V - V_gas before delivering; eta is the
    rest of the stroke. The line's own material law (pressure of a charge squeezed into V - V_c) gives p back."""
    from boompump.pump.line.material import pressure_for_content

    p = p_bar * 1e5
    volume = math.pi / 4 * 0.23 ** 2 * 2.1  # the default delivery cylinder, 87.25 L
    v_gas = PATM * air * volume / (PATM + p)
    assert charge_compression_volume_m3(p, volume, air) == pytest.approx(air * volume - v_gas, rel=1e-12)
    assert charge_fill_efficiency(p, air) == pytest.approx(1 - (air * volume - v_gas) / volume, rel=1e-12)
    matrix = (1 - air) * volume * p / K_MATRIX
    with_matrix = charge_compression_volume_m3(p, volume, air, matrix_bulk_modulus_pa=K_MATRIX)
    assert with_matrix == pytest.approx(air * volume - v_gas + matrix, rel=1e-12)
    back = pressure_for_content(volume, volume - with_matrix, air, K_MATRIX, 0.0, PATM, -PATM)
    assert back == pytest.approx(p, rel=1e-6)


def test_default_eta_corresponds_to_ten_percent_gas_at_the_plateau():
    """eta = 0.9 of pump/defaults.toml at the 56 bar long-span plateau is phi = 0.1 x (p_atm + p) / p = 10.2 %."""
    p = 56e5
    phi = 0.1 * (PATM + p) / p
    assert charge_fill_efficiency(p, phi) == pytest.approx(load_pump().replenishment, abs=1e-12)


# ---------------------------------------------------------------------------------------- implementation
def test_step_allocates_nothing():
    """advance keeps no growing state and allocates no Python-level arrays."""
    import tracemalloc

    line = CompressibleLine([LONG_SPAN[k:k + 1] for k in range(len(LONG_SPAN))], load_pump())
    line.reset(3.0)
    for _ in range(100):
        line.advance(1e-3, 3.0)
    tracemalloc.start()
    try:
        line.advance(1e-3, 3.0)
        c0, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(2000):
            line.advance(1e-3, 3.0)
        c1, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert c1 - c0 < 2000 and peak - c0 < 4000, (c1 - c0, peak - c0)


SCRIPT = """
import math, sys, numpy as np
from boompump.pump import load_pump
from boompump.pump.line import CompressibleLine, LineProperties
pts = np.array({pts})
line = CompressibleLine([pts[k:k + 1] for k in range(len(pts))], load_pump(), LineProperties(air_fraction=0.03))
for k in range(300):
    line.advance(1e-3, 3.0 * min(1.0, k / 100.0))
line.advance_pressure(1e-3, 40e5)
np.save(sys.argv[1], np.concatenate([line.forces_n.ravel(), line.pressures_pa, line.velocities_m_s,
                                     [line.inlet_pressure_pa, line.mass_in_kg]]))
"""


def test_pure_python_fallback_agrees_with_numba(tmp_path):
    """The same kernels run as Python (BOOMPUMP_NO_JIT=1) and compiled: the same numbers to 1e-9."""
    pytest.importorskip("numba")
    script = SCRIPT.format(pts=LONG_SPAN.tolist())
    out = {}
    for jit in ("0", "1"):
        env = dict(os.environ, BOOMPUMP_NO_JIT="1" if jit == "0" else "0")
        target = tmp_path / f"out{jit}.npy"
        subprocess.run([sys.executable, "-c", script, str(target)], env=env, check=True, timeout=300)
        out[jit] = np.load(target)
    np.testing.assert_allclose(out["0"], out["1"], rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("tau0_pa, holds", [(1000.0, True), (0.0, False)])
def test_static_yield_holds_a_hanging_column_at_rest(tau0_pa, holds):
    """A level line ending in a 6 m hanging leg, at rest, the inlet closed: with the plug's static yield
    (tau0 = 1000 Pa: 2 tau0 / R = 32 kPa/m > rho g = 23.5 kPa/m) nothing moves over 2 s; without it the hanging leg's
    weight (the regularised lubrication-layer law holds nothing at rest) sets it moving at decimetres per second,
    concrete leaves the outlet and a void opens at its top."""
    p = load_pump()
    path = [np.array([[0.0, 0.0]]), np.array([[20.0, 0.0]]), np.array([[20.0, -6.0]])]
    ks = 4.0 * tau0_pa / p.pipe_diameter_m
    line = CompressibleLine(path, p, LineProperties(static_yield_gradient_pa_m=ks, cells=26), hydrostatic=False)
    for _ in range(2000):
        line.advance(1e-3, 0.0)
    v = np.abs(line.face_velocities_m_s).max()
    if holds:
        assert v < 1e-9
        assert line.mass_out_kg < 1e-6
    else:
        assert v > 0.05 and line.mass_out_kg > 0.01


@pytest.mark.parametrize("drop_m", [4.3, 8.6, 25.0])
def test_the_rest_reference_of_a_hanging_column_has_no_pole(drop_m):
    """The forces beyond the column at rest (hydrostatic=False) are measured from the full column's hydrostatics,
    integrated from the outlet up (`kernel.geometry_kernel`). Above a hanging outlet it goes below -1 bar gauge,
    where the air's volume ratio has its pole: a segment whose middle sat near -1 bar lost its weight (a drop of
    8.6 m made the top's reference 0 instead of -2 bar). Now the full column's reference at the top of a drop of
    ``drop_m`` is -rho g drop within 2 % (the air compressed or expanded above the floor, nominal density below)
    and the bend forces of the line at rest are bounded by twice the column's weight pressure times the bore."""
    from boompump.pump.line import kernel as K

    pts = np.array([[0.0, 0.0], [0.0, drop_m], [3.0, drop_m], [3.0, 0.0]])  # up, across, down to the outlet
    params = load_pump()
    line = CompressibleLine([pts[k:k + 1] for k in range(4)], params, hydrostatic=False)
    rho_g = params.concrete_density_kg_m3 * params.gravity_m_s2
    top = line._gp[2, K.PREST]
    assert top == pytest.approx(-rho_g * drop_m, rel=0.02), top
    line.reset()
    line.advance(1e-3, 0.0)
    assert np.all(np.isfinite(line.forces_n))
    assert np.abs(line.forces_n).max() <= 2.0 * rho_g * drop_m * params.pipe_area_m2
