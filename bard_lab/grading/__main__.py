"""``python -m bard_lab.grading grade|bundle ...``: the grader without the full ``bard-lab`` CLI.

The Gradescope bundle's ``run_autograder`` uses this form.
"""

from __future__ import annotations

import argparse
import sys

from ..commands import bundle, grade


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bard_lab.grading")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module in (("grade", grade), ("bundle", bundle)):
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(p)
        p.set_defaults(_run=module.run)
    args = parser.parse_args(argv)
    return args._run(args)


if __name__ == "__main__":
    sys.exit(main())
