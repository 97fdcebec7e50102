"""Sweeps on the spatial boom (issue 16, models/boom40-spatial.toml, ``planar = false``): the lateral response beside
the vertical one in both engines (``tip5_lateral_acceleration_rms`` and its in-band variant: the tip's acceleration
along the turret's y axis), in the points, sweep.nc, summary.json and lateral_map.png; and the map's independence of
the slew angle (the pipe forces turn with the boom, gravity is vertical: a slewed configuration is the unslewed one
turned about the slew axis). The lateral forcing is the pipe's lateral offset ([pipeline] lateral_offset_m twists the
links): the shipped file has the pipe on the centre line (0.0), so its lateral response is zero by symmetry; the
tests of a nonzero one use the same boom with the pipe 0.35 m to the side. No spatial frequency is hard-coded (the
spatial chain may change them): each figure is compared with another path's."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from boompump import models
from boompump.studies import sweep

SPATIAL = models.path("boom40-spatial.toml").read_text(encoding="utf-8")
M_FOLD = "m-fold = [60.0, -30.0, -30.0, -45.0, -45.0]"
SLEWED = ("long-span-30 = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 30.0 }\n"
          "m-fold-30 = { angles_deg = [60.0, -30.0, -30.0, -45.0, -45.0], slew_deg = 30.0 }\n"
          "high-reach-m120 = { angles_deg = [85.0, 0.0, 0.0, 0.0, 0.0], slew_deg = -120.0 }")
PAIRS = (("long-span", "long-span-30"), ("m-fold", "m-fold-30"), ("high-reach", "high-reach-m120"))
LATERAL = tuple(sweep.spec.LATERAL_QUANTITIES)


def _boom_file(tmp_path, offset_m: float, name: str = "spatial") -> str:
    """boom40-spatial with the pipe ``offset_m`` beside the link axis and the slewed configurations of `SLEWED`."""
    text, n = re.subn(r"(?m)^lateral_offset_m = [-0-9.]+", f"lateral_offset_m = {offset_m!r}", SPATIAL)
    assert n == 1 and M_FOLD in text
    text = text.replace(M_FOLD, M_FOLD + "\n" + SLEWED, 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("BOOMPUMP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "spectra"))


def _linear(tmp_path, boom, configs, frequencies="0.25:0.5:0.05", out="lin"):
    spec = sweep.make_spec(boom, configs, None, frequencies)
    return spec, sweep.run_sweep(spec, tmp_path / out, workers=1)


# ------------------------------------------------------------------------------------------------ what is reported
def test_the_spatial_sweep_reports_the_lateral_response_in_every_file(tmp_path):
    boom = _boom_file(tmp_path, 0.35)
    spec, res = _linear(tmp_path, boom, "long-span,long-span-30,m-fold")
    assert not spec.planar and spec.quantities[-2:] == LATERAL
    assert [c.slew_deg for c in spec.configurations] == [0.0, 30.0, 0.0]
    assert not res.errors
    lat, ver = res.values["tip5_lateral_acceleration_rms"], res.values["tip5_acceleration_rms"]
    band = res.values["tip5_lateral_acceleration_rms_lowpass"]
    assert np.isfinite(lat).all() and np.all(band <= lat * (1 + 1e-12))
    assert np.nanmax(lat) > 0.3 * np.nanmax(ver)  # the offset pipe twists the links: of the vertical's order
    for f in (tmp_path / "lin" / "points").glob("*.json"):
        rec = json.loads(f.read_text())
        assert all(isinstance(rec[q], float) for q in LATERAL)
    summary = sweep.write_sweep(res, tmp_path / "lin")
    assert summary["files"] == ["sweep.nc", "resonance_map.png", "life_map.png", "lateral_map.png", "summary.json",
                                "points/"]
    assert (tmp_path / "lin" / "lateral_map.png").stat().st_size > 10_000
    assert summary["lateral_response"].startswith("largest RMS ")
    c = summary["configurations"][1]
    assert c["slew_deg"] == 30.0
    assert c["max_tip5_lateral_acceleration_rms_m_s2"] == pytest.approx(float(lat[1].max()), rel=1e-15)
    from boompump.io import open_netcdf

    with open_netcdf(tmp_path / "lin" / "sweep.nc") as ds:
        for q in LATERAL:
            assert ds[q].attrs["units"] == "m s-2" and "turret's y axis" in ds[q].attrs["long_name"]
            np.testing.assert_array_equal(ds[q].values, res.values[q])
        np.testing.assert_array_equal(ds.slew_angle.values, [0.0, 30.0, 0.0])
        assert ds.attrs["lateral_offset_m"] == 0.35
        assert ds.attrs["lateral_response"] == summary["lateral_response"]


def test_the_centred_pipe_has_no_lateral_response_and_the_files_say_so(tmp_path):
    """The shipped spatial boom's pipe runs on the centre line: its forces lie in the boom's plane and the boom is
    symmetric about it, so nothing forces it laterally; the map draws zero and says why (not round-off's colours)."""
    boom = _boom_file(tmp_path, 0.0)
    spec, res = _linear(tmp_path, boom, "long-span,m-fold,high-reach-m120")
    lat, ver = res.values["tip5_lateral_acceleration_rms"], res.values["tip5_acceleration_rms"]
    assert np.nanmax(ver) > 0.5
    assert np.nanmax(lat) < 1e-7 * np.nanmax(ver)
    summary = sweep.write_sweep(res, tmp_path / "lin")
    assert summary["lateral_response"].startswith("zero to round-off")
    assert "lateral_offset_m = 0 m" in summary["lateral_response"]
    # the shipped file itself: the same statement (whatever its frequencies)
    shipped = sweep.run_sweep(sweep.make_spec("boom40-spatial", "long-span", None, "0.4:0.45:0.05"),
                              tmp_path / "shipped", workers=1)
    if sweep.maps._lateral_offset_m(shipped.spec) == 0.0:
        assert sweep.maps.lateral_is_zero(shipped)


def test_the_lateral_response_is_mirror_symmetric_and_linear_in_a_small_offset(tmp_path):
    """The boom is symmetric about its plane: the pipe 0.35 m to the left or to the right gives the same figures.
    The offset's twisting moment is linear in it (the pipe's polar inertia, quadratic, is 1e-5 of the structure's at
    2 cm): 1 and 2 cm give lateral responses in the ratio 2, and the same vertical ones."""
    cfg, f = "long-span,m-fold", "0.3:0.5:0.1"
    plus = _linear(tmp_path, _boom_file(tmp_path, 0.35, "plus"), cfg, f, "plus")[1]
    minus = _linear(tmp_path, _boom_file(tmp_path, -0.35, "minus"), cfg, f, "minus")[1]
    for q in (*sweep.QUANTITIES, *LATERAL):
        np.testing.assert_allclose(minus.values[q], plus.values[q], rtol=1e-6, err_msg=q)
    np.testing.assert_allclose(minus.section_values["section_stress_range"],
                               plus.section_values["section_stress_range"], rtol=1e-6)
    one = _linear(tmp_path, _boom_file(tmp_path, 0.01, "one"), cfg, f, "one")[1]
    two = _linear(tmp_path, _boom_file(tmp_path, 0.02, "two"), cfg, f, "two")[1]
    for q in LATERAL:
        np.testing.assert_allclose(two.values[q] / one.values[q], 2.0, rtol=5e-4, err_msg=q)  # measured 3e-5
    # and the vertical response does not see it (by symmetry the two decouple to first order; measured 4e-11)
    np.testing.assert_allclose(two.values["tip5_acceleration_rms"], one.values["tip5_acceleration_rms"], rtol=1e-8)


# ------------------------------------------------------------------------------------------------ slew independence
def _pairs(res, q):
    labels = [c.label for c in res.spec.configurations]
    return [(res.values[q][labels.index(a)], res.values[q][labels.index(b)]) for a, b in PAIRS if b in labels]


def test_the_linear_engines_map_does_not_depend_on_the_slew_angle(tmp_path):
    """long-span / m-fold at 0 and 30 deg, high-reach at 0 and -120 deg: every acceleration, the cylinder forces, the
    stroke rhythm and the natural frequencies agree (measured within 6e-8: the linearisation's finite differences)."""
    spec, res = _linear(tmp_path, _boom_file(tmp_path, 0.35), ",".join(c for pair in PAIRS for c in pair))
    assert not res.errors
    for q in (*sweep.QUANTITIES, *LATERAL):
        if q == "max_damage_per_hour":
            continue  # the sections: test_section_stresses_do_not_depend_on_the_slew_angle (its tolerance)
        for a, b in _pairs(res, q):
            np.testing.assert_allclose(b, a, rtol=1e-6, err_msg=q)
    fn = res.natural_frequencies_hz
    for i in range(0, 6, 2):
        np.testing.assert_allclose(fn[i + 1], fn[i], rtol=1e-8)
    assert np.all([a.max() > 0.3 for a, _ in _pairs(res, "tip5_lateral_acceleration_rms")])


def test_the_time_engine_does_not_depend_on_the_slew_angle(tmp_path):
    """One point (long-span at 0.40 Hz; a steady run capped at 20 s: the comparison, not convergence, is the point)
    at slew 0 and 30 deg: the co-simulations agree to round-off (measured 9e-10, the sections 1.6e-9), the lateral
    response included."""
    boom = _boom_file(tmp_path, 0.35)
    spec = sweep.make_spec(boom, "long-span,long-span-30", None, "0.4:0.4:0.1", "time", 20.0, None, 0.005)
    a, b = (sweep.time_point(spec.boom_path, c, 0.4, spec.duration_s, None, spec.steady_tolerance)
            for c in spec.configurations)
    assert "error" not in a and "error" not in b
    for q in (*sweep.QUANTITIES, *LATERAL):
        assert b[q] == pytest.approx(a[q], rel=1e-8), q
    assert a["tip5_lateral_acceleration_rms"] > 0.3 * a["tip5_acceleration_rms"]
    assert a["tip5_lateral_acceleration_rms_lowpass"] < a["tip5_lateral_acceleration_rms"]
    # the monitored sections too (the turret column's moved by 23 % before b7d57cb)
    assert b["max_damage_per_hour"] == pytest.approx(a["max_damage_per_hour"], rel=1e-8)
    for q in ("section_stress_range", "section_damage_per_hour"):
        np.testing.assert_allclose(b[q], a[q], rtol=1e-8, err_msg=q)
    np.testing.assert_allclose(b["natural_frequencies_hz"], a["natural_frequencies_hz"], rtol=1e-8)


def test_section_stresses_do_not_depend_on_the_slew_angle(tmp_path):
    """The linear engine's monitored sections at 0 and slewed, stress ranges and damage per hour (measured within
    3.4e-7 and 1.7e-8; until b7d57cb the
    section outputs took the pump's force patterns in the world's x-z plane: up to 56 % off in long-span at 30 deg,
    165 % in m-fold, 553 % in high-reach at -120 deg; the co-simulation's turret column 23 %)."""
    spec, res = _linear(tmp_path, _boom_file(tmp_path, 0.35), ",".join(c for pair in PAIRS for c in pair))
    s = res.section_values["section_stress_range"]
    d = res.section_values["section_damage_per_hour"]
    assert np.nanmax(s) > 1.0
    for i in range(0, 6, 2):
        np.testing.assert_allclose(s[i + 1], s[i], rtol=1e-6)
        np.testing.assert_allclose(d[i + 1], d[i], rtol=1e-5, atol=1e-12 * np.nanmax(d))
    for a, b in _pairs(res, "max_damage_per_hour"):
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-12 * np.nanmax(a))


