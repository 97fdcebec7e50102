"""Ensembles of `sweep` (the banded resonance map, boompump.studies.ensemble.sweep) and of `control-eval` (the
nominal design judged on each member, boompump.studies.ensemble.control): a member at the nominal values is the
nominal grid bit for bit, the same seed gives the same band bit for bit whatever the workers, the nominal lies inside
its band, the band's width converges with N, the rank correlations are Spearman's, and bad input is one line with
exit status 2 before any point or run. Every comparison is against the nominal computed in the same test (the
default physics may change), never a hard-coded number.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from boompump.cli import main
from boompump.pump.config import load_pump
from boompump.studies.ensemble.run import plan_members
from boompump.studies.sweep import make_spec, run_sweep
from boompump.studies.sweep.run import _boom_of

GRID = ["--configs", "long-span,m-fold", "--frequencies", "0.30:0.50:0.05"]


def _plan(spec, n, seed=0):
    return plan_members(_boom_of(spec), load_pump(spec.pump_file), n, seed)


def test_a_member_at_the_nominal_values_is_the_nominal_grid(tmp_path):
    """The member path (its own boom, compiled model, pump parameters, spectra and points) is the nominal sweep's
    arithmetic: at the registry's nominal values it gives the nominal grid bit for bit (EI factor exactly 1)."""
    from boompump.studies.ensemble.sweep import nominal_grid, sweep_member
    from boompump.studies.sweep.linear_engine import pump_parameters_for

    spec = make_spec(configs="long-span,m-fold", frequencies="0.30:0.50:0.05")
    nominal = run_sweep(spec, tmp_path / "s", workers=1)
    plan = _plan(spec, 2)
    length = pump_parameters_for(plan.boom).pipeline_length_m
    rec = sweep_member(0, plan.boom, plan.pump, plan.registry, [p.nominal for p in plan.registry.parameters],
                       plan.f1_target_hz, spec.configurations, spec.frequencies_hz, length)
    values, nat = nominal_grid(nominal)
    assert rec["status"] == "complete" and rec["ei_scale"] == 1.0 and rec["failed_points"] == 0
    assert rec["values"].tobytes() == values.tobytes()
    assert rec["natural_frequencies_hz"].tobytes() == nat.tobytes()
    # and a member away from the nominal is another grid
    other = sweep_member(1, plan.boom, plan.pump, plan.registry, plan.samples[1], plan.f1_target_hz,
                         spec.configurations, spec.frequencies_hz, length)
    with np.errstate(invalid="ignore"):  # (a damage of 0 in both: no fatigue at that point)
        assert np.nanmax(np.abs(other["values"] / values - 1)) > 0.05


def test_a_member_whose_pump_is_the_nominal_reads_the_nominal_spectra(tmp_path, monkeypatch):
    """A member whose sampled parameters leave the pump alone (here only the damping moved) takes its pump spectra
    from the nominal sweep's spectra cache, computing none, and gets the grid it computes itself, bit for bit."""
    from boompump.studies.ensemble.sweep import sweep_member
    from boompump.studies.sweep import spectra
    from boompump.studies.sweep.linear_engine import pump_parameters_for

    monkeypatch.setenv("BOOMPUMP_CACHE_DIR", str(tmp_path / "cache"))
    spec = make_spec(configs="long-span,m-fold", frequencies="0.30:0.50:0.05")
    run_sweep(spec, tmp_path / "s", workers=1)  # fills the cache
    plan = _plan(spec, 2)
    params = pump_parameters_for(plan.boom)
    values = [1.6 if p.name == "damping_scale" else p.nominal for p in plan.registry.parameters]
    args = (0, plan.boom, plan.pump, plan.registry, values, plan.f1_target_hz, spec.configurations,
            spec.frequencies_hz, params.pipeline_length_m)
    computed = sweep_member(*args)
    jobs: list = []
    real = spectra._spectra_task
    monkeypatch.setattr(spectra, "_spectra_task", lambda todo, p: jobs.extend(todo) or real(todo, p))
    shared = sweep_member(*args, (params, ""))
    assert jobs == [] and shared["status"] == "complete"
    assert shared["values"].tobytes() == computed["values"].tobytes()
    # a member whose pump moved computes its own
    sweep_member(1, *args[1:4], plan.samples[1], *args[5:], (params, ""))
    assert len(jobs) > 0


