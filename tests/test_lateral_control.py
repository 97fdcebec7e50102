"""Lateral vibration control through the slew drive on the spatial boom (issue 16): the linear model's slew input and
lateral outputs, the scheduled lateral LQG's closed-loop damping per named pose, stability, the vertical modes left
alone, and the residual after a 30 deg slew stop within the drive's limits."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from boompump.boom.boomfile import load_boom
from boompump.controllers import check_parameters, make_controller
from boompump.controllers import lateral as L
from boompump.coupling.linear_model import SLEW_INPUT, linear_model
from boompump.errors import InputError

warnings.filterwarnings("ignore", category=UserWarning)
SPATIAL = Path(__file__).resolve().parent.parent / "models" / "boom40-spatial.toml"
POSES = ("long-span", "high-reach", "m-fold")


@pytest.fixture(scope="module")
def spatial():
    return load_boom(SPATIAL)


@pytest.fixture(scope="module")
def lins(spatial):
    return {pose: linear_model(pose, boom=spatial) for pose in POSES}


@pytest.fixture(scope="module")
def lateral(spatial):
    return make_controller("lqg-lateral", spatial)


@pytest.fixture(scope="module")
def single(spatial):
    """The one-pose designs on the full lateral model (`lateral.design_lateral_lqg`), by pose."""
    return {pose: make_controller("lqg-lateral", spatial, pose, scheduled=False) for pose in POSES}


@pytest.fixture(params=["scheduled", "one pose"])
def controller_at(request, lateral, single):
    """The controller to judge at a named pose: the scheduled one (the band-limited designs) or the one-pose design."""
    return (lambda pose: lateral) if request.param == "scheduled" else (lambda pose: single[pose])


def _at_pose(controller, lin):
    controller.reset(lin.y0)  # a scheduled controller blends for the pose its strokes show (weight 1 at a grid pose)
    return controller


def _split_poles(lin, poles):
    """(first lateral mode's band poles, {vertical open-loop pole: nearest closed-loop pole}) of the closed loop."""
    lam, is_lat = L.lateral_modes(lin, 8)
    f_lat = np.abs(lam[is_lat]) / (2 * np.pi)
    taken = np.zeros(len(poles), bool)
    vertical = {}
    for v in lam[~is_lat]:
        i = int(np.argmin(np.where(taken, np.inf, np.abs(poles - v))))
        taken[i] = True
        vertical[v] = poles[i]
    wn = np.abs(poles)
    band = ~taken & (poles.imag >= 0) & (wn > 2 * np.pi * 0.3 * f_lat[0]) & (wn < np.pi * (f_lat[0] + f_lat[1]))
    return poles[band], vertical


def test_spatial_linear_model_has_the_slew_input_and_lateral_outputs(lins, spatial):
    lin = lins["long-span"]
    assert lin.input_names[5] == SLEW_INPUT and lin.input_names[:5] == tuple(f"cylinder{j}_command_m" for j in range(5))
    assert lin.output_names[-2:] == ("link3_tip_acceleration_lateral_m_s2", "link5_tip_acceleration_lateral_m_s2")
    j = lin.input_index(SLEW_INPUT)
    tip = lin.output_names.index(L.TIP_OUTPUT)
    # the slew moves the tip sideways, not in the plane; the cylinders move it in the plane, not sideways
    sysd = L.slew_plant(lin, 0.01)
    assert np.abs(lin.B[:, j]).max() > 0 and np.abs(lin.C[tip]).max() > 0
    assert np.abs(lin.C[tip] @ lin.B[:, :5]).max() == 0.0 and sysd[0].shape == lin.A.shape
    # the slew's lever arm at the tip is the tip's distance from the slew axis (40 m extended, cos 85 deg x 40 up)
    assert L.slew_arm_m(lin) == pytest.approx(40.0, rel=0.01)
    assert L.slew_arm_m(lins["high-reach"]) == pytest.approx(40.0 * np.cos(np.radians(85.0)), rel=0.03)
    # the first lateral mode is the one `modes` calls lateral, at its frequency
    from boompump.boom.modal import modes
    from boompump.boom.physics import BoomPhysics

    md = modes(BoomPhysics(spatial, "long-span"), 4)
    lam, is_lat = L.lateral_modes(lin, 4)
    first = list(md.kinds).index("lateral")
    assert abs(lam[is_lat][0]) / (2 * np.pi) == pytest.approx(md.frequencies_hz[first], rel=1e-6)


def test_planar_boom_model_has_no_slew_and_lateral_control_refuses_it(boom40):
    lin = linear_model("long-span", boom=boom40)
    assert SLEW_INPUT not in lin.input_names and not any("lateral" in n for n in lin.output_names)
    with pytest.raises(ValueError, match="no slew input"):
        L.design_lateral_lqg(lin)


@pytest.mark.parametrize("pose", POSES)
def test_lateral_lqg_damps_the_first_lateral_mode_and_leaves_the_vertical_ones(lins, controller_at, pose):
    lin = lins[pose]
    c = _at_pose(controller_at(pose), lin)
    poles = L.closed_loop_poles(lin, c)
    assert poles.real.max() < 0, "the closed loop is unstable"
    lam, is_lat = L.lateral_modes(lin, 8)
    zeta_open = -lam[is_lat][0].real / abs(lam[is_lat][0])
    band, vertical = _split_poles(lin, poles)
    assert band.size > 0
    zeta = float(np.min(-band.real / np.abs(band)))
    print(f"{pose}: first lateral mode {abs(lam[is_lat][0]) / 2 / np.pi:.3f} Hz, zeta {zeta_open:.3f} -> {zeta:.3f}")
    assert zeta >= 0.15 and zeta > 3 * zeta_open
    for v, p in vertical.items():  # the vertical modes' damping is not made worse (nor are they moved)
        assert -p.real / abs(p) >= -v.real / abs(v) - 1e-6
        assert abs(p - v) < 1e-6 * abs(v)


@pytest.mark.parametrize("pose", POSES)
def test_slew_stop_residual_cut_by_15_db_within_the_drive_limits(lins, controller_at, spatial, pose):
    lin = lins[pose]
    limits = L.SlewLimits.of(spatial)
    c = _at_pose(controller_at(pose), lin)
    open_ = L.slew_stop_response(lin, None, limits)
    closed = L.slew_stop_response(lin, c, limits)
    db = 20 * np.log10(open_["rms_after_m_s2"] / closed["rms_after_m_s2"])
    print(f"{pose}: residual {open_['rms_after_m_s2']:.3f} -> {closed['rms_after_m_s2']:.4f} m/s2 ({db:.1f} dB); "
          f"correction {np.degrees(closed['peak_correction_rad']):.2f} deg, "
          f"{np.degrees(closed['peak_rate_rad_s']):.2f} deg/s, {np.degrees(closed['peak_acceleration_rad_s2']):.2f} "
          f"deg/s2; torque {open_['peak_torque_nm']:.3g} -> {closed['peak_torque_nm']:.3g} N m")
    assert open_["operator_peak_rate_rad_s"] == pytest.approx(limits.max_rate_rad_s, rel=1e-3)
    assert db >= 15.0
    # the correction on its own within the drive's rate and acceleration (the operator's slew has stopped)
    assert closed["peak_rate_rad_s"] <= 0.5 * limits.max_rate_rad_s
    assert closed["peak_acceleration_rad_s2"] <= 0.5 * limits.max_acceleration_rad_s2
    # with the operator's slew: the drive's torque stays that of the uncontrolled slew, within 20 %
    assert closed["peak_torque_nm"] <= 1.2 * open_["peak_torque_nm"]


PAIRS = [("long-span", "high-reach"), ("long-span", "m-fold"), ("high-reach", "m-fold")]
BETWEEN = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)  # 1/4, 1/2, 3/4 are grid poses; 1/8, 3/8, 5/8, 7/8 are not


