"""What several commands share: the scenario options (`simulate`, `render`, `view`), the clip options (`render`,
`simulate --clip`), the boom and pump options, and the JSON print-out (every ``--json`` keeps its documented keys
at the top level and adds ``boompump_version`` and ``command``)."""

from __future__ import annotations

import json
from pathlib import Path

from boompump._version import __version__


def json_text(obj: dict, command: str, **kwargs) -> str:
    """A command's ``--json`` output: its keys, then ``boompump_version`` and ``command``."""
    return json.dumps({**obj, "boompump_version": __version__, "command": command}, indent=2, **kwargs)


def rank_text(entry: dict) -> str:
    """An ensemble's rank entry as text: "friction_k2 (+0.66, partial +0.71)" (Spearman's rho, then the partial
    rank correlation when it is defined)."""
    partial = entry.get("partial_rho")
    return (f"{entry['parameter']} ({entry['spearman_rho']:+.2f}"
            + (f", partial {partial:+.2f})" if partial is not None else ")"))


def add_boom_argument(p) -> None:
    p.add_argument("--boom", metavar="FILE", help="boom file (default: the scenario's, or boom40)")


def add_pump_argument(p) -> None:
    p.add_argument("--pump", metavar="FILE|NAME",
                   help="pump parameter file (TOML overrides of pump/defaults.toml) or a shipped name (high-output, "
                        "shaped-changeover); default: the scenario's pump_file, or the defaults")


def add_scenario_arguments(p, default_duration_s: float) -> None:
    """--scenario | --config/--pump-frequency, --duration, --pump, --boom: shared by `simulate` and `render`."""
    p.add_argument("--scenario", metavar="FILE|NAME", help="scenario file (TOML) or a built-in scenario name")
    p.add_argument("--config", metavar="NAME", help="configuration for steady pumping (default: long-span)")
    p.add_argument("--pump-frequency", metavar="HZ", type=float, help="stroke frequency for steady pumping (default 0.40)")
    p.add_argument("--duration", metavar="S", type=float,
                   help=f"simulated time, s (default: the scenario's, or {default_duration_s:g})")
    add_pump_argument(p)
    add_boom_argument(p)


def scenario_of(args, default_duration_s: float):
    """The scenario the scenario options ask for (`add_scenario_arguments`), with ``--boom`` applied."""
    import dataclasses

    from boompump.cosim.scenario import scenario_from_options

    scenario = scenario_from_options(args.scenario, args.config, args.pump_frequency, args.duration,
                                     default_duration_s, pump_file=args.pump)
    return dataclasses.replace(scenario, boom=args.boom) if args.boom else scenario


def clip_options(args, out: str | Path):
    """The `ClipOptions` of the clip arguments (`add_clip_arguments`), written to ``out``."""
    from boompump.render.clips import ClipOptions

    return ClipOptions(Path(out), args.width, args.height, args.fps, args.camera, args.magnify, True,
                       args.pipe_pressure, args.magnify_about)


def add_clip_arguments(p) -> None:
    """Options shared by `render` and `simulate --clip`."""
    p.add_argument("--width", metavar="W", type=int, default=1280, help="pixels (default 1280, at most 1280)")
    p.add_argument("--height", metavar="H", type=int, default=720, help="pixels (default 720, at most 720)")
    p.add_argument("--fps", metavar="F", type=float, default=30.0, help="frames per simulated second (default 30)")
    p.add_argument("--camera", metavar="NAME",
                   help="model camera: side, tip or (a spatial boom) oblique; default oblique on a spatial boom, "
                        "else side")
    p.add_argument("--magnify", metavar="K", type=float, default=1.0,
                   help="scale the elastic deflection of each link by K (default 1; e.g. 50 to see the vibration)")
    p.add_argument("--magnify-about", choices=("static", "rigid"), default="static",
                   help="scale the deflection beyond the start pose's static sag (default) or the whole elastic angle")
    p.add_argument("--pipe-pressure", action="store_true", help="colour the pipe by concrete pressure")


def add_ensemble_arguments(p, title: str, ensemble_help: str, with_workers: bool = True) -> None:
    """The ensemble option group: --ensemble N (``ensemble_help``), --seed, --workers (``with_workers``: a command
    whose own --workers serve its points too has none here) and --uncertainty; `ensemble_size_and_seed` checks
    them."""
    e = p.add_argument_group(title)
    e.add_argument("--ensemble", metavar="N", help=ensemble_help)
    e.add_argument("--seed", metavar="S", help="the members' seed (default 0): the same seed, the same members")
    if with_workers:
        e.add_argument("--workers", metavar="W", help="worker processes for the members (default: all cores)")
    e.add_argument("--uncertainty", metavar="FILE",
                   help="registry of uncertain parameters (default: the shipped models/uncertainty.toml)")


def ensemble_size_and_seed(args, with_workers: bool = True) -> tuple[int, int] | None:
    """--ensemble N and --seed S validated (one `InputError` line naming the option), or None without --ensemble,
    when --seed, --uncertainty (and --workers, ``with_workers``: the command's workers serve the ensemble only) must
    not be given; ``args.workers`` is validated in place."""
    from boompump.errors import InputError

    given = [("--seed", args.seed)] + ([("--workers", args.workers)] if with_workers else []) + \
        [("--uncertainty", args.uncertainty)]
    if args.ensemble is None:
        for option, value in given:
            if value is not None:
                raise InputError(f"{option}: only with --ensemble N")
        return None
    from boompump.studies.ensemble import check_members, check_seed, check_workers

    n = check_members(args.ensemble)
    seed = check_seed(0 if args.seed is None else args.seed)
    if with_workers:
        args.workers = check_workers(args.workers)
    return n, seed
