"""The `boompump` command line: the top floor, holding no physics.

One module per command group (`boom`: describe, modes, identify-damping, generate; `simulate`; `control_eval`;
`motion` (motion-eval); `render`; `sweep`; `pump`), each with a module-level ``register(subparsers)``; `options` holds the options several
commands share. This module only assembles them and turns input errors into one line and exit status 2.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import re
import sys

from boompump._version import __version__
from boompump.errors import InputError, OutputError, RunIncomplete

# Modules that contribute sub-commands, in the order they appear in --help.
# A module that is not present (an optional subsystem not yet installed) is skipped.
COMMAND_MODULES = (
    "boompump.cli.boom",
    "boompump.cli.simulate",
    "boompump.cli.control_eval",
    "boompump.cli.motion",
    "boompump.cli.render",
    "boompump.cli.sweep",
    "boompump.cli.pump",
    "boompump.cli.view",
)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are a single line (no usage dump) and exit status 2, with a "did you mean" for
    a misspelt option or command."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse API
        self.exit(2, f"{self.prog}: error: {message}{_suggestion(self, message)}\n")


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every option string of a parser and of its sub-command parsers."""
    out = []
    for action in parser._actions:
        out += [o for o in action.option_strings if o.startswith("--")]
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out += _option_strings(sub)
    return out


def _suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    words = re.findall(r"(--[\w-]+)", message) if "unrecognized arguments" in message else []
    m = re.search(r"invalid choice: '([^']+)'", message)
    if m:
        choices = [c for a in parser._actions for c in (a.choices or ()) if isinstance(c, str)]
        close = difflib.get_close_matches(m.group(1), choices, n=1)
        return f" (did you mean {close[0]}?)" if close else ""
    for word in words:
        close = difflib.get_close_matches(word.split("=")[0], sorted(set(_option_strings(parser))), n=1)
        if close:
            return f" (did you mean {close[0]}?)"
    return ""


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Options that take one value (so that a value starting with '-', e.g. --angles -5,0,0,0,0, stays theirs)."""
    out = set()
    for action in parser._actions:
        if action.option_strings and action.nargs is None and not isinstance(
                action, (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._HelpAction,
                         argparse._VersionAction, argparse._CountAction, argparse._StoreConstAction)):
            out.update(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= _value_options(sub)
    return out


def _join_negative_values(argv: list[str], value_options: set[str]) -> list[str]:
    """``--angles -5,0,0,0,0`` -> ``--angles=-5,0,0,0,0``: argparse would read the value as an option."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in value_options and i + 1 < len(argv) and re.match(r"^-[\d.]", argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="boompump",
        description="MuJoCo testbench for truck-mounted concrete pump booms.",
    )
    parser.add_argument("--version", action="version", version=f"boompump {__version__}")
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
    """Run the command line; returns the exit status: 0 done, 1 a run that did not complete (diverged, or its
    results could not be written: one line, the previous results intact), 2 bad input (one line), 130 Ctrl-C."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(_join_negative_values(argv, _value_options(parser)))
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"boompump {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (OutputError, RunIncomplete) as exc:
        print(f"boompump {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"boompump {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a program that stopped reading (e.g. `| head`)
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
