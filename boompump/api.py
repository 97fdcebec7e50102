"""The names a user types first, one call each (re-exported by `boompump`): load a boom, its modes and linear
model, a co-simulation, a sweep, a clip, and results back from disk.

These functions only assemble the subpackages' own pieces (`boompump.boom`, `boompump.coupling`,
`boompump.cosim`, `boompump.studies`, `boompump.render`); they hold no physics. Units are SI throughout.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from boompump.boom.boomfile import Boom, load_boom
from boompump.boom.modal import Modes
from boompump.boom.physics import BoomPhysics
from boompump.errors import InputError

if TYPE_CHECKING:  # the heavier floors load on first use
    import xarray as xr

    from boompump.cosim.results import Results
    from boompump.cosim.scenario import Scenario
    from boompump.studies.sweep import SweepResults


def _boom(boom: Boom | str | Path | None) -> Boom:
    return boom if isinstance(boom, Boom) else load_boom(boom)


def modes(physics_or_config: BoomPhysics | str | None = None, count: int | None = 5, *,
          boom: Boom | str | Path | None = None, angles_deg: list[float] | None = None) -> Modes:
    """Natural frequencies (Hz), damping ratios (1) and mode shapes of the boom about a static equilibrium.

    Parameters
    ----------
    physics_or_config : BoomPhysics or str, optional
        A `BoomPhysics` already at its pose, or a named configuration of the boom (default: the boom file's
        default configuration).
    count : int or None
        How many modes, lowest first (None: all).
    boom : Boom, str or Path, optional
        The boom (or its file) when a configuration name is given; default boom40.
    angles_deg : list of float, optional
        Main joint angles, degrees, instead of a named configuration.

    Returns
    -------
    Modes
        ``frequencies_hz`` (count,), ``damping_ratios`` (count,), ``shapes`` (nv, count) in joint coordinates.
    """
    from boompump.boom.modal import modes as modes_of_physics

    if isinstance(physics_or_config, BoomPhysics):
        if boom is not None or angles_deg is not None:
            raise InputError("modes: give a BoomPhysics or a boom with its configuration/angles, not both")
        return modes_of_physics(physics_or_config, count)
    physics = BoomPhysics(_boom(boom), physics_or_config, angles_deg=angles_deg)
    return modes_of_physics(physics, count)


def simulate(scenario_or_config: Scenario | str | Path = "long-span", *, pump_frequency_hz: float | None = None,
             duration_s: float | None = None, pump: str | Path | None = None, boom: Boom | str | Path | None = None,
             controller: Any = None, out: str | Path | None = None, progress: bool = False) -> Results:
    """Co-simulate the boom and the pump (paper section V) and return the time histories.

    Parameters
    ----------
    scenario_or_config : Scenario, str or Path
        A `Scenario`, a scenario file or a built-in scenario name (movement, pumping, moving-pumping, slew), or a named
        configuration of the boom for steady pumping there (default long-span).
    pump_frequency_hz : float, optional
        Stroke frequency for steady pumping in a configuration, Hz (default 0.40).
    duration_s : float, optional
        Simulated time, s (default the scenario's, or 60 s of steady pumping).
    pump : str or Path, optional
        A pump parameter file or a shipped pump name (e.g. ``high-output``) replacing the scenario's.
    boom : Boom, str or Path, optional
        The boom (or its file) replacing the scenario's (default boom40).
    controller : optional
        A controller of `boompump.controllers` (e.g. from ``make_controller``), or the name of one ("lqg", "imsc",
        "decentralized") to design for the scenario's pose with its defaults.
    out : str or Path, optional
        Also write results.nc, summary.json and the plots into this folder.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    Results
        ``time_s`` (s) and named ``signals`` with their ``units``; ``status`` "complete", "interrupted" or
        "diverged: ..." (the signals end where the run stopped).
    """
    import dataclasses

    from boompump.cosim.scenario import scenario_from_options
    from boompump.cosim.simulation import CoSimulation

    the_boom = None if boom is None else _boom(boom)
    pump_file = None if pump is None else str(pump)
    if isinstance(scenario_or_config, str) and scenario_or_config in (the_boom or load_boom()).configurations:
        scenario = scenario_from_options(None, scenario_or_config, pump_frequency_hz, duration_s, pump_file=pump_file)
    else:
        scenario = scenario_from_options(scenario_or_config, None, pump_frequency_hz, duration_s, pump_file=pump_file)
    if the_boom is not None and isinstance(boom, (str, Path)):
        scenario = dataclasses.replace(scenario, boom=str(boom))
    if isinstance(controller, str):
        from boompump.controllers import make_controller

        b = the_boom or load_boom(scenario.boom)
        controller = make_controller(controller, b, scenario.config or b.default_config)
    results = CoSimulation(scenario, boom=the_boom, controller=controller).run(progress)
    if out is not None:
        from boompump.cosim.results import write_results

        write_results(results, out)
    return results


def open_results(path: str | Path) -> xr.Dataset:
    """A results file back as an `xarray.Dataset`, loaded into memory and the file closed: ``results.nc`` (or the
    folder `simulate` wrote it into), or a sweep's ``sweep.nc`` (or its folder). Every dimension has coordinate
    labels and every variable its ``units`` and ``long_name``; the global attributes hold the status, the inputs'
    text and the CF ones::

        ds = boompump.open_results("out")
        ds.tip5_acceleration.sel(axis="z")           # (time,), m s-2
        ds.joint_angle.sel(joint="joint0")           # (time,), rad
        grid = boompump.open_results("sweep")
        grid.tip5_acceleration_rms.sel(configuration="long-span", frequency=0.4, method="nearest")
    """
    from boompump.io import open_netcdf

    p = Path(path)
    if p.is_dir():
        found = [p / name for name in ("results.nc", "sweep.nc") if (p / name).is_file()]
        if not found:
            raise InputError(f"open_results: no results.nc or sweep.nc in {str(p)!r}")
        p = found[0]
    return open_netcdf(p)


def sweep(configs: str | None = None, *, family: str | None = None, frequencies: str = "0.2:0.5:0.01",
          engine: str = "linear", duration_s: float | None = None, boom: str | Path | None = None,
          pump: str | Path | None = None, out: str | Path = "sweep", workers: int | None = None,
          scheduler: str | None = None, threshold_m_s2: float = 1.0, progress: bool = False) -> SweepResults:
    """Sweep the pump's stroke frequency against the boom's configuration: the resonance map.

    Parameters
    ----------
    configs : str, optional
        Named configurations, comma-separated (default all of the boom file's), or use ``family``.
    family : str, optional
        A family of poses, e.g. ``reach:0:1:30`` (see docs).
    frequencies : str
        ``START:STOP:STEP`` in Hz, or a comma-separated list.
    engine : str
        ``linear`` (frequency response × pump spectrum) or ``time`` (co-simulation per point).
    duration_s : float, optional
        The time engine's simulated time per point, s.
    out : str or Path
        Folder for the resumable point files, sweep.nc and the plots.
    workers, scheduler :
        Local processes, or a Dask scheduler address.
    threshold_m_s2 : float
        Tip-acceleration RMS that separates safe from resonant bands, m/s².

    Returns
    -------
    SweepResults
        ``values[quantity]`` (n_config, n_freq) and the natural frequencies per configuration.
    """
    from boompump.studies.sweep import make_spec, run_sweep, write_sweep

    spec = make_spec(None if boom is None else str(boom), configs, family, frequencies, engine, duration_s,
                     None if pump is None else str(pump))
    results = run_sweep(spec, out, workers, scheduler, progress)
    write_sweep(results, out, threshold_m_s2)
    return results


def render(scenario: Scenario | str | Path | None = None, **options: Any) -> Path:
    """Co-simulate a scenario and write an offscreen clip (MP4 or GIF); returns its path. The options are those
    of `boompump.render.clips.render` (``config``, ``pump_frequency_hz``, ``duration_s`` in s, ``out``, ``width``,
    ``height`` in pixels, ``fps``, ``camera``, ``magnify``, ...). Needs the ``render`` extra."""
    from boompump.render.clips import render as render_clip

    return render_clip(scenario, **options)
