"""Pipeline forces against hand calculations; parameters validation; the `boompump pump` command."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from boompump.errors import InputError
from boompump.pump import PipelineForces, head_from_path, load_pump, pipeline_forces
from boompump.pump.concrete_side import friction_gradient_pa_m


@pytest.fixture(scope="module")
def params():
    return load_pump()


def test_straight_horizontal_pipe_total_force_is_friction_loss_times_area(params):
    L, v = 45.0, 3.0
    loss = L * friction_gradient_pa_m(v, params.friction_k1_pa_m, params.friction_k2_pa_s_m2,
                                      params.yield_regularisation_m_s)
    path = [np.array([[0.0, 2.0], [15.0, 2.0]]), np.array([[15.0, 2.0], [30.0, 2.0], [45.0, 2.0]])]
    f, pts, links = pipeline_forces(path, loss, v, 0.0, params)
    total = f.sum(axis=0)
    assert total[0] == pytest.approx(loss * params.pipe_area_m2, rel=1e-9)
    assert abs(total[1]) < 1e-6
    assert set(links.tolist()) == {0, 1}


def test_straight_pipe_under_acceleration_sees_only_friction(params):
    """Inertia of the concrete is not a wall force: P_in - P_out = (friction + rho a) L, shear = friction L A."""
    L, v, a = 45.0, 2.0, 5.0
    grad = friction_gradient_pa_m(v, params.friction_k1_pa_m, params.friction_k2_pa_s_m2,
                                  params.yield_regularisation_m_s)
    p_in = (grad + params.concrete_density_kg_m3 * a) * L
    f, _, _ = pipeline_forces([np.array([[0.0, 0.0], [L, 0.0]])], p_in, v, a, params)
    assert f.sum(axis=0)[0] == pytest.approx(grad * L * params.pipe_area_m2, rel=1e-9)


def test_elbow_thrust_magnitude_and_direction(params):
    P = 50e5
    path = [np.array([[0.0, 0.0], [1e-6, 0.0]]), np.array([[1e-6, 0.0], [1e-6, 1e-6]])]
    # zero flow, negligible lengths: pressure equal to P everywhere
    f, pts, links = pipeline_forces([np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])], P, 0.0, 0.0,
                                    params.replace(concrete_density_kg_m3=1e-9))
    bend = f[2]
    assert np.linalg.norm(bend) == pytest.approx(P * params.pipe_area_m2 * math.sqrt(2.0), rel=1e-6)
    assert math.degrees(math.atan2(bend[1], bend[0])) == pytest.approx(-45.0, abs=1e-6)  # outward at 45 deg
    assert np.allclose(pts[2], [1.0, 0.0])
    del path


def test_vertical_pipe_at_zero_flow_no_segment_force(params):
    h = 30.0
    rho_g_h = params.concrete_density_kg_m3 * params.gravity_m_s2 * h
    path = [np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([[5.0, 0.0], [5.0, 10.0], [5.0, 20.0], [5.0, 30.0]])]
    fe = PipelineForces([2, 4], params)
    f, pts, links = fe.update(path, rho_g_h, 0.0, 0.0)
    n_seg = 5
    assert np.allclose(f[:n_seg], 0.0, atol=1e-6)  # the wall carries no shear from a static column
    # the weight of the column is carried by the pressure at the bottom elbow: rho g h A, pointing +x and -z
    total = f.sum(axis=0)
    assert total[1] == pytest.approx(-rho_g_h * params.pipe_area_m2, rel=1e-9)
    assert total[0] == pytest.approx(rho_g_h * params.pipe_area_m2, rel=1e-9)
    assert fe.pressures_pa[-1] == pytest.approx(0.0, abs=1e-6)


def test_preallocated_matches_function_and_does_not_reallocate(params):
    path = [np.array([[0.0, 0.0], [3.0, 4.0]]), np.array([[3.0, 4.0], [9.0, 6.0], [12.0, 1.0]])]
    fe = PipelineForces([2, 3], params)
    ids = (id(fe.forces_n), id(fe.points_m))
    for _ in range(3):
        f, p, l = fe.update(path, 40e5, 2.5, -3.0)
    assert (id(f), id(p)) == ids
    g, q, m = pipeline_forces(path, 40e5, 2.5, -3.0, params)
    assert np.array_equal(f, g) and np.array_equal(p, q) and np.array_equal(l, m)


def test_head_from_path():
    path = [np.array([[0.0, 1.0], [3.0, 10.0]]), np.array([[3.0, 10.0], [20.0, 25.0], [30.0, 5.0]])]
    assert head_from_path(path) == pytest.approx(24.0)
    assert head_from_path([np.array([[0.0, 0.0], [5.0, -3.0]])]) == 0.0


def test_bad_parameter_names_key(params, tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text("[delivery]\nreplenishment = 1.5\n")
    with pytest.raises(InputError, match="delivery.replenishment"):
        load_pump(bad)
    bad.write_text("[delivery]\nbogus = 1\n")
    with pytest.raises(InputError, match="bogus"):
        load_pump(bad)


def _cli(*argv):
    return subprocess.run([sys.executable, "-m", "boompump", "pump", *argv], capture_output=True, text=True,
                          timeout=120)


def test_cli_json_keys():
    r = _cli("--json", "--duration", "8", "--head", "20")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    for key in ("stroke_frequency_hz", "mean_output_m3_per_h", "delivered_volume_m3", "strokes",
                "peak_inlet_pressure_pa", "peak_pipe_force_n"):
        assert key in s
    assert s["strokes"] >= 3
    assert s["stroke_frequency_hz"] == pytest.approx(0.45, rel=0.02)


@pytest.mark.parametrize("argv", [("--oil-flow", "-0.01"), ("--replenishment", "0"), ("--replenishment", "1.1"),
                                  ("--frequency", "0.8"), ("--frequency", "nan"), ("--head", "nan"),
                                  ("--oil-flow", "nan"), ("--duration", "-1")])
def test_cli_bad_input_exit_2_one_line(argv):
    r = _cli(*argv)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith("boompump pump: error:")


def test_cli_plot(tmp_path):
    out = tmp_path / "pump.png"
    r = _cli("--duration", "6", "--plot", str(out))
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10_000


def test_cli_sensitivity_json_and_plot(tmp_path):
    """`boompump pump --sensitivity` (the paper's oil flow x globe-valve sweep) on a reduced grid: valid JSON
    (no Infinity), steady-stroke figures, frequencies within 2 % of the kinematics, the globe-valve area of
    each head from eq. (7), and a plot."""
    out = tmp_path / "sens.png"
    r = _cli("--sensitivity", "--fractions", "0.45,1", "--heads", "0,40", "--json", "--plot", str(out))
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)  # json.loads accepts Infinity/NaN; forbid them explicitly
    assert "Infinity" not in r.stdout and "NaN" not in r.stdout
    rows = result["rows"]
    assert len(rows) == 4 and result["fractions"] == [0.45, 1.0] and result["heads"] == [0.0, 40.0]
    params = load_pump()
    for row in rows:
        assert row["stroke_frequency_hz"] == pytest.approx(row["kinematic_stroke_frequency_hz"], rel=0.02)
        assert row["duration_s"] * row["kinematic_stroke_frequency_hz"] >= 7.0  # >= 6 whole steady strokes
        assert 20e5 < row["steady_mean_inlet_pressure_pa"] < row["steady_peak_inlet_pressure_pa"] < 100e5
        q = row["steady_mean_output_m3_per_h"] / 3600.0
        assert 0.8 * row["oil_flow_m3_s"] * params.delivery_area_m2 / params.piston_area_m2 < q / params.replenishment
        if row["head_m"] == 0.0:
            assert row["globe_valve_cv_m2"] is None  # open valve
        else:
            rho = params.concrete_density_kg_m3
            dp = 0.5 * rho * (q / row["globe_valve_cv_m2"]) ** 2  # eq. (7) solved for the pressure drop
            assert dp == pytest.approx(rho * params.gravity_m_s2 * row["head_m"], rel=1e-9)
    by = {(r["oil_flow_fraction"], r["head_m"]): r for r in rows}
    for frac in (0.45, 1.0):  # more head, more pressure; more flow, more output
        assert by[(frac, 40.0)]["steady_mean_inlet_pressure_pa"] > by[(frac, 0.0)]["steady_mean_inlet_pressure_pa"]
    assert by[(1.0, 0.0)]["steady_mean_output_m3_per_h"] > 1.8 * by[(0.45, 0.0)]["steady_mean_output_m3_per_h"]
    assert out.stat().st_size > 20_000


def test_cli_sensitivity_table_and_bad_grid():
    r = _cli("--sensitivity", "--fractions", "1", "--heads", "20")
    assert r.returncode == 0, r.stderr
    assert "valve Cv m2" in r.stdout and len(r.stdout.strip().splitlines()) == 3
    r = _cli("--sensitivity", "--fractions", "0,2")
    assert r.returncode == 2 and r.stderr.strip().startswith("boompump pump: error: --fractions")


def test_pipeline_update_allocates_no_arrays(params):
    """PipelineForces.update allocates no arrays: with 3000 points any temporary would be >= 24 kB."""
    import tracemalloc

    n = 3000
    x = np.linspace(0.0, 40.0, n)
    path = [np.column_stack([x, 5.0 * np.sin(x / 7.0)]), np.array([[40.0, 5.0 * math.sin(40.0 / 7.0)]] * 2)]
    fe = PipelineForces([n, 2], params)
    fe.update(path, 60e5, 3.0, 2.0)
    tracemalloc.start()
    try:
        fe.update(path, 60e5, 3.0, 2.0)  # first call under tracing (interpreter caches)
        c0, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(5):
            fe.update(path, 60e5, 3.0, 2.0)
        c1, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak - c0 < 4000 and c1 - c0 < 4000  # a temporary array would be >= 24 kB
