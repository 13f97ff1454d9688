"""Command line: ``armik SUBCOMMAND ...``. The composition root.

Each subcommand lives in its own module in this package and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` to a callable taking the parsed namespace and returning
an exit status. ``main`` turns every :class:`armik.errors.ArmikError` into one line on stderr and
exit status 2 (control characters escaped; a fault the command also logged is said once, see
:mod:`armik.cli.output`); a KeyboardInterrupt exits 130 after the commands' own context managers
ran.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from armik.cli.helptext import HelpFormatter, examples
from armik.cli.output import FaultLog, one_line
from armik.errors import ArmikError

# Subcommand modules, in the order they appear in --help.
_COMMAND_MODULES = (
    "armik.cli.info",
    "armik.cli.view",
    "armik.cli.pose",
    "armik.cli.hardware",
    "armik.cli.serve",
    "armik.cli.teleop",
    "armik.cli.anim",
    "armik.cli.sim",
    "armik.cli.skin",
)


def build_parser() -> argparse.ArgumentParser:
    """The ``armik`` argument parser with every command registered."""
    parser = argparse.ArgumentParser(
        prog="armik",
        description="Pose articulated models with FK/IK, mirror them to Dynamixel servos, "
        "animate and replay. 'armik COMMAND --help' explains each command.",
        epilog=examples(["armik demo", "armik view humanoid", "armik info planar3",
                         "armik render humanoid_wave -o wave.mp4",
                         "armik mirror --hardware desk_arm --port /dev/ttyUSB0"]),
        formatter_class=HelpFormatter,
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``armik`` command line on ``argv`` (default ``sys.argv[1:]``) and return the exit
    status: 0, an ArmikError's exit code after its one line on stderr, or 130 on Ctrl-C."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The only logging setup in armik: records print through FaultLog (one escaped line each,
    # a fault once), removed again on the way out (main may be called more than once).
    log = FaultLog(verbose=args.verbose > 0)
    root = logging.getLogger()
    old_level = root.level
    root.addHandler(log)
    root.setLevel(logging.WARNING - 10 * min(args.verbose, 2))
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below
    except BrokenPipeError:  # `armik info planar3 | head`: the reader has gone, as with SIGPIPE
        log.close_quietly()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # nothing more to flush at exit
        return 141
    except ArmikError as err:
        more = log.close_with_error(str(err))
        print(f"armik: error: {one_line(str(err))}{more}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        log.close_quietly()
        print("armik: interrupted", file=sys.stderr)
        return 130
    finally:
        root.removeHandler(log)
        root.setLevel(old_level)
    log.close_quietly()
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
