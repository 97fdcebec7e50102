"""Uncertainty as an output (boompump.studies.ensemble, `simulate --ensemble N`): the registry (shipped, today's
values as nominals, one-line errors), the seeded quasi-random members, the overrides reaching the boom and the pump,
the same seed giving the same band bit for bit whatever the workers, the nominal inside its band, and the band's
convergence with the number of members (on the sweep's linear engine: see test_band_converges_on_the_linear_engine).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from boompump.boom.boomfile import load_boom
from boompump.cli import main
from boompump.cosim.scenario import scenario_from_options
from boompump.errors import InputError
from boompump.pump.config import load_pump
from boompump.studies.ensemble import (load_registry, member_inputs, parse_registry, plan_ensemble, run_ensemble,
                                       sample)
from boompump.studies.ensemble import members as mb
from boompump.studies.ensemble.registry import REGISTRY_FILE

def registry_text() -> str:
    from boompump import models

    return models.path(REGISTRY_FILE).read_text(encoding="utf-8")


def test_shipped_registry_holds_todays_values_and_the_planned_parameters():
    reg = load_registry()
    boom, pump = load_boom(), load_pump()
    assert reg.names == ("friction_k1", "friction_k2", "replenishment", "damping_scale", "cylinder_bulk_modulus",
                         "concrete_density", "oil_air_content", "rod_side_back_pressure", "concrete_air_content",
                         "fill_void_fraction")
    today = {"friction_k1": pump.friction_k1_pa_m, "friction_k2": pump.friction_k2_pa_s_m2,
             "replenishment": pump.replenishment, "damping_scale": 1.0,
             "cylinder_bulk_modulus": {j.cylinder.bulk_modulus_pa for j in boom.joints if j.cylinder}.pop(),
             "concrete_density": boom.pipeline.concrete_density_kg_m3,
             "oil_air_content": boom.hydraulics.air_content,
             "rod_side_back_pressure": boom.hydraulics.rod_back_pressure_pa,
             "concrete_air_content": pump.air_fraction, "fill_void_fraction": pump.fill_void_fraction}
    assert pump.concrete_density_kg_m3 == boom.pipeline.concrete_density_kg_m3
    for p in reg.parameters:
        assert p.nominal == today[p.name], p.name
        assert p.low < p.nominal < p.high and len(p.source) > 40
    assert {q.name for q in reg.planned} == {"end_hose_pressure"}
    assert reg.hold_first_frequency and reg.calibration_config == "long-span"


@pytest.mark.parametrize("old, new, expect", [
    ("low = 0.85", "low = 0.97", r"parameters\[2\]\.low: must be below high"),
    ("nominal = 0.9\n", "nominal = 0.8\n", r"parameters\[2\]\.nominal: must lie in \[low, high\]"),
    ('distribution = "uniform"', 'distribution = "normal"', r"distribution: must be one of uniform, log-uniform"),
    ("low = 640.0", "low = -640.0", r"parameters\[0\]\.low: a log-uniform range must be positive"),
    ('["pump:concrete.friction_k1_pa_m"]', '["pump:concrete.friction_k3_pa_m"]',
     r"applies_to\[0\]: 'pump:concrete.friction_k3_pa_m' is not a pump-file key"),
    ('["pump:concrete.friction_k1_pa_m"]', '["pump:delivery.friction_k1_pa_m"]',
     r"\(it is pump:concrete.friction_k1_pa_m\)"),
    ('["boom:joints[].cylinder.bulk_modulus_pa"]', '["boom:joints[].cylinder.bore_m"]',
     r"is not a boom-file key a parameter can override"),
    ("high = 1.6e9", "high = 1.6e11", r"leaves the boom file's allowed range of joints\[\]\.cylinder\.bulk_modulus_pa"),
    ("high = 0.95", "high = 1.2", r"not a valid pump file value: delivery.replenishment must be in"),
    ('\nmode = "scale"', '\nmode = "ratio"', r"parameters\[3\]\.mode: must be one of value, scale"),
    ('name = "friction_k2"', 'name = "friction_k1"', r"parameters\[1\]\.name: 'friction_k1' is used twice"),
    ('unit = "Pa/m"', 'unit = "Pa/m"\nsourse = "x"', r"parameters\[0\]\.sourse: unknown key \(did you mean 'source'\? "
                                                    r"see docs/uncertainty.md\)"),
    ("hold_first_frequency = true", "hold_first_frequency = 1", r"calibration\.hold_first_frequency: must be true"),
    ("[[parameters]]\nname = \"friction_k1\"", "[[parameters]\nname = \"friction_k1\"", r"malformed TOML"),
])
def test_registry_errors_are_one_line(tmp_path, old, new, expect):
    text = registry_text()
    assert old in text
    f = tmp_path / "bad.toml"
    f.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_registry(f)
    msg = str(err.value)
    assert "\n" not in msg and re.search(expect, msg), msg
    assert msg.startswith("bad.toml: ")


def test_registry_error_on_the_command_line_is_one_line_before_any_run(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(registry_text().replace("low = 0.85", "low = 0.97"), encoding="utf-8")
    argv = ["simulate", "--duration", "3600", "--out", str(tmp_path / "o"), "--ensemble", "2", "--uncertainty", str(f)]
    assert main(argv) == 2  # an hour of simulated time: refused before the nominal run
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "parameters[2].low" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("n", ["0", "1", "-3", "abc", "2.5", "5000", "1e3", ""])
def test_bad_member_counts_are_one_line(tmp_path, capsys, n):
    assert main(["simulate", "--duration", "3600", "--out", str(tmp_path / "o"), "--ensemble", n]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--ensemble: must be an integer number of members from 2 to 4096" in err


@pytest.mark.parametrize("extra, expect", [(["--seed", "3"], "--seed: only with --ensemble N"),
                                           (["--ensemble", "2", "--seed", "-1"], "--seed: must be an integer"),
                                           (["--ensemble", "2", "--workers", "0"], "--workers: must be an integer")])
def test_bad_seed_and_workers_are_one_line(tmp_path, capsys, extra, expect):
    assert main(["simulate", "--duration", "3600", "--out", str(tmp_path / "o"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expect in err


def test_sampling_is_seeded_in_range_and_a_prefix():
    reg = load_registry()
    a, b = sample(reg, 64, 7), sample(reg, 64, 7)
    assert a.tobytes() == b.tobytes()  # bit for bit
    assert not np.array_equal(a, sample(reg, 64, 8))
    assert sample(reg, 32, 7).tobytes() == a[:32].tobytes()  # the 32-member ensemble is the 64's first half
    assert sample(reg, 20, 7).tobytes() == a[:20].tobytes()
    for j, p in enumerate(reg.parameters):
        assert p.low <= a[:, j].min() and a[:, j].max() <= p.high
        # a scrambled Sobol' set of 2^m points puts exactly half of them in each half of every dimension: below the
        # arithmetic mean of a uniform range, below the geometric mean of a log-uniform one
        mid = 0.5 * (p.low + p.high) if p.distribution == "uniform" else math.sqrt(p.low * p.high)
        assert int((a[:, j] < mid).sum()) == 32, p.name


def _registry(hold: bool):
    import tomllib

    data = tomllib.loads(registry_text())
    data["calibration"]["hold_first_frequency"] = hold
    return parse_registry(data)


def test_overrides_reach_the_boom_the_pump_and_the_simulation(tmp_path):
    from boompump.boom import modal
    from boompump.boom.physics import BoomPhysics
    from boompump.cosim.simulation import CoSimulation

    boom, pump = load_boom(), load_pump()
    reg = _registry(hold=False)
    values = {"friction_k1": 1000.0, "friction_k2": 70000.0, "replenishment": 0.87, "damping_scale": 1.8,
              "cylinder_bulk_modulus": 0.85e9, "concrete_density": 2480.0, "oil_air_content": 0.015,
              "rod_side_back_pressure": 8.0e5, "concrete_air_content": 0.035, "fill_void_fraction": 0.05}
    m = member_inputs(boom, pump, reg, [values[n] for n in reg.names])
    undamped = member_inputs(boom, pump, reg, [1.0 if n == "damping_scale" else values[n] for n in reg.names])
    assert m.values == values and m.ei_scale == 1.0
    assert [j.cylinder.bulk_modulus_pa for j in m.boom.joints] == [0.85e9] * 5
    assert m.boom.pipeline.concrete_density_kg_m3 == 2480.0 == m.pump.concrete_density_kg_m3
    assert (m.boom.hydraulics.air_content, m.boom.hydraulics.rod_back_pressure_pa) == (0.015, 8.0e5)
    assert m.boom.hydraulics.supply_pressure_pa == boom.hydraulics.supply_pressure_pa
    assert m.boom.damping.alpha_per_s == boom.damping.alpha_per_s * 1.8
    assert m.boom.damping.beta_s == boom.damping.beta_s * 1.8
    assert [j.damper_Nms_per_rad for j in m.boom.joints] == [j.damper_Nms_per_rad * 1.8 for j in boom.joints]
    assert (m.pump.friction_k1_pa_m, m.pump.friction_k2_pa_s_m2, m.pump.replenishment) == (1000.0, 70000.0, 0.87)
    assert (m.pump.air_fraction, m.pump.fill_void_fraction) == (0.035, 0.05)
    assert dataclasses.replace(m.pump, friction_k1_pa_m=pump.friction_k1_pa_m, friction_k2_pa_s_m2=pump.friction_k2_pa_s_m2,
                               replenishment=pump.replenishment, concrete_density_kg_m3=pump.concrete_density_kg_m3,
                               air_fraction=pump.air_fraction,
                               fill_void_fraction=pump.fill_void_fraction) == pump  # nothing else
    # the physics sees them: every modal damping ratio x1.8 (light damping: first order exact), softer oil -> lower f1
    nominal, ref, member = (modal.modes(BoomPhysics(b, "long-span"), 3) for b in (boom, undamped.boom, m.boom))
    np.testing.assert_allclose(member.damping_ratios / ref.damping_ratios, 1.8, rtol=0.01)
    assert member.frequencies_hz[0] < 0.95 * nominal.frequencies_hz[0]
    # the member's pump file reads back exactly, and a co-simulation built from it runs with the member's values
    path = tmp_path / "member.pump.toml"
    path.write_text(mb.pump_file_text(m.pump), encoding="utf-8")
    assert load_pump(path) == m.pump
    sc = scenario_from_options(None, "long-span", 0.40, 2.0)
    sim = CoSimulation(dataclasses.replace(sc, pump_file=str(path)), boom=m.boom)
    assert sim.coupling.pump_params.friction_k2_pa_s_m2 == 70000.0 and sim.pump.params.replenishment == 0.87
    base = CoSimulation(sc)
    mass = lambda s: float(s.physics.model.body_mass.sum())  # noqa: E731
    concrete = (2480.0 - 2400.0) * boom.pipeline.bore_area_m2 * sum(l.length_m for l in boom.links)
    assert mass(sim) - mass(base) == pytest.approx(concrete, rel=1e-9)


def test_calibration_holds_the_first_frequency():
    boom, pump = load_boom(), load_pump()
    reg = _registry(hold=True)
    f1 = mb.first_frequency_hz(boom, "long-span")
    low = member_inputs(boom, pump, reg, [p.low for p in reg.parameters], f1)
    high = member_inputs(boom, pump, reg, [p.high for p in reg.parameters], f1)
    for m in (low, high):
        assert mb.first_frequency_hz(m.boom, "long-span") == pytest.approx(f1, rel=1e-7)
        np.testing.assert_allclose([l.EI_Nm2 / l0.EI_Nm2 for l, l0 in zip(m.boom.links, boom.links)], m.ei_scale,
                                   rtol=1e-12)
    # softer cylinders need stiffer links: every parameter at its low end (modulus 1.2 GPa, rod side at 5 bar; the
    # air's low end, 0.5 %, stiffens, but less) is softer than the nominal, at its high end stiffer (the review's
    # table, section 3.3, had EI x 1.53 for 0.8 GPa of one linear spring)
    assert low.ei_scale > 1.2 and high.ei_scale < 0.9


def test_calibration_on_the_spatial_boom_holds_its_first_vertical_mode():
    """On boom40-spatial the calibrated f1 is the first in-plane mode (the measured 0.47 Hz), not the lowest one
    (lateral, the slew drive's 0.28 Hz, which the links' EI hardly move: calibrating on it rejected members); it
    equals the planar boom's within 0.5 % (the spatial model's vertical modes are the planar ones), and the low and
    high members are held to it as on the planar boom, with the planar boom's EI factors."""
    from boompump.boom import modal
    from boompump.boom.physics import BoomPhysics

    planar, spatial, pump = load_boom(), load_boom("boom40-spatial"), load_pump()
    f1 = mb.first_frequency_hz(spatial, "long-span")
    assert f1 == pytest.approx(mb.first_frequency_hz(planar, "long-span"), rel=5e-3)
    lowest = modal.undamped_frequencies_hz(BoomPhysics(spatial.with_pipe(True), "long-span"), 1)[0]
    assert lowest < 0.7 * f1  # the lateral mode lies below it: the choice matters
    reg = _registry(hold=True)
    ref = member_inputs(planar, pump, reg, [p.low for p in reg.parameters], mb.first_frequency_hz(planar, "long-span"))
    low = member_inputs(spatial, pump, reg, [p.low for p in reg.parameters], f1)
    assert mb.first_frequency_hz(low.boom, "long-span") == pytest.approx(f1, rel=1e-7)
    assert low.ei_scale == pytest.approx(ref.ei_scale, rel=5e-3)


