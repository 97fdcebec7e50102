"""Results of a co-simulation on disk: one self-describing netCDF file, summary.json and the plots.

File format: CF-1.8 netCDF written by xarray (`to_dataset`, `Results.to_xarray`): netCDF-4 (HDF5, zlib) when
h5netcdf or netCDF4 is installed, else netCDF-3 (scipy); any netCDF tool (xarray, ncdump, MATLAB, Panoply)
opens it. Every dimension has a coordinate (time in s, axis x/z, the boom's link and joint names, chambers
C1..C4, pistons, pipe points by index), so ``ds.tip5_acceleration.sel(axis="z")`` works; every variable carries
``units`` and ``long_name``; global attributes hold the CF ones (Conventions, title, institution, source,
history), the run status, the scenario and boom file (TOML text, UTF-8) and the natural frequencies. All files
are written to a temporary name and renamed into place, so a crash or Ctrl-C never leaves a half-written file
that looks complete; a diverged or interrupted run is still written, with its ``status`` saying so.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from boompump._version import __version__
from boompump.cosim.analysis import analysis_window, section_fatigue, tip_placement
from boompump.boom.boomfile import Boom
from boompump.cosim.scenario import Scenario
from boompump.io import atomic_netcdf, atomic_write_text, open_netcdf
from boompump.io import read_netcdf as read_netcdf_file


@dataclass
class Results:
    """Time histories of a co-simulation (SI units), with the inputs that made them.

    ``signals`` maps a signal name to its samples at ``time_s`` ((n,) or (n, k)), with ``units`` and
    ``descriptions`` under the same names; ``status`` is "complete", "interrupted" or "diverged: ..." (the
    signals then end where the run stopped).
    """

    boom: Boom
    scenario: Scenario
    time_s: np.ndarray
    signals: dict[str, np.ndarray]  # name -> (n,) or (n, k)
    units: dict[str, str]
    descriptions: dict[str, str]
    status: str = "complete"  # or "diverged: ..." / "interrupted"
    wall_time_s: float = 0.0
    natural_frequencies_hz: list[float] = field(default_factory=list)
    n_steps: int = 0

    def to_xarray(self):
        """The `xarray.Dataset` that results.nc holds (`to_dataset`): ``ds.tip5_acceleration.sel(axis="z")``,
        ``ds.joint_angle.sel(joint="joint0")``, ``ds.pump_chamber_pressure.sel(chamber="C1")``."""
        return to_dataset(self)

    @property
    def real_time_factor(self) -> float:
        return float(self.time_s[-1] / self.wall_time_s) if self.wall_time_s > 0 and len(self.time_s) else 0.0


def dominant_frequency_hz(t: np.ndarray, x: np.ndarray) -> float:
    """Frequency of the largest peak of the amplitude spectrum (Hann window, mean removed), Hz."""
    if len(x) < 8:
        return float("nan")
    x = (x - x.mean()) * np.hanning(len(x))
    n = 8 * len(x)  # zero padding: a finer frequency grid for the peak
    spec = np.abs(np.fft.rfft(x, n))
    f = np.fft.rfftfreq(n, t[1] - t[0])
    spec[f < 0.05] = 0.0
    return float(f[np.argmax(spec)])


def summary(results) -> dict:
    w = analysis_window(results)
    a = results.signals["tip5_acceleration"][w]
    mag = np.hypot(a[:, 0], a[:, 1])
    t = results.time_s[w]
    force = np.abs(results.signals["cylinder_force"])
    return {
        "status": results.status,
        "simulated_time_s": float(results.time_s[-1]) if len(results.time_s) else 0.0,
        "analysis_window_s": [float(t[0]), float(t[-1])] if len(t) else [],
        "tip_acceleration_rms_m_s2": float(np.sqrt(np.mean(mag**2))),
        "tip_acceleration_peak_m_s2": float(mag.max()) if len(mag) else float("nan"),
        "tip_vertical_acceleration_rms_m_s2": float(np.sqrt(np.mean(a[:, 1] ** 2))),
        "tip3_acceleration_rms_m_s2": float(np.sqrt(np.mean(np.sum(results.signals["tip3_acceleration"][w] ** 2, 1)))),
        "dominant_frequency_hz": dominant_frequency_hz(t, a[:, 1]),
        "max_cylinder_force_n": float(force.max()),
        "max_cylinder_force_per_cylinder_n": force.max(axis=0).tolist(),
        "max_inlet_pressure_pa": float(results.signals["pump_inlet_pressure"].max()),
        "natural_frequencies_hz": results.natural_frequencies_hz,
        "real_time_factor": results.real_time_factor,
        "wall_time_s": results.wall_time_s,
        "boompump_version": __version__,
    } | tip_placement(results, w) | section_fatigue(results, w) | lateral_response(results, w)


def lateral_response(results, window) -> dict:
    """A spatial boom's lateral tip response (empty when planar): the RMS of the link-5 tip's lateral acceleration
    over the analysis window, and the residual lateral displacement, the RMS (mm) of its lateral position about the
    commanded boom plane over the last 10 s, or from the last slew's end when that is later."""
    sig, t = results.signals, results.time_s
    if "tip5_lateral_position" not in sig or len(t) == 0:
        return {}
    slews = results.scenario.slews
    start = max(t[-1] - 10.0, max((mv.start_s + mv.duration_s for mv in slews), default=-np.inf))
    last = t >= start
    y = sig["tip5_lateral_position"][last]
    return {"tip_lateral_acceleration_rms_m_s2": float(np.sqrt(np.mean(sig["tip5_lateral_acceleration"][window] ** 2))),
            "tip_lateral_residual_rms_mm": float(np.sqrt(np.mean(y**2)) * 1e3) if len(y) else float("nan"),
            "tip_lateral_residual_window_s": [float(t[last][0]), float(t[-1])] if len(y) else []}


