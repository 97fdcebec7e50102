"""Physics checks of the pump model (issue 3, tests 1-5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boompump.pump import Pump, load_pump, max_oil_flow_m3_s, oil_flow_for_stroke_frequency
from boompump.pump import changeover, oil_side

DT = 1e-3


@pytest.fixture(scope="module")
def params():
    return load_pump()


def run_strokes(pump, head, n_strokes, t_max=120.0):
    """Advance until n_strokes sensor trips; returns [(time, delivered volume) at each trip]."""
    trips = []
    last = pump.stroke_count()
    while len(trips) < n_strokes and pump.time_s() < t_max:
        pump.advance(DT, head)
        if pump.stroke_count() != last:
            last = pump.stroke_count()
            trips.append((pump.time_s(), pump.delivered_volume_m3()))
    assert len(trips) == n_strokes
    return np.array(trips)


@pytest.mark.parametrize("head", [0.0, 20.0, 40.0])
def test_mass_conservation(params, head):
    pump = Pump(params)
    trips = run_strokes(pump, head, 8)
    strokes = len(trips) - 2  # from the 2nd to the last trip: whole strokes in steady operation
    delivered = trips[-1, 1] - trips[1, 1]
    expected = strokes * params.delivery_area_m2 * params.stroke_m * params.replenishment
    assert delivered == pytest.approx(expected, rel=0.01)


def _measured_frequency(pump, head, n_strokes=6):
    trips = run_strokes(pump, head, n_strokes)
    return (len(trips) - 2) / (trips[-1, 0] - trips[1, 0])


@pytest.mark.parametrize("head", [0.0, 20.0, 40.0])
def test_default_flow_gives_045_hz(params, head):
    """Issue 3: the default flow gives 0.45 Hz +- 1 % at h = 0-40 m over the first 8 strokes (0.4514 / 0.4502 /
    0.4488 Hz; 40 m was -1.1 % before the slave pressure-limiting valve); the steady state is checked below."""
    assert _measured_frequency(Pump(params), head, 8) == pytest.approx(0.45, rel=0.01)


# Working range of the kinematic check: 30-100 % of the maximum oil flow, heads 0-40 m (docs/pump.md).
@pytest.mark.parametrize("fraction, head", [(0.3, 20.0), (0.45, 20.0), (0.6, 20.0), (0.8, 20.0), (1.0, 20.0),
                                            (0.3, 0.0), (1.0, 0.0), (0.3, 40.0), (1.0, 40.0)])
def test_stroke_frequency_matches_kinematics(params, fraction, head):
    """1/f = A_p L / Q + t_swing within 2 % over the working range (no braking-distance correction: the cap-end
    cushion and the ducts bring the refilling piston home every stroke, so the whole stroke is used)."""
    q = fraction * max_oil_flow_m3_s(params)
    f = _measured_frequency(Pump(params, oil_flow_m3_s=q), head)
    predicted = 1.0 / (params.piston_area_m2 * params.stroke_m / q + params.swing_time_s)
    assert oil_side.stroke_frequency_for_oil_flow(params, q) == pytest.approx(predicted, rel=1e-12)
    assert f == pytest.approx(predicted, rel=0.02)


@pytest.mark.parametrize("fraction", [0.3, 1.0])
def test_stroke_starts_near_home(params, fraction):
    """Each delivery starts with the piston within 1 % of the stroke of its home stop (the ducts re-synchronise
    the slave circuit in the last 11 mm before the sensor), so the stroke is nearly the same at every flow."""
    pump = Pump(params, oil_flow_m3_s=fraction * max_oil_flow_m3_s(params))
    starts = []
    last_state = pump.s_valve_state()
    while len(starts) < 5:
        pump.advance(DT, 20.0)
        state = pump.s_valve_state()
        if last_state == changeover.SWINGING and state != changeover.SWINGING:
            starts.append(pump.piston_positions_m()[state])
        last_state = state
    assert max(abs(y) for y in starts[1:]) < 0.01 * params.stroke_m


def test_frequency_flow_inverse(params):
    for f in (0.1, 0.3, 0.45, 0.5):
        q = oil_flow_for_stroke_frequency(params, f)
        assert oil_side.stroke_frequency_for_oil_flow(params, q) == pytest.approx(f, rel=1e-12)


@pytest.mark.parametrize("head", [10.0, 30.0])
def test_hydrostatics_at_zero_flow(params, head):
    pump = Pump(params, oil_flow_m3_s=0.0)
    for _ in range(5000):
        pump.advance(DT, head)
    rho_g_h = params.concrete_density_kg_m3 * params.gravity_m_s2 * head
    assert pump.inlet_pressure_pa() == pytest.approx(rho_g_h, rel=0.005)
    assert abs(pump.concrete_flow_m3_s()) < 1e-6


def test_vanishing_flow_approaches_yield_plus_head(params):
    """Creeping flow: as the flow vanishes the inlet pressure tends to rho g h + k1 L, the Bingham yield on top of
    the head (Kaplan's lubrication-layer law dp/L = k1 + k2 v, v -> 0+; 'vanishing flow' is the column at rest).

    The pump is driven at 4, 8 and 16 % of the maximum oil flow (steady mid-stroke delivery at 0.14-0.57 m/s), and
    the measured P_in(v) is extrapolated to v -> 0 by a straight line; its intercept must be the analytic
    rho g h + k1 L (6.149 bar at 20 m), its slope k2 L. The yield regularisation (k1 v / sqrt(v^2 + v_eps^2),
    v_eps = 0.01 m/s) bends the line by (v_eps / v)^2 k1 L / 2 <= 3.5 mbar: measured intercept -3.8 mbar (-0.06 %),
    slope +0.04 %; checked to 0.2 % and 0.5 %."""
    head = 20.0
    velocities, pressures = [], []
    for fraction in (0.04, 0.08, 0.16):
        pump = Pump(params, oil_flow_m3_s=fraction * max_oil_flow_m3_s(params))
        v, p = [], []
        for k in range(4000):  # the first stroke: accelerated in < 1 s, then steady delivery
            pump.advance(DT, head)
            if k >= 3000:
                v.append(pump.concrete_velocity_m_s())
                p.append(pump.inlet_pressure_pa())
        assert pump.stroke_count() == 0 and pump.s_valve_state() != changeover.SWINGING
        assert np.ptp(v) < 1e-6 * np.mean(v)  # steady: no column acceleration term in P_in
        velocities.append(np.mean(v))
        pressures.append(np.mean(p))
    slope, intercept = np.polyfit(velocities, pressures, 1)
    rho_g_h = params.concrete_density_kg_m3 * params.gravity_m_s2 * head
    yield_term = params.friction_k1_pa_m * params.pipeline_length_m
    assert intercept == pytest.approx(rho_g_h + yield_term, rel=0.002), (intercept / 1e5, (rho_g_h + yield_term) / 1e5)
    assert slope == pytest.approx(params.friction_k2_pa_s_m2 * params.pipeline_length_m, rel=0.005)
    assert min(velocities) > 10.0 * params.yield_regularisation_m_s  # creeping, but past the regularisation


def _history(params, step, duration=6.0, head=20.0):
    pump = Pump(params.replace(internal_step_s=step))
    n = int(round(duration / DT))
    out = np.zeros((n, 5))
    for k in range(n):
        pump.advance(DT, head)
        p1, _, p3, p4 = pump.chamber_pressures_pa()
        out[k] = (pump.concrete_flow_m3_s(), pump.inlet_pressure_pa(), p1, p3, p4)
    return out


def test_step_convergence(params):
    """Halving the internal step (1 ms -> 0.5 ms, event refinement included) changes flows and pressures by < 1 %
    (RMS of the difference over 6 s, relative to the RMS of the signal) and the cycle means by < 1 %."""
    h = params.internal_step_s
    a = _history(params, h)
    b = _history(params, h / 2.0)
    for j in range(a.shape[1]):
        rms = np.sqrt(np.mean(b[:, j] ** 2))
        diff = np.sqrt(np.mean((a[:, j] - b[:, j]) ** 2))
        assert diff / rms < 0.01, (j, diff / rms)
    for j in range(a.shape[1]):  # cycle means
        assert a[:, j].mean() == pytest.approx(b[:, j].mean(), rel=0.01)


def test_ten_minutes_max_flow_max_head(params):
    """No NaN, no negative absolute pressure over 10 simulated minutes at maximum flow and 40 m head."""
    pump = Pump(params, oil_flow_m3_s=max_oil_flow_m3_s(params))
    p_atm = params.atmospheric_pressure_pa
    lowest = math.inf
    for _ in range(600):
        for _ in range(1000):
            pump.advance(DT, 40.0)
            lowest = min(lowest, pump.inlet_pressure_pa(), *pump.chamber_pressures_pa())
        values = (*pump.chamber_pressures_pa(), pump.inlet_pressure_pa(), *pump.piston_positions_m(),
                  pump.concrete_flow_m3_s())
        assert all(math.isfinite(x) for x in values)
    assert lowest + p_atm > 0.0
    assert pump.stroke_count() > 0.95 * 600 * oil_side.stroke_frequency_for_oil_flow(params, pump.oil_flow_m3_s)


def test_changeover_visible(params):
    """While the S-valve swings delivery stops; the inlet pressure drops and recovers every stroke."""
    head = 20.0
    rho_g_h = params.concrete_density_kg_m3 * params.gravity_m_s2 * head
    pump = Pump(params)
    for _ in range(3000):
        pump.advance(DT, head)
    swings = []
    current = None
    states, flows, pressures = [], [], []
    for _ in range(9000):
        pump.advance(DT, head)
        states.append(pump.s_valve_state())
        flows.append(pump.concrete_flow_m3_s())
        pressures.append(pump.inlet_pressure_pa())
    states = np.array(states)
    flows = np.array(flows)
    pressures = np.array(pressures)
    swinging = states == changeover.SWINGING
    edges = np.flatnonzero(np.diff(swinging.astype(int)))
    starts = edges[::2] + 1 if swinging[edges[0] + 1] else edges[1::2] + 1
    assert len(starts) >= 3
    delivering_flow = np.median(flows[~swinging])
    delivering_p = np.median(pressures[~swinging])
    for s in starts:
        end = s + np.argmax(~swinging[s:])
        window = slice(s, end)
        assert flows[window].min() < 0.02 * delivering_flow  # delivery stops
        assert pressures[window].min() < rho_g_h < delivering_p  # pressure drops below the static head
        after = slice(end + 300, end + 600)
        assert np.median(pressures[after]) == pytest.approx(delivering_p, rel=0.05)  # and recovers
        current = s
    assert current is not None


def test_deterministic(params):
    a = _history(params, params.internal_step_s, duration=3.0)
    b = _history(params, params.internal_step_s, duration=3.0)
    assert np.array_equal(a, b)


def _relief_setting_pa(params):
    """Main relief setting from the primary parameters (docs/pump.md): 85 bar concrete x A_d / A_p = 199.8 bar oil."""
    return params.max_concrete_pressure_pa * (params.delivery_bore_m / params.cylinder_bore_m) ** 2


def test_pressures_capped_by_relief(params):
    """A very high head saturates the relief valve: the drive pressure stays near the setting.

    The relief passes G (P - P_set) with G = q_max / override, so while the piston does not run back into its
    drive chamber the drive pressure cannot exceed P_set + override q / q_max; the bound P_set + override (the
    whole maximum pump flow over the relief, 209.8 bar) leaves room for the column pushing the piston back at a
    stroke start (measured 209.25 bar at 45 m). In a blocked line (a 450 bar yield plug, k1 L >> the 85 bar rating)
    the whole flow goes over the relief and the drive pressure settles at P_set + override (q - A_p v_p) / q_max
    (208.57 bar at the default flow; the creeping piston's v_p is 0.6 mm/s; measured to 1e-9 bar, checked to 0.01 bar):
    the relief is exercised."""
    p_set = _relief_setting_pa(params)
    bound = p_set + params.relief_override_pa
    pump = Pump(params)
    peak = 0.0
    for _ in range(8000):
        pump.advance(DT, 45.0)
        p1, _, _, p4 = pump.chamber_pressures_pa()
        peak = max(peak, p1, p4)
    assert math.isfinite(peak)
    assert p_set < peak <= bound, (peak / 1e5, p_set / 1e5, bound / 1e5)  # reaches the relief, capped by it

    blocked = Pump(params.replace(friction_k1_pa_m=1.0e6))
    peak = 0.0
    for _ in range(2000):
        blocked.advance(DT, 45.0)
        peak = max(peak, *blocked.chamber_pressures_pa())
    assert blocked.stroke_count() == 0  # the line is blocked: the first stroke never ends
    p_drive = blocked.chamber_pressures_pa()[0]
    v_p = blocked.piston_velocities_m_s()[0]
    q_max = max_oil_flow_m3_s(params)
    expected = p_set + params.relief_override_pa * (blocked.oil_flow_m3_s - params.piston_area_m2 * v_p) / q_max
    assert p_drive == pytest.approx(expected, abs=1e3), (p_drive / 1e5, expected / 1e5)
    assert peak <= bound, (peak / 1e5, bound / 1e5)


# --- Inlet pressure is physical: no spikes when the column meets a piston (issue 3 defect 1) -----------------

def _relief_limited_inlet_pa(params):
    """Concrete pressure the drive can hold: relief setting + override (full flow through the relief valve) on the
    piston area, over the delivery area (89.3 bar at the defaults)."""
    return (params.relief_pressure_pa + params.relief_override_pa) * params.piston_area_m2 / params.delivery_area_m2


@pytest.mark.parametrize("fraction, head, dt, strokes", [(None, 20.0, DT, 8), (None, 0.0, DT, 8),
                                                         (None, 20.0, DT / 4, 5), (1.0, 40.0, DT, 8),
                                                         (1.0, 40.0, DT / 4, 5), (0.3, 40.0, DT, 4)])
def test_inlet_pressure_bounded_over_strokes(params, fraction, head, dt, strokes):
    """Over several strokes the inlet pressure never exceeds the relief-limited pressure + 10 % (98 bar at the defaults;
    the 10 % covers the end-of-stroke transients: the column run back onto the next piston and stopped by the
    cushion, measured 91 bar at maximum flow and 40 m). The old inelastic stops gave 350-930 bar for one step.
    Checked at the co-simulation step and at a quarter of it (every internal step of the refined changeovers),
    together with the bend thrusts of a pipe with a 90 degree bend at the pump outlet and one at the boom."""
    from boompump.pump import PipelineForces

    q = None if fraction is None else fraction * max_oil_flow_m3_s(params)
    pump = Pump(params, oil_flow_m3_s=q)
    bound = 1.10 * _relief_limited_inlet_pa(params)
    rise = head if head > 0.0 else -3.0  # at h = 0 the line turns down (the outlet stays the highest point)
    path = [np.array([[0.0, 0.0], [4.0, 0.0]]), np.array([[4.0, 0.0], [4.0, rise]]),
            np.array([[4.0, rise], [45.0 - abs(rise), rise]])]
    forces = PipelineForces([2, 2, 2], params)
    n_seg = 5
    area = params.pipe_area_m2
    peak = -math.inf
    peak_bend = 0.0
    while pump.stroke_count() < strokes:
        pump.advance(dt, head)
        p_in = pump.inlet_pressure_pa()
        assert math.isfinite(p_in)
        peak = max(peak, p_in)
        f, _, _ = forces.update(path, p_in, pump.concrete_velocity_m_s(), pump.concrete_acceleration_m_s2())
        peak_bend = max(peak_bend, float(np.hypot(f[n_seg:, 0], f[n_seg:, 1]).max()))
    assert peak <= bound, (peak / 1e5, bound / 1e5)
    # A 90 degree bend: |t_in - t_out| = sqrt(2); the pressure at a bend is below the inlet pressure.
    rho_v2 = params.concrete_density_kg_m3 * 5.0 ** 2  # momentum flux at a generous 5 m/s
    assert peak_bend <= (bound + rho_v2) * area * math.sqrt(2.0)
    assert peak_bend > 0.3 * _relief_limited_inlet_pa(params) * area  # and the thrusts are there at all


def test_column_separates_and_recontacts(params):
    """At the stroke end the piston brakes harder than the column: the column separates (gap > 0, inlet at the
    separation pressure) and the contact closes again; during delivery the column is in contact."""
    pump = Pump(params)
    gaps, contact_delivering = [], []
    for _ in range(9000):
        pump.advance(DT, 20.0)
        gaps.append(pump.column_gap_m())
        if pump.s_valve_state() != changeover.SWINGING:
            contact_delivering.append(pump.column_in_contact())
    assert max(gaps) > 1e-3
    assert np.mean(contact_delivering) > 0.97


def test_advance_does_not_allocate(params):
    """The simulation step keeps no growing state and allocates no arrays (only its few float objects)."""
    import tracemalloc

    pump = Pump(params)
    for _ in range(3000):
        pump.advance(DT, 20.0)
    tracemalloc.start()
    try:
        pump.advance(DT, 20.0)  # first call under tracing (interpreter caches)
        c0, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(3000):
            pump.advance(DT, 20.0)
        c1, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # what a call allocates is its state tuple's floats (25 of them): bounded by the state's size, no arrays
    assert c1 - c0 < 4000 and peak - c0 < 200 * len(pump._state)


def _history_10ms(params, duration=8.0, head=20.0):
    pump = Pump(params)
    n = int(round(duration / 0.01))
    out = np.zeros((n, 5))
    for k in range(n):
        pump.advance(0.01, head)
        p1, _, p3, p4 = pump.chamber_pressures_pa()
        out[k] = (pump.concrete_flow_m3_s(), pump.inlet_pressure_pa(), p1, p3, p4)
    return out, pump.delivered_volume_m3(), pump.stroke_count()


def test_adaptive_steps_match_fixed_steps(params):
    """advance(10 ms) with adaptive steps (the co-simulation's case) against fixed steps (max_internal_step_s =
    internal_step_s) and against fixed 0.25 ms steps everywhere: flows and pressures (RMS of the difference over
    8 s, sampled every 10 ms) within 1 % of the fixed 1 ms schedule, flow within 1 % of 0.25 ms, cycle means of
    all five within 1 % of both, same strokes, delivered volume within 0.1 %."""
    a, va, sa = _history_10ms(params)
    b, vb, sb = _history_10ms(params.replace(max_internal_step_s=params.internal_step_s))
    c, vc, sc = _history_10ms(params.replace(internal_step_s=2.5e-4, event_refinement_factor=1.0,
                                             max_internal_step_s=2.5e-4))
    for ref in (b, c):
        for j in range(5):
            assert a[:, j].mean() == pytest.approx(ref[:, j].mean(), rel=0.01)
    for j in range(5):
        rms = np.sqrt(np.mean(b[:, j] ** 2))
        assert np.sqrt(np.mean((a[:, j] - b[:, j]) ** 2)) / rms < 0.01, j
    assert np.sqrt(np.mean((a[:, 0] - c[:, 0]) ** 2)) / np.sqrt(np.mean(c[:, 0] ** 2)) < 0.01
    assert sa == sb == sc
    assert va == pytest.approx(vc, rel=1e-3) and va == pytest.approx(vb, rel=1e-3)


# --- Steady state over long runs (issue 3 defect: the slave circuit ratcheted up, the rhythm drifted -2.2 %) ------

STEADY_DT = 0.01  # the co-simulation step (adaptive internal steps)


def _steady_frequency(params, head, oil_flow=None, t_start=90.0, t_end=120.0):
    """Stroke frequency over the strokes after t_start s of pumping (whole strokes between sensor trips)."""
    pump = Pump(params, oil_flow_m3_s=oil_flow)
    trips = []
    last = pump.stroke_count()
    while pump.time_s() < t_end:
        pump.advance(STEADY_DT, head)
        if pump.stroke_count() != last:
            last = pump.stroke_count()
            if pump.time_s() > t_start:
                trips.append(pump.time_s())
    assert len(trips) >= 5
    return (len(trips) - 1) / (trips[-1] - trips[0])


@pytest.mark.parametrize("head", [0.0, 20.0, 40.0])
def test_steady_default_flow_gives_045_hz(params, head):
    """Issue 3: the default flow gives 0.45 Hz +- 1 %, in the periodic steady state (strokes after 90 s of pumping;
    the former model drifted from 0.448 to 0.440 Hz within 60 s as its slave circuit ratcheted up)."""
    assert _steady_frequency(params, head) == pytest.approx(0.45, rel=0.01)


@pytest.mark.parametrize("fraction, head", [(0.3, 20.0), (0.6, 20.0), (1.0, 20.0), (0.3, 40.0), (1.0, 40.0),
                                            (1.0, 0.0)])
def test_steady_frequency_matches_kinematics(params, fraction, head):
    """Steady-state stroke frequency (after 90 s) within 2 % of 1/f = A_p L / Q + t_swing over 30-100 % flow."""
    q = fraction * max_oil_flow_m3_s(params)
    f = _steady_frequency(params, head, q)
    assert f == pytest.approx(oil_side.stroke_frequency_for_oil_flow(params, q), rel=0.02)


def test_slave_pressure_reaches_steady_value(params):
    """Over 10 minutes at the default flow (20 m) the mean slave pressure of every minute stays within 2 % of the
    first minute's (no ratchet: the former model went 35 -> 40 -> 41 bar), and the stroke-end peaks stay capped by
    the slave pressure-limiting valve (setting + override; the former model held 240-245 bar)."""
    pump = Pump(params)
    minute_means = []
    peak_last = 0.0
    n = int(round(60.0 / STEADY_DT))
    for minute in range(10):
        total = 0.0
        for _ in range(n):
            pump.advance(STEADY_DT, 20.0)
            ps = pump.chamber_pressures_pa()[1]
            total += ps
            if minute == 9:
                peak_last = max(peak_last, ps)
        minute_means.append(total / n)
    first = minute_means[0]
    assert all(m == pytest.approx(first, rel=0.02) for m in minute_means), [m / 1e5 for m in minute_means]
    assert peak_last <= params.slave_relief_pressure_pa + params.slave_relief_override_pa
