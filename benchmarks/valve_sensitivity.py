"""What the proportional valves cost the LQG (issue 14 item 3): one pose, the valve's features switched on one by one.

    python benchmarks/valve_sensitivity.py [--pose long-span] [--workers 2]

Each row is `boompump.studies.control_eval.evaluate("lqg", pose, resonant=True)` (60 s pumping at the pose's f1,
then the free decay) on the boom file with the cylinders' valve keys changed, the design on the same boom:

* ideal servo (``[hydraulics] valve_model = "servo"``): the stroke command straight into MuJoCo's first-order servo
  (no valve: what the controllers are designed on, and what the co-simulation ran before the valves);
* stiff supply: the valves with a 1000 bar supply (the load hardly changes the flow gain), no spool lag, no deadband;
* no lag, no deadband: the 350 bar supply, so the flow gain follows the live chamber pressure (orifice law);
* spool lag: + the 10 Hz spool; then the deadbands 0.5, 1 (the default) and 2 %.

The reduction is given broadband / below 4 Hz (``rms_reduction_db`` / ``rms_reduction_in_band_db`` of the report):
since the pipe crosses the joints through swivels (issue 15) the broadband figure carries an 8-25 Hz floor that no
cylinder-driven controller touches.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

ROWS = [("ideal servo (no valve)", None), ("valve, 1000 bar supply, no lag, no deadband", (0.0, 500.0, 1000e5)),
        ("valve, no lag, no deadband", (0.0, 500.0, None)), ("valve, 10 Hz spool, no deadband", (0.0, 10.0, None)),
        ("valve, 10 Hz spool, deadband 0.5 %", (0.005, 10.0, None)),
        ("valve, 10 Hz spool, deadband 1 % (default)", (0.01, 10.0, None)),
        ("valve, 10 Hz spool, deadband 2 %", (0.02, 10.0, None))]


def _run(job):
    pose, variant = job
    warnings.simplefilter("ignore")
    from boompump.boom.boomfile import load_boom
    from boompump.studies.control_eval import evaluate

    boom = load_boom()
    if variant is None:
        boom = dataclasses.replace(boom, hydraulics=dataclasses.replace(boom.hydraulics, valve_model="servo"))
    else:
        deadband, bandwidth, supply = variant
        joints = tuple(dataclasses.replace(j, cylinder=dataclasses.replace(
            j.cylinder, valve_deadband=deadband, valve_bandwidth_hz=bandwidth)) for j in boom.joints)
        boom = dataclasses.replace(boom, joints=joints)
        if supply is not None:
            boom = dataclasses.replace(boom, hydraulics=dataclasses.replace(boom.hydraulics, supply_pressure_pa=supply))
    rep = evaluate("lqg", pose, resonant=True, boom=boom, design_boom=boom)["report"]
    return job, rep


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pose", default="long-span")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    jobs = [(a.pose, v) for _, v in ROWS]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as pool:
        reports = dict(pool.map(_run, jobs))
    print(f"| {a.pose}: LQG through | RMS reduction: broadband / below 4 Hz | zeta1 free-decay fit | settling (5 %) |"
          " samples limited |")
    print("|---|---|---|---|---|")
    for (label, v), job in zip(ROWS, jobs):
        r = reports[job]
        print(f"| {label} | {r['rms_reduction_db']:.1f} / {r['rms_reduction_in_band_db']:.1f} dB | "
              f"{r['first_mode_damping_ratio_free_decay_fit']:.3f} | "
              f"{r['settling_time_s']:.1f} s | {r['saturated_samples']} of {r['controller_samples']} |")
    print(f"\n({time.perf_counter() - t0:.0f} s on {a.workers} workers; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")


if __name__ == "__main__":
    main()
