"""dm_control environments of the boom (`boompump.envs.boom`): ``load(task_name, **options)``.

>>> env = load("damp_long_span", task_kwargs={"random": 0}, time_limit=10.0)
>>> ts = env.reset()

Tasks (``TASKS``): ``damp_long_span`` (long span, pumping at the first natural frequency: damp the tip) and
``move_and_settle`` (a minimum-jerk move to a target pose, then stop the ring-down) and ``place_tip`` (put the
tip on a target drawn per episode and hold it still, `boompump.envs.place_tip`), on boom40 (or ``boom=``, a
spatial boom too, but for ``place_tip``, whose inverse kinematics is planar); ``damp_slew`` (a spatial boom slews
30° and stops: damp the lateral ring-down through the slew drive, `boompump.envs.damp_slew`; boom40-spatial).
Conventions (units, actions, observations, rewards) are in `boompump.envs.boom`.
"""

from __future__ import annotations

from boompump.envs.boom import SUITE, Physics
from boompump.envs import damp_slew as _damp_slew  # noqa: F401  (registers damp_slew)
from boompump.envs import place_tip as _place_tip  # noqa: F401  (registers place_tip)

TASKS = SUITE  # name -> factory returning a dm_control control.Environment

__all__ = ["TASKS", "Physics", "load"]


def load(task_name: str, task_kwargs: dict | None = None, environment_kwargs: dict | None = None, **options):
    """The environment of a named task.

    ``task_kwargs`` (dm_control suite style, e.g. ``{"random": seed}``) and ``options`` (e.g. ``time_limit``,
    ``control_timestep``, ``boom``, ``pump_frequency_hz``, ``action_bound_m``) are passed to the task's factory
    together; ``environment_kwargs`` go to ``control.Environment``.
    """
    if task_name not in TASKS:
        raise KeyError(f"unknown task {task_name!r}; known: {', '.join(sorted(TASKS))}")
    kwargs = dict(task_kwargs or {})
    kwargs.update(options)
    return TASKS[task_name](environment_kwargs=environment_kwargs, **kwargs)
