"""Sweeps of the pump's stroke frequency against the boom's configuration: where does pumping drive the boom into
resonance, and how hard?

The grid is configurations (named poses, or a one-parameter family such as ``reach:0:1:9``, m-fold → long-span)
× stroke frequencies (``START:STOP:STEP``, each reachable by the pump). Every point gives the tip acceleration RMS
and peak of links 3 and 5 (m/s², magnitude of the world-frame (x, z) acceleration, the steady state only), the
largest cylinder force amplitude (N, half the peak-to-peak of the dynamic force, over all cylinders) and the
configuration's natural frequencies. On a spatial boom (``planar = false``) the tip accelerations are taken in the
turret's frame (the boom's plane), each point adds the lateral response (`LATERAL_QUANTITIES`: the tip-5 acceleration
along the turret's y axis, RMS and below 4 Hz) and runs at its configuration's slew angle (a named configuration's
``slew_deg``); the pumping response does not depend on it (tests/test_sweep_spatial.py). Two engines:

``linear`` (fast)
    The linear engine of `boompump.coupling.linear_response`, factored for a grid. With ``hydrostatic=False`` the pipe forces
    on a fixed path are, exactly, a sum of three pump signals times three geometric force patterns
    (`boompump.pump.pipeline`): segment j carries A f(t) d_j, bend i carries A (t_i-1 − t_i)(p'(t) − g(t) s_i), with
    f the friction gradient, p' = P_in − ρ g h + ρ v² the dynamic inlet pressure plus momentum flux, g = f + ρ a the
    pressure gradient, d_j the segment vectors, t the unit tangents and s_i the arc length. So:

    * per frequency (once): the pump runs alone against a head; the harmonics of (f, p', g) on its measured stroke
      rhythm are `PumpSpectrum`;
    * per configuration (once): equilibrium, M R K (`boompump.boom.modal.linearize`), the three patterns mapped to
      generalised forces through the point Jacobians, the tip Jacobians and the cylinder-force sensitivities,
      all projected on the (complete) modal basis of the first-order system: `ConfigurationModel`;
    * per point: a modal superposition over all modes for all harmonics at once (a few small matrix products).

    Approximation (the only one beyond `harmonic_response`'s): the pump's dynamic signals depend on the static head
    it pumps against (by ~10 % between 3 m and 42 m), so per frequency the spectra are computed on a grid of heads
    ``HEAD_STEP_M`` apart (only the nodes that bracket a configuration's head) and interpolated linearly in head;
    with 10 m nodes this stays within 2 % of the spectrum at the exact head (tests/test_sweep.py).

``time`` (ground truth)
    The full nonlinear co-simulation (`boompump.cosim.simulation`) of steady pumping for ``duration_s`` (default 110 s: the
    start transient has decayed), with the steady values over the last ``STEADY_WINDOW_S`` seconds.

`run_sweep` runs the points in-process, on a process pool started once per sweep, or on a Dask cluster, persists
every finished point at once in ``DIR/points/`` (one JSON file each, written atomically, named by a hash of what
defines the point), so a rerun with the same arguments recomputes none of the finished points, and a damaged point
file is recomputed (one line on stderr); a failed point is recorded with its error. The linear engine's pump
spectra are cached on disk (`SpectrumCache`, under `cache_dir`: ``$BOOMPUMP_CACHE_DIR``, else the user's cache
folder), keyed by the pump's parameters and file, the frequency, the head node and the pump model's code.
`write_sweep` writes the labelled grid (netCDF) and the plots.
"""

from __future__ import annotations

from . import executors, linear_engine, outputs, run, spec, spectra, time_engine
from .linear_engine import ConfigurationModel, configuration_model, linear_point, time_grid
from .linear_engine import set_slew
from .outputs import plot_lateral_map, plot_resonance_map, read_sweep, safe_band, write_netcdf, write_sweep
from .run import SweepResults, run_sweep
from .spec import (HEAD_STEP_M, LATERAL_QUANTITIES, N_HARMONICS, N_MODES, QUANTITIES, STEADY_WINDOW_S, Configuration,
                   SweepSpec,
                   family_configurations, make_spec, named_configurations, parse_frequencies)
from .spectra import (PumpSpectrum, SpectrumCache, cache_dir, head_nodes, interpolate_spectrum, pipe_head_m,
                      pump_parameters, pump_spectrum)
from .time_engine import time_point

__all__ = [
    "HEAD_STEP_M", "STEADY_WINDOW_S", "N_HARMONICS", "N_MODES", "QUANTITIES", "LATERAL_QUANTITIES",
    "Configuration", "SweepSpec", "parse_frequencies", "named_configurations", "family_configurations", "make_spec",
    "PumpSpectrum", "pump_spectrum", "interpolate_spectrum", "head_nodes", "pipe_head_m", "pump_parameters",
    "SpectrumCache", "cache_dir",
    "ConfigurationModel", "configuration_model", "time_grid", "linear_point", "set_slew",
    "time_point",
    "SweepResults", "run_sweep",
    "safe_band", "write_netcdf", "read_sweep", "plot_resonance_map", "plot_lateral_map", "write_sweep",
]
