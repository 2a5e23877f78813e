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
from ..beam import BeamModelError  # noqa: E402
from ..errors import InputError, OutputError, SolverError, Unconverged  # noqa: E402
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
    if dest.is_file() or (dest.is_dir() and any(dest.iterdir())):
        before = (previous_run(dest) or {}).get("started") if dest.is_dir() else None
        since = f" (run.json: started {before})" if isinstance(before, str) else ""
        return f"flexmotion: aborted, nothing written: {dest} still holds the previous run's results{since}"
    return f"flexmotion: aborted, nothing written to {dest}"


def main(argv=None) -> int:
    """Entry point: maps input errors to exit status 2 with a one-line message."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    run = RunRecord(argv)
    try:
        cli.main(args=argv, prog_name="flexmotion", standalone_mode=False, obj=run)
    except OutputError as exc:
        click.echo(f"flexmotion: error: --out: {_one_line(exc)}", err=True)
        return 2
    except InputError as exc:
        click.echo(f"flexmotion: error: {_one_line(exc)}", err=True)
        return 2
    except click.exceptions.UsageError as exc:
        click.echo(f"flexmotion: error: {_one_line(exc.format_message())}", err=True)
        return 2
    except BeamModelError as exc:
        click.echo(f"flexmotion: solver failed: {_one_line(exc)}", err=True)
        return 1
    except SolverError as exc:
        click.echo(f"flexmotion: solver failed: {_one_line(exc)}", err=True)
        return 1
    except Unconverged as exc:
        click.echo(f"flexmotion: not converged: {_one_line(exc)}", err=True)
        return 3
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo(_aborted(run), err=True)
        return 130
    except click.exceptions.Exit as exc:
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
