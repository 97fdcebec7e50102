"""results.nc and sweep.nc as the ecosystem reads them: xarray Datasets following CF-1.8, written atomically.

Every dimension has a coordinate, so every signal of a co-simulation and every quantity of a sweep is selected by
its labels (``ds.tip5_acceleration.sel(axis="z")``, ``ds.joint_angle.sel(joint="joint0")``,
``grid.tip5_acceleration_rms.sel(configuration="long-span", frequency=0.4, method="nearest")``) and equals what
was computed; netCDF-4 (h5netcdf) and netCDF-3 (scipy) read back equal; non-ASCII scenario and boom names and
texts survive both (the API and the command line); an interrupted write leaves the previous file as it was.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from importlib.util import find_spec

import numpy as np
import pytest
import xarray as xr

import boompump
from boompump import models
from boompump.cosim.results import read_netcdf, write_netcdf, write_results
from boompump.cosim.scenario import pumping_scenario
from boompump.cosim.simulation import run_scenario
from boompump.errors import InputError, OutputError
from boompump.io import ENGINE_VARIABLE, netcdf_engine
from boompump.studies import sweep

HAVE_H5NETCDF = find_spec("h5netcdf") is not None and find_spec("h5py") is not None
ENGINES = [pytest.param("h5netcdf", marks=pytest.mark.skipif(not HAVE_H5NETCDF, reason="h5netcdf/h5py not "
                                                             "installed (pip install 'boompump[netcdf4]')")),
           "scipy"]
CF_GLOBALS = ("Conventions", "title", "institution", "source", "history")


@pytest.fixture(scope="module")
def results():
    return run_scenario(pumping_scenario("long-span", 0.45, 2.0), progress=False)


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    spec = sweep.make_spec(configs="long-span,m-fold", frequencies="0.40:0.44:0.02")
    return sweep.run_sweep(spec, tmp_path_factory.mktemp("sweep"), workers=1)


def _same(a: xr.Dataset, b: xr.Dataset) -> None:
    """Identical but for the history line (its time and the writer's name)."""
    xr.testing.assert_identical(a.assign_attrs(history=""), b.assign_attrs(history=""))


def _has_units_and_long_names(ds: xr.Dataset) -> None:
    for name, var in ds.variables.items():
        assert var.attrs.get("long_name"), name
        if var.dtype.kind != "U":  # text labels carry no unit
            assert var.attrs.get("units"), name
    for key in CF_GLOBALS:
        assert ds.attrs[key], key
    assert ds.attrs["Conventions"] == "CF-1.8"
    assert ds.attrs["history"].split()[1:3] == ["boompump", boompump.__version__]
    for dim in ds.dims:
        assert dim in ds.coords, dim


# ------------------------------------------------------------------------------------------------ co-simulation
@pytest.mark.parametrize("engine", ENGINES)
def test_every_signal_is_selectable_by_its_labels_and_equals_the_results(results, engine, tmp_path):
    write_netcdf(results, tmp_path / "results.nc", engine=engine)
    ds = boompump.open_results(tmp_path)
    _has_units_and_long_names(ds)
    np.testing.assert_array_equal(ds.time.values, results.time_s)
    assert ds.time.units == "s" and ds.status == "complete"
    assert list(ds.axis.values) == ["x", "z"] and list(ds.chamber.values) == ["C1", "C2", "C3", "C4"]
    assert list(ds.joint.values) == [j.name for j in results.boom.joints if j.cylinder is not None]
    assert list(ds.link.values) == [link.name for link in results.boom.links]
    assert list(ds.pipe_point.values) == list(range(results.signals["pipe_path"].shape[1]))
    assert set(results.signals) <= set(ds.data_vars)
    for name, values in results.signals.items():
        var = ds[name]
        assert var.units == results.units[name] and var.long_name == results.descriptions[name]
        assert var.dims[0] == "time" and var.shape == values.shape, name
        np.testing.assert_array_equal(var.values, values)
        if values.ndim == 1:
            continue
        for i, label in enumerate(ds[var.dims[1]].values):
            column = var.sel({var.dims[1]: label})
            if values.ndim == 2:
                np.testing.assert_array_equal(column.values, values[:, i], err_msg=f"{name}[{label}]")
            else:
                for k, axis in enumerate(("x", "z")):
                    np.testing.assert_array_equal(column.sel(axis=axis).values, values[:, i, k])
    # the brief's examples, by name
    np.testing.assert_array_equal(ds.tip5_acceleration.sel(axis="z"), results.signals["tip5_acceleration"][:, 1])
    np.testing.assert_array_equal(ds.joint_angle.sel(joint="joint0"), results.signals["joint_angle"][:, 0])
    np.testing.assert_array_equal(ds.pump_chamber_pressure.sel(chamber="C4"),
                                  results.signals["pump_chamber_pressure"][:, 3])
    assert float(ds["head"].sel(time=1.001, method="nearest")) == results.signals["head"][50]
    # the Dataset in memory is the one on disk; the old dict readers still read it
    _same(results.to_xarray(), ds)
    data = read_netcdf(tmp_path / "results.nc")
    assert data["units"]["tip5_acceleration"] == "m s-2" and data["attrs"]["status"] == "complete"
    np.testing.assert_array_equal(data["pipe_path"], results.signals["pipe_path"])


def test_both_engines_read_back_equal_missing_values_and_status_included(results, tmp_path):
    if not HAVE_H5NETCDF:
        pytest.skip("h5netcdf/h5py not installed (pip install 'boompump[netcdf4]')")
    sig = {k: v.copy() for k, v in results.signals.items()}
    sig["tip5_acceleration"][-5:] = np.nan  # missing samples: the float variables' _FillValue is NaN
    broken = dataclasses.replace(results, signals=sig, status="diverged: at t = 1.9 s (non-finite accelerations)")
    assert write_netcdf(broken, tmp_path / "a.nc", engine="h5netcdf") == "h5netcdf"
    assert write_netcdf(broken, tmp_path / "b.nc", engine="scipy") == "scipy"
    assert (tmp_path / "a.nc").read_bytes()[:4] == b"\x89HDF" and (tmp_path / "b.nc").read_bytes()[:4] == b"CDF\x02"
    a, b = boompump.open_results(tmp_path / "a.nc"), boompump.open_results(tmp_path / "b.nc")
    _same(a, b)
    _same(a, broken.to_xarray())
    assert a.status == b.status == broken.status
    assert np.isnan(a.tip5_acceleration.values[-5:]).all() and np.isfinite(a.tip5_acceleration.values[:-5]).all()
    for ds in (a, b):
        assert np.isnan(ds.tip5_acceleration.encoding["_FillValue"])
        assert "_FillValue" not in ds.time.encoding and "_FillValue" not in ds.pipe_point.encoding
    assert a.tip5_acceleration.encoding.get("zlib") and not b.tip5_acceleration.encoding.get("zlib")
    np.testing.assert_array_equal(a.attrs["natural_frequencies_hz"], results.natural_frequencies_hz)


def test_the_engine_is_netcdf4_when_installed_and_can_be_forced(monkeypatch):
    monkeypatch.delenv(ENGINE_VARIABLE, raising=False)
    expected = "h5netcdf" if HAVE_H5NETCDF else "netcdf4" if find_spec("netCDF4") else "scipy"
    assert netcdf_engine() == expected
    monkeypatch.setenv(ENGINE_VARIABLE, "scipy")
    assert netcdf_engine() == "scipy" and netcdf_engine("h5netcdf") == "h5netcdf"
    with pytest.raises(InputError, match="netCDF engine: must be one of"):
        netcdf_engine("zarr")


# ------------------------------------------------------------------------------------------------ sweep
@pytest.mark.parametrize("engine", ENGINES)
def test_every_sweep_quantity_is_selectable_by_configuration_and_frequency(grid, engine, tmp_path):
    sweep.write_netcdf(grid, tmp_path / "sweep.nc", 1.0, engine=engine)
    ds = boompump.open_results(tmp_path)
    _has_units_and_long_names(ds)
    labels = [c.label for c in grid.spec.configurations]
    assert list(ds.configuration.values) == labels and list(ds.configuration_label.values) == labels
    np.testing.assert_array_equal(ds.frequency.values, grid.spec.frequencies_hz)
    for q, (units, _) in sweep.QUANTITIES.items():
        assert ds[q].units == units and ds[q].dims == ("configuration", "frequency")
        for ci, label in enumerate(labels):
            for fi, f in enumerate(grid.spec.frequencies_hz):
                assert ds[q].sel(configuration=label, frequency=f).item() == grid.values[q][ci, fi], (q, label, f)
                near = ds[q].sel(configuration=label, frequency=f + 0.004, method="nearest")
                assert near.item() == grid.values[q][ci, fi]
    assert ds.tip5_acceleration_rms.sel(configuration="long-span", frequency=0.4, method="nearest").item() == \
        grid.values["tip5_acceleration_rms"][0, 0]
    np.testing.assert_array_equal(ds.natural_frequency.sel(mode=1), grid.natural_frequencies_hz[:, 0])
    np.testing.assert_array_equal(ds.joint_angle.sel(joint="joint0"), [c.angles_deg[0] for c in grid.spec.configurations])
    safe = grid.values["tip5_acceleration_rms"] < 1.0
    np.testing.assert_array_equal(ds.safe.values.astype(bool), safe)
    assert ds.attrs["threshold_m_s2"] == 1.0 and ds.attrs["engine"] == "linear"
    assert np.isnan(ds.tip5_acceleration_rms.encoding["missing_value"])
    _same(ds, sweep.outputs.to_dataset(grid, 1.0))
    old = sweep.read_sweep(tmp_path / "sweep.nc")  # the dict view scripts used
    assert old["labels"] == labels and old["units"]["frequency"] == "Hz"
    np.testing.assert_array_equal(old["tip5_acceleration_rms"], grid.values["tip5_acceleration_rms"])


# ------------------------------------------------------------------------------------------------ non-ASCII inputs
def _german_inputs(folder):
    """A boom file with a German comment, a degree sign and non-ASCII names, and a scenario 'Pumpversuch Höhe'."""
    boom_text = ("# Betonpumpe 40 m: Neigungen in °, Höhe über Grund in m (geprüft für Straßenbaustellen)\n"
                 + models.path("boom40.toml").read_text(encoding="utf-8")
                 .replace('name = "boom40"', 'name = "Mast 40 m – Höhe"', 1)
                 .replace('name = "link1"', 'name = "Ausleger_Ä1"', 1))
    boom_file = folder / "mast_höhe.toml"
    boom_file.write_text(boom_text, encoding="utf-8")
    scenario_text = (f'# Pumpversuch bei 0,45 Hz, Mast gestreckt (0°)\nname = "Pumpversuch Höhe"\n'
                     f'boom = "{boom_file}"\nconfig = "long-span"\nduration_s = 1.0\n\n'
                     f'[pump]\nstroke_frequency_hz = 0.45\n')
    scenario_file = folder / "pumpversuch.toml"
    scenario_file.write_text(scenario_text, encoding="utf-8")
    return boom_text, scenario_file, scenario_text


def _check_german(ds, boom_text, scenario_text):
    assert ds.title == "boompump co-simulation: Pumpversuch Höhe on Mast 40 m – Höhe"
    assert ds.scenario_toml == scenario_text and ds.boom_toml == boom_text
    assert "°" in ds.boom_toml and "Höhe über Grund" in ds.boom_toml
    assert ds.link.values[0] == "Ausleger_Ä1"
    assert ds.inclination.sel(link="Ausleger_Ä1").shape == ds.time.shape


@pytest.mark.parametrize("engine", ENGINES)
def test_a_german_scenario_and_boom_file_write_and_read_back_intact(engine, tmp_path, monkeypatch):
    monkeypatch.setenv(ENGINE_VARIABLE, engine)
    boom_text, scenario_file, scenario_text = _german_inputs(tmp_path)
    res = boompump.simulate(scenario_file, out=tmp_path / "out")
    assert res.status == "complete" and res.scenario.name == "Pumpversuch Höhe"
    ds = boompump.open_results(tmp_path / "out")
    _check_german(ds, boom_text, scenario_text)
    _same(ds, res.to_xarray())
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "complete" and "results.nc" in summary["files"]


@pytest.mark.parametrize("engine", ENGINES)
def test_the_command_line_writes_a_german_scenario(engine, tmp_path):
    boom_text, scenario_file, scenario_text = _german_inputs(tmp_path)
    out = tmp_path / "Ergebnisse Höhe"
    env = {**os.environ, ENGINE_VARIABLE: engine}
    proc = subprocess.run([sys.executable, "-m", "boompump", "simulate", "--scenario", str(scenario_file), "--out",
                           str(out)], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "Pumpversuch Höhe: complete" in proc.stdout
    ds = boompump.open_results(out / "results.nc")
    _check_german(ds, boom_text, scenario_text)
    assert ds.history.endswith(f"boompump {boompump.__version__} simulate --scenario {scenario_file} --out '{out}'")
    assert (out / "results.nc").read_bytes()[:4] == (b"\x89HDF" if engine == "h5netcdf" else b"CDF\x02")


# ------------------------------------------------------------------------------------------------ atomic writes
@pytest.mark.parametrize("error, raised", [(RuntimeError("disk pulled out midway"), RuntimeError),
                                           (KeyboardInterrupt(), KeyboardInterrupt),
                                           (OSError(28, "No space left on device"), OutputError)],
                         ids=["error", "ctrl-c", "disk-full"])
@pytest.mark.parametrize("engine", ENGINES)
def test_an_interrupted_write_leaves_the_previous_file_intact(results, engine, error, raised, tmp_path,
                                                               monkeypatch):
    write_results(results, tmp_path)
    before = (tmp_path / "results.nc").read_bytes()
    original = xr.Dataset.to_netcdf

    def half_then_fail(self, path, *args, **kwargs):
        original(self, path, *args, **kwargs)
        with open(path, "r+b") as f:  # half a file under the temporary name, then the failure
            f.truncate(os.path.getsize(path) // 2)
        raise error

    monkeypatch.setattr(xr.Dataset, "to_netcdf", half_then_fail)
    later = dataclasses.replace(results, status="interrupted")
    with pytest.raises(raised) as caught:
        write_netcdf(later, tmp_path / "results.nc", engine=engine)
    if raised is OutputError:  # one line naming the file and the system's reason
        assert str(caught.value) == f"cannot write {str(tmp_path / 'results.nc')!r}: No space left on device"
    assert (tmp_path / "results.nc").read_bytes() == before
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    monkeypatch.undo()
    assert boompump.open_results(tmp_path).status == "complete"


def test_open_results_says_what_is_missing(tmp_path):
    with pytest.raises(InputError, match="no results.nc or sweep.nc in"):
        boompump.open_results(tmp_path)
    with pytest.raises(InputError, match="no such netCDF file"):
        boompump.open_results(tmp_path / "results.nc")
    (tmp_path / "results.nc").write_text("not netCDF")
    with pytest.raises(InputError, match="cannot read as netCDF"):
        boompump.open_results(tmp_path)
