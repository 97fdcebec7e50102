"""The lateral LQG scheduled across poses: a grid of designs run side by side, their outputs blended (issue 16).

The vertical LQG is blended by its parts (`boompump.controllers.scheduling`), which needs the same physical state
coordinates in every design. The lateral design scheduled here (`lateral.design_band_limited_lqg`) has a reduced
modal model's state with its sensor filters, whose coordinates differ from pose to pose (the modes' shapes, signs and
order), so every design keeps its own state, driven by the same measurements and told the same applied correction,
and only the corrections are blended:

    u = Σ_i v_i u_i,   v_i = w_i r_i / Σ_j w_j r_j,

w the inverse-distance weights of the grid poses on the measured strokes (`scheduling.StrokeWeights`, exactly 1 at
a grid pose) and r_i the slew's lever arm at the tip of design i's pose (`lateral.slew_arm_m`): each design's
correction is the tip displacement r_i u_i it commands, blended and turned back into a slew angle by the blended arm.
(The loop gain through the slew scales with the arm, 40 m extended to 3.6 m in high-reach, 11 times; blended by w
alone the high-reach design's gain was 1.5 times too large 7/8 of the way from long-span, and unstable.)

The grid: the named poses and, between each pair, the poses at ``fractions`` (1/4, 1/2, 3/4) of the way in joint
angles, each designed on its own linear model once, up front. With the named poses alone (or blended by w alone) the
blend was unstable between them (tests/test_lateral_control.py measures both).

The controller is one `LinearController`: its state is every design's (block-diagonal A, stacked B_y, B_u), its
output row C = [v_1 C_1, ..., v_n C_n]; the weights are recomputed only when one moves by more than ``tolerance``
(a stationary boom runs one fixed linear controller).
"""

from __future__ import annotations

import numpy as np

from boompump.controllers.base import LinearController
from boompump.controllers.scheduling import StrokeWeights, WeightScheduled

GRID_FRACTIONS = (0.25, 0.5, 0.75)


class OutputBlend(WeightScheduled):
    """Designs at grid poses run side by side, their corrections blended by arm-weighted stroke weights (module doc)."""

    def __init__(self, designs: list[LinearController], strokes_m: np.ndarray, full_stroke_m: np.ndarray,
                 stroke_index: np.ndarray, arms_m: np.ndarray, poses: list[str], tolerance: float = 1e-3):
        from scipy.linalg import block_diag

        ref = designs[0]
        if len(designs) != len(strokes_m) or len(designs) != len(arms_m):
            raise ValueError("OutputBlend: one stroke vector and one lever arm per design")
        for d in designs[1:]:
            if d.sample_time_s != ref.sample_time_s or d.sensor_names != ref.sensor_names or d.C.shape[0] != 1:
                raise ValueError("OutputBlend: the designs must share their sample time, sensors and one output")
        self.designs, self.poses = designs, list(poses)
        self.arms_m = np.asarray(arms_m, float)
        self.weights_for = StrokeWeights(strokes_m, full_stroke_m, stroke_index)
        self._blocks = np.cumsum([0] + [d.A.shape[0] for d in designs])
        self._yrefs = np.stack([d.y_ref for d in designs])
        self.tolerance = tolerance
        super().__init__(name=f"scheduled {ref.name}", sample_time_s=ref.sample_time_s,
                         A=block_diag(*[d.A for d in designs]), B_y=np.vstack([d.B_y for d in designs]),
                         B_u=np.vstack([d.B_u for d in designs]), C=np.zeros((1, self._blocks[-1])),
                         D_y=np.zeros_like(ref.D_y), y_ref=ref.y_ref.copy(), sensor_names=ref.sensor_names,
                         description=f"{ref.description}; {len(designs)} designs over {', '.join(self.poses)}, "
                                     f"their corrections blended (inverse distance on the strokes, by lever arm)",
                         info=dict(ref.info, poses=self.poses))
        self.weights = np.full(len(designs), -1.0)
        self._dw = np.zeros(len(designs))
        self.set_weights(np.eye(len(designs))[0])

    def set_weights(self, w: np.ndarray) -> None:
        """Blend for the grid weights ``w`` (sum 1): C and y_ref (see the module doc)."""
        self.weights[:] = w
        v = w * self.arms_m
        v /= v.sum()
        for i, d in enumerate(self.designs):
            self.C[:, self._blocks[i]:self._blocks[i + 1]] = v[i] * d.C
        self.y_ref[...] = w @ self._yrefs



def grid_poses(boom, fractions=GRID_FRACTIONS) -> list[tuple[str, np.ndarray]]:
    """The grid: (label, main joint angles in rad) of each named pose, then of the poses at ``fractions`` of the way
    between each pair of named poses (angles interpolated linearly)."""
    names = list(boom.configurations)
    grid = [(n, np.asarray(boom.configurations[n], float)) for n in names]
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            qa, qb = grid[names.index(a)][1], grid[names.index(b)][1]
            grid += [(f"{a}/{b} {f:g}", (1 - f) * qa + f * qb) for f in fractions]
    return grid


def schedule_lateral(boom, fractions=GRID_FRACTIONS, **design_kwargs) -> OutputBlend:
    """`lateral.design_band_limited_lqg(lin, **design_kwargs)` at every pose of `grid_poses` (a linear model each),
    blended by `OutputBlend`."""
    from boompump.controllers.lateral import design_band_limited_lqg
    from boompump.coupling.linear_model import linear_model

    designs, strokes, labels = [], [], []
    for label, angles in grid_poses(boom, fractions):
        lin = (linear_model(label, boom=boom) if label in boom.configurations
               else linear_model(boom=boom, angles_deg=list(np.degrees(angles))))
        designs.append(design_band_limited_lqg(lin, **design_kwargs))
        strokes.append(lin.y0[[i for i, n in enumerate(lin.output_names) if n.endswith("_stroke_m")]])
        labels.append(label)
    idx = np.array([i for i, n in enumerate(designs[0].sensor_names) if n.endswith("_stroke_m")])
    full = np.array([j.cylinder.stroke_m for j in boom.joints if j.cylinder is not None])
    arms = np.array([d.info["slew_arm_m"] for d in designs])
    return OutputBlend(designs, np.array(strokes), full, idx, arms, labels)
