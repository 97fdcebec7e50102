"""The pipe path across the boom's joints (`boompump.coupling.pipe_forces`): through a swivel on every pin.

Under a uniform pressure p with the concrete at rest (no wall friction), the pipe forces are the bends' thrusts
p A (t_in − t_out). Summed over a polyline that starts at a pin, their moment about that pin telescopes to the open
end's thrust alone, −p A (r_end − r_pin) × t_end: a pipe that crosses the joint through a rotary joint coaxial with
the pin puts no other moment on the part outboard of it, whatever the boom's deflection or the number of elements.
(The older chord across the joint added p A h n × t_chord, with a chord that depended on the first piece's length.)
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from boomfiles import boom40_data
from boompump.boom.boomfile import parse_boom
from boompump.boom.physics import BoomPhysics
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.pump.config import load_pump


def swivel_boom(elements: int | None = None):
    """boom40 with ``[pipeline] joint_crossing = "swivel"`` (and ``elements`` per link if given)."""
    data = boom40_data()
    data["pipeline"]["joint_crossing"] = "swivel"
    for link in data["links"] if elements else ():
        link["elements"] = elements
    return parse_boom(data)


def _outboard_moments(physics, coupling, p_pa):
    """Moment (y, N m) about every joint's pin of the pipe forces on the bodies outboard of it, and of the open
    end's thrust, for a uniform pressure p_pa with the concrete at rest."""
    m, d = physics.model, physics.data
    mujoco.mj_forward(m, d)
    path = np.vstack(coupling.update_path())
    f, pts, _ = coupling.forces.update(coupling._groups, p_pa, 0.0, 0.0)
    area = coupling.pump_params.pipe_area_m2
    p_pipe = coupling.forces.pressures_pa  # uniform: the inlet's less the static head (hydrostatic=False)
    assert np.ptp(p_pipe) < 1e-9 * p_pa
    t_end = (path[-1] - path[-2]) / np.linalg.norm(path[-1] - path[-2])
    got, want = [], []
    for j in range(physics.boom.n_links):
        root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{physics.boom.links[j].name}_seg00")
        pin = d.xpos[root][[0, 2]]
        out = np.array([b > 0 and _descends(m, int(b), root) for b in coupling.force_body])
        r = pts[out] - pin
        got.append(float(np.sum(r[:, 1] * f[out, 0] - r[:, 0] * f[out, 1])))
        thrust = -p_pipe[-1] * area * t_end  # on the pipe at its open end, beyond the last bend
        re = path[-1] - pin
        want.append(float(re[1] * thrust[0] - re[0] * thrust[1]))
    return np.array(got), np.array(want)


def _descends(m, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(m.body_parentid[b])
    return False


@pytest.mark.parametrize("pose", ("long-span", "high-reach", "m-fold"))
def test_uniform_pressure_loads_the_outboard_boom_only_by_the_open_end_thrust(pose):
    boom = swivel_boom()
    physics = BoomPhysics(boom, pose)
    coupling = PipeCoupling(physics, load_pump())
    p = 50e5
    got, want = _outboard_moments(physics, coupling, p)
    scale = p * coupling.pump_params.pipe_area_m2 * boom.pipeline.offset_m  # the swivel's own pair, p A h
    assert np.abs(got - want).max() < 1e-9 * scale, (got, want)


def test_the_joint_crossing_does_not_depend_on_the_elements():
    """The path points at the joints (the pipe's last point on a link, the pin, the next link's first point) of the
    default chain and of a 4x finer one, at rest in m-fold: within the two chains' static deflection difference."""
    paths = []
    for boom in (swivel_boom(), swivel_boom(12)):
        physics = BoomPhysics(boom, "m-fold")
        c = PipeCoupling(physics, load_pump())
        mujoco.mj_forward(physics.model, physics.data)
        pts = np.vstack(c.update_path())
        keep = np.setdiff1d(np.arange(2, len(pts)), c.piece_point_index)  # the swivels' pins and pipe starts
        ends = [c.piece_point_index[len([0 for q in range(i + 1) for _ in range(boom.links[q].elements + 1)]) - 1]
                for i in range(boom.n_links)]
        paths.append(np.vstack([pts[:2], pts[keep], pts[ends]]))
    assert paths[0].shape == paths[1].shape
    assert np.abs(paths[0] - paths[1]).max() < 5e-3  # m


def test_an_unknown_joint_crossing_is_one_line():
    from boompump.errors import InputError

    data = boom40_data()
    data["pipeline"]["joint_crossing"] = "elbow"
    with pytest.raises(InputError, match=r"^pipeline\.joint_crossing: must be one of swivel, chord, got 'elbow'$"):
        parse_boom(data)
