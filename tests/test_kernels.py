"""The numba kernels (boompump/pump/_jit.py) against the pure-Python / numpy code they replace.

- `advance_kernel` (pump/model.py): the numba-compiled function and its Python original (``.py_func``) run the
  same pump for 30 s at the default and at 30 % flow; every state variable must be bitwise equal at every
  coupling step (same type, same IEEE-754 bits: numba compiles without fastmath, so it does each operation of the
  Python original in its order, and libm's functions are the same).
- The coupling kernels (boompump/coupling.py): path, head, pipe forces and xfrc_applied against the numpy methods
  (`PipelineForces.update`, hydrostatic=False, the reference) on a deflected boom. Without numba the kernels run
  as plain Python, so these tests check the kernels' formulas in both modes.
"""

import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from boompump.pump import _jit, load_pump, model, oil_side
from boompump.pump.model import Pump


def _drive(kernel, k, pump, dt_s, head_m):
    """What `Pump.advance` does, with a given kernel and constants."""
    pump._state, pump._p_in, pump._a_col, pump._h_ad, pump._relief = kernel(
        k, pump._state, dt_s, head_m, pump.oil_flow_m3_s, pump._p_in, pump._a_col, pump._h_ad, pump._relief)


def _values(pump):
    return pump._state + (pump._p_in, pump._a_col, pump._h_ad, pump._relief)


def _assert_same(a, b, where):
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b)):
        assert type(x) is type(y), (where, i, x, y)
        if isinstance(x, float):
            assert x.hex() == y.hex(), (where, i, x, y)  # bitwise (a signed zero too)
        else:
            assert x == y, (where, i, x, y)


@pytest.mark.skipif(not _jit.JIT_ACTIVE, reason="numba not active (not installed or BOOMPUMP_NO_JIT=1)")
@pytest.mark.parametrize("flow_fraction", [None, 0.3])
def test_advance_kernel_compiled_equals_python(flow_fraction):
    params = load_pump()
    q = None if flow_fraction is None else flow_fraction * oil_side.max_oil_flow_m3_s(params)
    jit_pump, py_pump, api_pump = Pump(params, oil_flow_m3_s=q), Pump(params, oil_flow_m3_s=q), \
        Pump(params, oil_flow_m3_s=q)
    kernel = model.advance_kernel
    assert kernel.py_func.__module__ == model.__name__
    for i in range(1500):  # 30 s of 20 ms coupling steps, the head moving between 5 and 35 m
        head = 20.0 + 15.0 * math.sin(0.37 * i * 0.02)
        _drive(kernel, jit_pump._kernel_k, jit_pump, 0.02, head)
        _drive(kernel.py_func, py_pump._k, py_pump, 0.02, head)
        api_pump.advance(0.02, head)
        _assert_same(_values(jit_pump), _values(py_pump), i)
        assert _values(api_pump) == _values(jit_pump)  # Pump.advance is the compiled kernel
    assert py_pump.stroke_count() >= (9 if flow_fraction is None else 3)  # through many changeovers


def test_no_jit_environment_variable_gives_the_python_functions():
    code = ("from boompump.pump import _jit, model; from boompump.coupling import pipe_forces as coupling; import types; "
            "assert not _jit.JIT_ACTIVE; "
            "assert all(isinstance(f, types.FunctionType) for f in (model.advance_kernel, coupling.exchange_kernel, "
            "coupling.path_kernel, coupling.forces_kernel, coupling.xfrc_kernel, coupling.head_kernel))")
    env = dict(os.environ, BOOMPUMP_NO_JIT="1")
    subprocess.run([sys.executable, "-c", code], check=True, env=env)


# ---------------------------------------------------------------------------------------------- coupling
@pytest.fixture(scope="module")
def deflected():
    """A co-simulation after 2 s of the pumping scenario: the boom deflected, the pump running."""
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import load_scenario

    from boompump.cosim.scenario import resolve_pump_file

    # the rigid column's coupling kernels (the compressible line has its own, tests/test_line.py)
    sim = CoSimulation(dataclasses.replace(load_scenario("pumping"), duration_s=2.0,
                                           pump_file=resolve_pump_file("rigid-column", "--pump")))
    res = sim.run(progress=False)
    assert res.status == "complete"
    return sim


def _numpy_exchange(c, pump):
    c._update_path_numpy()
    c._compute_numpy(pump)
    c._write_xfrc_numpy()
    head = max(0.0, float(c._points[:, 1].max() - c._points[0, 1]))
    return head, _outputs(c)


