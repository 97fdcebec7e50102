"""The pipe crossing over the boom at the joints (issue 16; `boompump.coupling.pipe_spatial`, "The crossover").

Per-link lateral offsets ([pipeline] lateral_offset_m = [y_1, ..., y_n]) and, at a swivel joint where two links'
offsets differ, the lateral run along the pin between two elbows. Checked against truth: a list equal to a scalar is
the scalar bit for bit; the planar boom40 and the centred boom40-spatial MJCF and pipe forces hash as the code before
this change printed them; under a uniform static pressure the pipe's force system is its end thrusts only (the
crossovers add no force and no moment); each link's moment about the world x axis is y times its in-plane vertical
forces, the pin bends split at their two elbows with B = (p + rho v^2) A from the pressure profile; the lateral force
is -rho A dy dv/dt against the compressible line's own pin-point velocity history, differenced here; the numba
kernel equals the numpy reference; pumping, a crossover boom moves its tip sideways where the centred boom does not.
"""

from __future__ import annotations

import hashlib
import math
import tomllib

import mujoco
import numpy as np
import pytest

from boompump import models
from boompump.boom.boomfile import load_boom, parse_boom
from boompump.boom.mjcf import build_spec
from boompump.boom.physics import BoomPhysics
from boompump.coupling.line_forces import LineCoupling, make_pump
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.errors import InputError
from boompump.pump.config import load_pump

#: the line on the side of the box, changing sides at every joint (0.35 m: half the box width plus the clamps)
CROSSING = [0.35, -0.35, 0.35, -0.35, 0.35]
#: the line crossing once, at joint 3 (between links 2 and 3)
ONCE = [0.35, 0.35, -0.35, -0.35, -0.35]


def spatial_boom(lateral_offset_m=0.0, **pipeline):
    data = tomllib.loads(models.path("boom40-spatial.toml").read_text())
    data["pipeline"]["lateral_offset_m"] = lateral_offset_m
    data["pipeline"].update(pipeline)
    return parse_boom(data)


def _write(c, p_in=60e5, v=0.6, a=2.0, slew_rad=0.0):
    """Path, rigid-column forces for a fixed concrete state and xfrc_applied (copy) at ``slew_rad``."""
    physics = c.physics
    m, d = physics.model, physics.data
    d.qpos[m.jnt_qposadr[m.dof_jntid[physics.slew_dof]]] = slew_rad
    mujoco.mj_forward(m, d)
    c.update_path()
    c.forces.update(c._groups, p_in, v, a)
    c._cross_acc.fill(a)  # the rigid column's acceleration at every crossover (what `compute` sets)
    c.write_xfrc()
    return d.xfrc_applied.copy()


