"""``quad-mj firmware build [--source DIR]``: the command line of :mod:`quad_mj.firmware.build`."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_commands", "cmd_firmware_build"]


def cmd_firmware_build(args: argparse.Namespace) -> int:
    """Build (or find) the bindings; print where they are and whether this call built them."""
    from quad_mj.firmware.build import build_bindings

    r = build_bindings(args.source, log=not args.quiet)
    what = f"built in {r.seconds:.1f} s" if r.built else "already built (nothing to do)"
    print(f"firmware: {what}: cffirmware from {r.source} in {r.path} (key {r.key})")
    return 0


def add_commands(sub: Any) -> None:
    """Add ``firmware build`` to the ``quad-mj`` subcommands."""
    f = sub.add_parser("firmware", help="the Crazyflie firmware's controllers: build their Python bindings",
                       description="The Crazyflie firmware (GPL-3.0, not shipped with quad-mj) built on this machine "
                                   "for the cf_pid, cf_mellinger, cf_brescianini and cf_lee controllers "
                                   "(docs/firmware.md).")
    fs = f.add_subparsers(dest="firmware_cmd", required=True)
    b = fs.add_parser("build", help="build the firmware's Python bindings into quad-mj's cache (a no-op when built)")
    b.add_argument("--source", metavar="DIR",
                   help="the firmware tree (default: $QUAD_MJ_CF_FIRMWARE, else ../shared/vendor/crazyflie-firmware "
                        "next to the checkout); never written to")
    b.add_argument("--quiet", action="store_true", help="no progress lines")
    b.set_defaults(fn=cmd_firmware_build)
