"""Gain scheduling across configurations: designs at a grid of poses, interpolated as the boom moves.

Every design of one boom by one method has the same state coordinates (the LQG's are the physical joint angles,
rates, valve states, sensor biases and filtered commands; the decentralised filters' are per cylinder), so the
controllers at the grid poses can be blended. An LQG is blended by its parts, the plant model (A, B, C) its
estimator predicts with, the Kalman gain L and the regulator gains K, and then re-formed (`lqg_matrices`): the
blend is an estimator of an interpolated plant with interpolated gains. (Blending the finished controller
matrices instead is not the same: A_c = A − L C is a product, and that blend was unstable half-way between the
named poses.) Other designs, linear in their gains, are blended matrix by matrix. The scheduling variable is the measured cylinder
strokes (stroke transducers: no simulator state), normalised by each cylinder's full stroke; the weights are
inverse-distance (Shepard) weights w_i ∝ 1/d_i², exactly 1 at a grid pose. The blended matrices are recomputed
only when a weight moves by more than ``tolerance`` (1e-3), so a stationary boom (stroke noise moves the weights
by about 1e-4) runs one fixed linear controller.
"""

from __future__ import annotations

import numpy as np

from boompump.controllers.base import LinearController

_FIELDS = ("A", "B_y", "B_u", "C", "D_y", "y_ref")


class StrokeWeights:
    """Inverse-distance weights of grid poses for the strokes in a measurement ``y`` (see the module doc): called
    with ``y``, returns w (a preallocated buffer), w_i ∝ 1/d_i², d_i the distance of the strokes normalised by each
    cylinder's full stroke from grid pose i's, exactly 1 at a grid pose."""

    def __init__(self, strokes_m: np.ndarray, full_stroke_m: np.ndarray, stroke_index: np.ndarray):
        self._nodes = np.asarray(strokes_m, float) / np.asarray(full_stroke_m, float)
        self._scale = np.asarray(full_stroke_m, float)
        self._stroke_index = np.asarray(stroke_index, int)
        self._s = np.zeros(len(self._stroke_index))
        self._diff = np.zeros_like(self._nodes)
        self._d2 = np.zeros(len(self._nodes))
        self._w = np.zeros(len(self._nodes))

    def __call__(self, y: np.ndarray) -> np.ndarray:
        s, diff, d2, w = self._s, self._diff, self._d2, self._w
        np.take(y, self._stroke_index, out=s)
        s /= self._scale
        np.subtract(self._nodes, s, out=diff)
        diff *= diff
        diff.sum(axis=1, out=d2)
        i = int(d2.argmin())
        if d2[i] < 1e-12:
            w[:] = 0.0
            w[i] = 1.0
        else:
            np.divide(1.0, d2, out=w)
            w /= w.sum()
        return w


class WeightScheduled(LinearController):
    """A `LinearController` re-blended from its designs when the grid weights of the measured pose move by more than
    ``tolerance``: subclasses give ``weights_for`` (a `StrokeWeights`), ``weights``, ``_dw`` (a buffer like it) and
    ``set_weights(w)``, the blend itself."""

    def schedule(self, y: np.ndarray) -> None:
        """Blend for the pose the measurement ``y`` shows (if it moved)."""
        w = self.weights_for(y)
        np.subtract(w, self.weights, out=self._dw)
        np.abs(self._dw, out=self._dw)
        if self._dw.max() > self.tolerance:  # a stationary boom: nothing is recomputed
            self.set_weights(w)

    def reset(self, y=None) -> None:
        if y is not None:
            self.weights[:] = -1.0  # force a blend
            self.schedule(y)
        super().reset(y)

    def output(self, y: np.ndarray) -> np.ndarray:
        self.schedule(y)
        return super().output(y)


class Scheduled(WeightScheduled):
    """A `LinearController` whose matrices are blended from designs at grid poses (see the module doc)."""

    def __init__(self, designs: list[LinearController], strokes_m: np.ndarray, full_stroke_m: np.ndarray,
                 stroke_index: np.ndarray, poses: list[str], tolerance: float = 1e-3):
        if len(designs) != len(strokes_m):
            raise ValueError("Scheduled: one stroke vector per design")
        ref = designs[0]
        for d in designs[1:]:
            if d.A.shape != ref.A.shape or d.sample_time_s != ref.sample_time_s or d.sensor_names != ref.sensor_names:
                raise ValueError("Scheduled: the designs must share their structure, sample time and sensors")
        self.designs = designs
        self.poses = list(poses)
        self.weights_for = StrokeWeights(strokes_m, full_stroke_m, stroke_index)
        self._stack = {f: np.stack([getattr(d, f) for d in designs]) for f in _FIELDS}
        self._parts = None
        if all("parts" in d.info for d in designs):
            keys = designs[0].info["parts"]
            self._parts = {k: np.stack([np.asarray(d.info["parts"][k], float) for d in designs]) for k in keys}
        self.tolerance = tolerance
        super().__init__(name=f"scheduled {ref.name}", sample_time_s=ref.sample_time_s,
                         **{f: getattr(ref, f).copy() for f in _FIELDS}, sensor_names=ref.sensor_names,
                         description=f"{ref.description}; scheduled over {', '.join(self.poses)} "
                                     f"(inverse-distance blend on the measured strokes)",
                         info={"poses": self.poses})
        self.weights = np.zeros(len(designs))
        self.weights[0] = 1.0
        self._dw = np.zeros(len(designs))

    def set_weights(self, w: np.ndarray) -> None:
        """Blend the matrices for the grid weights ``w`` (allocating: only when the boom moves)."""
        self.weights[:] = w
        if self._parts is not None:
            from boompump.controllers.lqg import lqg_matrices

            p = {k: np.tensordot(w, v, axes=1) for k, v in self._parts.items()}
            mats = lqg_matrices(p["Aa"], p["Ba"], p["Ca"], p["L"], p["Ka"], p["Kf"], float(p["rolloff_pole"]))
            for f, value in zip(("A", "B_y", "B_u", "C"), mats):
                getattr(self, f)[...] = value
            self.y_ref[...] = np.tensordot(w, self._stack["y_ref"], axes=1)
            return
        for f in _FIELDS:
            getattr(self, f)[...] = np.tensordot(w, self._stack[f], axes=1)


def schedule(design, boom, poses: list[str], **design_kwargs) -> Scheduled:
    """Design with ``design(lin, **design_kwargs)`` at each named pose and schedule the results."""
    from boompump.coupling.linear_model import linear_model

    designs, strokes = [], []
    for pose in poses:
        lin = linear_model(pose, boom=boom)
        c = design(lin, **design_kwargs)
        designs.append(c)
        strokes.append(lin.y0[[i for i, n in enumerate(lin.output_names) if n.endswith("_stroke_m")]])
    idx = np.array([i for i, n in enumerate(designs[0].sensor_names) if n.endswith("_stroke_m")])
    full = np.array([j.cylinder.stroke_m for j in boom.joints if j.cylinder is not None])
    return Scheduled(designs, np.array(strokes), full, idx, poses)
