"""Studies built on the co-simulation and the linear models (floor 6).

* `sweep`: stroke frequency × configuration sweeps (the resonance map), linear and time engines;
* `control_eval`: open versus closed loop with an active vibration controller;
* `pump_side`: pump-side measures judged on the sweep's linear engine (changeover shaping, stroke-frequency
  selection).
"""
