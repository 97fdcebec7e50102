"""The co-simulation (paper section V, Fig. 10): the boom and the pump advanced together, and its results.

Floor 5: on the boom, the pump, their coupling and the controllers (a scenario may name one).

* `scenario`: scenario files (TOML) validated into `Scenario` (start pose, pump schedule, movements, controller);
* `simulation`: `CoSimulation`, the stepping loop, with its recorder and divergence check;
* `control_loop`: a controller in the loop (sensor noise, actuator limits, held corrections);
* `results`: the results files (results.nc, summary.json, plots), written atomically;
* `analysis`: read-outs shared by the studies and the tests (steady RMS, ring-down fit, stroke rhythm, statics).
"""
