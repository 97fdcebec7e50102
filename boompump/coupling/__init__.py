"""Where the pump meets the boom (paper sections IV-B and V): the pipe forces and the linearised coupled plant.

Floor 3: it joins `boompump.boom` and `boompump.pump`, and sits below the controllers (which are designed on its
linear models) and the co-simulation (which runs them).

* `pipe_forces`: `PipeCoupling`, the pipe path on the boom, the head and the pump's pipeline forces (eq. 11)
  written into ``MjData.xfrc_applied``;
* `linear_response`: the pipe forces' generalised-force patterns and the linear prediction of the steady
  response to pumping (frequency response × pump force spectrum);
* `linear_model`: the boom with its cylinders and pump-force inputs as a python-control `StateSpace`
  (`linearize`), with named states, inputs and outputs.
"""