def _ensemble_json(path) -> dict:
    data = json.loads((path / "ensemble.json").read_text(encoding="utf-8"))
    for m in data["member_runs"]:
        m.pop("wall_time_s")
    for k in ("wall_time_s", "workers"):
        data.pop(k)
    return data


def test_same_seed_same_band_bit_for_bit_whatever_the_workers(tmp_path, capsys):
    argv = ["simulate", "--config", "long-span", "--pump-frequency", "0.40", "--duration", "20", "--ensemble", "4",
            "--seed", "11", "--json"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--workers", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert main([*argv, "--out", str(tmp_path / "b"), "--workers", "1"]) == 0
    capsys.readouterr()
    a, b = _ensemble_json(tmp_path / "a"), _ensemble_json(tmp_path / "b")
    assert a == b  # floats compared as written (repr): the same band, ranks and members bit for bit
    assert a["spectrum"]["members"] == 4 and len(a["spectrum"]["p95"]) == len(a["spectrum"]["frequency_hz"]) > 10
    assert (tmp_path / "a" / "ensemble.png").stat().st_size > 10_000
    # --json: the usual keys as they were, plus "ensemble" with the percentiles and the ranks
    for key in ("status", "tip_acceleration_rms_m_s2", "tip_acceleration_peak_m_s2", "dominant_frequency_hz",
                "max_cylinder_force_n", "max_inlet_pressure_pa", "files", "boompump_version", "command"):
        assert key in out
    summary = json.loads((tmp_path / "a" / "summary.json").read_text(encoding="utf-8"))
    assert out["tip_acceleration_rms_m_s2"] == summary["tip_acceleration_rms_m_s2"]
    e = out["ensemble"]
    assert e["members"] == e["complete"] == 4 and e["seed"] == 11
    r = e["results"]["tip_acceleration_rms_m_s2"]
    assert r["p5"] <= r["p50"] <= r["p95"] and r["nominal"] == out["tip_acceleration_rms_m_s2"]
    assert sorted(x["parameter"] for x in r["ranks"]) == sorted(e["parameters"])
    assert summary["ensemble"]["results"] == e["results"]  # the bands and ranks in the results folder's summary too
    assert [m["parameters"] for m in a["member_runs"]] == [dict(zip(e["parameters"], row))
                                                            for row in sample(load_registry(), 4, 11).tolist()]


def test_nominal_run_lies_inside_its_band():
    from boompump.cosim.simulation import CoSimulation

    sc = scenario_from_options(None, "long-span", 0.40, 20.0)
    plan = plan_ensemble(sc, 16, seed=0)
    ens = run_ensemble(plan, CoSimulation(sc).run(progress=False), workers=2)
    assert ens.status == "complete" and not ens.failed and len(ens.complete) + len(ens.rejected) == 16
    assert len(ens.complete) >= 10  # (a member no EI factor gives the measured f1 is rejected)
    for key in ("tip_acceleration_rms_m_s2", "tip_acceleration_peak_m_s2", "max_cylinder_force_n",
                "max_inlet_pressure_pa", "dominant_frequency_hz"):
        r = ens.stats["results"][key]
        assert r["p5"] < r["p95"] and r["nominal_inside_band"], (key, r["p5"], r["nominal"], r["p95"])
    # the calibration holds the long-span f1 in every member (to the damping's share of the damped frequency)
    f1 = ens.stats["results"]["first_natural_frequency_hz"]
    assert f1["p95"] - f1["p5"] < 1e-4


@pytest.mark.slow
def test_band_converges_on_the_linear_engine():
    """The 5-95 % band of every steady output of the linear engine (long-span, 0.40 Hz), from the registry's members
    at N = 256 and 2N = 512 (the Sobol' prefix: the 256-member ensemble is the first half of the 512): widths
    within 10 % (measured, seeds 0 / 1 / 2: at most 3.4 / 3.2 / 5.4 %; docs/uncertainty.md has the table). A 60 s co-simulation member costs ~1.5 s and its 30-60 s window still holds the start-up transient
    of the lightly damped modes (a heavy upper tail), so N = 512 of them is out of a test's reach; the linear engine
    (0.1 s a member, steady state, held to the co-simulation within 15 % by tests/test_sweep.py) is where the
    convergence is measured. The nominal lies inside every band, and the damping moves the tip most (measured
    rho -0.47, then the friction law's k2 at -0.30: through the swivels steady wall friction no longer bends the
    straight boom; on the first rounds' chord path k2 moved it most, +0.75)."""
    from boompump.studies.ensemble.linear import OUTPUTS, linear_ensemble
    from boompump.studies.ensemble.run import band_of

    sc = scenario_from_options(None, "long-span", 0.40, 60.0)
    plan = plan_ensemble(sc, 512, seed=0)
    full = linear_ensemble(plan, 0.40, workers=2)
    half = {k: band_of(plan.samples[:256], full["values"][:256, j], plan.registry.names, full["nominal"][k])
            for j, k in enumerate(OUTPUTS)}
    for key, r in full["results"].items():
        if key == "first_natural_frequency_hz":  # held by the calibration: its width is the damping's 5e-5 Hz
            continue
        w2, w1 = r["p95"] - r["p5"], half[key]["p95"] - half[key]["p5"]
        assert abs(w1 - w2) <= 0.10 * w2, (key, w1, w2)
        assert r["nominal_inside_band"], key
    ranks = full["results"]["tip_acceleration_rms_m_s2"]["ranks"]
    top = ranks[0]
    assert top["parameter"] == "damping_scale" and top["spearman_rho"] < -0.3, ranks[:3]
