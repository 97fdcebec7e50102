"""Boom sub-commands: describe, modes, loads, identify-damping, generate.

Each command validates its input at the edge (the boom file through `load_boom`, angles
through the joint limits) and reports bad input as an `InputError` (one line, exit status 2).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.boom.describe import describe
from boompump.errors import InputError
from boompump.cli.options import json_text
from boompump.io import atomic_write_text, check_output


def _parse_angles(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--angles: must be comma-separated numbers of degrees, got {text!r}") from None
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise InputError(f"--angles[{i}]: must be a finite number of degrees, got {v}")
    return values


def _add_boom_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--boom", metavar="FILE", help="boom file (TOML) or a name in models/ (default: boom40)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--config", metavar="NAME", help="named configuration (default: the boom's default_config)")
    g.add_argument("--angles", metavar="DEG,...", help="joint angles in degrees, one per joint (joint0 from horizontal)")
    p.add_argument("--empty", action="store_true", help="pipeline empty (default: as the boom file says)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


def _boom_and_angles(args) -> tuple[Boom, np.ndarray, str]:
    boom = load_boom(args.boom)
    if args.empty:
        boom = boom.with_pipe(False)
    angles_deg = _parse_angles(args.angles)
    q = boom.angles(args.config, angles_deg)
    label = args.config or (args.angles and f"angles {args.angles}") or boom.default_config
    return boom, q, label


# ----------------------------------------------------------------------------------------
# describe


def _cmd_describe(args) -> int:
    boom, q, label = _boom_and_angles(args)
    desc = describe(boom, q, boom.slew_rad(args.config) if args.angles is None else 0.0)
    desc["config"] = label
    if args.json:
        print(json_text(desc, "describe", allow_nan=False, default=str).replace("Infinity", '"inf"'))
        return 0
    print(f"{boom.name} at {label} (pipe {'full' if boom.pipeline.filled else 'empty'}), base height {boom.base_height_m} m")
    print(f"{'link':8} {'length_m':>9} {'EI_Nm2':>10} {'kg/m':>8} {'elem':>5} {'angle_deg':>10}")
    for li in desc["links"]:
        print(f"{li['name']:8} {li['length_m']:9.3f} {li['EI_Nm2']:10.3e} {li['mass_per_length_kg_m']:8.1f} "
              f"{li['elements']:5d} {math.degrees(li['angle_rad']):10.2f}")
    print(f"{'joint':8} {'k_rot_Nm/rad':>13} {'arm_m':>7} {'stroke_m':>9} {'damper':>10} {'force_kN':>9} "
          f"{'p_piston_bar':>12} {'p_rod_bar':>9} {'rod_share':>9}")
    for jt in desc["joints"]:
        if jt["clamped"]:
            print(f"{jt['name']:8} {'clamped':>13}")
        else:
            share = jt["rod_chamber_stiffness_N_per_m"] / jt["oil_stiffness_N_per_m"]
            print(f"{jt['name']:8} {jt['rotational_stiffness_Nm_per_rad']:13.4e} {jt['lever_arm_m']:7.3f} "
                  f"{jt['stroke_m']:9.3f} {jt['damper_Nms_per_rad']:10.3e} {jt['static_force_n'] / 1e3:9.1f} "
                  f"{jt['piston_pressure_gauge_pa'] / 1e5:12.1f} {jt['rod_pressure_gauge_pa'] / 1e5:9.1f} "
                  f"{100 * share:8.0f}%")
    print("chamber pressures gauge, at the static equilibrium (boompump/boom/chambers.py); rod_share: the rod "
          "chamber's part of the locked stiffness")
    if not desc["planar"]:
        print(f"{'link':8} {'EI_lat_Nm2':>11} {'GJ_Nm2':>10} {'rhoIp_kgm':>10}   (spatial boom)")
        for li in desc["links"]:
            print(f"{li['name']:8} {li['EI_lateral_Nm2']:11.3e} {li['GJ_Nm2']:10.3e} "
                  f"{li['torsional_inertia_per_length_kgm']:10.2f}")
        slew, base = desc["slew"], desc["base"]
        print("slew: fixed turret" if slew is None else
              f"slew: k {slew['stiffness_Nm_per_rad']:.3e} N m/rad, c {slew['damping_Nms_per_rad']:.3e} N m s/rad, "
              f"J_turret {slew['turret_inertia_kgm2']:.3g} kg m^2"
              + (f"; at {math.degrees(slew['angle_rad']):g} deg" if slew["angle_rad"] else ""))
        print("base: " + ", ".join(f"{axis} {'rigid' if base[key] is None else f'{base[key]:.3e} N m/rad'}"
                                   for axis, key in (("roll", "roll_stiffness_Nm_per_rad"),
                                                     ("pitch", "pitch_stiffness_Nm_per_rad"))))
    print("lumped masses:")
    for m in desc["lumped_masses"]:
        print(f"  {m['name']:26} link {m['link']} at {m['position_m']:6.3f} m: {m['mass_kg']:7.1f} kg, J {m['rot_inertia_kgm2']:.1f} kg m^2")
    return 0


# ----------------------------------------------------------------------------------------
# modes


def _cmd_modes(args) -> int:
    from boompump.boom.modal import modes
    from boompump.boom.physics import BoomPhysics

    if args.count < 1:
        raise InputError(f"--count: must be a positive integer, got {args.count}")
    if args.plot:
        check_output(args.plot, "--plot", "file", (".png", ".pdf", ".svg"))
    boom, q, label = _boom_and_angles(args)
    physics = (BoomPhysics(boom, angles_deg=np.degrees(q), gravity=not args.no_gravity) if args.angles is not None
               else BoomPhysics(boom, args.config, gravity=not args.no_gravity))  # a named one: with its slew
    md = modes(physics, args.count)
    if (md.damping_ratios < 0).any():
        k = int(np.argmax(md.damping_ratios < 0))
        raise InputError(f"{label}: mode {k + 1} ({md.frequencies_hz[k]:.3f} Hz) has a negative damping ratio "
                         f"{md.damping_ratios[k]:.3g}: the equilibrium is unstable (check the boom file's damping, "
                         f"EI_Nm2 and cylinders)")
    result = {
        "boom": boom.name,
        "config": label,
        "pipe_filled": boom.pipeline.filled,
        "gravity": not args.no_gravity,
        "frequencies_hz": md.frequencies_hz.tolist(),
        "damping_ratios": md.damping_ratios.tolist(),
        "kinds": list(md.kinds),
        "planar": boom.planar,
    }
    if args.plot:
        from boompump.render.plots import plot_modes, plt

        plt.close(plot_modes(physics, md, args.plot,
                             title=f"{boom.name}, {label}, pipe {'full' if boom.pipeline.filled else 'empty'}"))
        result["plot"] = str(args.plot)
    if args.json:
        print(json_text(result, "modes"))
        return 0
    print(f"{boom.name} at {label} (pipe {'full' if boom.pipeline.filled else 'empty'}): modes of the linearised MuJoCo model")
    print(f"{'mode':>4} {'f_Hz':>9} {'zeta_%':>8} {'kind':>10}")
    for k, (f, z, kind) in enumerate(zip(md.frequencies_hz, md.damping_ratios, md.kinds), 1):
        print(f"{k:4d} {f:9.4f} {100 * z:8.3f} {kind:>10}")
    if not boom.planar:
        print("kind: the kinetic-energy share above 80 % (in-plane 'vertical', lateral, torsional), else mixed")
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


# ----------------------------------------------------------------------------------------
# loads


def _cmd_loads(args) -> int:
    from boompump.boom.loads import SectionLoads, section_rows
    from boompump.boom.physics import BoomPhysics

    boom, q, label = _boom_and_angles(args)
    if not boom.sections.hot_spots:
        raise InputError(f"{boom.name}: the boom file has no [[hot_spots]]; add monitored sections (docs/boom-file.md)")
    physics = BoomPhysics(boom, angles_deg=np.degrees(q))
    loads = SectionLoads(physics)
    rows = section_rows(loads, loads.now())
    cyls = [{"name": f"cylinder{j}", "joint": boom.joints[j].name, "force_n": physics.cylinder_force_n(c)}
            for c, j in enumerate(physics.cylinder_joints)]
    if args.json:
        print(json_text({"boom": boom.name, "config": label, "pipe_filled": boom.pipeline.filled,
                         "sections": rows, "cylinders": cyls}, "loads"))
        return 0
    print(f"{boom.name} at {label} (pipe {'full' if boom.pipeline.filled else 'empty'}): static section forces at the "
          f"equilibrium (M > 0: top fibre in tension)")
    print(f"{'section':16} {'link':>4} {'x_m':>6} {'M_kNm':>9} {'N_kN':>8} {'V_kN':>8} {'top_MPa':>8} {'bot_MPa':>8} "
          f"{'util_%':>6} {'cat':>4}")
    for r in rows:
        print(f"{r['name']:16} {r['link']:4d} {r['position_m']:6.2f} {r['bending_moment_Nm'] / 1e3:9.1f} "
              f"{r['axial_force_N'] / 1e3:8.1f} {r['shear_force_N'] / 1e3:8.1f} {r['stress_top_mpa']:8.1f} "
              f"{r['stress_bottom_mpa']:8.1f} {100 * r['utilisation']:6.1f} {r['detail_category_mpa']:4.0f}")
    for c in cyls:
        print(f"{c['name']:16} force {c['force_n'] / 1e3:9.1f} kN")
    return 0


# ----------------------------------------------------------------------------------------
# identify-damping


def _cmd_identify(args) -> int:
    from boompump.boom.damping import identify_damping

    boom = load_boom(args.boom)
    fit = identify_damping(boom, fit_joints=not args.no_joints)
    result = {
        "alpha_per_s": fit.alpha_per_s,
        "beta_s": fit.beta_s,
        "joint_dampers_Nms_per_rad": fit.joint_dampers_Nms_per_rad,
        "rms_relative_error": fit.rms_relative_error,
        "targets": fit.rows,
    }
    if args.json:
        print(json_text(result, "identify-damping"))
        return 0
    print(f"{'config':12} {'mode':>4} {'f_Hz':>8} {'target_%':>9} {'model_%':>8}")
    for r in fit.rows:
        print(f"{r['config']:12} {r['mode']:4d} {r['frequency_hz']:8.3f} {100 * r['target']:9.2f} {100 * r['achieved']:8.2f}")
    print(f"RMS relative mismatch: {100 * fit.rms_relative_error:.1f} %")
    print("paste into the boom file:")
    print(f"  [damping] alpha_per_s = {fit.alpha_per_s:.3g}, beta_s = {fit.beta_s:.3g}")
    for name, c in fit.joint_dampers_Nms_per_rad.items():
        print(f"  [[joints]] {name}: damper_Nms_per_rad = {c:.3g}")
    return 0


# ----------------------------------------------------------------------------------------
# generate


def _cmd_generate(args) -> int:
    from pathlib import Path

    from boompump import models
    from boompump.boom.generate import model_xml, scene_xml

    boom = load_boom(args.boom)
    out = Path(args.out or models.path(f"{boom.name}.xml"))
    scene = out.with_name("scene.xml")
    if out.name == scene.name:
        raise InputError(f"--out {str(out)!r}: scene.xml is the scene written beside the model; name the model "
                         f"otherwise (e.g. {boom.name}.xml)")
    atomic_write_text(out, model_xml(boom))
    atomic_write_text(scene, scene_xml(boom, model_file=out.name))
    print(f"wrote {out} and {scene}", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("describe", help="mechanical description of the linear model at a configuration",
                       description="Print links, joint stiffnesses and lumped masses at a configuration, "
                                   "enough for an independent finite-element code to rebuild the model.")
    _add_boom_args(p)
    p.set_defaults(func=_cmd_describe)

    p = sub.add_parser("modes", help="natural frequencies, damping ratios and mode shapes",
                       description="Modes of the MuJoCo model linearised about its static equilibrium under gravity.")
    _add_boom_args(p)
    p.add_argument("--count", type=int, default=5, help="number of modes (default 5)")
    p.add_argument("--plot", metavar="FILE.png", help="draw the boom and its first mode shapes")
    p.add_argument("--no-gravity", action="store_true",
                   help="linearise without gravity (no geometric stiffness): the model `describe` reports exactly")
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("loads", help="static section forces and stresses at the monitored sections of a pose",
                       description="Bending moment, axial and shear force and fibre stresses at every hot spot of the "
                                   "boom file, and the cylinder forces, at the static equilibrium of a pose (from "
                                   "MuJoCo's internal forces, by equilibrium of the part outboard of each section).")
    _add_boom_args(p)
    p.set_defaults(func=_cmd_loads)

    p = sub.add_parser("identify-damping", help="fit alpha, beta and joint dampers to target damping ratios",
                       description="Fit Rayleigh alpha, beta (eq. 5) and the joint dampers to the boom file's "
                                   "[damping] targets over several configurations (least squares).")
    p.add_argument("--boom", metavar="FILE", help="boom file (default: boom40)")
    p.add_argument("--no-joints", action="store_true", help="fit alpha and beta only")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_identify)

    p = sub.add_parser("generate", help="write the MuJoCo model (MJCF) generated from a boom file, and its scene",
                       description="Generate models/<name>.xml from the boom file and models/scene.xml, the viewer "
                                   "scene that includes it (both checked in; tests keep them in sync).")
    p.add_argument("--boom", metavar="FILE", help="boom file (default: boom40)")
    p.add_argument("--out", metavar="FILE.xml",
                   help="output path (default: models/<name>.xml); scene.xml is written beside it")
    p.set_defaults(func=_cmd_generate)