def _outputs(c):
    return {"points": c._points.copy(), "forces": c.forces.forces_n.copy(), "force_points": c.forces.points_m.copy(),
            "pressures": c.forces.pressures_pa.copy(), "xfrc": c.physics.data.xfrc_applied.copy()}


def _assert_close(got, ref):
    # 1e-10 relative to each array's largest entry: a bend between two nearly collinear pieces (a few mN out of
    # 15 kN) is a difference of two unit tangents, where 1 ulp of a segment length (libm hypot in the kernel,
    # numpy's complex abs in PipelineForces) is 2e-10 of that entry.
    for name, r in ref.items():
        np.testing.assert_allclose(got[name], r, rtol=1e-10, atol=1e-10 * np.abs(r).max(), err_msg=name)
    np.testing.assert_array_equal(got["points"], ref["points"])
    np.testing.assert_array_equal(got["force_points"], ref["force_points"])


def test_coupling_kernels_equal_numpy_on_a_deflected_boom(deflected):
    c, pump, d = deflected.coupling, deflected.pump, deflected.physics.data
    jit = c.jit
    try:
        c.jit = False
        head_ref, ref = _numpy_exchange(c, pump)
        # the state is a real test: deflected (bends carry force), pump running, head positive, xfrc nonzero
        m = len(c._points) - 1
        bend = np.hypot(*ref["forces"][m:].T)
        assert bend.max() > 1e3 and head_ref > 1.0 and abs(pump.concrete_velocity_m_s()) > 0.1
        assert np.abs(ref["xfrc"][:, [0, 2, 4]]).max() > 1e3
        assert not np.any(ref["xfrc"][:, [1, 3, 5]])
        c.jit = True
        for garbage in (0.0, 7.0):
            c._points[2:] = garbage
            c.forces.forces_n[:] = garbage
            c.forces.points_m[:] = garbage
            d.xfrc_applied[:, [0, 2, 4]] = garbage
            head = c.exchange(pump)
            assert type(head) is float and head == head_ref
            _assert_close(_outputs(c), ref)
        # the separate methods (the co-simulation loop's calls) give the same
        d.xfrc_applied[:, [0, 2, 4]] = 3.0
        c.update_path()
        h2 = c.head_m()
        c.compute(pump)
        c.write_xfrc()
        assert type(h2) is float and h2 == head_ref
        _assert_close(_outputs(c), ref)
        c.apply(pump)
        _assert_close(_outputs(c), ref)
    finally:
        c.jit = jit


def test_exchange_twice_gives_the_same_xfrc(deflected):
    c, pump, d = deflected.coupling, deflected.pump, deflected.physics.data
    c.exchange(pump)
    once = d.xfrc_applied.copy()
    c.exchange(pump)
    np.testing.assert_array_equal(d.xfrc_applied, once)
    assert np.abs(once).max() > 0


def test_zero_length_segment_falls_back_to_the_general_path(deflected):
    """A repeated point: the kernel refuses it (writing nothing) and `compute` uses PipelineForces' general path."""
    c, pump = deflected.coupling, deflected.pump
    jit = c.jit
    saved = c._points.copy()
    try:
        c._points[5] = c._points[4]
        c.jit = False
        c.compute(pump)
        ref = c.forces.forces_n.copy()
        c.forces.forces_n[:] = 1.0
        from boompump.coupling.pipe_forces import forces_kernel

        assert not forces_kernel(c._kc, c._points, c.forces.forces_n, c.forces.points_m, c.forces.pressures_pa,
                                 1e6, 1.0, 0.0)
        assert np.all(c.forces.forces_n == 1.0)
        c.jit = True
        c.compute(pump)
        np.testing.assert_array_equal(c.forces.forces_n, ref)
    finally:
        c._points[:] = saved
        c.jit = jit


def test_coupling_step_does_not_allocate(deflected):
    """exchange and the loop's four calls (compiled or numpy) keep no growing state and allocate no Python-level
    arrays (what tracemalloc sees; the kernels themselves only write into the buffers they are given)."""
    import tracemalloc

    c, pump = deflected.coupling, deflected.pump

    def step():
        c.exchange(pump)
        c.update_path()
        c.head_m()
        c.compute(pump)
        c.write_xfrc()

    for _ in range(100):
        step()
    tracemalloc.start()
    try:
        step()  # first call under tracing (interpreter caches)
        c0, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for _ in range(3000):
            step()
        c1, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert c1 - c0 < 4000 and peak - c0 < 4000, (c1 - c0, peak - c0)
