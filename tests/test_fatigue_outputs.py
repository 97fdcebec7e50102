"""Stresses and fatigue through the tool: simulate's results.nc, summary.json and plots (issue 15)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from boompump import fatigue
from boompump.boom.boomfile import load_boom
from boompump.boom.loads import SectionLoads
from boompump.boom.physics import BoomPhysics
from boompump.cli import main


@pytest.fixture(scope="module")
def resonant_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fatigue") / "run"
    assert main(["simulate", "--config", "long-span", "--pump-frequency", "0.47", "--duration", "40",
                 "--out", str(out)]) == 0
    return out


def test_results_carry_section_stresses(resonant_run):
    """results.nc: stress histories in MPa over (time, section), the hot spots' names as the coordinate, their detail
    categories as attributes; summary.json: per-section fatigue, the worst section and the tip placement."""
    import xarray as xr

    boom = load_boom()
    with xr.open_dataset(resonant_run / "results.nc") as ds:
        top = ds.section_stress_top.load()
        assert top.dims == ("time", "section") and top.attrs["units"] == "MPa"
        assert list(ds.section.values) == [s.name for s in boom.sections.hot_spots]
        assert list(top.attrs["detail_category_mpa"]) == [s.detail_category_mpa for s in boom.sections.hot_spots]
        bottom = ds.section_stress_bottom.load()
        t = ds.time.values
    summary = json.loads((resonant_run / "summary.json").read_text())
    keys = {"damage_per_hour", "life_hours", "equivalent_stress_range_mpa", "max_stress_range_mpa", "detail_category_mpa"}
    assert set(summary["fatigue"]) == {s.name for s in boom.sections.hot_spots}
    assert all(keys <= set(v) for v in summary["fatigue"].values())
    assert summary["worst_section"] in summary["fatigue"]
    assert {"section_stress.png", "section_life.png"} <= set(summary["files"])
    assert summary["tip_displacement_rms_mm"] > 0 and summary["tip_displacement_peak_to_peak_mm"] > 0
    # the summary's damage is boompump.fatigue's of the file's stresses over the analysis window
    lo, hi = summary["analysis_window_s"]
    w = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    spot = next(s for s in boom.sections.hot_spots if s.name == summary["worst_section"])
    k = [s.name for s in boom.sections.hot_spots].index(spot.name)
    duration = hi - lo + (t[1] - t[0])
    worst = max((fatigue.assess(x.values[w, k], duration, spot.detail_category_mpa, spot.gamma_mf) for x in (top, bottom)),
                key=lambda r: r.damage_per_hour)
    assert summary["fatigue"][spot.name]["damage_per_hour"] == pytest.approx(worst.damage_per_hour, rel=1e-9)
    # resonant pumping in long-span costs life: the worst section has a finite one, all lives are consistent
    assert summary["fatigue"][spot.name]["life_hours"] == pytest.approx(1.0 / worst.damage_per_hour, rel=1e-9)


def test_recorded_stresses_start_from_the_static_ones(resonant_run):
    """Before the pump starts the recorded section stresses are those of `boompump loads` at the same pose."""
    import xarray as xr

    boom = load_boom()
    physics = BoomPhysics(boom, "long-span")
    static = SectionLoads(physics).now().stress_top_pa[0] / 1e6
    with xr.open_dataset(resonant_run / "results.nc") as ds:
        first = ds.section_stress_top.isel(time=0).values
    assert np.allclose(first, static, rtol=2e-3, atol=0.05)


def test_control_eval_reports_life_extension_and_placement():
    """control-eval's report: per section the lives open and closed loop and their ratio (the damages' ratio), the
    tip placement of both runs; at long-span resonance the LQG lengthens the worst section's life and steadies the tip."""
    from boompump.studies.control_eval import evaluate

    rep = evaluate("lqg", "long-span", resonant=True, duration_s=40.0)["report"]
    boom = load_boom()
    assert set(rep["fatigue"]) == {s.name for s in boom.sections.hot_spots}
    for name, f in rep["fatigue"].items():
        if f["damage_per_hour"] > 0:
            assert f["life_extension_factor"] == pytest.approx(f["damage_per_hour_open_loop"] / f["damage_per_hour"])
        else:
            assert f["life_extension_factor"] is None
    worst = rep["fatigue"][rep["worst_section_open_loop"]]
    assert worst["damage_per_hour_open_loop"] > 0 and worst["damage_per_hour"] < worst["damage_per_hour_open_loop"]
    assert rep["tip_displacement_rms_mm"] < 0.5 * rep["tip_displacement_rms_mm_open_loop"]


