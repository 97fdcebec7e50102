"""The active-control reference figures of docs/control.md (issue 7), printed as its tables.

    python benchmarks/control_reference.py [--tables nominal,robust,shaping] [--workers 2]

Every figure is a co-simulation pumping at the pose's own first natural frequency (`boompump.studies.control_eval.evaluate`
with ``resonant=True``; the high-output pump where f1 is above the default pump's 0.509 Hz), 60 s, steady window
30-60 s, with sensor noise and actuator limits in the loop; about 15 s per run, 36 runs.

* nominal: the scheduled LQG (damping alone) and the LQG with the harmonic cancellation, in the three poses;
* robust: the same two, designed for the nominal boom with a full pipe, run on the pipe empty and on mass and
  stiffness scaled by 1.3/0.7 and 0.7/1.3;
* shaping: the pump-side changeover shaping (0.12 s swing, 0.1 s valve ramp) alone, with the LQG, and with the LQG
  and the cancellation, each against the unshaped open loop.

Every reduction is given broadband / below 4 Hz (``rms_reduction_db`` / ``rms_reduction_in_band_db`` of the report,
`boompump.studies.control_eval.CONTROL_BAND_HZ`): since the pipe crosses the joints through swivels (issue 15) the
broadband figure carries an 8-25 Hz floor that no cylinder-driven controller touches.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

POSES = ("long-span", "high-reach", "m-fold")
PLANTS = ("nominal", "empty", "mass+30 stiffness-30", "mass-30 stiffness+30")


def _plant(boom, name):
    if name == "nominal":
        return boom
    if name == "empty":
        return boom.with_pipe(False)
    return boom.with_structure_scaled(*((1.3, 0.7) if name.startswith("mass+30") else (0.7, 1.3)))


def _evaluate(job):
    pose, plant, cancel = job
    warnings.simplefilter("ignore")
    from boompump.boom.boomfile import load_boom
    from boompump.studies.control_eval import evaluate

    boom = load_boom()
    rep = evaluate("lqg", pose, resonant=True, boom=_plant(boom, plant), design_boom=boom,
                   params={"reject_harmonics": True} if cancel else None)["report"]
    return job, rep


def _rms(res, band_hz: float | None = None) -> float:
    """Tip-5 acceleration RMS over 30-60 s, m/s² (below ``band_hz`` if given: the zero-phase 4th-order Butterworth
    of `boompump.studies.control_eval`, over the whole run first)."""
    a = res.signals["tip5_acceleration"]
    if band_hz is not None:
        from scipy.signal import butter, sosfiltfilt

        fs = 1.0 / float(res.time_s[1] - res.time_s[0])
        a = sosfiltfilt(butter(4, band_hz, fs=fs, output="sos"), a, axis=0)
    return float(np.sqrt((a[res.time_s >= 30.0] ** 2).sum(axis=1).mean()))


def _db(open_loop, res) -> str:
    """Reduction against the open-loop run, broadband / below the control band."""
    from boompump.studies.control_eval import CONTROL_BAND_HZ

    return (f"{20 * np.log10(_rms(open_loop) / _rms(res)):.1f} / "
            f"{20 * np.log10(_rms(open_loop, CONTROL_BAND_HZ) / _rms(res, CONTROL_BAND_HZ)):.1f} dB")


def _shaping(pose):
    warnings.simplefilter("ignore")
    from boompump.boom.boomfile import load_boom
    from boompump.controllers import make_controller
    from boompump.controllers.base import natural_frequencies_hz
    from boompump.cosim.simulation import CoSimulation
    from boompump.coupling.linear_model import linear_model
    from boompump.cosim.scenario import resolve_pump_file, scenario_from_options

    boom = load_boom()
    f1 = float(natural_frequencies_hz(linear_model(pose, boom=boom).A)[0])
    with tempfile.TemporaryDirectory() as tmp:
        if f1 > 0.509:  # the high-output pump, and the same pump shaped the same way
            plain = resolve_pump_file("high-output", "--pump")
            shaped = os.path.join(tmp, "high-output-shaped.toml")
            with open(shaped, "w") as f:
                f.write("[delivery]\nmax_output_m3_per_h = 260.0\nmax_concrete_pressure_pa = 160.0e5\n"
                        "[changeover]\nswing_time_s = 0.12\nvalve_closing_time_s = 0.1\n")
        else:
            plain, shaped = None, resolve_pump_file("shaped-changeover", "--pump")
        open_loop = CoSimulation(scenario_from_options(None, pose, f1, 60.0, pump_file=plain)).run(progress=False)
        row = [pose]
        sc = scenario_from_options(None, pose, f1, 60.0, pump_file=shaped)
        for controller in (None, make_controller("lqg", boom), make_controller("lqg", boom, reject_harmonics=True)):
            row.append(_db(open_loop, CoSimulation(sc, controller=controller).run(progress=False)))
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tables", default="nominal,robust,shaping")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    tables = args.tables.split(",")
    t0 = time.perf_counter()
    jobs = [(pose, plant, cancel) for pose in POSES for plant in PLANTS for cancel in (False, True)
            if (plant == "nominal" and "nominal" in tables) or (plant != "nominal" and "robust" in tables)]
    with ProcessPoolExecutor(args.workers) as pool:
        reports = dict(pool.map(_evaluate, jobs))
        shaping = list(pool.map(_shaping, POSES)) if "shaping" in tables else []
    if "nominal" in tables:
        print("| controller | pose | zeta1 open -> closed (fit) | RMS reduction: broadband / below 4 Hz |"
              " settling (5 %) | peak force / limit | peak flow / valve | samples limited |")
        print("|---|---|---|---|---|---|---|---|")
        for cancel in (False, True):
            for pose in POSES:
                r = reports[(pose, "nominal", cancel)]
                force = max(f / l for f, l in zip(r["max_cylinder_force_n"], r["cylinder_force_limit_n"]))
                flow = max(r["max_cylinder_flow_m3_s"]) / r["valve_flow_limit_m3_s"]
                print(f"| {'lqg + cancellation' if cancel else 'lqg (scheduled)'} | {pose} | "
                      f"{r['first_mode_damping_ratio_open_loop']:.3f} -> {r['first_mode_damping_ratio']:.3f} "
                      f"({r['first_mode_damping_ratio_free_decay_fit']:.3f}) | {r['rms_reduction_db']:.1f} / "
                      f"{r['rms_reduction_in_band_db']:.1f} dB | "
                      f"{r['settling_time_open_loop_s']:.1f} -> {r['settling_time_s']:.1f} s | {force:.0%} | {flow:.0%} | "
                      f"{r['saturated_samples']} of {r['controller_samples']} |")
    if "robust" in tables:
        print("\n| pose | " + " | ".join(PLANTS[1:]) + " |  (damping alone / with the cancellation: broadband, "
              "then below 4 Hz; zeta1)")
        print("|---|---|---|---|")
        for pose in POSES:
            cells = []
            for plant in PLANTS[1:]:
                a, b = reports[(pose, plant, False)], reports[(pose, plant, True)]
                stable = a["closed_loop_stable"] and b["closed_loop_stable"]
                cells.append(f"{a['rms_reduction_db']:.1f} / {b['rms_reduction_db']:.1f} dB, below 4 Hz "
                             f"{a['rms_reduction_in_band_db']:.1f} / {b['rms_reduction_in_band_db']:.1f} dB "
                             f"({a['first_mode_damping_ratio']:.2f}){'' if stable else ' UNSTABLE'}")
            print(f"| {pose} | " + " | ".join(cells) + " |")
    if shaping:
        print("\n| pose | shaping alone | LQG and shaping | LQG, cancellation and shaping |  (broadband / below 4 Hz)")
        print("|---|---|---|---|")
        for pose, *db in shaping:
            print(f"| {pose} | " + " | ".join(db) + " |")
    print(f"\n({time.perf_counter() - t0:.0f} s on {args.workers} workers; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")


if __name__ == "__main__":
    main()