# ------------------------------------------------------------------------------------------------ bookkeeping
def test_a_spatial_rerun_loads_every_point_and_a_record_without_the_lateral_response_is_recomputed(tmp_path):
    boom = _boom_file(tmp_path, 0.35)
    spec, first = _linear(tmp_path, boom, "long-span,long-span-30", "0.4:0.45:0.05")
    notes = []
    again = sweep.run_sweep(spec, tmp_path / "lin", workers=1, warn=notes.append)
    assert again.computed == 0 and not notes
    for q in spec.quantities:
        np.testing.assert_array_equal(again.values[q], first.values[q])
    # the slew is part of a spatial point's hash: the slewed rows are their own points
    assert spec.point_key(0, 0) != spec.point_key(1, 0)
    victim = sorted((tmp_path / "lin" / "points").glob("c0001-f00000-*.json"))[0]
    rec = json.loads(victim.read_text())
    del rec["tip5_lateral_acceleration_rms_lowpass"]
    victim.write_text(json.dumps(rec))
    third = sweep.run_sweep(spec, tmp_path / "lin", workers=1, warn=notes.append)
    assert third.computed == 1
    assert notes == ["sweep: point long-span-30@0.4 Hz: damaged point file (no "
                     "'tip5_lateral_acceleration_rms_lowpass'), recomputed"]
    np.testing.assert_array_equal(third.values["tip5_lateral_acceleration_rms_lowpass"],
                                  first.values["tip5_lateral_acceleration_rms_lowpass"])