def _between(spatial, pair, fraction):
    """The linear model at ``fraction`` of the way from pair[0] to pair[1] in the main joint angles."""
    # the named poses hold radians; linear_model takes the main joint angles in degrees
    angles = (1 - fraction) * np.array(spatial.configurations[pair[0]]) + fraction * np.array(
        spatial.configurations[pair[1]])
    lin = linear_model(boom=spatial, angles_deg=list(np.degrees(angles)))
    assert lin.x0[list(lin.state_names).index("joint0_rad")] == pytest.approx(angles[0], abs=1e-3)
    return lin


def _first_mode_zeta(lin, poles):
    band, _ = _split_poles(lin, poles)
    assert band.size > 0
    return float(np.min(-band.real / np.abs(band)))


@pytest.mark.parametrize("pair", PAIRS)
def test_scheduled_lateral_lqg_is_stable_and_damps_between_the_poses(spatial, lateral, pair):
    """The scheduled controller on the plant linearised between two named poses, at 1/8 steps: off the grid (odd
    eighths) a real blend of several designs, on it (1/4, 1/2, 3/4) the grid pose's own design."""
    from boompump.controllers.lateral_schedule import GRID_FRACTIONS

    for f in BETWEEN:
        lin = _between(spatial, pair, f)
        lateral.reset(lin.y0)
        if f in GRID_FRACTIONS:
            assert lateral.weights.max() == 1.0
        else:
            assert lateral.weights.max() < 0.9  # a real blend, not one design
        poles = L.closed_loop_poles(lin, lateral)
        zeta = _first_mode_zeta(lin, poles)
        print(f"{pair} {f:.3f}: max Re s {poles.real.max():+.4f} /s, first lateral mode zeta {zeta:.3f}")
        assert poles.real.max() < 0
        assert zeta >= 0.15


