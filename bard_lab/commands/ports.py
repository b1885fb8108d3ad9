"""``bard-lab ports``: list the serial ports, to help find the robot's.

Example::

    $ bard-lab ports
    /dev/ttyUSB0  FT232R USB UART [USB VID:PID=0403:6001]
"""

from __future__ import annotations

import argparse

HELP = "list the serial ports on this computer (to find the robot's)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--all", action="store_true",
                        help="also list ports without a description (built-in serial ports)")


def run(args: argparse.Namespace) -> int:
    from ..serial_robot import list_ports

    ports = list_ports()
    shown = ports if args.all else [p for p in ports if p[1]]
    if not shown:
        hidden = len(ports) - len(shown)
        extra = f" ({hidden} without a description: --all shows them)" if hidden else ""
        print(f"no serial adapters found{extra}. Plug in the robot's cable (a USB-serial "
              "adapter shows up as /dev/ttyUSB0, COM3 or /dev/cu.usbserial-...), or run "
              "`bard-lab serve --pty` for a virtual Khepera.")
        return 0
    width = max(len(d) for d, _ in shown)
    for device, description in shown:
        print(f"{device:<{width}}  {description}".rstrip())
    print("connect with bard_lab.connect(PORT); a Khepera I uses 9600, 19200 or 38400 baud")
    return 0