def _without_timings(data: dict) -> dict:
    for k in ("wall_time_s", "workers", "member_evaluations_per_s", "banded_points_per_s"):
        data.pop(k, None)
    for m in data.get("member_runs", []):
        m.pop("wall_time_s", None)
    return data


def test_sweep_same_seed_same_band_bit_for_bit_whatever_the_workers(tmp_path, capsys):
    import xarray as xr

    from boompump.io import open_netcdf

    argv = ["sweep", *GRID, "--ensemble", "6", "--seed", "5", "--json"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--workers", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert main([*argv, "--out", str(tmp_path / "b"), "--workers", "1"]) == 0
    capsys.readouterr()
    a, b = (open_netcdf(tmp_path / d / "ensemble.nc") for d in "ab")
    for name in a.data_vars:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name
    ja, jb = (_without_timings(json.loads((tmp_path / d / "ensemble.json").read_text())) for d in "ab")
    assert ja == jb  # floats compared as written (repr)
    # the files and what they hold: the band per point around the nominal of sweep.nc, labelled
    nominal = open_netcdf(tmp_path / "a" / "sweep.nc")
    assert a.tip5_acceleration_rms_nominal.values.tobytes() == nominal.tip5_acceleration_rms.values.tobytes()
    assert a.tip5_acceleration_rms.dims == ("member", "configuration", "frequency") and a.sizes["member"] == 6
    band = a.tip5_acceleration_rms_band
    assert band.dims == ("percentile", "configuration", "frequency")
    assert (band.sel(percentile=5) <= band.sel(percentile=50)).all() and (band.sel(percentile=50)
                                                                         <= band.sel(percentile=95)).all()
    ok = a.member_ok.values == 1  # (a member that contradicts the measured f1 is rejected: NaN, left out)
    assert ok.sum() >= 4
    np.testing.assert_array_equal(band.values, np.percentile(a.tip5_acceleration_rms.values[ok], [5, 50, 95], axis=0))
    assert a.tip5_acceleration_rms_band.attrs["units"] == "m s-2" and a.attrs["Conventions"] == "CF-1.8"
    assert float(band.sel(percentile=95, configuration="m-fold", frequency=0.4, method="nearest")) > 0
    assert isinstance(a, xr.Dataset) and (tmp_path / "a" / "ensemble_map.png").stat().st_size > 20_000
    # --json: the sweep's keys as before, plus "ensemble" with a band and ranks for every headline of every row
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["ensemble"]["configurations"] == out["ensemble"]["configurations"]
    e = out["ensemble"]
    assert e["members"] == e["complete"] + e["rejected"] == 6 and e["failed"] == 0 and e["seed"] == 5
    assert {"configurations", "errors", "files", "boompump_version", "command"} <= set(out)
    from boompump.studies.ensemble.sweep import HEADLINES

    for row in e["configurations"]:
        assert set(row["results"]) == set(HEADLINES)
        for key, r in row["results"].items():
            assert sorted(x["parameter"] for x in r["ranks"]) == sorted(e["parameters"]), key
            rho = a[f"{key}_rank_correlation"].sel(configuration=row["label"])
            for x in r["ranks"]:
                v = float(rho.sel(parameter=x["parameter"]))
                assert (np.isnan(v) if x["spearman_rho"] is None else v == x["spearman_rho"]), (key, x)


def test_nominal_inside_its_band_and_the_ranks_are_spearmans(tmp_path):
    """32 members on a small grid: the nominal's headline numbers lie in their 5-95 % bands (calibrated f1 aside:
    its band is the calibration's tolerance), and so does the nominal map at the most points; the vectorised point
    ranks are scipy's spearmanr. (The nominal long-span peak, at 0.50 Hz where a stroke harmonic meets a mode, sits
    in the band's upper tail, near its 90th percentile: seed 1 at 64 members puts it 1 % above the 95 % point.)"""
    from scipy.stats import spearmanr

    from boompump.studies.ensemble.sweep import map_summary, sweep_ensemble

    spec = make_spec(configs="long-span,m-fold", frequencies="0.30:0.50:0.05")
    nominal = run_sweep(spec, tmp_path / "s", workers=1)
    ens = sweep_ensemble(_plan(spec, 32, seed=0), nominal, workers=2)
    assert ens.status == "complete" and not ens.failed and len(ens.complete) + len(ens.rejected) == 32
    assert len(ens.complete) >= 28
    for label, res in ens.results.items():
        for key in ("peak_tip5_acceleration_rms", "peak_tip5_acceleration_peak", "peak_cylinder_force_amplitude"):
            r = res[key]
            assert r["p5"] < r["p95"] and r["nominal_inside_band"], (label, key, r["p5"], r["nominal"], r["p95"])
    m = map_summary(ens)
    assert m["points_banded"] == spec.n_points and m["nominal_inside_band"] >= 0.8 * spec.n_points, m
    ok = ens.complete
    y = ens.values[ok, 1, 2, 0]  # m-fold, 0.40 Hz, tip-5 RMS, the complete members
    for j in range(ens.plan.samples.shape[1]):
        assert ens.point_ranks["tip5_acceleration_rms"][j, 1, 2] == pytest.approx(
            spearmanr(ens.plan.samples[ok, j], y).statistic, abs=1e-12)


@pytest.mark.slow
def test_map_band_converges_at_a_point(tmp_path):
    """The banded map at one point (long-span, 0.40 Hz) from N = 256 and 2N = 512 members (the Sobol' prefix: the
    256 are the 512's first half): the 5-95 % widths of every quantity agree within 10 %, and the nominal lies inside
    each band. (~25 s on 2 idle cores: a member at one point costs ~0.1 s, mostly its f1 calibration.)"""
    from boompump.studies.ensemble.sweep import _quantities, sweep_ensemble

    spec = make_spec(configs="long-span", frequencies="0.40:0.40:0.01")
    nominal = run_sweep(spec, tmp_path / "s", workers=1)
    ens = sweep_ensemble(_plan(spec, 512, seed=0), nominal, workers=2)
    assert len(ens.complete) + len(ens.rejected) == 512 and len(ens.complete) > 450
    for j, q in enumerate(_quantities()):
        y = ens.values[:, 0, 0, j]  # (NaN: rejected, left out)
        w2 = np.subtract(*np.nanpercentile(y, [95, 5]))
        w1 = np.subtract(*np.nanpercentile(y[:256], [95, 5]))
        assert abs(w1 - w2) <= 0.10 * w2, (q, w1, w2)
        b, nom = ens.band[q][:, 0, 0], nominal.values[q][0, 0]
        assert b[0] <= nom <= b[2], (q, b, nom)


def _one_line(capsys, option: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err and "Traceback" not in err, err
    return err


def _bad_registry(tmp_path, name: str, old: str, new: str):
    from boompump import models
    from boompump.studies.ensemble.registry import REGISTRY_FILE

    text = models.path(REGISTRY_FILE).read_text(encoding="utf-8")
    assert old in text
    f = tmp_path / name
    f.write_text(text.replace(old, new, 1), encoding="utf-8")
    return str(f)


@pytest.mark.parametrize("command", [["sweep", *GRID], ["control-eval", "--controller", "lqg", "--duration", "3600"]])
@pytest.mark.parametrize("extra, option", [
    (["--ensemble", "1"], "--ensemble: must be an integer number of members from 2 to 4096"),
    (["--ensemble", "0"], "--ensemble: must be an integer number of members from 2 to 4096"),
    (["--ensemble", "100000"], "--ensemble: must be an integer number of members from 2 to 4096"),
    (["--ensemble", "many"], "--ensemble: must be an integer number of members from 2 to 4096"),
    (["--seed", "3"], "--seed: only with --ensemble N"),
    (["--ensemble", "4", "--seed", "-2"], "--seed: must be an integer"),
    (["--ensemble", "4", "--uncertainty", "UNKNOWN_NAME"], "--uncertainty"),
    (["--ensemble", "4", "--uncertainty", "KEY"], "--uncertainty: key.toml: parameters[0].nominall: unknown key"),
    (["--ensemble", "4", "--uncertainty", "TARGET"], "--uncertainty: target.toml: parameters[1].applies_to[0]: "
                                                     "'pump:concrete.friction_k9_pa_s_m2' is not a pump-file key"),
])
def test_bad_ensemble_input_is_one_line_before_any_point_or_run(tmp_path, capsys, command, extra, option):
    files = {"UNKNOWN_NAME": str(tmp_path / "missing.toml"),
             "KEY": _bad_registry(tmp_path, "key.toml", "nominal = 3200.0", "nominal = 3200.0\nnominall = 3200.0"),
             "TARGET": _bad_registry(tmp_path, "target.toml", '"pump:concrete.friction_k2_pa_s_m2"',
                                     '"pump:concrete.friction_k9_pa_s_m2"')}
    extra = [files.get(x, x) for x in extra]
    out = tmp_path / "o"
    assert main([*command, *extra, "--out", str(out)]) == 2  # (control-eval: an hour's run refused before it)
    _one_line(capsys, option)
    assert not (out / "ensemble.json").exists() and not (out / "sweep.nc").exists()


def test_sweep_ensemble_on_the_time_engine_is_refused(tmp_path, capsys):
    argv = ["sweep", "--configs", "long-span", "--frequencies", "0.40:0.40:0.01", "--engine", "time",
            "--ensemble", "4", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    _one_line(capsys, "--ensemble: a sweep ensemble runs on the linear engine only")
    assert not (tmp_path / "o" / "points").exists()


def test_control_eval_same_seed_same_band_bit_for_bit_whatever_the_workers(tmp_path, capsys):
    """The controller designed on the nominal model and judged on each member: the same seed gives the same
    numbers bit for bit with 2 workers or 1; the report keeps its keys and adds "ensemble" with a band and ranks
    for every headline; the members differ from the nominal and from each other."""
    from boompump.studies.ensemble.control import HEADLINES

    from boompump.boom.boomfile import load_boom
    from boompump.studies.ensemble.control import control_ensemble, to_json

    argv = ["control-eval", "--controller", "lqg", "--duration", "20", "--ensemble", "2", "--seed", "4", "--json"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--workers", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    # the same members again, in this process (1 worker), beside the nominal report of the run above
    boom = load_boom()
    plan = plan_members(boom, load_pump(), 2, 4)
    options = {"controller_name": "lqg", "config": out["config"], "pump_frequency_hz": out["pump_frequency_hz"],
               "duration_s": 20.0, "params": None, "pipe_filled": None}
    again = control_ensemble(plan, out, options, boom, workers=1)
    ja = _without_timings(json.loads((tmp_path / "a" / "ensemble.json").read_text()))
    jb = _without_timings(json.loads(json.dumps(to_json(plan, again))))
    for d in (ja, jb):
        d.pop("files", None)
        d.pop("registry", None)
    assert ja == jb
    rep = json.loads((tmp_path / "a" / "control_eval.json").read_text())
    assert rep["ensemble"]["results"] == out["ensemble"]["results"] == ja["results"]
    for key in ("rms_reduction_db", "first_mode_damping_ratio", "tip_acceleration_rms_m_s2", "closed_loop_stable"):
        assert key in out
    e = out["ensemble"]
    assert e["members"] == e["complete"] == 2 and e["seed"] == 4 and "nominal model" in e["design"]
    assert set(e["results"]) == set(HEADLINES)
    r = e["results"]["rms_reduction_db"]
    assert r["nominal"] == out["rms_reduction_db"] and sorted(x["parameter"] for x in r["ranks"]) == sorted(
        e["parameters"])
    runs = ja["member_runs"]
    dbs = [m["results"]["rms_reduction_db"] for m in runs]
    assert len(set(dbs)) == 2 and out["rms_reduction_db"] not in dbs
    assert [m["results"]["first_mode_damping_ratio_open_loop"] for m in runs] != [out[
        "first_mode_damping_ratio_open_loop"]] * 2  # each member's own plant, not the nominal
    assert (tmp_path / "a" / "ensemble.png").stat().st_size > 20_000


def test_a_member_that_contradicts_the_measured_f1_is_rejected_not_failed(tmp_path):
    """Oil columns too soft for any EI factor in the calibration's range to give the nominal f1 (much air, a rod
    side near tank pressure): `CalibrationImpossible`, the member's status "rejected: ...", left out of the bands
    and not counted as failed."""
    from boompump.studies.ensemble import members as mb
    from boompump.studies.ensemble.sweep import SweepEnsemble, reduce, sweep_member
    from boompump.studies.sweep.linear_engine import pump_parameters_for

    spec = make_spec(configs="long-span", frequencies="0.40:0.40:0.01")
    plan = _plan(spec, 2)
    soft = [{"oil_air_content": 0.1, "rod_side_back_pressure": 1.0e5}.get(p.name, p.nominal)
            for p in plan.registry.parameters]
    with pytest.raises(mb.CalibrationImpossible, match=r"no EI factor in \[0.25, 4\] gives f1"):
        mb.member_inputs(plan.boom, plan.pump, plan.registry, soft, plan.f1_target_hz)
    length = pump_parameters_for(plan.boom).pipeline_length_m
    rec = sweep_member(0, plan.boom, plan.pump, plan.registry, soft, plan.f1_target_hz, spec.configurations,
                       spec.frequencies_hz, length)
    assert rec["status"].startswith("rejected: uncertainty: calibration:") and np.isnan(rec["values"]).all()
    ok = sweep_member(1, plan.boom, plan.pump, plan.registry, plan.samples[1], plan.f1_target_hz,
                      spec.configurations, spec.frequencies_hz, length)
    nominal = run_sweep(spec, tmp_path / "s", workers=1)
    ens = SweepEnsemble(plan, nominal, 1.0, [rec, ok], np.stack([rec["values"], ok["values"]]),
                        np.stack([rec["natural_frequencies_hz"], ok["natural_frequencies_hz"]]),
                        np.full((2, 1, 8), np.nan), np.zeros(0))
    reduce(ens)
    assert ens.rejected == [0] and ens.failed == [] and ens.complete == [1]
    assert ens.band["tip5_acceleration_rms"][:, 0, 0].tolist() == [ok["values"][0, 0, 0]] * 3


def test_partial_rank_correlation_discounts_what_a_parameter_borrows_from_another():
    """A 64-member scrambled Sobol' set in 10 dimensions has rank correlations of up to 0.375 between its columns
    (seed 0; 0.09 at 128 members, under 0.03 at 512; independent random points: ~0.3 at 64). A number that depends on
    one parameter alone then shows a Spearman rho for its most correlated partner; the partial rank correlation,
    with the other parameters' ranks regressed out, leaves the partner at the noise level."""
    from scipy.stats import rankdata, spearmanr

    from boompump.studies.ensemble import load_registry, sample
    from boompump.studies.ensemble.run import partial_rank_correlations, rank_correlations

    def largest_pair(x):
        c = spearmanr(x).statistic
        np.fill_diagonal(c, 0.0)
        return np.unravel_index(np.abs(c).argmax(), c.shape), np.abs(c).max()

    reg = load_registry()
    x = sample(reg, 64, 0)
    (a, b), rho_ab = largest_pair(x)
    assert rho_ab > 0.3  # the sample's own correlation
    assert largest_pair(sample(reg, 128, 0))[1] < 0.1 and largest_pair(sample(reg, 512, 0))[1] < 0.03
    y = np.log(x[:, b]) + 0.3 * np.random.default_rng(1).standard_normal(64)
    ranks = {r["parameter"]: r for r in rank_correlations(x, y, reg.names)}
    strong, partner = ranks[reg.names[b]], ranks[reg.names[a]]
    assert strong["spearman_rho"] > 0.8 and abs(partner["spearman_rho"]) > 0.25
    assert abs(partner["partial_rho"]) < 0.2 < 0.8 < strong["partial_rho"]
    # the definition, independently: residuals of least squares on the other columns' ranks (with an intercept)
    r, ry = rankdata(x, axis=0), rankdata(y)
    others = np.column_stack([np.ones(64), np.delete(r, a, axis=1)])
    ex = r[:, a] - others @ np.linalg.lstsq(others, r[:, a], rcond=None)[0]
    ey = ry - others @ np.linalg.lstsq(others, ry, rcond=None)[0]
    assert partial_rank_correlations(x, y)[a] == pytest.approx(np.corrcoef(ex, ey)[0, 1], abs=1e-10)