def test_the_grid_between_the_poses_and_the_arm_weighting_are_both_needed(spatial):
    """Measured, 7/8 of the way from long-span to high-reach (where the slew's lever arm falls from 11 m to 3.6 m):
    the named poses' designs alone, blended the same way, are unstable there, and so is the grid blended by the
    stroke weights alone (the high-reach design's gain too large for the longer arm)."""
    from boompump.controllers.lateral_schedule import OutputBlend, schedule_lateral

    lin = _between(spatial, PAIRS[0], 0.875)
    named = schedule_lateral(spatial, fractions=())
    grid = schedule_lateral(spatial)
    plain = OutputBlend(grid.designs, [d.y_ref[grid.weights_for._stroke_index] for d in grid.designs],
                        grid.weights_for._scale, grid.weights_for._stroke_index, np.ones(len(grid.designs)), grid.poses)
    worst = {}
    for name, c in (("named poses only", named), ("grid, stroke weights alone", plain), ("grid, by arm", grid)):
        c.reset(lin.y0)
        worst[name] = float(L.closed_loop_poles(lin, c).real.max())
    print(", ".join(f"{k}: max Re s {v:+.3f} /s" for k, v in worst.items()))
    assert worst["named poses only"] > 0 and worst["grid, stroke weights alone"] > 0 and worst["grid, by arm"] < 0


