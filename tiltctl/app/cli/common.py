"""What every command of the ``tiltctl`` command line shares: the exit statuses, the argument types,
the flight options, the subcommand set-up. Every command takes --help; --json prints one JSON object
as the last line of stdout; bad input gives a one-line error and exit status 2, never a traceback."""
from __future__ import annotations

import argparse
import textwrap
from pathlib import Path

EXIT_OK, EXIT_VERDICT_FAILED, EXIT_USAGE, EXIT_TARGET_FAILED = 0, 1, 2, 3
EXIT_STATUSES = """exit status:
  0  the verdict holds (or the command has none: simulate, collect, train, export)
  1  a verdict failed: not bit-exact, fault accounting broken, SIL off MIL, a budget exceeded, a
     deterministic figure off the bench baseline, a reproduce stage's check failed
  2  bad input: a file, a flag or a number (one line on stderr names it)
  3  the target failed: it died, hung, timed out, or could not be built or started (the message
     carries its last output)"""


# Tests only: build the firmware from another controller folder than the SIL reference, to prove
# that a mismatch (or a dying / hanging firmware) gives the right exit status. Not a user option.
TEST_FIRMWARE_GEN_ENV = "TILTCTL_TEST_FIRMWARE_GEN"


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def seed_arg(text: str) -> int:
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
    if val < 0:
        raise argparse.ArgumentTypeError(f"expected a seed >= 0, found {val}")
    return val


def positive_arg(text: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not (val > 0 and val < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, found {text!r}")
    return val


def nonnegative_arg(text: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not (val >= 0 and val < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, found {text!r}")
    return val


def maneuver_arg(text: str) -> int:
    if text not in {"1", "2", "3", "4", "5"}:
        raise argparse.ArgumentTypeError(f"expected one of the paper's maneuvers 1..5, found {text!r}")
    return int(text)


def add_flight_args(p: argparse.ArgumentParser, duration: float) -> None:
    g = p.add_argument_group("flight")
    g.add_argument("--maneuver", type=maneuver_arg, default=5,
                   help="the paper's maneuver 1..5 (1-3 train, 4 validation, 5 test; default 5)")
    g.add_argument("--trajectory", metavar="FILE", help="a user trajectory JSON file instead of --maneuver "
                   "(format: README, 'Trajectory files')")
    g.add_argument("--duration", type=positive_arg, default=duration, metavar="S",
                   help=f"flight time in seconds (default {duration:g})")
    g.add_argument("--challenged", action="store_true",
                   help="all of the paper's challenges: motor lag, servo slew, actuation errors, "
                        "parameter changes, wind")
    g.add_argument("--challenge", metavar="LIST",
                   help="a comma-separated subset: motor-lag,servo-rate,actuation-error,params,wind")
    g.add_argument("--seed", type=seed_arg, default=1, help="seed of the challenge draws (default 1)")
    g.add_argument("--actuation-mode", choices=("bias", "noise"), default="bias",
                   help="actuation errors drawn once per run (bias, default) or every step (noise)")
    g.add_argument("--servo-rate", type=positive_arg, default=150.0, metavar="DEG_S",
                   help="servo slew limit with the servo-rate challenge, deg/s (default 150)")
    g.add_argument("--motor-tau", type=positive_arg, default=100e-6, metavar="S",
                   help="BLDC first-order lag with the motor-lag challenge, s (default 100e-6)")
    add_vehicle_arg(g)


def add_vehicle_arg(g) -> None:
    g.add_argument("--vehicle", metavar="FILE|NAME",
                   help="the vehicle the plant is: a JSON file of vehicle parameters (m, l, e, Ixx, Iyy, Izz, "
                        "kf, km, w_max, layout; a field left out is nominal) or a name: nominal, paper (the "
                        "paper's parameter changes), paper-x<S> (those at scale S, e.g. paper-x2). The "
                        "controller keeps the nominal model (default: nominal)")


def vehicle_setup(text):
    """The Vehicle of --vehicle (None when not given); a bad file or name is a CliError (exit 2)."""
    if text is None:
        return None
    from tiltctl.vehicle.vehicles import VehicleError, resolve
    try:
        return resolve(text)
    except VehicleError as exc:
        raise CliError(f"--vehicle: {exc}") from None


def flight_setup(args):
    from tiltctl.vehicle import trajectory
    from tiltctl.vehicle.plant import Challenges
    traj = trajectory.load(args.trajectory) if args.trajectory else trajectory.maneuver(args.maneuver)
    ch = Challenges.parse(args.challenge, args.challenged, actuation_mode=args.actuation_mode,
                          servo_rate_dps=args.servo_rate, motor_tau=args.motor_tau,
                          vehicle=vehicle_setup(getattr(args, "vehicle", None)))
    return traj, ch


def add_command(sub, name, func, help_text, description=None, verdict=None) -> argparse.ArgumentParser:
    """A subcommand with the flags every command has, its verdict and the exit statuses in --help."""
    p = sub.add_parser(name, help=help_text, description=description or help_text,
                       epilog=(textwrap.fill(verdict, 100) + "\n\n" if verdict else "") + EXIT_STATUSES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(func=func)
    p.add_argument("--json", action="store_true", help="print one JSON object as the last line of stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def json_default(obj):
    import numpy as np
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
