"""Active vibration controllers acting through the boom's cylinders (see docs/control.md).

Every controller sees only the realistic sensor vector (`boompump.sensors`) at its own sample time and returns
stroke-command corrections added to the operator's (`boompump.controllers.base`). Designs:

* ``decentralized``: the industrial baseline, each cylinder on its own pressure signal (`.decentralized`);
* ``lqg``: LQR with a Kalman filter (`.lqg`), by default scheduled over the boom's named configurations
  (`.scheduling`);
* ``imsc``: independent modal space control with a modal observer (`.imsc`).

`make_controller(name, boom, config, **params)` builds one by name (what scenario files and ``control-eval`` use).
"""

from __future__ import annotations

from boompump.errors import InputError

CONTROLLERS = ("lqg", "imsc", "decentralized")


def make_controller(name: str, boom, config: str | None = None, scheduled: bool | None = None,
                    sample_rate_hz: float = 100.0, **params):
    """A controller by name, designed for ``boom`` (at ``config``, or scheduled over all named configurations:
    the default for ``lqg`` and ``decentralized``; IMSC's modal coordinates differ from pose to pose, so it is
    designed at one pose)."""
    from boompump.controllers.decentralized import design_decentralized
    from boompump.controllers.imsc import design_imsc
    from boompump.controllers.lqg import design_lqg
    from boompump.controllers.scheduling import schedule
    from boompump.linear_model import linear_model

    designs = {"lqg": design_lqg, "imsc": design_imsc, "decentralized": design_decentralized}
    if name not in designs:
        raise InputError(f"controller: unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    if not (sample_rate_hz > 0):
        raise InputError(f"controller.sample_rate_hz: must be a positive number of Hz, got {sample_rate_hz}")
    params = dict(params, sample_time_s=1.0 / sample_rate_hz)
    design = designs[name]
    check_parameters(name, params)
    if scheduled is None:
        scheduled = name != "imsc"
    if scheduled and name == "imsc":
        raise InputError("controller: imsc cannot be scheduled (its modal coordinates differ between poses)")
    if scheduled and boom.configurations:
        return schedule(design, boom, list(boom.configurations), **params)
    return design(linear_model(config, boom=boom), **params)


def check_parameters(name: str, params: dict) -> None:
    """One `InputError` line for a parameter the named design does not take (checked before any design work)."""
    import inspect

    from boompump.controllers.decentralized import design_decentralized
    from boompump.controllers.imsc import design_imsc
    from boompump.controllers.lqg import design_lqg

    design = {"lqg": design_lqg, "imsc": design_imsc, "decentralized": design_decentralized}[name]
    known = set(inspect.signature(design).parameters) - {"lin", "name", "noise"}
    for key in params:
        if key not in known | {"sample_time_s", "sample_rate_hz", "scheduled"}:
            raise InputError(f"controller.{key}: not a parameter of {name}; known: {', '.join(sorted(known))}")