@pytest.mark.parametrize("pose", POSES)
def test_modal_reduction_keeps_the_low_modes_and_the_static_gain(lins, pose):
    """The reduced design model against the full lateral model: its poles are the full model's first ones, its
    steady-state gain is the full one's (residualisation), and its response to the slew command matches within 10 %
    from 0.5 to 6 Hz, the band the controller acts in (measured: at most 7.7 %, m-fold at 4-6 Hz). Below the first
    mode, where the acceleration response falls as f², it does not: 8-53 % at 0.1 Hz (the truncated stiff hinges'
    damping, which the static residualisation drops)."""
    sub = L.lateral_submodel(lins[pose])
    red = L.modal_reduction(sub, 5)
    lam = np.linalg.eigvals(sub.A)
    osc = lam[lam.imag > 1e-9]
    osc = osc[np.argsort(np.abs(osc))[:5]]
    got = np.linalg.eigvals(red.A)
    got = got[got.imag > 0]
    assert np.abs(np.sort_complex(got) - np.sort_complex(osc)).max() < 1e-8 * np.abs(osc).max()
    rows = L.lateral_rows(sub)

    def response(m, f):
        s = 2j * np.pi * f
        return m.C[rows] @ np.linalg.solve(s * np.eye(m.A.shape[0]) - m.A, m.B) + m.D[rows]

    # the accelerations' static gain is zero (the slew servo holds the boom): equal to rounding, against 0.1 Hz's
    assert np.abs(response(red, 0.0) - response(sub, 0.0)).max() < 1e-6 * np.abs(response(sub, 0.1)).max()
    for f in (0.5, 1.0, 2.0, 4.0, 6.0):
        full = response(sub, f)
        assert np.abs(response(red, f) - full).max() < 0.10 * np.abs(full).max()


def test_dare_matches_scipy_where_scipy_works(lins):
    import control

    sub = L.lateral_submodel(lins["long-span"])
    A, Bs, C, _ = L.slew_plant(sub, 0.01)
    rows = L.lateral_rows(sub)
    RN = np.eye(len(rows)) * 0.02**2
    _, P_ref, _ = control.dlqe(A, Bs, C[rows], np.eye(1) * 1e-6, RN)
    P = L.dare(A.T, C[rows].T, 1e-6 * Bs @ Bs.T, RN)
    assert np.abs(P - P_ref).max() <= 1e-6 * np.abs(P_ref).max()


def test_make_controller_lateral_options(spatial, boom40):
    c = make_controller("lqg-lateral", spatial, "long-span", scheduled=False, effort=0.5)
    assert c.n_commands == 1 and c.info["commands"] == (SLEW_INPUT,) and c.info["effort"] == 0.5
    with pytest.raises(InputError, match="not a parameter of lqg-lateral"):
        make_controller("lqg-lateral", spatial, accelerometer_weight=0.1)
    # the scheduled form's own parameters (its band-limited designs) reach it; the one-pose design refuses them
    check_parameters("lqg-lateral", {"pumping_mode_weight": 0.1, "sensor_order": 2, "pipe_disturbance": 0.5})
    with pytest.raises(InputError, match="controller.pumping_mode_weight: not a parameter of lqg-lateral"):
        make_controller("lqg-lateral", spatial, "long-span", scheduled=False, pumping_mode_weight=0.1)


# ------------------------------------------------------------ boom40-crossover: the pipe's lateral forces in the design

CROSSOVER = SPATIAL.parent / "boom40-crossover.toml"


@pytest.fixture(scope="module")
def crossover():
    return load_boom(CROSSOVER)


@pytest.fixture(scope="module")
def crossover_lins(crossover):
    return {pose: linear_model(pose, boom=crossover) for pose in POSES}


def test_the_pipe_terms_leave_a_centred_boom_bit_for_bit(lins):
    """On boom40-spatial (the pipe on the links' axis) the pipe forces do not move the lateral model, so the design's
    pipe terms (`pipe_disturbance`, `pumping_mode_weight`) are absent: the design is the one without them, exactly."""
    for pose in POSES:
        a = L.design_band_limited_lqg(lins[pose])
        b = L.design_band_limited_lqg(lins[pose], pipe_disturbance=0.0)
        assert np.array_equal(a.A, b.A) and np.array_equal(a.B_y, b.B_y) and np.array_equal(a.B_u, b.B_u)


def _second_lateral_mode_zeta(lin, poles):
    """The least closed-loop damping within ±25 % of the second open-loop lateral mode's frequency (the vertical
    poles excluded)."""
    lam, is_lat = L.lateral_modes(lin, 8)
    _, vertical = _split_poles(lin, poles)
    vert = np.array(list(vertical.values()))
    p = np.array([q for q in poles if q.imag > 0 and np.abs(vert - q).min() > 1e-6])
    f = abs(lam[is_lat][1])
    near = p[np.abs(np.abs(p) - f) < 0.25 * f]
    return float(np.min(-near.real / np.abs(near)))


