"""The ``flexmotion`` command.

Bad input ends with a one-line message on stderr naming the field and the problem, and exit
status 2, with nothing written; so does an --out that cannot be written, found before any
computation. A solver that fails exits with status 1, one that does not converge with 3, an
interrupt (Ctrl-C) with 130. Every output folder gets a run.json (io/provenance.py).
"""

from __future__ import annotations

import os
import sys

# The matrices here are small (hundreds of DOFs): a threaded BLAS only contends for the cores,
# and on a busy 2-core machine it made an eigensolve 40x slower. Set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import click  # noqa: E402

from .. import __version__  # noqa: E402
from ..errors import FlexmotionError, InputError, OutputError, SolverError, Unconverged  # noqa: E402
from ..io.provenance import RunRecord, previous_run  # noqa: E402


@click.group()
@click.version_option(__version__, prog_name="flexmotion")
def cli():
    """Dynamics and design of flexible precision-motion machines."""


from .arm_commands import arm  # noqa: E402  (the command groups, added below)
from .gantry_commands import gantry  # noqa: E402

cli.add_command(gantry)
cli.add_command(arm)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _aborted(run: RunRecord) -> str:
    """The line after an interrupt: what --out holds now (its previous results, never half)."""
    dest = run.destination
    if dest is None:
        return "flexmotion: aborted"
    if run.written:
        return f"flexmotion: aborted after writing {dest}"
    parts = sorted((dest / "parts").glob("*.parquet")) if dest.is_dir() else []
    if parts:       # a study: its finished parts are kept, and --resume completes it
        return (f"flexmotion: aborted: {len(parts)} finished parts kept in {dest / 'parts'}; "
                "run the same command with --resume to complete the study")
    if dest.is_file() or (dest.is_dir() and any(dest.iterdir())):
        before = (previous_run(dest) or {}).get("started") if dest.is_dir() else None
        since = f" (run.json: started {before})" if isinstance(before, str) else ""
        return f"flexmotion: aborted, nothing written: {dest} still holds the previous run's results{since}"
    return f"flexmotion: aborted, nothing written to {dest}"


# What each error means to the caller of the command: the exit status and the line's prefix.
# The first entry the error is an instance of wins; a FlexmotionError a command did not turn
# into one of the kinds above it (BeamModelError: a beam model the solver cannot use) is a
# solver failure.
EXIT_STATUS = (
    (OutputError, 2, "error: --out: "),
    (InputError, 2, "error: "),
    (click.exceptions.UsageError, 2, "error: "),
    (SolverError, 1, "solver failed: "),
    (Unconverged, 3, "not converged: "),
    (FlexmotionError, 1, "solver failed: "),
)


def _exit_status(exc: Exception) -> int:
    """Print the error's one line to stderr and give its exit status (EXIT_STATUS)."""
    for kind, status, prefix in EXIT_STATUS:
        if isinstance(exc, kind):
            text = exc.format_message() if isinstance(exc, click.exceptions.UsageError) else str(exc)
            click.echo(f"flexmotion: {prefix}{_one_line(text)}", err=True)
            return status
    raise exc


def main(argv=None) -> int:
    """Entry point: runs one command; its errors become one line on stderr and an exit status
    (EXIT_STATUS: 2 bad input, 1 solver failure, 3 not converged, 130 interrupted)."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    run = RunRecord(argv)
    try:
        cli.main(args=argv, prog_name="flexmotion", standalone_mode=False, obj=run)
    except (FlexmotionError, click.exceptions.UsageError) as exc:
        return _exit_status(exc)
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo(_aborted(run), err=True)
        return 130
    except click.exceptions.Exit as exc:
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
