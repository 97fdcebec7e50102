"""Moving the boom as an operator does (issue 17): tip-space commands, inverse kinematics with limits, and motion
shaped so that it leaves no vibration behind. See docs/motion.md.

* `ik`: inverse kinematics of the deflected planar boom (posture preference, joint/stroke/flow limits, ground
  clearance, static sag compensated on the MuJoCo equilibrium), and straight-line paths in tip space;
* `trajectory`: time laws along a path, the stroke-command trajectories the co-simulation follows, and the
  valves' deadband play with its compensation (the final commands aimed past the plan's);
* `shaping`: input shapers (ZV, ZVD, EI) on the pose's own modes and model-based (optimal-control) time laws;
* `pathmodal`: the boom's modes along a solved path (the time-varying modal model) and the robust zero-residual
  minimum-jerk law on it (``path-optimal``);
* `rest`: the boom's rest under gravity and the full stopped line's static pipe forces (the move's start, the
  final rest of the read-outs);
* `tracking`: a feedback controller given the planned move as its reference;
* `simulate`: the co-simulation following a sampled command trajectory (scenario files' ``[[tip_moves]]``);
* `evaluate`: the same move with each strategy, and what it leaves behind (`boompump motion-eval`).
"""
