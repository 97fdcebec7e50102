"""`CompressibleLine`: the concrete column from the S-valve outlet to the hose exit as 1-D compressible flow.

Build it once on a pipe path (the `PipelineForces` layout: a list, one entry per link, of (n_i, 2) arrays of
(x, z) points in flow order), then call `advance(dt, inlet_velocity)` (or `advance_pressure(dt, inlet_pressure)`)
every step; it returns ``(forces_n, points_m, link_index)`` in the layout and sign conventions of
`PipelineForces.update` (the force of the concrete on the pipe, N, world frame: the N-1 segments at their
midpoints, then the N-2 bends at the interior points), and updates the pressure, velocity and volume flow at
every pipe point (``pressures_pa``, ``velocities_m_s``, ``flows_m3_s``), the inlet pressure and the cell state.
Nothing is allocated per step: every result lives in a buffer made here (read the arrays, do not keep them:
they are rewritten by the next step).

Forces (see `boompump.pump.line` for the derivation):
- segment k (points k -> k+1, unit tangent t, arc [s_k, s_k+1]): the wall shear A int f(v(s)) ds t, f the
  friction gradient of each face's control volume. By the discrete momentum equation of each face this is
  [(P_k - P_k+1) A - (momentum change) - M g t_z] t, eq. (10) as `PipelineForces` evaluates it for a rigid column;
- bend at an interior point: (P + rho v^2) A (t_in - t_out) with the local P, rho, v;
- ``hydrostatic=False`` (the co-simulation's choice: the boom carries the concrete as mass) takes the pressure
  of the full column at rest out of the bends' P: p_rest(z) hydrostatic from the outlet pressure with the
  compressed density rho(p) (p_out + rho0 g (z_out - z) to the concrete's compression); the segments carry no
  weight either way. A column at rest then puts no force on the pipe.
"""

from __future__ import annotations

import numpy as np

from boompump.errors import InputError
from boompump.pump import concrete_side
from boompump.pump._jit import JIT_ACTIVE
from boompump.pump.line import kernel as K
from boompump.pump.line.material import (LineProperties, compressibility, content_for_pressure, volume_ratio,
                                         wave_speed)