# the labelled dimensions of the signals beyond time: signal -> its dimension (then "axis" for (x, z) pairs)
_DIMENSION = {"inclination": "link", "joint_angle": "joint", "cylinder_stroke": "joint",
              "cylinder_stroke_command": "joint", "control_correction": "joint", "cylinder_force": "joint",
              "cylinder_pressure": "joint", "cylinder_piston_pressure": "joint", "cylinder_rod_pressure": "joint",
              "cylinder_valve_opening": "joint", "pump_chamber_pressure": "chamber", "pump_piston_position": "piston",
              "pipe_force_on_link": "link", "pipe_path": "pipe_point", "tip3_acceleration": "axis",
              "tip5_acceleration": "axis", "tip3_position": "axis", "tip5_position": "axis",
              "section_stress_top": "section", "section_stress_bottom": "section",
              "section_bending_moment": "section", "section_axial_force": "section", "section_shear_force": "section"}


def _labels(results) -> dict:
    """Coordinate values and attributes of every dimension but time."""
    boom, sig = results.boom, results.signals
    joints = [j.name for j in boom.joints if j.cylinder is not None]
    if len(joints) != sig["joint_angle"].shape[1]:
        joints = [f"joint{i}" for i in range(sig["joint_angle"].shape[1])]
    n_points = sig["pipe_path"].shape[1]
    spots = boom.sections.hot_spots
    sections = ([s.name for s in spots],
                {"long_name": "monitored section (boom file [[hot_spots]])",
                 "link": [s.link for s in spots], "position_m": [s.position_m for s in spots],
                 "detail_category_mpa": [s.detail_category_mpa for s in spots],
                 "gamma_mf": [s.gamma_mf for s in spots]})
    return {
        "section": sections,
        "axis": (["x", "z"], {"long_name": "component in the boom plane: x horizontal away from the truck, z up"}),
        "link": ([l.name for l in boom.links], {"long_name": "boom link, from the turret out"}),
        "joint": (joints, {"long_name": "main joint driven by a cylinder, from the turret out"}),
        "chamber": ([f"C{i}" for i in range(1, 5)], {"long_name": "oil chamber of the pump's drive cylinders"}),
        "piston": (["piston1", "piston2"], {"long_name": "concrete piston (delivery cylinder 1, 2)"}),
        "pipe_point": (np.arange(n_points, dtype="i4"),
                       {"units": "1", "long_name": "index of the pipe point, pump outlet first"}),
    }