def test_a_planar_sweep_has_none_of_it(tmp_path):
    spec, res = _linear(tmp_path, None, "long-span", "0.4:0.45:0.05")
    assert spec.planar and spec.quantities == tuple(sweep.QUANTITIES)
    assert set(res.values) == set(sweep.QUANTITIES)
    summary = sweep.write_sweep(res, tmp_path / "lin")
    assert "lateral_response" not in summary and "slew_deg" not in summary["configurations"][0]
    assert not (tmp_path / "lin" / "lateral_map.png").exists()
    rec = json.loads(next((tmp_path / "lin" / "points").glob("*.json")).read_text())
    assert not [k for k in rec if "lateral" in k]
    from boompump.io import open_netcdf

    with open_netcdf(tmp_path / "lin" / "sweep.nc") as ds:
        assert not [v for v in ds.variables if "lateral" in v or "slew" in v]
        assert "lateral_response" not in ds.attrs


def test_the_command_line_prints_the_lateral_response(tmp_path, capsys):
    from boompump.cli import main

    boom = _boom_file(tmp_path, 0.35)
    assert main(["sweep", "--boom", boom, "--configs", "long-span,long-span-30", "--frequencies", "0.4:0.45:0.05",
                 "--workers", "1", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"slew 30 deg  max lateral tip RMS [0-9.]+ m/s² at 0\.4[05]0 Hz", out)
    assert "lateral response: largest RMS" in out
    assert "(sweep.nc, resonance_map.png, lateral_map.png, summary.json)" in out


@pytest.mark.slow
def test_the_engines_lateral_responses_agree_below_4_hz(tmp_path):
    """The lateral response by two paths: the linear engine's modal superposition and the nonlinear co-simulation
    (110 s runs), both with the rigid column (as tests/test_sweep.py's vertical comparison), the pipe 0.35 m aside,
    long-span and m-fold from the first lateral mode's neighbourhood (0.28 Hz) to 0.47 Hz. Below 4 Hz within 15 %
    (measured: within 12.0 %). Broadband the time engine carries the changeover's 8-25 Hz content (measured up to
    +64 %, m-fold at 0.28 Hz, before a6c2a3f's lateral hinge): not compared."""
    kw = dict(boom_path=_boom_file(tmp_path, 0.35), configs="long-span,m-fold", frequencies="0.28:0.47:0.0633333",
              pump_file="rigid-column")
    lin = sweep.run_sweep(sweep.make_spec(engine="linear", **kw), tmp_path / "lin", workers=1)
    tim = sweep.run_sweep(sweep.make_spec(engine="time", duration_s=110.0, **kw), tmp_path / "time", workers=2)
    assert not lin.errors and not tim.errors
    a, b = lin.values["tip5_lateral_acceleration_rms_lowpass"], tim.values["tip5_lateral_acceleration_rms_lowpass"]
    print(np.round(a, 3), np.round(b, 3))
    assert np.all(a > 0.3)
    np.testing.assert_allclose(b, a, rtol=0.15)
    assert np.all(b <= tim.values["tip5_lateral_acceleration_rms"])


#: boom40-crossover's comparison points (Hz): near a lateral resonance (long-span 0.40: its third harmonic on the
#: 1.20 Hz lateral mode; m-fold 0.35: on the 0.349 Hz lateral mode and its third on the 1.05 Hz one) and off them
CROSSOVER_POINTS = {"long-span": (0.30, 0.40), "high-reach": (0.30, 0.33), "m-fold": (0.30, 0.35)}


def _engines(tmp_path, cfg, frequencies, duration_s=200.0):
    """The linear and the time engine (200 s from rest: long-span's 0.28 Hz lateral mode, 2.5 % damped, moved its
    lateral RMS at 0.30 Hz by 8 % between 110 and 200 s) at one pose of boom40-crossover, rigid column."""
    lo, hi = frequencies
    kw = dict(boom_path=str(models.path("boom40-crossover.toml")), configs=cfg, frequencies=f"{lo}:{hi}:{hi - lo}",
              pump_file="rigid-column")
    lin = sweep.run_sweep(sweep.make_spec(engine="linear", **kw), tmp_path / f"lin-{cfg}", workers=1)
    tim = sweep.run_sweep(sweep.make_spec(engine="time", duration_s=duration_s, **kw), tmp_path / f"time-{cfg}",
                          workers=2)
    assert not lin.errors and not tim.errors
    return lin, tim


@pytest.mark.slow
@pytest.mark.parametrize("cfg", list(CROSSOVER_POINTS))
def test_the_engines_agree_on_the_crossover_boom(tmp_path, cfg):
    """boom40-crossover (the line 0.35 m on the side, crossing over at joints 1-4): the linear engine with the
    crossovers' elbow split and lateral run force (`linear_response.pattern_generalised_forces`) against the
    co-simulation, rigid column, below 4 Hz: the lateral tip response within 12 % (the uniform offset's measured
    agreement, test_the_engines_lateral_responses_agree_below_4_hz) and the vertical within 15 % (tests/test_sweep.py).
    Measured (linear / time, m/s2): long-span 0.217 / 0.219 at 0.30 Hz, 0.399 / 0.389 at 0.40; high-reach 0.384 /
    0.418 at 0.30, 0.283 / 0.284 at 0.33; m-fold 0.166 / 0.167 at 0.30, 0.517 / 0.498 at 0.35 (within 8.2 %; the
    linear engine with neither the split nor the run force had 0.261, 0.490, 0.493, 0.354, 0.235, 0.291 there: 18-42 %
    off); vertical within 7 %."""
    lin, tim = _engines(tmp_path, cfg, CROSSOVER_POINTS[cfg])
    a, b = lin.values["tip5_lateral_acceleration_rms_lowpass"], tim.values["tip5_lateral_acceleration_rms_lowpass"]
    print(cfg, np.round(a, 3), np.round(b, 3))
    assert np.all(a > 0.1)
    np.testing.assert_allclose(b, a, rtol=0.12)
    np.testing.assert_allclose(tim.values["tip5_acceleration_rms_lowpass"], lin.values["tip5_acceleration_rms_lowpass"],
                               rtol=0.15)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured: high-reach's 1.44 Hz lateral mode (4th harmonic at 0.36 Hz, 3rd "
                   "at 0.48 Hz) is 13 % and 24 % above the co-simulation in the linear engine (1.29 / 1.14, 2.26 / "
                   "1.82 m/s2); not the crossovers': with the uniform 0.35 m offset +27 % and +32 % (1.57 / 1.24, "
                   "2.61 / 1.98)")
def test_the_engines_agree_on_high_reachs_second_lateral_mode(tmp_path):
    """As test_the_engines_agree_on_the_crossover_boom, high-reach on the harmonics that meet its second lateral
    mode (1.44 Hz): the linear engine's resonance is higher than the co-simulation's, for any lateral offset."""
    lin, tim = _engines(tmp_path, "high-reach", (0.36, 0.48))
    a, b = lin.values["tip5_lateral_acceleration_rms_lowpass"], tim.values["tip5_lateral_acceleration_rms_lowpass"]
    print(np.round(a, 3), np.round(b, 3))
    np.testing.assert_allclose(b, a, rtol=0.12)
