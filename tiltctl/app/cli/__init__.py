"""The ``tiltctl`` command line: one parser, one subcommand module per group of commands.

    tiltctl simulate | collect | train | export     tiltctl/app/cli/design.py
    tiltctl hil | budget                            tiltctl/app/cli/loop.py
    tiltctl bench | sweep | soak | reproduce        tiltctl/app/cli/campaigns.py
    tiltctl log-flights | vehicle                   tiltctl/app/cli/vehicle.py

Only this package reads argparse namespaces: it turns them into the library's option objects
(tiltctl.app.hil_run.HilSpec, tiltctl.app.sweep.Config, ...) and calls the library.
"""
from __future__ import annotations

import argparse
import json
import sys

from tiltctl.app.cli import campaigns, design, loop, vehicle
from tiltctl.app.cli.common import (EXIT_STATUSES, EXIT_TARGET_FAILED, EXIT_USAGE, TEST_FIRMWARE_GEN_ENV, CliError,
                                    json_default)

__all__ = ["build_parser", "main", "TEST_FIRMWARE_GEN_ENV", "CliError"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tiltctl",
        description="Neural-network-enhanced sliding-mode control of a fully actuated tilt-rotor: "
                    "simulate, collect data, train the plant dynamics predictors, export C, run it in the loop.",
        epilog=EXIT_STATUSES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for group in (design, loop, campaigns, vehicle):
        group.register(sub)
    return parser


def main(argv=None) -> int:
    """The ``tiltctl`` command; returns its exit status (see common.EXIT_STATUSES)."""
    from hil.errors import TargetError
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except KeyboardInterrupt:
        print(f"tiltctl {args.command}: interrupted", file=sys.stderr)
        return 130
    except TargetError as exc:      # before RuntimeError: the target failed, not the input
        print(f"tiltctl {args.command}: the target failed: {str(exc).strip()}", file=sys.stderr)
        return EXIT_TARGET_FAILED
    except (CliError, ValueError, OSError, RuntimeError) as exc:
        msg = str(exc).strip() or exc.__class__.__name__
        print(f"tiltctl {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    if args.json:
        print(json.dumps(result, default=json_default))
    return int(result.get("exit_status", 0)) if isinstance(result, dict) else 0

