"""The pipe's path across the joints (issue 15's discretization check): chord against swivel.

    python benchmarks/pipe_crossing.py elements [--pose m-fold] [--frequency 0.40]
    python benchmarks/pipe_crossing.py coupling [--pose long-span] [--frequency 0.45] [--steps 0.02,0.01,0.005]

``elements``: the linear engine's stress range at the turret, the largest range and the tip-5 RMS with 3, 6, 12
and 24 elements per link, for both `[pipeline] joint_crossing` values (boom40 otherwise).
``coupling``: the co-simulation's steady tip-5 RMS (the default compressible line, 150 s, four 20 s windows from 70 s)
for each coupling step and both crossings. Prints one line per case; the load average at the end.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import tempfile

import numpy as np


def boom_text(crossing: str, elements: int = 3) -> str:
    from boompump import models

    text = models.path("boom40.toml").read_text().replace("elements = 3", f"elements = {elements}")
    return text.replace('joint_crossing = "swivel"', f'joint_crossing = "{crossing}"')  # (boom40's default)


def elements(pose: str, f: float) -> None:
    import xarray as xr

    from boompump.cli import main

    tmp = pathlib.Path(tempfile.mkdtemp())
    for crossing in ("chord", "swivel"):
        for n in (3, 6, 12, 24):
            path = tmp / f"{crossing}{n}.toml"
            path.write_text(boom_text(crossing, n), encoding="utf-8")
            out = tmp / f"{crossing}{n}"
            assert main(["sweep", "--configs", pose, "--frequencies", f"{f}:{f}:0.01", "--out", str(out),
                         "--boom", str(path)]) == 0
            with xr.open_dataset(out / "sweep.nc") as ds:
                r = ds.section_stress_range.values[0, 0]
                rms = float(ds.tip5_acceleration_rms.values[0, 0])
            print(f"{crossing:6s} {n:2d} elements: turret range {r[0]:.2f} MPa, largest {r.max():.2f} MPa, "
                  f"tip-5 RMS {rms:.3f} m/s2", flush=True)


def coupling(pose: str, f: float, steps: list[float]) -> None:
    import tomllib

    from boompump.boom.boomfile import parse_boom
    from boompump.cosim.scenario import pumping_scenario
    from boompump.cosim.simulation import run_scenario

    base = pumping_scenario(pose, f, 150.0)
    for crossing in ("chord", "swivel"):
        boom = parse_boom(tomllib.loads(boom_text(crossing)))
        for step in steps:
            r = run_scenario(dataclasses.replace(base, coupling_step_s=step, sample_rate_hz=50.0), progress=False,
                             boom=boom)
            t = np.asarray(r.time_s)
            a = np.asarray(r.signals["tip5_acceleration"])
            win = [float(np.sqrt(np.mean(np.sum(a[(t > s) & (t < s + 20)] ** 2, axis=1)))) for s in (70, 90, 110, 130)]
            print(f"{crossing:6s} coupling step {step * 1e3:4.1f} ms: steady tip-5 RMS "
                  f"{np.mean(win):.3f} m/s2 (20 s windows {', '.join(f'{w:.3f}' for w in win)})", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("elements", "coupling"))
    ap.add_argument("--pose")
    ap.add_argument("--frequency", type=float)
    ap.add_argument("--steps", default="0.02,0.01,0.005,0.004,0.002")
    a = ap.parse_args()
    if a.what == "elements":
        elements(a.pose or "m-fold", a.frequency or 0.40)
    else:
        coupling(a.pose or "long-span", a.frequency or 0.45, [float(x) for x in a.steps.split(",")])
    print("load average:", " ".join(f"{x:.2f}" for x in os.getloadavg()))