POINTS = (("m-fold", 0.29), ("m-fold", 0.37), ("m-fold", 0.46))


@pytest.mark.slow
@pytest.mark.parametrize("config,frequency_hz", POINTS)
def test_linear_and_time_engines_agree_on_stress_and_damage(tmp_path, config, frequency_hz):
    """The two sweep engines on the same forcing (the rigid column, the linear engine's pump spectra): at the worst
    section the stress range within 10 % and the damage per hour within 30 %. The points are those of the rigid
    column's map where a section is damaged at all (linear engine: 748 h at 0.29 Hz, 3,292 h at 0.37 Hz, 13,317 h
    at 0.46 Hz, all m-fold): since the pipe crosses the joints through swivels (issue 15) the rigid column leaves
    every range of long-span and high-reach below its detail's cut-off over 0.2-0.5 Hz, f1 included (on the chord
    path the points were long-span 0.48, high-reach 0.43 and m-fold 0.37 Hz). They lie off the 1 %-wide peak of
    f1 itself, where the time engine's 1.5 %-damped start has not died out even in 200 s (issue 18's subject)."""
    import xarray as xr

    ds = {}
    for engine in ("linear", "time"):
        out = tmp_path / engine
        assert main(["sweep", "--configs", config, "--frequencies", f"{frequency_hz}:{frequency_hz}:0.01",
                     "--engine", engine, "--pump", "rigid-column", "--duration", "200", "--out", str(out)]) == 0
        with xr.open_dataset(out / "sweep.nc") as d:
            ds[engine] = {q: d[q].values[0, 0] for q in ("section_stress_range", "section_damage_per_hour")}
    k = int(np.argmax(ds["time"]["section_damage_per_hour"]))
    assert ds["time"]["section_damage_per_hour"][k] > 0
    assert ds["linear"]["section_stress_range"][k] == pytest.approx(ds["time"]["section_stress_range"][k], rel=0.10)
    assert ds["linear"]["section_damage_per_hour"][k] == pytest.approx(ds["time"]["section_damage_per_hour"][k], rel=0.30)


def test_sweep_writes_the_life_map(tmp_path):
    """A linear sweep's fatigue outputs: per point and section the stress range and damage, the worst section's life,
    the life map, and per configuration its shortest life with the section that governs it."""
    import xarray as xr

    out = tmp_path / "sweep"
    assert main(["sweep", "--configs", "long-span,m-fold", "--frequencies", "0.25:0.5:0.05", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "life_map.png" in summary["files"] and (out / "life_map.png").stat().st_size > 10_000
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds.section_damage_per_hour.dims == ("configuration", "frequency", "section")
        damage = ds.section_damage_per_hour.values
        life = ds.fatigue_life.values
        names = list(ds.section.values)
    assert np.allclose(np.where(damage.max(-1) > 0, 1 / np.maximum(damage.max(-1), 1e-300), np.inf), life)
    for ci, c in enumerate(summary["configurations"]):
        if c["min_fatigue_life_hours"] is not None:
            fi = int(np.argmin(life[ci]))
            assert c["min_fatigue_life_hours"] == pytest.approx(life[ci, fi])
            assert c["governing_section"] == names[int(np.argmax(damage[ci, fi]))]
