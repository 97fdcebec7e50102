"""The harmonic cancellation through the slew drive: the pump's harmonics cancelled at the tip sideways (issue 16).

A pipe beside the links' axis (models/boom40-crossover.toml: 0.35 m on the side, crossing over at the joints) turns
the pump's pulsating forces into torsion y₀ F_z, a yaw −y₀ F_x of the turret and the crossovers' lateral forces, so
the tip moves sideways at the stroke harmonics (long-span at 0.45 Hz: 1.71 m/s² RMS). The lateral LQG
(`boompump.controllers.lateral`) damps the lateral modes, not the off-resonant harmonics. This module puts the
stroke-synchronous adaptive feedforward of `boompump.controllers.harmonic` on top of it, with the slew drive as the
command group (the module doc there has the method; the same `HarmonicCanceller`):

* **commands**: the slew angle command correction (rad), one amplitude and phase θ_h per harmonic;
* **tip output**: the lateral tip-5 acceleration ``link5_tip_acceleration_lateral_m_s2`` (along the turret's y);
* **secondary path** (`lateral_secondary_path`): that acceleration per unit slew-command amplitude added to the
  lateral LQG's correction in the sampled closed loop (the full linear model with its slew feedthrough D, the LQG
  told of the addition, as `LateralLoop` tells it), tabulated at every pose of the lateral schedule's grid
  (`lateral_schedule.grid_poses`) and blended with the schedule's stroke weights; its 1 × 1 inverse is
  1/(G (1 + ρ²)) (the regularisation only scales it);
* **budgets**: the slew drive's maximum rate and acceleration ([slew] max_rate_deg_s, max_acceleration_deg_s2)
  times ``rate_share`` (default 0.5: the LQG's correction and the operator's slew share the drive): the amplitudes
  are scaled down whenever Σ_h h ω̂ |θ_h| or Σ_h (h ω̂)² |θ_h| would exceed them, so the sum of the harmonics stays
  within the drive at every instant (`LateralLoop` limits the rate and the acceleration of the whole correction);
  and the stroke clock's phase is smoothed (`harmonic.StrokeClock`, ``smoothing_s`` 0.5 s): stepped at every early or
  late changeover, the harmonics made the cancellation alone reach 15.1°/s² of correction acceleration in the
  co-simulation (2.6°/s² smoothed; boom40-crossover, long-span, 0.47 Hz).

`LateralLoop` feeds its stroke clock with the pump's changeovers, as `ControlLoop` does the cylinders'.

**Adaptation** (`harmonic.stable_adaptation`): the one adaptation rate b = 0.05 Hz of the cylinders' canceller is
unstable here. A harmonic's canceller, a resonator at its harmonic, closes a loop through the lightly damped lateral
modes, where |G| is many times its value at the harmonic: with the lateral LQG as it was before it modelled the
pipe's lateral forces (1.2 Hz ζ 0.027, 3.05 Hz ζ 0.038 in long-span) one harmonic at 0.47 Hz alone put the 1.2 Hz
mode at Re s = +0.42 1/s in the exact rotating form, all twelve up to 6 Hz at +0.94 1/s (+0.81 with the one-pose
design, which still leaves it so: tests/test_lateral_harmonic.py). So each harmonic's rate is bounded by that loop's
gain, κ = ``stability_factor`` 0.1 (0.5 and 0.2 were unstable in some pose). On the scheduled LQG as it is
(long-span's 1.2 Hz mode at ζ 0.28 on boom40-crossover) it gives, in long-span at 0.47 Hz, b = 0.0075-0.010 Hz for
the eight harmonics below 4 Hz (before: 0.0009-0.010 Hz, the fundamental's time constant 177 s, now 21 s).

**What the drive can do**: boom40-crossover pumping in long-span at 0.47 Hz moves the tip sideways mostly above
4 Hz (the 13th-19th harmonics, 6-9 Hz, 1.2-1.7 m/s² lines). Cancelling every line up to 6 Hz through the secondary
path would take a slew correction of 25°/s² (the sum of (h ω)² |θ_h|), the drive's limit is 5°/s²; the lines below
4 Hz take 4.1°/s². So the default cancels up to 4 Hz (``up_to_hz``).
"""

