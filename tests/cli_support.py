"""Running `tiltctl` in a test: in this process through the CLI's main (no ~3 s of imports per call),
or as a process of its own where the process itself is what is tested."""
from __future__ import annotations

import contextlib
import io
import subprocess
import sys

TILTCTL = [sys.executable, "-m", "tiltctl"]


class Ran:
    """What a command gave: its exit status, stdout and stderr (as subprocess.run's result)."""

    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_in_process(args) -> Ran:
    """`tiltctl ARGS` through cli.main in this process; argparse's usage errors become exit statuses,
    any other exception escapes (and fails the test)."""
    from tiltctl.app import cli
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main([str(a) for a in args])
        except SystemExit as exc:          # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 1
    return Ran(code, out.getvalue(), err.getvalue())


def run_process(args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([*TILTCTL, *map(str, args)], capture_output=True, text=True, env=env)
