"""The `boompump` command line: the top floor, holding no physics.

One module per command group (`boom`: describe, modes, identify-damping, generate; `simulate`; `control_eval`;
`render`; `sweep`; `pump`), each with a module-level ``register(subparsers)``; `options` holds the options several
commands share. This module only assembles them and turns input errors into one line and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from boompump.errors import InputError

# Modules that contribute sub-commands, in the order they appear in --help.
# A module that is not present (an optional subsystem not yet installed) is skipped.
COMMAND_MODULES = (
    "boompump.cli.boom",
    "boompump.cli.simulate",
    "boompump.cli.control_eval",
    "boompump.cli.render",
    "boompump.cli.sweep",
    "boompump.cli.pump",
)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are a single line (no usage dump) and exit status 2."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="boompump",
        description="MuJoCo testbench for truck-mounted concrete pump booms.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and name.startswith(exc.name):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"boompump {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"boompump {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a program that stopped reading (e.g. `| head`)
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
