"""A boom file's named configurations (``[configurations]``; docs/boom-file.md, "Named configurations"): each name
the main joint angles of a pose, in degrees, as a list or as a table that may also give a spatial boom's slew angle,
``name = { angles_deg = [...], slew_deg = 30 }``; validated once at the edge, one line naming the field; and the
check of any pose's angles against the joints' limits (`check_angles`).
"""

from __future__ import annotations

import math

from boompump.errors import InputError
from boompump.tables import Table


def parse_configurations(ct: Table, n: int) -> tuple[dict[str, tuple[float, ...]], dict[str, float]]:
    """``[configurations]``: each name either a list of the ``n`` main joint angles (deg) or a table
    ``{ angles_deg = [...], slew_deg = ... }`` (``slew_deg`` optional: a spatial boom's slew angle, checked by
    `check_configuration_slews` once the [slew] table is read). Returns the angles (rad) and the slews given (deg)."""
    configs: dict[str, tuple[float, ...]] = {}
    slews_deg: dict[str, float] = {}
    for key in list(ct.data):
        value = ct.data[key]
        if isinstance(value, dict):
            t = ct.table(key)
            v = t.vector("angles_deg", n)
            if t.has("slew_deg"):
                slews_deg[key] = t.number("slew_deg")
            t.done()
        elif isinstance(value, list):
            v = ct.vector(key, n)
        else:
            raise InputError(f"{ct._name(key)}: must be a list of {n} joint angles (deg) or a table "
                             f"{{ angles_deg = [...], slew_deg = ... }}, got {value!r}")
        configs[key] = tuple(math.radians(x) for x in v)
    ct.done()
    return configs, slews_deg


def check_configuration_slews(slews_deg: dict[str, float], planar: bool, spatial) -> dict[str, float]:
    """The configurations' slew angles (rad), each within the [slew] range; refused on a planar boom and on a
    spatial boom whose turret is fixed (no [slew] table), in one line naming the field."""
    out = {}
    for name, deg in slews_deg.items():
        where = f"configurations.{name}.slew_deg"
        if planar:
            raise InputError(f"{where}: a slew angle needs a spatial boom (planar = false, with a [slew] table); this "
                             f"boom is planar")
        if spatial.slew is None:
            raise InputError(f"{where}: the turret is fixed (no [slew] table); a slew angle needs a slew drive")
        lo, hi = spatial.slew.angle_limits_rad
        rad = math.radians(deg)
        if not lo - 1e-12 <= rad <= hi + 1e-12:
            raise InputError(f"{where}: {deg:g} deg is outside the slew range [{math.degrees(lo):g}, "
                             f"{math.degrees(hi):g}] deg ([slew] angle_limits_deg)")
        out[name] = rad
    return out


def check_angles(boom, q, label: str) -> None:
    """The main joint angles ``q`` (rad) of a pose of ``boom`` (a `boompump.boom.boomfile.Boom`): finite, within each
    joint's limits, 0 where the joint is clamped; one line naming ``label[i]`` and the joint otherwise."""
    for i, (angle, joint) in enumerate(zip(q, boom.joints)):
        if not math.isfinite(angle):
            raise InputError(f"{label}[{i}]: angle of {joint.name} must be a finite number of degrees")
        lo, hi = joint.limits_rad
        if joint.cylinder is None:
            if abs(angle) > 1e-12:
                raise InputError(f"{label}[{i}]: {joint.name} is clamped; its angle must be 0")
            continue
        if not lo - 1e-9 <= angle <= hi + 1e-9:
            raise InputError(
                f"{label}[{i}]: {joint.name} angle {math.degrees(angle):.2f} deg is outside its limits "
                f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
            )
