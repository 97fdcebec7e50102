"""`boompump.pump.line`: the concrete line from the S-valve outlet to the hose exit as one-dimensional compressible
flow (issue 14, item 2; a building block, not yet wired into the co-simulation).

Why (docs/pump.md, "The compressible line"; ../shared/notes/forcing-review.md 3.2): with 1-5 % of air the line's
wave speed runs from ~30-130 m/s at the outlet to ~1000-1300 m/s at the pump, its quarter-wave mode lies at
2-8 Hz, among the stroke harmonics and boom modes 2-5, while the rigid column of eqs. (10)-(11) has neither.

Method: staggered finite volumes, not characteristics. Cells (default 40 over a 44 m line, 1.1 m each) carry
mass and pressure, faces between them the velocity; every step is split into sub-steps under the explicit
stability limit of the stiffest cell (c dt / dx <= 0.9 / (c_l + sqrt(1 + c_l^2)) at the highest pressure, with
the shock viscosity below: 3-4 sub-steps per 1 ms at 1150-1340 m/s), each a symplectic-Euler update (faces from
the pressure difference, then the cells from the new fluxes) with the wall friction linearly implicit per face.
Air makes the wave speed rise with pressure, so a compression (every stroke's restart into the decompressed
line) steepens into a shock; a non-dissipative scheme rings behind it (+-40 bar on a 12 bar front, measured), so
the faces also see a limited artificial viscosity (Caramana, Shashkov & Whalen 1998, 1-D): a pressure
q = rho |dv| (c_q |dv| + c_l c) in compressing cells whose velocity profile is not smooth (MC limiter of the
neighbours' velocity jumps; c_l = c_q = 1). Smooth waves keep essentially no numerical damping (the quarter-
wave frequency within 0.005 %, a front's travel time within 0.2 %), the shock keeps its Rankine-Hugoniot
pressure and speed (within 2 %, tests/test_line.py). Reasons for finite volumes:
- the wave speed varies 40x along the line and with time; characteristics on a fixed grid would need
  interpolation at the feet of the characteristics (numerical damping, the very quantity to be modelled) or a
  moving grid; the staggered scheme is non-dissipative (the friction alone damps) and its discrete waves
  travel at c to O((k dx)^2): 2e-4 on the quarter-wave mode at 40 cells;
- mass is conserved to rounding (each face's flux leaves one cell and enters the next), the compression the
  line stores included, and the pressure follows from each cell's mass by the exact (closed-form, quadratic)
  inverse of the material law, so the stored volume and the pressure cannot drift apart;
- cavitation (column separation at the vapour pressure) needs no special logic: a cell whose mass does not fill
  it at the vapour pressure holds a void there;
- the pipe forces need the pressure and the wall shear where the boom's pipe points are; both are cell and face
  quantities, integrated over each segment and interpolated at each bend.
40 cells resolve the 20-25 Hz content of the co-simulation's 20 ms coupling with >= 4 cells per wavelength down
to c = 100 m/s; fewer cells (10-20) run proportionally faster.

Physics per cell (SI, gauge pressures; `material` has the sources): isothermal air, fraction alpha0 at
atmospheric pressure; the air-free concrete's modulus K_m (1e10 Pa, Reuss average of water and grains); the
thin steel wall, 1/K_wall = D/(E e); density from mass and volume. Per face: rho dv/dt = -dp/ds - f(v) - rho g
dz/ds with f the project's friction law (`concrete_side.friction_gradient_pa_m`, the same function), gravity
along the local slope of the path (a full pipe: downhill legs regain hydrostatic pressure, unlike
`PipelineForces`' highest-point rule, see docs/pump.md). The convective term rho v dv/ds is left out (Mach
< 0.05: below 1 % of the friction gradient); the momentum flux rho v^2 is kept in the bend thrusts, as in
`PipelineForces`. Boundaries: inlet velocity (or pressure) from the pump, outlet pressure (0: atmosphere).

Public: `CompressibleLine`, `LineProperties`, `effective_bulk_modulus_pa`, `wave_speed_m_s`,
`mixture_density_kg_m3`, `charge_compression_volume_m3`, `charge_fill_efficiency`.
"""

from boompump.pump.line.column import CompressibleLine
from boompump.pump.line.material import (
    LineProperties,
    charge_compression_volume_m3,
    charge_fill_efficiency,
    effective_bulk_modulus_pa,
    mixture_density_kg_m3,
    wave_speed_m_s,
)

__all__ = [
    "CompressibleLine", "LineProperties", "effective_bulk_modulus_pa", "wave_speed_m_s", "mixture_density_kg_m3",
    "charge_compression_volume_m3", "charge_fill_efficiency",
]
