"""The ``bard-lab`` command: a thin dispatcher over ``bard_lab/commands/<name>.py``.

Each command module defines ``HELP``, ``configure(parser)`` and ``run(args) -> int``.
Run ``bard-lab --help`` for the list, ``bard-lab COMMAND --help`` for one.
"""

from __future__ import annotations

import argparse
import sys
from importlib import import_module

#: name -> module; one obvious place to add a subcommand.
COMMANDS = {
    "demo": "bard_lab.commands.demo",
    "serve": "bard_lab.commands.serve",
    "ports": "bard_lab.commands.ports",
    "record": "bard_lab.commands.record",
    "calibrate": "bard_lab.commands.calibrate",
    "assign": "bard_lab.commands.assign",
    "grade": "bard_lab.commands.grade",
    "bundle": "bard_lab.commands.bundle",
    "world": "bard_lab.commands.world",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``only``, just that subcommand's module is imported (the
    others get a bare entry), so ``bard-lab demo`` does not pay for loading the grader."""
    parser = argparse.ArgumentParser(
        prog="bard-lab",
        description="BARD Lab: the BARD mail-delivery robot (Khepera) in simulation and on "
        "real robots.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"bard-lab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name)
            continue
        module = import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    only = argv[0] if argv and argv[0] in COMMANDS else None
    parser = build_parser(only)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
