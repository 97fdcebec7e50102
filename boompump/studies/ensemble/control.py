"""Robustness as a band: `control-eval --ensemble N`.

The controller is designed once, on the nominal model, as the nominal evaluation designs it. Each member (the
registry's members, f1 recalibrated as for `simulate`) is then a plant the controller has not seen: its open- and
closed-loop runs, free decays and closed-loop poles are those of the member's boom and pump, with the nominal design
(`boompump.studies.control_eval.evaluate` with ``design_boom`` the nominal boom). This is the control engineer's
robustness question: how much of the nominal reduction survives the plant's uncertainty? The members' headline
numbers (`HEADLINES`, from the report `evaluate` writes) are reduced to 5/50/95 % bands with the nominal and the
Spearman ranks (`run.band_of`), and a member whose closed loop diverges is listed with its status and left out of
the statistics.

A member's pump reaches `evaluate` as a temporary pump file (`members.pump_file_text`, read back and checked equal),
as in `simulate --ensemble`. Every member pumps at the nominal's stroke frequency (with ``--resonant``: the nominal
first natural frequency), with the nominal's pump file as the base of its overrides.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from boompump.errors import InputError, RunIncomplete
from boompump.progress import ProgressBar

from . import members as mb
from .run import (PERCENTILES, SAMPLER, Plan, _finite, band_of, check_workers, member_records, member_rows,
                  registry_json)

#: headline -> (unit, label): the numbers of the control-eval report the ensemble reports.
HEADLINES: dict[str, tuple[str, str]] = {
    "rms_reduction_db": ("dB", "tip RMS reduction, open over closed loop"),
    "rms_reduction_in_band_db": ("dB", "tip RMS reduction below the control band's edge (4 Hz), open over closed loop"),
    "tip_acceleration_rms_in_band_open_loop_m_s2": ("m/s²", "tip acceleration RMS below 4 Hz, open loop"),
    "tip_acceleration_rms_in_band_m_s2": ("m/s²", "tip acceleration RMS below 4 Hz, closed loop"),
    "tip_displacement_rms_mm_open_loop": ("mm", "tip displacement RMS about its mean (placement), open loop"),
    "tip_displacement_rms_mm": ("mm", "tip displacement RMS about its mean (placement), closed loop"),
    "max_damage_per_hour_open_loop": ("1/h", "largest Miner damage per hour of pumping over the sections, open loop"),
    "max_damage_per_hour": ("1/h", "largest Miner damage per hour of pumping over the sections, closed loop"),
    "tip_acceleration_rms_open_loop_m_s2": ("m/s²", "tip acceleration RMS, open loop"),
    "tip_acceleration_rms_m_s2": ("m/s²", "tip acceleration RMS, closed loop"),
    "first_mode_damping_ratio_open_loop": ("1", "first-mode damping ratio, open loop"),
    "first_mode_damping_ratio": ("1", "first-mode damping ratio, closed loop (poles)"),
    "first_mode_damping_ratio_free_decay_fit": ("1", "first-mode damping ratio, closed-loop free-decay fit"),
    "settling_time_open_loop_s": ("s", "free-decay settling time, open loop"),
    "settling_time_s": ("s", "free-decay settling time, closed loop"),
    "max_cylinder_force_ratio": ("1", "largest cylinder force over its limit, closed loop"),
    "max_valve_flow_ratio": ("1", "largest cylinder flow over the valve's rated flow, closed loop"),
    "max_correction_m": ("m", "largest stroke correction"),
    "saturated_fraction": ("1", "share of controller samples limited"),
}


def headline(report: dict) -> dict[str, float]:
    """The `HEADLINES` of a control-eval report (NaN where the report has none)."""
    out = {k: float(report[k]) if report.get(k) is not None else float("nan") for k in HEADLINES
           if k in report}
    out["max_cylinder_force_ratio"] = max(f / lim for f, lim in zip(report["max_cylinder_force_n"],
                                                                    report["cylinder_force_limit_n"]))
    out["max_valve_flow_ratio"] = max(report["max_cylinder_flow_m3_s"]) / report["valve_flow_limit_m3_s"]
    out["saturated_fraction"] = report["saturated_samples"] / max(report["controller_samples"], 1)
    fatigue = report.get("fatigue") or {}  # per section (a boom without hot spots has none: NaN)
    for key in ("damage_per_hour_open_loop", "damage_per_hour"):
        values = [f[key] for f in fatigue.values() if f.get(key) is not None]
        out[f"max_{key}"] = max(values) if values else float("nan")
    for key in HEADLINES:
        out.setdefault(key, float("nan"))
    return {k: float(out[k]) for k in HEADLINES}


def control_member(index: int, options: dict, boom, design_boom, pump, registry, values, f1_target_hz) -> dict:
    """One member's evaluation with the nominal design (a worker task): {"member", "status", "results"
    (`headline`), "closed_loop_stable", "ei_scale", "wall_time_s"}. ``options``: `evaluate`'s controller_name,
    config, pump_frequency_hz, duration_s, params, pipe_filled."""
    from boompump.pump.config import load_pump
    from boompump.studies.control_eval import evaluate

    t0 = time.perf_counter()
    nan = {k: float("nan") for k in HEADLINES}

    def record(status, results=nan, stable=None, scale=float("nan")):
        return {"member": index, "status": status, "results": results, "closed_loop_stable": stable,
                "ei_scale": scale, "wall_time_s": time.perf_counter() - t0}

    try:
        inputs = mb.member_inputs(boom, pump, registry, values, f1_target_hz)
    except InputError as exc:
        return record(mb.input_status(exc))
    with tempfile.TemporaryDirectory(prefix="boompump-member-") as tmp:
        path = Path(tmp) / f"member{index}.pump.toml"
        path.write_text(mb.pump_file_text(inputs.pump), encoding="utf-8")
        if load_pump(path) != inputs.pump:  # the file must be the member's pump, exactly
            raise RuntimeError(f"member {index}: its pump file does not read back to its parameters")
        try:
            with warnings.catch_warnings():  # as the command: Riccati conditioning notes, the decay fit's trials
                warnings.simplefilter("ignore")
                rep = evaluate(options["controller_name"], options["config"], options["pump_frequency_hz"], False,
                               options["duration_s"], boom=inputs.boom, params=options["params"],
                               pipe_filled=options["pipe_filled"], design_boom=design_boom,
                               pump_file=str(path))["report"]
        except (RunIncomplete, InputError) as exc:
            return record(str(exc), scale=inputs.ei_scale)
    return record("complete", headline(rep), bool(rep["closed_loop_stable"]), inputs.ei_scale)


def control_ensemble(plan: Plan, nominal_report: dict, options: dict, design_boom, workers: int | None = None,
                     progress: bool = False) -> dict:
    """Run the plan's members with the nominal design and reduce them: {"status", "workers", "wall_time_s",
    "members" (records by index, None: not run), "results" (headline -> `run.band_of` with unit and label),
    "stable" (closed-loop stable members), "nominal" (`headline` of the nominal report)}. Ctrl-C keeps the members
    finished (status "interrupted")."""
    workers = min(check_workers(workers) or os.cpu_count() or 1, plan.n)
    tasks = [(i, options, plan.boom, design_boom, plan.pump, plan.registry, plan.samples[i], plan.f1_target_hz)
             for i in range(plan.n)]
    records: list = [None] * plan.n
    status = "complete"
    bar = ProgressBar(plan.n, progress, lambda done, rate, eta: f"member {done:.0f} / {plan.n}  "
                                                                  f"{rate:5.3f} members/s  ETA {eta:5.0f} s")
    t0, done = time.perf_counter(), 0
    try:
        for rec in member_records(control_member, tasks, workers):
            records[rec["member"]] = rec
            done += 1
            bar.update(done)
    except KeyboardInterrupt:
        status = f"interrupted: {done} of {plan.n} members"
    finally:
        bar.close()
    ok = [i for i, r in enumerate(records) if r is not None and r["status"] == "complete"]
    nominal = headline(nominal_report)
    x = plan.samples[ok]
    results = {}
    for key, (unit, label) in HEADLINES.items():
        y = np.array([records[i]["results"][key] for i in ok], dtype=float)
        results[key] = {"unit": unit, "label": label, **band_of(x, y, plan.registry.names, nominal[key])}
    return {"status": status, "workers": workers, "wall_time_s": time.perf_counter() - t0, "members": records,
            "results": results, "nominal": nominal, "complete": ok,
            "stable": sum(1 for i in ok if records[i]["closed_loop_stable"]),
            "failed": [i for i, r in enumerate(records) if r is not None and r["status"] != "complete"
                       and not mb.is_rejected(r["status"])],
            "rejected": [i for i, r in enumerate(records) if r is not None and mb.is_rejected(r["status"])]}


def summary_of(plan: Plan, ens: dict) -> dict:
    """The short summary (the ``ensemble`` key of control_eval.json and of ``control-eval --json``)."""
    reg = plan.registry
    return {"status": ens["status"], "members": plan.n, "complete": len(ens["complete"]),
            "failed": len(ens["failed"]), "rejected": len(ens["rejected"]),
            "closed_loop_stable_members": ens["stable"], "seed": plan.seed,
            "sampler": SAMPLER, "registry": reg.path, "parameters": list(reg.names),
            "hold_first_frequency": reg.hold_first_frequency, "design": "nominal model (the controller designed once, "
            "on the nominal boom; each member is a plant it was not designed for)", "workers": ens["workers"],
            "wall_time_s": ens["wall_time_s"], "percentiles": list(PERCENTILES), "results": ens["results"]}


def to_json(plan: Plan, ens: dict) -> dict:
    """ensemble.json of a control-eval ensemble: the summary, the parameter ranges, every member's values and
    numbers."""
    params, planned = registry_json(plan)
    members = member_rows(plan, ens["members"], lambda m: {
        "closed_loop_stable": m["closed_loop_stable"], "results": {k: _finite(v) for k, v in m["results"].items()}})
    return {**summary_of(plan, ens), "first_frequency_target_hz": plan.f1_target_hz,
            "calibration_config": plan.registry.calibration_config, "parameter_ranges": params, "planned": planned,
            "member_runs": members}


def plot_control_ensemble(data: dict, path=None, ax=None):
    """Three panels from a control-eval ensemble.json dict: the members' closed- against open-loop tip RMS (lines of
    constant reduction, the nominal marked), the dB reduction's members with the band and the nominal, and the rank
    correlation of every headline with every parameter. Returns the Figure."""
    from boompump.figures import finish, panels

    fig, (a_sc, a_db, a_mat) = panels(ax, 3, 3, 1, (9, 12), gridspec_kw={"height_ratios": [1.2, 0.6, 1.1]})
    runs = [m for m in data["member_runs"] if m.get("status") == "complete"]
    r = data["results"]
    ol = np.array([m["results"]["tip_acceleration_rms_open_loop_m_s2"] for m in runs], dtype=float)
    cl = np.array([m["results"]["tip_acceleration_rms_m_s2"] for m in runs], dtype=float)
    a_sc.loglog(ol, cl, "o", color="C0", ms=4, alpha=0.7, label=f"members ({len(runs)})")
    n_ol, n_cl = r["tip_acceleration_rms_open_loop_m_s2"]["nominal"], r["tip_acceleration_rms_m_s2"]["nominal"]
    if n_ol is not None and n_cl is not None:
        a_sc.loglog([n_ol], [n_cl], "*", color="k", ms=12, label="nominal")
    lim = np.array([np.nanmin(np.r_[ol, cl, [n_ol or np.nan]]) / 1.5, np.nanmax(np.r_[ol, cl, [n_ol or np.nan]]) * 1.5])
    if np.isfinite(lim).all():
        for db in (0, 6, 12, 20):
            a_sc.loglog(lim, lim / 10 ** (db / 20), color="0.6", lw=0.7, ls=":" if db else "-")
            a_sc.text(lim[1], lim[1] / 10 ** (db / 20), f" {db} dB", fontsize=7, color="0.4", va="center")
        a_sc.set_xlim(*lim)
    a_sc.set(xlabel="tip acceleration RMS, open loop [m/s²]", ylabel="tip acceleration RMS, closed loop [m/s²]",
             title="each member with the nominal design (below a line: more reduction)")
    a_sc.grid(alpha=0.3, which="both")
    a_sc.legend(fontsize=8, loc="upper left")
    db = np.array([m["results"]["rms_reduction_db"] for m in runs], dtype=float)
    a_db.plot(db, np.zeros_like(db), "|", color="C0", ms=20)
    rr = r["rms_reduction_db"]
    if rr["p5"] is not None:
        a_db.axvspan(rr["p5"], rr["p95"], color="C0", alpha=0.2, label="5-95 %")
        a_db.axvline(rr["p50"], color="C0", ls="--", lw=1, label="median")
    if rr["nominal"] is not None:
        a_db.axvline(rr["nominal"], color="k", lw=1.5, label="nominal")
    a_db.set_yticks([])
    a_db.set(xlabel="tip RMS reduction [dB]", title="reduction over the members")
    a_db.legend(fontsize=8, ncol=3, loc="upper left")
    names, outputs = list(data["parameters"]), list(r)
    m = np.full((len(names), len(outputs)), np.nan)
    for k, out in enumerate(outputs):
        for x in r[out]["ranks"]:
            if x["spearman_rho"] is not None:
                m[names.index(x["parameter"]), k] = x["spearman_rho"]
    im = a_mat.imshow(m, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for (i, k), v in np.ndenumerate(m):
        if math.isfinite(v):
            a_mat.text(k, i, f"{v:+.2f}", ha="center", va="center", fontsize=6, color="w" if abs(v) > 0.6 else "k")
    a_mat.set_yticks(range(len(names)), names, fontsize=8)
    a_mat.set_xticks(range(len(outputs)), [r[o]["label"] for o in outputs], fontsize=6, rotation=30, ha="right")
    fig.colorbar(im, ax=a_mat, label="Spearman rank correlation [1]")
    a_mat.set_title("rank correlation of each headline number with each parameter", fontsize=10)
    fig.suptitle(f"{data['members']} members (seed {data['seed']}), controller designed on the nominal model",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    finish(fig, path)
    return fig


def write_control_ensemble(plan: Plan, ens: dict, out_dir) -> dict:
    """ensemble.json (atomically) and ensemble.png into ``out_dir``; returns the summary."""
    import json

    import matplotlib.pyplot as plt

    from boompump.io import atomic_write_text

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = to_json(plan, ens)
    data["files"] = ["ensemble.json", "ensemble.png"]
    plt.close(plot_control_ensemble(data, out / "ensemble.png"))
    atomic_write_text(out / "ensemble.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
    return summary_of(plan, ens)