# ---------------------------------------------------------------------------------------------- input and identity
@pytest.mark.parametrize("value, message", [
    ([0.35, -0.35], r"^pipeline\.lateral_offset_m: must be a number in \[-5.0, 5.0\] or a list of 5 such numbers "
                    r"\(one per link\), got a list of 2$"),
    ([0.35, -0.35, 0.35, 9.0, 0.0], r"^pipeline\.lateral_offset_m: must be a number in .*, got \[0.35, -0.35"),
    ([0.35, -0.35, "a", 0.35, 0.0], r"^pipeline\.lateral_offset_m: must be a number in"),
    ([0.35, -0.35, True, 0.35, 0.0], r"^pipeline\.lateral_offset_m: must be a number in"),
    ("0.35", r"^pipeline\.lateral_offset_m: must be a number in"),
])
def test_bad_offsets_are_one_line_errors_naming_the_field(value, message):
    with pytest.raises(InputError, match=message) as err:
        spatial_boom(value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("pipeline", [{"joint_crossing": "chord"}, {"offset_m": 0.0}])
def test_a_crossover_needs_the_swivel_crossing(pipeline):
    with pytest.raises(InputError, match=r'^pipeline\.lateral_offset_m: offsets that differ between links'):
        spatial_boom(CROSSING, **pipeline)
    spatial_boom(0.35, **pipeline)  # one offset for all links: no crossover, allowed as before


def test_a_list_equal_to_a_scalar_is_the_scalar_bit_for_bit():
    one, per_link = spatial_boom(0.35), spatial_boom([0.35] * 5)
    assert build_spec(one).to_xml() == build_spec(per_link).to_xml()
    for cfg in ("long-span", "m-fold"):
        c1 = PipeCoupling(BoomPhysics(one, cfg), load_pump())
        c2 = PipeCoupling(BoomPhysics(per_link, cfg), load_pump())
        assert c1._n_cross == c2._n_cross == 0
        for jit in (True, False):
            c1.jit = c2.jit = jit
            assert _write(c1, slew_rad=0.3).tobytes() == _write(c2, slew_rad=0.3).tobytes()


#: sha256 of boom40's and the centred boom40-spatial's MJCF and pipe forces (long-span, m-fold; kernels and numpy), as
#: this test's hashing printed them on the code before per-link offsets (d5340f2, x86-64, mujoco 4.0.1), the same with
#: numba and with BOOMPUMP_NO_JIT=1. A deliberate change of the planar model must update them and say why.
HASHES = {"boom40": "5f04d106c9cc1d1058ee4aee158b03bcb3d088ab51a838dc7fc271136552cd52",
          "boom40-spatial": "cdacc9a91cadf6d9102d811c0ffc504c86c26ed3d68dafb5e006e2a1945ad044"}


@pytest.mark.parametrize("name", ["boom40", "boom40-spatial"])
def test_the_planar_and_the_centred_boom_are_unchanged(name):
    boom = load_boom(models.path(name + ".toml"))
    h = hashlib.sha256(build_spec(boom).to_xml().encode())
    for cfg in ("long-span", "m-fold"):
        c = PipeCoupling(BoomPhysics(boom, cfg), load_pump())
        for jit in (True, False):
            c.jit = jit
            c.update_path()
            c.forces.update(c._groups, 60e5, 0.6, 2.0)
            c.write_xfrc()
            h.update(c.physics.data.xfrc_applied.tobytes())
    assert h.hexdigest() == HASHES[name]


def test_the_shipped_crossover_boom_is_boom40_spatial_with_the_line_on_the_side():
    spatial = tomllib.loads(models.path("boom40-spatial.toml").read_text())
    crossover = tomllib.loads(models.path("boom40-crossover.toml").read_text())
    assert crossover["pipeline"].pop("lateral_offset_m") == CROSSING
    for d in (spatial, crossover):
        d.pop("name"), d.pop("description"), d["pipeline"].pop("lateral_offset_m", None)
    assert crossover == spatial
    boom = load_boom(models.path("boom40-crossover.toml"))
    assert boom.spatial.crosses_over and boom.spatial.lateral_offset_m is None


# ---------------------------------------------------------------------------------------------- the force system
def _on_boom(c):
    return np.isin(np.arange(c.physics.model.nbody), c.piece_bodies)


def _resultant(c, xf, bodies):
    """Total force and moment about the world origin of xfrc_applied on ``bodies`` (mask)."""
    d = c.physics.data
    F = xf[bodies, :3]
    return F.sum(axis=0), (np.cross(d.xipos[bodies], F) + xf[bodies, 3:]).sum(axis=0)


@pytest.mark.parametrize("cfg", ["long-span", "m-fold"])
@pytest.mark.parametrize("offsets", [CROSSING, ONCE], ids=["crossing", "once"])
def test_under_a_uniform_static_pressure_the_crossovers_add_no_force_and_no_moment(cfg, offsets):
    """v = a = 0: no friction, every bend B (t_in - t_out) with one B = p A. Every leg's two thrusts then act on the
    leg's own line, so the boom feels only the thrusts where the pipe enters (link 1's first pipe point, along the
    riser's last leg) and leaves (the outlet, along the last leg): F = B (t_1 - t_e), M = w_2 x B t_1 - w_e x B t_e."""
    c = PipeCoupling(BoomPhysics(spatial_boom(offsets), cfg), load_pump())
    assert c._n_cross == np.count_nonzero(np.diff(offsets))
    for jit in (True, False):
        c.jit = jit
        xf = _write(c, p_in=60e5, v=0.0, a=0.0, slew_rad=math.radians(25.0))
        p = c.forces.pressures_pa
        assert np.ptp(p) <= 1e-9 * p.max()  # uniform
        B = p[0] * c.pump_params.pipe_area_m2
        ex, ez = c.plane_axes()
        pts, w = c._points, c._world

        def tangent(a, b):
            t = pts[b] - pts[a]
            t = t / np.hypot(*t)
            return t[0] * ex + t[1] * ez

        P = len(pts)
        t1, te = tangent(1, 2), tangent(P - 2, P - 1)
        F, M = _resultant(c, xf, _on_boom(c))
        scale = B * 40.0
        np.testing.assert_allclose(F, B * (t1 - te), rtol=0, atol=1e-9 * B)
        np.testing.assert_allclose(M, np.cross(w[2], B * t1) - np.cross(w[P - 2], B * te), rtol=0, atol=1e-9 * scale)
        # unsplit, the pin bends would be off by the couples B dy e x t_up: 51 kN m at one crossover (ONCE), 12 N m
        # summed over CROSSING's four in long-span (alternating, they nearly cancel; the per-link test sees each)


def test_each_link_is_twisted_by_its_own_offset_times_its_vertical_forces():
    """At slew 0 (the boom in the world x-z plane), no acceleration (no lateral force): the moment about the world x
    axis of the pipe forces on link i is sum y F_z over its forces, y = y_i for its segments and bends, y_1 / 2 for the
    riser's last leg (from the turret's centre line at the joint-0 pin up to y_1), and at the pin ending link i the
    bend's two elbows y_i B t_in,z - y_i+1 B t_out,z with B = (p + rho v^2) A from the pressure profile."""
    c = PipeCoupling(BoomPhysics(spatial_boom(CROSSING), "long-span"), load_pump())
    pp = c.pump_params
    v = 0.6
    for jit in (True, False):
        c.jit = jit
        xf = _write(c, p_in=60e5, v=v, a=0.0)
        f = c.forces.forces_n
        pts = c._points
        P = len(pts)
        n_seg = P - 1
        layout = c.pipe_layout()
        link_of = layout["point_link"]
        y = np.array([CROSSING[i] if i >= 0 else 0.0 for i in link_of])
        pins = set(c._pins)
        d = c.physics.data
        bodies_of = [np.isin(np.arange(c.physics.model.nbody),
                             [b for b in c.piece_bodies if c.physics.model.body(b).name.startswith(f"link{i + 1}_")])
                     for i in range(5)]
        want = np.zeros(5)
        for j, b in enumerate(c.force_body):
            if b not in c.piece_bodies:
                continue
            if j < n_seg:  # segment j: from point j to j + 1, on point j + 1's link
                i = link_of[j + 1]
                yj = 0.5 * CROSSING[0] if j == 1 else CROSSING[i]
                want[i] += yj * f[j, 1]
            else:
                q = j - n_seg + 1
                i = link_of[q]
                if q in pins:
                    t_in = (pts[q] - pts[q - 1]) / np.hypot(*(pts[q] - pts[q - 1]))
                    t_out = (pts[q + 1] - pts[q]) / np.hypot(*(pts[q + 1] - pts[q]))
                    B = (c.forces.pressures_pa[q] + pp.concrete_density_kg_m3 * v * v) * pp.pipe_area_m2
                    np.testing.assert_allclose(f[j], B * (t_in - t_out), rtol=1e-12, atol=1e-6)
                    want[i] += y[q] * B * t_in[1] - CROSSING[i + 1] * B * t_out[1]
                else:
                    want[i] += y[q] * f[j, 1]
        for i in range(5):
            on = bodies_of[i]
            mx = np.sum(d.xipos[on, 1] * xf[on, 2] - d.xipos[on, 2] * xf[on, 1] + xf[on, 3])
            assert mx == pytest.approx(want[i], rel=1e-9, abs=1e-6), (i, mx, want[i])
        assert np.abs(want).min() > 1e3


def test_the_crossover_kernel_equals_the_numpy_reference():
    c = PipeCoupling(BoomPhysics(spatial_boom(CROSSING), "m-fold"), load_pump())
    out = []
    for jit in (True, False):
        c.jit = jit
        out.append(_write(c, slew_rad=math.radians(-40.0)))
    scale = np.abs(out[1]).max()
    assert scale > 1e4
    np.testing.assert_allclose(out[0], out[1], rtol=0, atol=1e-12 * scale)


def test_the_lateral_force_is_the_run_column_momentum_change_of_the_line():
    """The compressible line pumping on the crossover boom's path (the boom held): each coupling step the lateral force
    on every crossover's pin is -rho A dy dv/dt, dv/dt the line's velocity at the pin point differenced over the step
    (here from the recorded history, np.diff), and xfrc_applied carries exactly it along the pin."""
    physics = BoomPhysics(spatial_boom(CROSSING), "long-span")
    c = LineCoupling(physics, load_pump())
    c.force_blocks = 4
    pump = make_pump(c, stroke_frequency_hz=0.45)
    mujoco.mj_forward(physics.model, physics.data)
    c.update_path()
    c.start(pump)
    head = c.head_m()
    Tc, n = 0.02, 150
    v = np.zeros((n + 1, c._n_cross))
    v[0] = c.line.velocities_m_s[c._cross_q]
    lateral = np.zeros((n, c._n_cross))
    xf_lat = np.zeros((n, c._n_cross))
    for k in range(n):
        c.advance_pump(pump, Tc, head)
        v[k + 1] = c.line.velocities_m_s[c._cross_q]
        lateral[k] = c.crossover_forces_n
        for j in range(c.force_blocks):  # the step's lateral force is held over all its blocks
            c.hold_block(j)
            with_it = physics.data.xfrc_applied.copy()
            acc = c._cross_acc.copy()
            c._cross_acc[:] = 0.0
            c.write_xfrc()
            diff = with_it - physics.data.xfrc_applied
            c._cross_acc[:] = acc
            for m_, b in enumerate(c._cross_body):
                e = physics.data.xmat[b].reshape(3, 3)[:, 1]
                np.testing.assert_allclose(diff[b, :3], lateral[k, m_] * e, rtol=1e-12, atol=1e-9)
            xf_lat[k] = [diff[b, :3] @ physics.data.xmat[b].reshape(3, 3)[:, 1] for b in c._cross_body]
    pp = c.pump_params
    want = -pp.concrete_density_kg_m3 * pp.pipe_area_m2 * c._cross_dy * np.diff(v, axis=0) / Tc
    assert np.abs(want).max() > 10.0  # N: the stroke's changeover accelerates the column
    np.testing.assert_allclose(lateral, want, rtol=1e-12, atol=1e-9 * np.abs(want).max())
    np.testing.assert_allclose(xf_lat, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_the_rigid_column_pushes_the_pins_by_its_acceleration():
    """Rigid column: the lateral force is -rho A dy a, a the pump's column acceleration (its last internal step's),
    for each force block; its impulse is the column's momentum change in the runs: integrated (trapezoidal, 1 ms
    samples) over 6 s of pumping with changeovers in them, -rho A dy (v(t) - v(0)) within 1.5 % of its range
    (measured 1.1 %; 4.5 % at 5 ms samples, 0.64 % at 0.5 ms: the pump's a converges with the sample interval)."""
    physics = BoomPhysics(spatial_boom(CROSSING), "long-span")
    c = PipeCoupling(physics, load_pump().replace(line_model="rigid"))
    pump = make_pump(c, stroke_frequency_hz=0.45)
    mujoco.mj_forward(physics.model, physics.data)
    c.update_path()
    head = c.head_m()
    pp = c.pump_params
    rho_a = pp.concrete_density_kg_m3 * pp.pipe_area_m2
    dt, n = 0.001, 6000
    v, F = np.zeros(n + 1), np.zeros((n + 1, c._n_cross))
    c.compute(pump)
    v[0], F[0] = pump.concrete_velocity_m_s(), c.crossover_forces_n
    for k in range(1, n + 1):
        c.advance_pump(pump, dt, head)
        c.compute(pump)
        v[k] = pump.concrete_velocity_m_s()
        F[k] = c.crossover_forces_n
        assert F[k] == pytest.approx(-rho_a * c._cross_dy * pump.concrete_acceleration_m_s2(), rel=1e-12)
    impulse = np.concatenate([np.zeros((1, c._n_cross)), np.cumsum(0.5 * (F[1:] + F[:-1]) * dt, axis=0)])
    want = -rho_a * np.outer(v - v[0], c._cross_dy)
    scale = np.ptp(want)
    assert scale > 50.0  # N s: the column's speed swings by ~3 m/s at each changeover
    np.testing.assert_allclose(impulse, want, rtol=0, atol=0.015 * scale)
    # the blocks: each holds the acceleration at its own end
    c.force_blocks = 4
    c.advance_pump(pump, 0.02, head)
    c.compute(pump)
    first = c.crossover_forces_n.copy()
    c.hold_block(3)
    np.testing.assert_allclose(first, -pp.concrete_density_kg_m3 * pp.pipe_area_m2 * c._blocks_acc[0] * c._cross_dy)
    np.testing.assert_allclose(c.crossover_forces_n,
                               -pp.concrete_density_kg_m3 * pp.pipe_area_m2 * pump.concrete_acceleration_m_s2()
                               * c._cross_dy)


def test_describe_gives_each_links_offset():
    from boompump.boom.describe import describe

    boom = load_boom(models.path("boom40-crossover.toml"))
    out = describe(boom, boom.configurations["long-span"])
    assert [link["pipe_lateral_offset_m"] for link in out["links"]] == CROSSING
    assert out["pipeline_lateral_offset_m"] is None  # no common value: the per-link ones say it
    out = describe(spatial_boom(0.35), boom.configurations["long-span"])
    assert [link["pipe_lateral_offset_m"] for link in out["links"]] == [0.35] * 5
    assert out["pipeline_lateral_offset_m"] == 0.35


@pytest.mark.slow
def test_pumping_moves_the_crossover_boom_sideways():
    """boom40-crossover's line in long-span pumping at 0.45 Hz for 30 s (the tip's lateral acceleration over the last
    20 s): the centred boom (boom40-spatial) has no lateral response at all, the crossover boom's RMS is 1.71 m/s2
    (tip lateral motion 39 mm peak to peak), of which the runs' lateral force F_y accounts for a fifth (1.34 m/s2,
    31 mm, without it: the links' torsion alone)."""
    from boompump.cosim.scenario import parse_scenario
    from boompump.cosim.simulation import CoSimulation

    base = ('boom = "boom40-spatial"\nconfig = "long-span"\nduration_s = 30.0\n[pump]\nstroke_frequency_hz = 0.45\n'
            'ramp_s = 5.0\n')
    rms = {}
    for name, boom, run_force in [("centred", spatial_boom(0.0), True),
                                  ("crossover", load_boom(models.path("boom40-crossover.toml")), True),
                                  ("no run force", load_boom(models.path("boom40-crossover.toml")), False)]:
        sim = CoSimulation(parse_scenario(tomllib.loads(base), source=base), boom=boom)
        if not run_force:
            sim.coupling._rho_area = 0.0
        res = sim.run(progress=False)
        assert res.status == "complete"
        t = np.asarray(res.time_s)
        lat = np.asarray(res.signals["tip5_lateral_acceleration"])[t > 10.0]
        rms[name] = float(np.sqrt(np.mean(lat**2)))
    assert rms["centred"] == 0.0, rms  # the symmetric boom: exactly nothing sideways
    assert rms["crossover"] > 1.0, rms  # m/s2
    assert rms["crossover"] > 1.1 * rms["no run force"], rms


@pytest.mark.parametrize("offsets, zero_by_symmetry", [(0.0, True), ([0.0] * 5, True), (CROSSING, False),
                                                        ([0.0, 0.0, 0.35, 0.0, 0.0], False)])
def test_the_sweeps_lateral_note_says_symmetry_only_for_a_centred_line(offsets, zero_by_symmetry):
    """`maps.lateral_note` on a stand-in sweep whose lateral response is zero or not: "symmetric" only when every
    link's offset is 0; sweep.nc's attribute is the common offset or the per-link list."""
    from types import SimpleNamespace

    from boompump.studies.sweep import maps
    from boompump.studies.sweep.spec import Configuration, SweepSpec

    import re

    text, n = re.subn(r"(?m)^lateral_offset_m = [-0-9.]+", f"lateral_offset_m = {offsets!r}",
                      models.path("boom40-spatial.toml").read_text())
    assert n == 1
    spec = SweepSpec(boom_path="boom40-spatial.toml", configurations=(Configuration("long-span", (0.0,) * 5),),
                     frequencies_hz=(0.4, 0.5), boom_source=text, planar=False)
    want_attr = offsets if isinstance(offsets, float) else (offsets[0] if len(set(offsets)) == 1 else offsets)
    assert maps._lateral_offset_m(spec) == want_attr
    for lat, zero in ((np.zeros((1, 2)), True), (np.array([[0.5, 1.0]]), False)):
        results = SimpleNamespace(spec=spec, values={"tip5_lateral_acceleration_rms": lat,
                                                     "tip5_acceleration_rms": np.ones((1, 2))})
        note = maps.lateral_note(results)
        assert note.startswith("zero to round-off") == zero, note
        assert ("symmetric" in note) == (zero and zero_by_symmetry), note
        assert "lateral_offset_m = " in note or not zero, note


# ---------------------------------------------------------------------------------------------- the linear engine
@pytest.mark.parametrize("cfg, slew_deg", [("long-span", 0.0), ("m-fold", 25.0)])
def test_the_linear_engines_force_patterns_carry_the_elbow_split_and_the_run_force(cfg, slew_deg):
    """`linear_response.pattern_generalised_forces` on boom40-crossover against the force system built here from the
    docstring through MuJoCo's point Jacobians (mj_jac): every pattern force in the turret's plane at its 3-D point
    (segments at the middle of their chord, the up legs at the outboard offset y_i+1), the pin bends split into
    B t_in at the pin (y_i) and -B t_out at y_i+1 (B = F . d / d . d), and the run's lateral force
    -rho A dy a along the pin, a the rigid column's acceleration: the pressure gradient is the friction gradient plus
    rho a, so per unit friction gradient a = -1/rho, per unit gradient +1/rho. Agree to 1e-10 of each column; the
    patterns with the up legs placed but neither the split nor the run force (what the linear engine had) are off by
    41-87 % of each column's largest generalised force in long-span, 1.7-3.9 % in m-fold (measured)."""
    from boompump.coupling.linear_response import force_patterns, generalised_force_matrix, pattern_generalised_forces

    physics = BoomPhysics(load_boom(models.path("boom40-crossover.toml")), cfg)
    physics.set_slew(math.radians(slew_deg))
    m, d = physics.model, physics.data
    c = PipeCoupling(physics, load_pump())
    got = pattern_generalised_forces(physics, c)  # (nv, 3)
    mujoco.mj_forward(m, d)
    c.update_path()
    pattern = force_patterns(c)
    ex, ez = c.plane_axes()
    w, pts = c._world, c._points
    P = len(pts)
    n_seg = P - 1
    link = c.pipe_layout()["point_link"]  # a pin point is on its inboard link
    pin_dy = {q: CROSSING[link[q] + 1] - CROSSING[link[q]] for q in c._pins}
    crossings = {q: dy for q, dy in pin_dy.items() if dy != 0.0}
    assert len(crossings) == 4
    area, rho = c.pump_params.pipe_area_m2, c.pump_params.concrete_density_kg_m3
    want = np.zeros((m.nv, 3))
    jacp = np.zeros((3, m.nv))

    def push(force, point, body, j):
        mujoco.mj_jac(m, d, jacp, None, point, body)
        want[:, j] += jacp.T @ force

    for j in range(3):
        for r, b in enumerate(c.force_body):
            if b not in c.piece_bodies:
                continue
            f = pattern[j, r, 0] * ex + pattern[j, r, 1] * ez
            if r < n_seg:  # segment r: from point r to r + 1
                a_pt = w[r]
                if r in crossings:  # the up leg from the pin: at the outboard offset (its pin end moved by dy e)
                    e = d.xmat[c.force_body[n_seg + r - 1]].reshape(3, 3)[:, 1]
                    a_pt = w[r] + crossings[r] * e
                push(f, 0.5 * (a_pt + w[r + 1]), int(b), j)
                continue
            q = r - n_seg + 1
            if q not in crossings:
                push(f, w[q], int(b), j)
                continue
            e = d.xmat[b].reshape(3, 3)[:, 1]  # the pin's axis: the inboard piece's y axis
            t_in, t_out = pts[q] - pts[q - 1], pts[q + 1] - pts[q]
            t_in, t_out = t_in / np.hypot(*t_in), t_out / np.hypot(*t_out)
            dd = t_in - t_out
            B = (pattern[j, r] @ dd) / (dd @ dd)
            push(B * (t_in[0] * ex + t_in[1] * ez), w[q], int(b), j)
            push(-B * (t_out[0] * ex + t_out[1] * ez), w[q] + crossings[q] * e, int(b), j)
            acc = (-1.0 / rho, 0.0, 1.0 / rho)[j]
            push(-rho * area * crossings[q] * acc * e, w[q], int(b), j)
    scale = np.abs(want).max(axis=0)  # per unit signal (Pa/m, Pa, Pa/m)
    assert np.all(scale > 0.0)
    np.testing.assert_allclose(got / scale, want / scale, rtol=0, atol=1e-10)
    before = generalised_force_matrix(physics, c) @ pattern.reshape(3, -1).T  # the up legs placed, nothing else
    assert np.all(np.abs(before - want).max(axis=0) > 0.01 * scale)


@pytest.mark.parametrize("engine", ["linear", "time"])
def test_the_lateral_note_of_a_crossover_sweep_is_the_same_for_both_engines(engine):
    """Both engines have the crossovers' elbow split and lateral run force: the note names them for either, and no
    longer says the linear engine lacks them."""
    from types import SimpleNamespace

    from boompump.studies.sweep import maps
    from boompump.studies.sweep.spec import Configuration, SweepSpec

    spec = SweepSpec(boom_path="boom40-crossover.toml", configurations=(Configuration("long-span", (0.0,) * 5),),
                     frequencies_hz=(0.4, 0.5), boom_source=models.path("boom40-crossover.toml").read_text(),
                     planar=False, engine=engine)
    results = SimpleNamespace(spec=spec, values={"tip5_lateral_acceleration_rms": np.array([[0.5, 1.0]]),
                                                 "tip5_acceleration_rms": np.ones((1, 2))})
    note = maps.lateral_note(results)
    assert note.startswith("largest RMS 1 m/s2 at long-span 0.5 Hz"), note
    assert note.endswith("twists the links and its crossovers push the pins sideways)"), note
    assert "linear engine" not in note


@pytest.mark.parametrize("boom", ["boom40", "centred", "uniform"])
def test_without_a_crossover_the_linear_engines_mapping_is_the_point_jacobians_bit_for_bit(boom):
    """Where no joint crosses over, `pattern_generalised_forces` is the point-Jacobian mapping it always was, bit for
    bit (the sweep's points of boom40-spatial centred and 0.35 m aside, three poses x 31 frequencies, byte-identical
    before and after the crossovers entered the linear engine); and the co-simulation's own xfrc_applied of each
    pattern (`pattern_xfrc`, what a crossover boom's mapping uses) gives the same generalised forces through
    mj_applyFT to 1e-12: the two routes are one model where both apply."""
    from boompump.coupling.linear_response import (force_patterns, generalised_force_matrix,
                                                   pattern_generalised_forces, pattern_xfrc)

    b = load_boom(models.path("boom40.toml")) if boom == "boom40" else spatial_boom(0.0 if boom == "centred" else 0.35)
    physics = BoomPhysics(b, "m-fold")
    if not b.planar:
        physics.set_slew(math.radians(25.0))
    m, d = physics.model, physics.data
    c = PipeCoupling(physics, load_pump())
    assert c._n_cross == 0
    got = pattern_generalised_forces(physics, c)
    assert got.tobytes() == (generalised_force_matrix(physics, c) @ force_patterns(c).reshape(3, -1).T).tobytes()
    pattern = force_patterns(c)
    via_xfrc = np.zeros((3, m.nv))
    xf0 = d.xfrc_applied.copy()
    with pattern_xfrc(c) as write:
        for j in range(3):
            write(pattern, j)
            for body in range(m.nbody):
                x = d.xfrc_applied[body]
                mujoco.mj_applyFT(m, d, x[:3].copy(), x[3:].copy(), d.xipos[body].copy(), body, via_xfrc[j])
    assert d.xfrc_applied.tobytes() == xf0.tobytes()  # restored
    scale = np.abs(got).max(axis=0)
    np.testing.assert_allclose(via_xfrc.T / scale, got / scale, rtol=0, atol=1e-12)