def to_dataset(results, written_by: str = "boompump.cosim.results.to_dataset"):
    """The results as an `xarray.Dataset`, CF-1.8: a coordinate for every dimension (time in s; axis x/z; the
    boom's link and joint names; chambers C1..C4; piston1, piston2; pipe points by index), every signal with its
    ``units`` and ``long_name``, the inputs (scenario and boom file text) and the status as attributes;
    ``written_by`` names the function in the ``history`` line (the command line when run as ``boompump``)."""
    import xarray as xr

    from boompump.io import history, tidy_dataset

    labels = _labels(results)
    data_vars = {}
    for name, values in results.signals.items():
        dims = ("time",) + (() if values.ndim == 1 else (_DIMENSION[name],)) + (("axis",) if values.ndim == 3 else ())
        attrs = {"units": results.units[name], "long_name": results.descriptions[name]}
        if name.startswith("section_stress"):  # the EN 1993-1-9 details the stresses are judged against
            attrs["detail_category_mpa"] = np.array([s.detail_category_mpa for s in results.boom.sections.hot_spots])
        data_vars[name] = (dims, np.asarray(values, dtype="f8"), attrs)
    used = {d for dims, _, _ in data_vars.values() for d in dims}
    coords = {"time": ("time", np.asarray(results.time_s, dtype="f8"),
                       {"units": "s", "long_name": "simulated time", "axis": "T"})}
    coords.update({dim: (dim, np.asarray(values), attrs) for dim, (values, attrs) in labels.items() if dim in used})
    attrs = {
        "Conventions": "CF-1.8",
        "title": f"boompump co-simulation: {results.scenario.name} on {results.boom.name}",
        "institution": "boompump",
        "source": f"boompump {__version__}",
        "history": history(written_by),
        "status": results.status,
        "scenario_toml": results.scenario.source or "",
        "boom_toml": results.boom.source or "",
        "natural_frequencies_hz": np.asarray(results.natural_frequencies_hz or [np.nan], dtype="f8"),
        "conventions": "boom plane x (horizontal, away from the truck) and z (up); SI units; pressures gauge",
    }
    return tidy_dataset(xr.Dataset(data_vars, coords, attrs))


def write_netcdf(results, path, engine: str | None = None) -> str:
    """results.nc: `to_dataset` written atomically (`boompump.io.atomic_netcdf`: netCDF-4 with zlib when h5netcdf
    or netCDF4 is installed, else netCDF-3; ``engine`` forces one). Returns the engine used."""
    return atomic_netcdf(to_dataset(results, "boompump.cosim.results.write_netcdf"), path, engine)


def open_dataset(path):
    """A results file (or the folder holding results.nc) back as the `xarray.Dataset` that `to_dataset` made,
    loaded into memory, the file closed."""
    p = Path(path)
    return open_netcdf(p / "results.nc" if p.is_dir() else p)


def read_netcdf(path) -> dict:
    """Read a results file back: {'time': ..., name: array, 'attrs': {...}, 'units': {...}} (copies; the
    coordinates too). Older scripts' view; `open_dataset` (`boompump.open_results`) gives the labelled Dataset."""
    return read_netcdf_file(path)


def plot_results(results, out_dir) -> list[Path]:
    """The plots a user looks at first (`boompump.cosim.plots`), written into ``out_dir``; returns their paths."""
    import matplotlib.pyplot as plt

    from boompump.cosim import plots  # (matplotlib loads only when plots are drawn)

    paths = []
    for name, plot in (("tip_acceleration.png", plots.plot_tip_acceleration),
                       ("tip_acceleration_spectrum.png", plots.plot_spectrum), ("pump.png", plots.plot_pump),
                       ("envelope.png", plots.plot_envelope)):
        paths.append(Path(out_dir) / name)
        plt.close(plot(results, paths[-1]))
    if "section_stress_top" in results.signals and len(results.time_s) >= 8:
        for name, plot in (("section_stress.png", plots.plot_section_stress),
                           ("section_life.png", plots.plot_section_life)):
            paths.append(Path(out_dir) / name)
            plt.close(plot(results, paths[-1]))
    return paths


def write_results(results, out_dir) -> dict:
    """Write results.nc, summary.json and the plots into out_dir; returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_netcdf(results, out / "results.nc")
    s = summary(results)
    s["files"] = ["results.nc", "summary.json"] + [p.name for p in plot_results(results, out)]
    atomic_write_text(out / "summary.json", json.dumps(s, indent=2, allow_nan=True) + "\n")
    return s
