"""The co-simulation's reference figures (issue 4, "What it must show"), printed with what they are compared to.

    python benchmarks/cosim_reference.py          (about a minute)

1. movement in long-span: ring-down frequency and damping (two-mode fit) vs `boompump modes`;
2. pumping in long-span at 0.40 and 0.45 Hz (130 s, steady window 70-130 s) on the rigid column: the pump's stroke
   rhythm, the dominant frequency of the tip acceleration, the steady RMS, and the linear prediction (frequency
   response x pump force spectrum, the rigid column's), per harmonic; and the compressible line's dominant and RMS;
3. coupling step: tip RMS at 20 ms and 10 ms;
4. pump stopped, line full: cylinder forces vs the moment balance of the boom's weight (both forcings; in m-fold
   the compressible line holds a void at its top, docs/pump.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from boompump.boom import modal
from boompump.cosim.analysis import fit_ring_down, steady_rms, stroke_frequency_hz, weight_moment_cylinder_forces
from boompump.boom.boomfile import load_boom
from boompump.cosim.simulation import CoSimulation, run_scenario
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.coupling.linear_response import harmonic_response
from boompump.boom.physics import BoomPhysics
from boompump.pump.config import load_pump
from boompump.pump.model import Pump
from boompump.cosim.results import dominant_frequency_hz
from boompump.cosim.scenario import load_scenario, parse_scenario, pumping_scenario, resolve_pump_file


def main() -> None:
    boom = load_boom()
    md = modal.modes(BoomPhysics(boom, "long-span"), 5)
    r = run_scenario(load_scenario("movement"), progress=False)
    w = r.time_s >= 12.0
    z = r.signals["tip5_position"][w, 1]
    f1, z1, f2, z2 = fit_ring_down(r.time_s[w], z - z[-500:].mean(), md.frequencies_hz, md.damping_ratios)
    print(f"1. ring-down after movement: f1 {f1:.4f} Hz vs modes {md.frequencies_hz[0]:.4f} Hz "
          f"({100 * (f1 / md.frequencies_hz[0] - 1):+.2f} %), zeta1 {100 * z1:.3f} % vs {100 * md.damping_ratios[0]:.3f} % "
          f"({100 * (z1 / md.damping_ratios[0] - 1):+.1f} %)")
    rigid = resolve_pump_file("rigid-column", "--pump")  # the linear prediction is the rigid column's
    for f in (0.40, 0.45):
        res = run_scenario(dataclasses.replace(pumping_scenario("long-span", f, 130.0), pump_file=rigid),
                           progress=False)
        line = run_scenario(pumping_scenario("long-span", f, 130.0), progress=False)  # the default: the line
        win = res.time_s >= 70.0
        p = BoomPhysics(boom, "long-span")
        c = PipeCoupling(p, load_pump(rigid))
        lin = harmonic_response(p, c, Pump(c.pump_params, stroke_frequency_hz=f), f)
        dom = dominant_frequency_hz(res.time_s[win], res.signals["tip5_acceleration"][win, 1])
        rms = steady_rms(res, 70.0)
        amps = np.abs(lin.tip_acceleration[:6, 1])
        print(f"2. pumping at {f:.2f} Hz: stroke rhythm {stroke_frequency_hz(res, 70.0):.4f} Hz (pump alone "
              f"{lin.stroke_frequency_hz:.4f}), dominant {dom:.4f} Hz, steady tip RMS {rms:.3f} m/s2, linear "
              f"{lin.rms_m_s2:.3f} m/s2 ({100 * (rms / lin.rms_m_s2 - 1):+.1f} %); linear vertical harmonics 1-6 "
              f"[m/s2]: {np.array2string(amps, precision=3)} (rigid column); compressible line: dominant "
              f"{dominant_frequency_hz(line.time_s[win], line.signals['tip5_acceleration'][win, 1]):.4f} Hz, "
              f"steady tip RMS {steady_rms(line, 70.0):.3f} m/s2")
    base = pumping_scenario("long-span", 0.45, 60.0)
    rms = [steady_rms(run_scenario(dataclasses.replace(base, coupling_step_s=s, sample_rate_hz=50.0), progress=False), 20.0)
           for s in (0.02, 0.01)]
    print(f"3. coupling step: tip RMS {rms[0]:.4f} (20 ms) vs {rms[1]:.4f} m/s2 (10 ms): {100 * (rms[0] / rms[1] - 1):+.2f} %")
    for cfg, pump_file in (("long-span", None), ("long-span", rigid), ("m-fold", rigid), ("m-fold", None)):
        sc = parse_scenario({"name": "rest", "config": cfg, "duration_s": 1.0})
        sim = CoSimulation(dataclasses.replace(sc, pump_file=pump_file) if pump_file else sc)
        res = sim.run(progress=False)
        errs = 100 * (res.signals["cylinder_force"][-1] / weight_moment_cylinder_forces(sim.physics) - 1)
        print(f"4. pump stopped, {cfg}, {'rigid column' if pump_file else 'compressible line'}: cylinder force vs "
              f"weight moment balance [%]: {np.array2string(errs, precision=4)}")


if __name__ == "__main__":
    main()
