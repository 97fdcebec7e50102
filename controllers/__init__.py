"""Active vibration controllers acting through the boom's cylinders (see docs/control.md).

Every controller sees only the realistic sensor vector (`boompump.boom.sensors`) at its own sample time and returns
stroke-command corrections added to the operator's (`boompump.controllers.base`). Designs:

* ``decentralized``: the industrial baseline, each cylinder on its own pressure signal (`.decentralized`);
* ``lqg``: LQR with a Kalman filter (`.lqg`), by default scheduled over the boom's named configurations
  (`.scheduling`);
* ``imsc``: independent modal space control with a modal observer (`.imsc`);
* ``lqg-lateral``: a spatial boom's lateral LQG through the slew drive (`.lateral`), by default scheduled over the
  named poses and the poses between them (`.lateral_schedule`); its one output is the slew angle command correction
  (rad), not a stroke correction.

On a spatial boom (issue 16) the three vertical designs act through the cylinders alone, on the sensors of the
co-simulation's bus (`boompump.coupling.linear_model.vertical_submodel`); the slew drive is ``lqg-lateral``'s.

Any of them can carry the stroke-synchronous cancellation of the pump's harmonics (`.harmonic`, parameter
``reject_harmonics = true``), an adaptive feedforward on top of the damping; on ``lqg-lateral`` it acts through the
slew drive at the tip's lateral acceleration (`.lateral_harmonic`).

`make_controller(name, boom, config, **params)` builds one by name (what scenario files and ``control-eval`` use).
"""

from __future__ import annotations

import numpy as np

from boompump.errors import InputError

CONTROLLERS = ("lqg", "imsc", "decentralized", "lqg-lateral")