def test_crossover_design_damps_the_first_two_lateral_modes(crossover, crossover_lins):
    """boom40-crossover (pumping pushes it sideways), the scheduled design at the named poses: the estimator models the
    pipe's lateral forces and the regulator weights modes 2-3 (`pumping_mode_weight`), so the first lateral mode is
    damped as on boom40-spatial and long-span's second (1.20 Hz, open ζ 0.025) too. Measured: ζ1 0.72 / 0.58 /
    0.66; long-span ζ2 0.280 (0.027 without the pipe terms)."""
    c = make_controller("lqg-lateral", crossover)
    for pose in POSES:
        lin = crossover_lins[pose]
        c.reset(lin.y0)
        poles = L.closed_loop_poles(lin, c)
        assert poles.real.max() < 0
        z1 = _first_mode_zeta(lin, poles)
        print(f"{pose}: lateral zeta1 {z1:.3f}")
        assert z1 >= 0.15
    lin = crossover_lins["long-span"]
    c.reset(lin.y0)
    z2 = _second_lateral_mode_zeta(lin, L.closed_loop_poles(lin, c))
    without = L.design_band_limited_lqg(lin, pumping_mode_weight=0.0)
    z2_without = _second_lateral_mode_zeta(lin, L.closed_loop_poles(lin, without))
    print(f"long-span: second lateral mode zeta {z2:.3f} (without the modes 2-3 weight {z2_without:.3f})")
    assert z2 >= 0.2 and z2_without < 0.05


@pytest.mark.xfail(strict=True, reason="measured: on boom40-crossover the slew-stop residual is cut by 10.8 / 10.3 / "
                                       "11.5 dB (long-span / high-reach / m-fold; 15.9 / 15.4 / 16.8 without the pipe "
                                       "terms, 13.8 / 15.1 / 14.9 with the estimator's alone): the modes 2-3 weight "
                                       "that keeps pumping below the open loop costs the first seconds after the stop")
@pytest.mark.parametrize("pose", POSES)
def test_crossover_slew_stop_residual_cut_by_15_db(crossover, crossover_lins, pose):
    lin = crossover_lins[pose]
    c = L.design_band_limited_lqg(lin)
    limits = L.SlewLimits.of(crossover)
    db = 20 * np.log10(L.slew_stop_response(lin, None, limits)["rms_after_m_s2"]
                       / L.slew_stop_response(lin, c, limits)["rms_after_m_s2"])
    assert db >= 15.0


def test_second_order_sensor_filter():
    """`sensor_filter(order=2)`: two matched first-order stages per sensor (each the zero-order-hold equivalent of
    1/(1 + s/ω_c)), unit gain at rest, and the critically damped 1/(1 + jf/f_c)² of the continuous filter behind one
    sample's delay (a half sample per stage) within 1.5 % and 1° up to 6 Hz at 100 Hz sampling (measured: 1.2 %,
    0.7° at 6 Hz; 3.3 % at 10 Hz)."""
    T, fc = 0.01, 3.0
    F, G, H = L.sensor_filter(2, fc, 2, T)
    assert F.shape == (4, 4) and np.allclose(H @ np.linalg.solve(np.eye(4) - F, G), np.eye(2), atol=1e-12)
    for f in (0.3, 1.0, 3.0, 6.0):
        z = np.exp(2j * np.pi * f * T)
        got = (H @ np.linalg.solve(z * np.eye(4) - F, G))[0, 0]
        want = np.exp(-2j * np.pi * f * T) / (1 + 1j * f / fc) ** 2
        assert abs(got) == pytest.approx(abs(want), rel=0.015), f
        assert abs(np.degrees(np.angle(got / want))) < 1.0, f
