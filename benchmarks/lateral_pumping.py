"""The lateral response of a pumped spatial boom, by where its pipe runs (README, "The spatial boom").

Co-simulations of boom40-spatial in long-span, pumping at --frequency (default 0.45 Hz) for --duration s (default
30), with the pipe on the centre line, 0.35 m aside on every link, and crossing over at joints 1-4
(models/boom40-crossover.toml's offsets), the last also without the crossover runs' lateral force. Prints the tip's
lateral acceleration RMS and its lateral motion peak to peak after 10 s.

    python benchmarks/lateral_pumping.py [--frequency 0.45] [--duration 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import tomllib

import numpy as np

from boompump import models
from boompump.boom.boomfile import parse_boom
from boompump.cosim.scenario import scenario_from_options
from boompump.cosim.simulation import CoSimulation

CROSSOVER = [0.35, -0.35, 0.35, -0.35, 0.35]  # models/boom40-crossover.toml


def boom(offsets):
    data = tomllib.loads(models.path("boom40-spatial.toml").read_text(encoding="utf-8"))
    data["pipeline"]["lateral_offset_m"] = offsets
    return parse_boom(data)


def run(offsets, frequency_hz: float, duration_s: float, run_force: bool = True):
    sc = scenario_from_options(None, "long-span", frequency_hz, duration_s)
    sim = CoSimulation(dataclasses.replace(sc, boom=None), boom=boom(offsets))
    if not run_force:
        sim.coupling._rho_area = 0.0  # the crossover runs' F_y = -rho A dy dv/dt off
    res = sim.run(progress=False)
    keep = np.asarray(res.time_s) > 10.0
    acc = np.asarray(res.signals["tip5_lateral_acceleration"])[keep]
    pos = np.asarray(res.signals["tip5_lateral_position"])[keep]
    return res.status, float(np.sqrt(np.mean(acc**2))), float(np.ptp(pos)) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frequency", type=float, default=0.45)
    ap.add_argument("--duration", type=float, default=30.0)
    a = ap.parse_args()
    print(f"long-span, pumping at {a.frequency:g} Hz for {a.duration:g} s; after 10 s:")
    print(f"{'pipe':<34} {'lateral RMS m/s2':>17} {'lateral p-p mm':>15}")
    for name, offsets, force in (("centred", 0.0, True), ("0.35 m aside on every link", 0.35, True),
                                 ("crossing over at joints 1-4", CROSSOVER, True),
                                 ("the same, no run force", CROSSOVER, False)):
        status, rms, ptp = run(offsets, a.frequency, a.duration, force)
        print(f"{name:<34} {rms:17.3f} {ptp:15.1f}" + ("" if status == "complete" else f"  ({status})"), flush=True)


if __name__ == "__main__":
    main()
