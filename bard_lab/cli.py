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
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bard-lab",
        description="BARD Lab: the BARD mail-delivery robot (Khepera) in simulation and on "
        "real robots.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"bard-lab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise  # a real bug inside the command, not a missing command
            # A command whose module is not installed still shows up, and says so.
            p = sub.add_parser(name, help=f"(unavailable: {exc})")
            p.set_defaults(_unavailable=f"bard-lab {name} is unavailable: {exc}")
            continue
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "_unavailable", None):
        print(args._unavailable, file=sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
