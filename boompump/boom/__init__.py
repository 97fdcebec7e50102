"""The boom (paper section III): the flexible multi-link structure and its hydraulic cylinders, in MuJoCo.

Floor 2 of the package, beside `boompump.pump`; it knows nothing of the pump or the co-simulation.

* `boomfile`: the boom file (TOML) parsed and validated into dataclasses (`load_boom`, `Boom`);
* `structure`: each link discretized as a chain of rigid pieces with elastic hinges (EI/h);
* `cylinders`: the cylinders' joint kinematics (Λ_act of eq. 2) and the constant-modulus oil-column stiffness;
* `chambers`: each cylinder's piston and rod chamber pressures, the pressure-dependent bulk modulus of oil with
  entrained air and the locked stiffness per chamber; `statics`: the rigid-body cylinder forces of a pose;
* `valves`: the cylinders' proportional valves (spool lag, deadband, orifice flow) that the co-simulation drives;
* `mjcf`: the MJCF model generated from a boom file; `generate`: the shipped model file with its keyframes;
* `physics`: `BoomPhysics`, the compiled model with named read-outs, static equilibria and the Rayleigh α M term;
* `modal`: the linearised M, R, K (eq. 4) and the modes; `damping`: identification of α, β and the joint dampers;
* `sensors`: the realistic sensor vector and its noise model; `describe`: the linear model's description.
"""
