"""boompump: a MuJoCo testbench for the dynamics and vibration control of truck-mounted concrete pump booms.

The public API, one call each (SI units throughout):

* `load_boom` (a boom file, validated) and `BoomPhysics` (the boom in MuJoCo at a pose, with named read-outs);
* `modes` (natural frequencies, damping ratios, mode shapes) and `linearize` (a python-control `StateSpace`);
* `simulate` (the boom/pump co-simulation of a scenario) returning `Results`, and `open_results` (a results file
  back); `load_scenario` for scenario files;
* `sweep` (stroke frequency × configuration: the resonance map) and `render` (an offscreen clip).

The package is layered, each floor importing only the floors below it: the foundation (`errors`, `io`, `tables`,
`progress`); `boompump.pump` (the concrete pump, folder pump/) beside `boompump.boom` (the boom), which know
nothing of each other; `boompump.coupling` (pipe forces and the linearised coupled plant); `boompump.controllers`
(folder controllers/); `boompump.cosim` (scenarios, the co-simulation loop, results); `boompump.studies`
(sweeps, control evaluation), `boompump.render` (clips, plots) and `boompump.envs` (dm_control); the command line
`boompump.cli` and this API on top. `boompump.models` (folder models/) holds the shipped boom and scenario files.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from boompump._version import __version__

__all__ = ["BoomPhysics", "Results", "Scenario", "linearize", "load_boom", "load_scenario", "modes",
           "open_results", "render", "simulate", "sweep"]

# name -> module that defines it; imported on first use, so `import boompump.pump` stays light
_API = {
    "load_boom": "boompump.boom.boomfile",
    "BoomPhysics": "boompump.boom.physics",
    "modes": "boompump.api",
    "linearize": "boompump.coupling.linear_model",
    "simulate": "boompump.api",
    "Results": "boompump.cosim.results",
    "open_results": "boompump.api",
    "Scenario": "boompump.cosim.scenario",
    "load_scenario": "boompump.cosim.scenario",
    "sweep": "boompump.api",
    "render": "boompump.api",
}

if TYPE_CHECKING:
    from boompump.api import modes, open_results, render, simulate, sweep
    from boompump.boom.boomfile import load_boom
    from boompump.boom.physics import BoomPhysics
    from boompump.coupling.linear_model import linearize
    from boompump.cosim.results import Results
    from boompump.cosim.scenario import Scenario, load_scenario


def __getattr__(name: str) -> Any:
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'boompump' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