def make_controller(name: str, boom, config: str | None = None, scheduled: bool | None = None,
                    sample_rate_hz: float = 100.0, **params):
    """A controller by name, designed for ``boom`` (at ``config``, or scheduled over all named configurations:
    the default for ``lqg`` and ``decentralized``; IMSC's modal coordinates differ from pose to pose, so it is
    designed at one pose)."""
    from boompump.controllers.scheduling import schedule
    from boompump.coupling.linear_model import linear_model

    designs = _designs()
    if name not in designs:
        raise InputError(f"controller: unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    if not (sample_rate_hz > 0):
        raise InputError(f"controller.sample_rate_hz: must be a positive number of Hz, got {sample_rate_hz}")
    params = dict(params, sample_time_s=1.0 / sample_rate_hz)
    design = designs[name]
    check_parameters(name, dict(params, scheduled=scheduled) if scheduled is not None else params)
    cancel = {k: params.pop(k) for k in HARMONIC_PARAMETERS if k in params}
    if name != "lqg-lateral" and not boom.planar:
        design = _vertical(design)  # the cylinders' group on a spatial boom: no slew, no lateral accelerometers
    if scheduled is None:
        scheduled = name != "imsc"
    if scheduled and name == "imsc":
        raise InputError("controller: imsc cannot be scheduled (its modal coordinates differ between poses)")
    if scheduled and boom.configurations and name == "lqg-lateral":
        from boompump.controllers.lateral_schedule import schedule_lateral

        base = schedule_lateral(boom, **params)  # designs between the poses too, their outputs blended
        return _lateral_cancel(base, boom, None, cancel) if cancel.pop("reject_harmonics", False) else base
    if scheduled and boom.configurations:
        poses = list(boom.configurations)
        base = schedule(design, boom, poses, **params)
    else:
        poses = [config]
        base = design(linear_model(config, boom=boom), **params)
    if not cancel.pop("reject_harmonics", False):
        return base
    if name == "lqg-lateral":
        return _lateral_cancel(base, boom, [linear_model(config, boom=boom)], cancel)
    from boompump.boom.cylinders import ActuatorLimits
    from boompump.controllers.harmonic import design_harmonic_canceller

    rates = np.array([ActuatorLimits().valve_flow_m3_s / j.cylinder.piston_area_m2 for j in boom.joints if j.cylinder])
    share = cancel.pop("harmonic_rate_share", DEFAULT_RATE_SHARE)
    from boompump.coupling.linear_model import vertical_submodel

    return design_harmonic_canceller(base, [vertical_submodel(linear_model(p, boom=boom)) for p in poses],
                                     command_scale=rates / rates.max(), rate_budget_m_s=share * rates,
                                     **{HARMONIC_PARAMETERS[k]: v for k, v in cancel.items()})


def _lateral_cancel(base, boom, lins, cancel: dict):
    """The harmonic cancellation through the slew drive on a lateral controller (`.lateral_harmonic`)."""
    from boompump.controllers.lateral_harmonic import DEFAULT_SLEW_SHARE, design_lateral_canceller

    share = cancel.pop("harmonic_rate_share", DEFAULT_SLEW_SHARE)
    return design_lateral_canceller(base, boom, lins, rate_share=share,
                                    **{HARMONIC_PARAMETERS[k]: v for k, v in cancel.items() if k != "reject_harmonics"})


def _vertical(design):
    """``design`` on a spatial boom's `vertical_submodel` (the cylinders, the bus's sensors, the in-plane states)."""
    from boompump.coupling.linear_model import vertical_submodel

    def on_cylinders(lin, **params):
        return design(vertical_submodel(lin), **params)

    return on_cylinders


# parameters of the harmonic cancellation (`boompump.controllers.harmonic`): name -> design_harmonic_canceller's
HARMONIC_PARAMETERS = {"reject_harmonics": None, "harmonics_up_to_hz": "up_to_hz",
                       "harmonic_adaptation_hz": "adaptation_hz", "harmonic_leakage": "leakage",
                       "harmonic_regularisation": "regularisation", "harmonic_rate_share": None}
DEFAULT_RATE_SHARE = 1.0  # of each valve's stroke-rate capacity that the cancellation may use on its own


def _designs() -> dict:
    from boompump.controllers.decentralized import design_decentralized
    from boompump.controllers.imsc import design_imsc
    from boompump.controllers.lateral import design_lateral_lqg
    from boompump.controllers.lqg import design_lqg

    return {"lqg": design_lqg, "imsc": design_imsc, "decentralized": design_decentralized,
            "lqg-lateral": design_lateral_lqg}


def check_parameters(name: str, params: dict) -> None:
    """One `InputError` line for a parameter the named design does not take (checked before any design work)."""
    import inspect

    design = _designs()[name]
    if name == "lqg-lateral" and params.get("scheduled") is not False:
        from boompump.controllers.lateral import design_band_limited_lqg

        design = design_band_limited_lqg  # the scheduled form's designs (`lateral_schedule`), the default
    known = set(inspect.signature(design).parameters) - {"lin", "name", "noise"}
    for key in params:
        if key not in known | {"sample_time_s", "sample_rate_hz", "scheduled"} | set(HARMONIC_PARAMETERS):
            raise InputError(f"controller.{key}: not a parameter of {name}; known: "
                             f"{', '.join(sorted(known | set(HARMONIC_PARAMETERS)))}")
    if "reject_harmonics" in params and not isinstance(params["reject_harmonics"], bool):
        raise InputError(f"controller.reject_harmonics: true or false, got {params['reject_harmonics']!r}")
    limits = {"harmonics_up_to_hz": (0.0, 20.0, "Hz, above 0 and at most 20 (the pump's harmonics above are weak)"),
              "harmonic_adaptation_hz": (0.0, 1.0, "Hz, above 0 and at most 1 (slow against the stroke)"),
              "harmonic_leakage": (-1e-300, 0.999, "at least 0 and below 1"),
              "harmonic_regularisation": (-1e-300, 10.0, "at least 0 and at most 10"),
              "harmonic_rate_share": (0.0, 1.0, "above 0 and at most 1")}
    for key, (lo, hi, what) in limits.items():
        if key in params:
            v = params[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo < v <= hi):
                raise InputError(f"controller.{key}: {what}, got {v!r}")