class CompressibleLine:
    """The compressible concrete line on a pipe path (module docstring); ``params`` a `PumpParameters` (density at
    atmospheric pressure, pipe diameter, friction law, gravity, atmospheric pressure), ``properties`` a
    `LineProperties` (air, concrete and wall moduli, cells, outlet pressure). The grid's length is the initial
    path's; later paths are mapped onto it by arc-length fraction (the pipe does not stretch)."""

    def __init__(self, path_points_m: list[np.ndarray], params, properties: LineProperties | None = None,
                 hydrostatic: bool = True):
        props = LineProperties() if properties is None else properties
        arrays = [np.asarray(a, dtype=float).reshape(-1, 2) for a in path_points_m]
        counts = [len(a) for a in arrays]
        if any(c < 1 for c in counts) or sum(counts) < 2:
            raise InputError("pipe path needs at least two points in total and at least one per link")
        self.params, self.properties, self.hydrostatic = params, props, bool(hydrostatic)
        npt = sum(counts)
        self.n_points = npt
        self._pts = np.zeros((npt, 2))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self._link_views = [self._pts[i:i + c] for i, c in zip(starts, counts)]
        for view, a in zip(self._link_views, arrays):
            np.copyto(view, a)
        length = float(np.hypot(*np.diff(self._pts, axis=0).T).sum())
        if not length > 0.0:
            raise InputError("pipe path has zero length")
        n = props.cells
        self.n_cells = n
        self.length_m = length
        self.cell_length_m = length / n
        self._area = params.pipe_area_m2
        self._wall = props.wall_compliance_1_pa(params.pipe_diameter_m)
        self._rho0 = params.concrete_density_kg_m3
        self._patm = params.atmospheric_pressure_pa
        self._pfloor = props.vapour_pressure_abs_pa - self._patm
        pout = props.outlet_pressure_pa
        kc = np.zeros(K.N_KC)
        kc[K.DS], kc[K.AREA], kc[K.RHO0] = self.cell_length_m, self._area, self._rho0
        kc[K.ALPHA], kc[K.KM], kc[K.WALL] = props.air_fraction, props.matrix_bulk_modulus_pa, self._wall
        kc[K.PATM], kc[K.PFLOOR], kc[K.GRAV] = self._patm, self._pfloor, params.gravity_m_s2
        kc[K.K1], kc[K.K2], kc[K.VEPS] = params.friction_k1_pa_m, params.friction_k2_pa_s_m2, \
            params.yield_regularisation_m_s
        kc[K.COURANT], kc[K.POUT], kc[K.LEN0] = props.courant, pout, length
        kc[K.MU_OUT] = self._linear_density(pout)
        kc[K.HYDRO] = 1.0 if self.hydrostatic else 0.0
        kc[K.CL], kc[K.CQ] = props.viscosity_linear, props.viscosity_quadratic
        kc[K.KS] = props.static_yield_gradient_pa_m
        self._kc = kc
        self._st = np.zeros((K.N_ST, n + 1))
        self._sc = np.zeros(K.N_SC)
        self._gp = np.zeros((npt, K.N_GP))
        self._op = np.zeros((3, npt))
        m = npt - 1
        k = m + max(npt - 2, 0)
        self.forces_n = np.zeros((k, 2))
        self.points_m = np.zeros((k, 2))
        owner = np.repeat(np.arange(len(counts)), counts)
        self.link_index = np.concatenate([owner[1:], owner[1:-1]]).astype(np.int64)
        # Views (read-only by convention): per pipe point, per cell, per face.
        self.pressures_pa = self._op[K.OP_P]
        self.velocities_m_s = self._op[K.OP_V]
        self.flows_m3_s = self._op[K.OP_Q]
        self.cell_masses_kg = self._st[K.M, :n]
        self.cell_pressures_pa = self._st[K.P, :n]
        self.face_velocities_m_s = self._st[K.V]
        self.cell_elevations_m = self._st[K.ZC, :n]
        self.cell_centres_m = (np.arange(n) + 0.5) * self.cell_length_m  # arc positions on the grid
        self.face_friction_pa_m = self._st[K.FR]
        self._geometry()
        self.reset()

    # ------------------------------------------------------------------ material
    def _linear_density(self, p: float) -> float:
        """Mass per metre of full pipe at gauge p, kg/m."""
        pr = self.properties
        return self._rho0 * float(content_for_pressure(float(p), self._area, pr.air_fraction,
                                                       pr.matrix_bulk_modulus_pa, self._wall, self._patm))

    def wave_speed_m_s(self, pressure_pa: float) -> float:
        """c(p) of this line's concrete and wall, m/s."""
        pr = self.properties
        return float(wave_speed(float(pressure_pa), self._rho0, pr.air_fraction, pr.matrix_bulk_modulus_pa,
                                self._wall, self._patm))

    def effective_bulk_modulus_pa(self, pressure_pa: float) -> float:
        """K_eff(p) of this line (concrete with air, and the wall), Pa."""
        pr = self.properties
        return 1.0 / float(compressibility(float(pressure_pa), pr.air_fraction, pr.matrix_bulk_modulus_pa,
                                           self._wall, self._patm))

    def density_kg_m3(self, pressure_pa: float) -> float:
        """rho(p) of this line's concrete, kg/m3."""
        pr = self.properties
        return self._rho0 / float(volume_ratio(float(pressure_pa), pr.air_fraction, pr.matrix_bulk_modulus_pa,
                                               self._patm))

    # ------------------------------------------------------------------ geometry and state
    def _geometry(self) -> None:
        total = K.geometry_kernel(self._kc, self._st, self._sc, self._gp, self.points_m, self._pts)
        if not total > 0.0:
            raise InputError("pipe path has zero length")

    def set_path(self, path_points_m: list[np.ndarray]) -> None:
        """A new pipe path (same points per link as at construction), used from the next step on."""
        if len(path_points_m) != len(self._link_views):
            raise InputError(f"pipe path needs {len(self._link_views)} links, got {len(path_points_m)}")
        for view, a in zip(self._link_views, path_points_m):
            np.copyto(view, a)
        self._geometry()

    def set_path_points(self, points_m: np.ndarray) -> None:
        """A new pipe path as one (n_points, 2) array in flow order (the points of all links, as at construction),
        used from the next step on: `set_path` without the per-link lists (one copy; for a caller that keeps the
        path in one array, such as the co-simulation's coupling)."""
        np.copyto(self._pts, points_m)
        self._geometry()

    def reset(self, velocity_m_s: float = 0.0, pressure_pa=None) -> None:
        """Restart at time 0. ``pressure_pa`` None: the steady state of this inlet velocity (at 0: the column at
        rest, hydrostatic, full pipe); else the cells' pressures (scalar or (n,)) with every face at
        ``velocity_m_s``. The boundary mass counters are zeroed."""
        n, st = self.n_cells, self._st
        v = float(velocity_m_s)
        if pressure_pa is None:
            p = self._steady_pressures(v)
            st[K.V, :] = self._steady_velocities(v, p)
        else:
            p = np.broadcast_to(np.asarray(pressure_pa, dtype=float), (n,))
            st[K.V, :] = v
        p = np.maximum(p, self._pfloor)
        ds = self.cell_length_m
        st[K.P, :n] = p
        st[K.M, :n] = [self._linear_density(x) * ds for x in p]
        self._sc[:] = 0.0
        self._sc[K.LAM] = 1.0
        self._geometry()
        self._sc[K.VIN] = v
        K.step_kernel(self._kc, st, self._sc, self._gp, self._op, self.forces_n, 0.0, 0, v, True, False)

    def _steady_velocities(self, v_in: float, p: np.ndarray) -> np.ndarray:
        """Face velocities of a uniform mass flux mu(p_0) v_in with the kernel's upwind fluxes."""
        n = self.n_cells
        mu = np.array([self._linear_density(x) for x in p])
        mdot = mu[0] * v_in
        out = np.empty(n + 1)
        out[0] = v_in
        for j in range(1, n):
            out[j] = mdot / (mu[j - 1] if v_in > 0.0 else mu[j])
        mu_out = self._kc[K.MU_OUT]
        out[n] = mdot / (min(mu_out, mu[n - 1]) if v_in > 0.0 else mu_out)
        return out

    def _steady_pressures(self, v_in: float) -> np.ndarray:
        """Cell pressures of the steady flow (friction and gravity), marched from the outlet; fixed-point. Never below
        the vapour pressure: upstream of a void the march restarts from it (the rest state of a line whose top lies
        far above its outlet: the riser's column stands on the pump, the top holds a void)."""
        n, ds, st = self.n_cells, self.cell_length_m, self._st
        pr, kc = self.params, self._kc
        f = concrete_side.friction_gradient_pa_m
        k1, k2, veps, g = pr.friction_k1_pa_m, pr.friction_k2_pa_s_m2, pr.yield_regularisation_m_s, pr.gravity_m_s2
        pout, mu_out, area, wall = kc[K.POUT], kc[K.MU_OUT], self._area, self._wall
        p = np.full(n, pout)
        for _ in range(6):
            mdot = self._linear_density(p[0]) * v_in
            for it in range(4):
                mu_c = self._linear_density(p[n - 1])
                v = mdot / (min(mu_out, mu_c) if v_in > 0.0 else mu_out)
                rho_f = mu_c / (area * (1.0 + 0.5 * (p[n - 1] + pout) * wall))
                p[n - 1] = max(pout + 0.5 * ds * (f(v, k1, k2, veps) + rho_f * g * st[K.GZ, n]), self._pfloor)
            for j in range(n - 1, 0, -1):
                mu_r = self._linear_density(p[j])
                for it in range(4):
                    mu_l = self._linear_density(p[j - 1])
                    v = mdot / (mu_l if v_in > 0.0 else mu_r)
                    rho_f = 0.5 * (mu_l + mu_r) / (area * (1.0 + 0.5 * (p[j - 1] + p[j]) * wall))
                    p[j - 1] = max(p[j] + ds * (f(v, k1, k2, veps) + rho_f * g * st[K.GZ, j]), self._pfloor)
        return p

    # ------------------------------------------------------------------ stepping
    def advance(self, dt_s: float, inlet_velocity_m_s: float,
                path_points_m: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of dt_s (s) with the inlet velocity (m/s, volume flow / pipe area at the inlet's state) held
        over it; an optional new path first. Returns the preallocated (forces_n, points_m, link_index)."""
        if path_points_m is not None:
            self.set_path(path_points_m)
        K.step_kernel(self._kc, self._st, self._sc, self._gp, self._op, self.forces_n, float(dt_s), 0,
                      float(inlet_velocity_m_s), True, False)
        return self.forces_n, self.points_m, self.link_index

    def advance_pressure(self, dt_s: float, inlet_pressure_pa: float,
                         path_points_m: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As `advance`, with the inlet pressure (gauge Pa) given instead of the flow."""
        if path_points_m is not None:
            self.set_path(path_points_m)
        K.step_kernel(self._kc, self._st, self._sc, self._gp, self._op, self.forces_n, float(dt_s), 1,
                      float(inlet_pressure_pa), True, False)
        return self.forces_n, self.points_m, self.link_index

    # ------------------------------------------------------------------ read-outs
    @property
    def time_s(self) -> float:
        return float(self._sc[K.TIME])

    @property
    def inlet_pressure_pa(self) -> float:
        """Gauge pressure at the inlet (s = 0), Pa: given, or from cell 0 over the half cell (flow inlet)."""
        return float(self._sc[K.PIN])

    @property
    def inlet_velocity_m_s(self) -> float:
        return float(self._sc[K.VIN])

    @property
    def inlet_acceleration_m_s2(self) -> float:
        """(v_in - v_in of the previous step) / dt, m/s2."""
        return float(self._sc[K.AIN])

    @property
    def outlet_velocity_m_s(self) -> float:
        return float(self._st[K.V, self.n_cells])

    @property
    def mass_in_kg(self) -> float:
        """Mass through the inlet since `reset`, kg."""
        return float(self._sc[K.MASS_IN])

    @property
    def mass_out_kg(self) -> float:
        """Mass through the outlet since `reset`, kg."""
        return float(self._sc[K.MASS_OUT])

    @property
    def stored_mass_kg(self) -> float:
        return float(self.cell_masses_kg.sum())

    @property
    def substeps(self) -> int:
        """Sub-steps of the last step (CFL of the stiffest cell)."""
        return int(self._sc[K.NSUB])

    @property
    def jit(self) -> bool:
        """True when the kernels are numba-compiled."""
        return JIT_ACTIVE