from __future__ import annotations

import numpy as np

from boompump.controllers.harmonic import (DEFAULT_ADAPTATION_HZ, DEFAULT_LEAKAGE, DEFAULT_REGULARISATION,
                                           HarmonicCanceller, design_harmonic_canceller, frequency_response)
from boompump.controllers.lateral import TIP_OUTPUT, SlewLimits, closed_loop, slew_plant

DEFAULT_UP_TO_HZ = 4.0  # the harmonics below 4 Hz (module doc, "What the drive can do")
DEFAULT_STABILITY_FACTOR = 0.1  # κ of `harmonic.stable_adaptation` (module doc, "Adaptation")
CLOCK_SMOOTHING_S = 0.5  # the stroke clock's phase smoothing (module doc, "budgets")
DEFAULT_SLEW_SHARE = 0.5  # of the slew drive's rate and acceleration that the cancellation may use on its own
TIP_OUTPUTS = (TIP_OUTPUT,)


def lateral_secondary_path(lin, base, frequencies_hz, plant=None) -> np.ndarray:
    """G (len(f), 1, 1) complex: the lateral tip-5 acceleration (m/s²) per unit slew-command amplitude (rad) added to
    the lateral controller ``base``'s correction, in the sampled closed loop of the spatial boom ``lin`` (``plant``:
    `lateral.slew_plant`, if computed) with ``base`` told of the addition: the input enters the plant (B_s), the
    measurement (through the slew servo's feedthrough D_s) and the controller's estimator (B_u)."""
    A, Bs, C, Ds = plant if plant is not None else slew_plant(lin, base.sample_time_s)
    A_cl, _, C_cl = closed_loop(lin, base, (A, Bs, C, Ds))
    row = lin.output_names.index(TIP_OUTPUT)
    Bv = np.vstack([Bs, base.B_y @ Ds + base.B_u])
    return frequency_response(A_cl, Bv, C_cl[[row]], frequencies_hz, base.sample_time_s, D=Ds[[row]])


def grid_models(boom, base) -> list:
    """The linear models of a lateral controller's design poses: the schedule's grid (`lateral_schedule.grid_poses`,
    in the order of ``base.designs``) for a scheduled one, else the pose its ``info['pose']`` names."""
    from boompump.controllers.lateral_schedule import grid_poses
    from boompump.coupling.linear_model import linear_model

    grid = grid_poses(boom)
    if len(getattr(base, "designs", ())) != len(grid):
        raise ValueError("lateral cancellation: the scheduled controller's designs are not the schedule's grid")
    return [linear_model(label, boom=boom) if label in boom.configurations
            else linear_model(boom=boom, angles_deg=list(np.degrees(angles))) for label, angles in grid]


def design_lateral_canceller(base, boom, lins=None, up_to_hz: float = DEFAULT_UP_TO_HZ,
                             adaptation_hz: float = DEFAULT_ADAPTATION_HZ, leakage: float = DEFAULT_LEAKAGE,
                             regularisation: float = DEFAULT_REGULARISATION,
                             rate_share: float = DEFAULT_SLEW_SHARE,
                             stability_factor: float | None = DEFAULT_STABILITY_FACTOR) -> HarmonicCanceller:
    """The cancellation through the slew drive on the lateral controller ``base`` (`make_controller("lqg-lateral",
    boom, reject_harmonics=True)`): ``lins`` its design poses' linear models (None: the schedule's grid,
    `grid_models`), the budgets ``rate_share`` of the drive's limits (module doc)."""
    limits = SlewLimits.of(boom)
    lins = grid_models(boom, base) if lins is None else lins
    return design_harmonic_canceller(
        base, lins, up_to_hz, adaptation_hz, leakage, regularisation, command_scale=None,
        rate_budget_m_s=[rate_share * limits.max_rate_rad_s], path=lateral_secondary_path, tip_outputs=TIP_OUTPUTS,
        acceleration_budget=[rate_share * limits.max_acceleration_rad_s2], stability_factor=stability_factor,
        where="at the link-5 tip, sideways, through the slew drive", clock_smoothing_s=CLOCK_SMOOTHING_S)
