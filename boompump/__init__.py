"""boompump: a MuJoCo testbench for the dynamics and vibration control of truck-mounted concrete pump booms.

Subpackages: ``boompump.pump`` (the concrete pump, top-level folder pump/), ``boompump.controllers``
(top-level controllers/), ``boompump.models`` (the boom files and generated MJCF, top-level models/).
"""

__version__ = "0.1.0"


def render(*args, **kwargs):
    """Render an offscreen clip of a co-simulation: see `boompump.clips.render` (needs the ``render`` extra)."""
    from boompump.clips import render as _render

    return _render(*args, **kwargs)


def linearize(*args, **kwargs):
    """The boom about a configuration's static equilibrium as a python-control StateSpace: see
    `boompump.linear_model.linearize`."""
    from boompump.linear_model import linearize as _linearize

    return _linearize(*args, **kwargs)
