"""``flexmotion gantry``: the dual-drive gantry commands, each a thin wrapper: options parsed,
the file loaded (:func:`flexmotion.io.gantry_config.load_gantry`), one library call, its text
printed, its files written (``result.save``) and listed."""

from __future__ import annotations

import contextlib
import sys

import click

from ..errors import InputError, SolverError
from .common import check_count, current_run, destination, parse_beta, progress_printer, wrote_line

__all__ = ["gantry"]


def _load(path: str):
    from ..io.gantry_config import load_gantry
    case = load_gantry(path)
    current_run().add_input("config", path)
    return case


@contextlib.contextmanager
def _dynamics_errors(path: str):
    """A simulation's failures as the command reports them: an unstable loop or a self-locking
    carriage is a solver failure (exit 1), a friction law too steep for the sample time is bad
    input (exit 2)."""
    from ..gantry.setup import DynamicsError, FrictionStepError
    try:
        yield
    except FrictionStepError as exc:
        raise InputError(f"{path}: {exc.key}: {exc}") from None
    except DynamicsError as exc:
        raise SolverError(f"simulation: {exc}") from None


@click.group(short_help="Dual-drive gantry with compliant joints.")
def gantry():
    """Dual-drive gantry with compliant joints (Park et al., KSME Int. J. 17(4), 2003)."""


@gantry.command(short_help="Admissible window of the stiffness ratio beta (Fig. 10).")
@click.argument("file")
@click.option("--out", "out_dir", required=True, help="folder for design.json, report.md and figures")
@click.option("--quiet", is_flag=True, help="no progress messages")
def design(file, out_dir, quiet):
    """Fig. 10 design procedure: the admissible window of the stiffness ratio beta."""
    from ..io.gantry_output import summary_table

    out = destination(out_dir)
    case = _load(file)
    progress = progress_printer(quiet)
    with _dynamics_errors(file):
        study = case.design(progress)
    written = study.save(out, run=current_run(), progress=progress)
    click.echo(summary_table(study))
    click.echo("\n" + wrote_line(out, written))


@gantry.command(short_help="Natural frequencies against beta and head position.")
@click.argument("file")
@click.option("--beta", "betas", multiple=True, help="stiffness ratio (repeatable; default from the file)")
@click.option("--positions", default=5, show_default=True, help="number of head positions over the travel")
@click.option("--json", "as_json", is_flag=True, help="print JSON instead of a table")
def modes(file, betas, positions, as_json):
    """Natural frequencies against beta and head position: Eq. (1), exact, FE."""
    from ..gantry.tables import MAX_POSITIONS
    from ..io.gantry_output import mode_table_text
    from ..io.writers import dumps

    case = _load(file)
    beta_list = [parse_beta(b) for b in betas] if betas else None
    check_count(positions, "--positions", 1, MAX_POSITIONS)
    table = case.modes(beta_list, positions)
    click.echo(dumps(table.summary()) if as_json else mode_table_text(table))


@gantry.command(short_help="Head-error map over the travel at one beta (Eqs. 2-5).")
@click.argument("file")
@click.option("--beta", "beta", required=True, help="stiffness ratio beta = k l / (6 EI)")
@click.option("--positions", default=11, show_default=True, help="number of head positions over the travel")
@click.option("--json", "as_json", is_flag=True, help="print JSON instead of a table")
def error(file, beta, positions, as_json):
    """Head-error map over the travel at one beta: Eqs. (2)-(5) and Fig. 6."""
    from ..gantry.tables import MAX_POSITIONS
    from ..io.gantry_output import error_map_text
    from ..io.writers import dumps

    case = _load(file)
    b = parse_beta(beta)
    check_count(positions, "--positions", 2, MAX_POSITIONS)
    emap = case.error_map(b, positions)
    click.echo(dumps(emap.summary()) if as_json else error_map_text(emap))


@gantry.command("simulate", short_help="The file's [move] in time: errors, moments, forces.")
@click.argument("file")
@click.option("--out", "out_dir", required=True, help="folder for timeseries.csv, summary.json and figures")
@click.option("--beta", "beta", default=None, help="stiffness ratio (default: [dynamics] beta of the file)")
@click.option("--quiet", is_flag=True, help="no progress messages")
def gantry_simulate(file, out_dir, beta, quiet):
    """Simulate the file's [move] in time: head error, joint moments, driving forces, settling."""
    from ..io import gantry_dynamics_output as output

    out = destination(out_dir)
    case = _load(file)
    case.require_dynamics("gantry simulate")
    b = parse_beta(beta) if beta is not None else case.beta
    if b is None:
        raise InputError("--beta: required (or give beta in the file's [dynamics] table)")
    progress = progress_printer(quiet)
    with _dynamics_errors(file):
        res = case.simulate(b, progress)
    written = res.save(out, run=current_run(), progress=progress)
    click.echo(output.simulation_text(res))
    click.echo(wrote_line(out, written))


def _engine_options(chunk_what: str):
    """The study engine's options, shared by ``gantry montecarlo`` and ``gantry sweep``:
    --workers, --scheduler, --chunk-size and --resume."""
    def decorate(fn):
        for opt in reversed((
                click.option("--workers", type=int, default=None,
                             help="local Dask workers (default: one per core; 0: in this process, serially)"),
                click.option("--scheduler", default=None,
                             help="address of an existing Dask scheduler, e.g. tcp://host:8786"),
                click.option("--chunk-size", "chunk_size", type=int, default=100, show_default=True,
                             help=f"{chunk_what} per chunk (one part file each)"),
                click.option("--resume", is_flag=True, help="complete an interrupted study from its finished parts"))):
            fn = opt(fn)
        return fn
    return decorate


def _check_engine_options(workers, chunk_size) -> None:
    check_count(chunk_size, "--chunk-size", 1, 10**6)
    if workers is not None and workers < 0:
        raise InputError(f"--workers: must be >= 0 (got {workers})")


@gantry.command("sweep", short_help="The simulated move over a range of beta, or a grid of parameters.")
@click.argument("file")
@click.option("--beta", "beta_range", default=None, help="LO:HI:N: N values of beta (geometric if LO > 0)")
@click.option("--axis", "axes", multiple=True, metavar="NAME=LO:HI:N",
              help="a grid axis (repeatable; the last varies fastest): a [tolerances] parameter (beta, head.position, "
                   "beam.EI, ...), move.max_acceleration or requirements.bandwidth_hz; N values, linear "
                   "(geometric for beta with LO > 0); runs on the study engine and writes sweep.parquet")
@click.option("--out", "out_dir", required=True,
              help="folder for sweep.csv (or sweep.parquet), sweep.json and sweep.png")
@_engine_options("grid points")
@click.option("--quiet", is_flag=True, help="no progress bar")
def gantry_sweep(file, beta_range, axes, out_dir, workers, scheduler, chunk_size, resume, quiet):
    """The simulated move over a range of beta: settling time, peak head error, joint moment, force difference.

    With --axis (or --workers, --scheduler, --chunk-size, --resume) the sweep runs on the study
    engine over the grid of every axis (--beta first when given) and writes sweep.parquet, one
    row per grid point with the axes as columns."""
    from ..gantry.sweep import parse_beta_range

    ctx = click.get_current_context()
    engine_given = any(ctx.get_parameter_source(k) != click.core.ParameterSource.DEFAULT
                       for k in ("workers", "scheduler", "chunk_size", "resume"))
    if beta_range is None and not axes:
        param = next(p for p in ctx.command.params if p.name == "beta_range")
        raise click.MissingParameter(ctx=ctx, param=param, message="give --beta LO:HI:N or --axis NAME=LO:HI:N")
    out = destination(out_dir)
    betas = None
    if beta_range is not None:
        try:
            betas = parse_beta_range(beta_range)
        except ValueError as exc:
            raise InputError(f"--beta: {exc}") from None
    if axes or engine_given:
        _grid_sweep(file, out, betas, axes, workers, scheduler, chunk_size, resume, quiet)
        return
    from ..io.gantry_dynamics_output import sweep_text
    case = _load(file)
    case.require_dynamics("gantry sweep")
    with _dynamics_errors(file):
        if quiet:
            sweep = case.sweep(betas)
        else:
            with click.progressbar(length=len(betas), label="beta sweep", file=sys.stderr,
                                   item_show_func=lambda b: None if b is None else f"beta = {b:.4g}") as bar:
                sweep = case.sweep(betas, lambda i, b: bar.update(1, b))
    written = sweep.save(out, run=current_run())
    click.echo(sweep_text(sweep))
    click.echo(wrote_line(out, written, f" ({len(betas)} moves in {sweep.wall_time_s:.2f} s)"))


def _grid_sweep(file, out, betas, axes, workers, scheduler, chunk_size, resume, quiet):
    """``gantry sweep`` on the study engine (:class:`~flexmotion.gantry.grid_sweep.GridSweepStudy`)."""
    from ..gantry.grid_sweep import GridSweepStudy, grid_axes, parse_axis
    from ..gantry.stepping import check_friction_step
    from ..io.gantry_dynamics_output import grid_sweep_data, grid_sweep_text, write_grid_sweep_outputs
    from ..studies import run_study

    _check_engine_options(workers, chunk_size)
    parsed = [parse_axis(a) for a in axes]
    if betas is not None:
        parsed.insert(0, ("beta", betas))
    names = [n for n, _ in parsed]
    if names.count("beta") > 1 and betas is not None:
        raise InputError("--axis beta: given twice (once as --beta)")
    case = _load(file)
    setup = case.require_dynamics("gantry sweep")
    with _dynamics_errors(file):
        check_friction_step(setup)
    study = GridSweepStudy(case, grid_axes(case, parsed), chunk_size=chunk_size)
    with _sample_bar(study.n_items, quiet) as progress:
        done = run_study(study, out, workers=workers, scheduler=scheduler, resume=resume, progress=progress)
    table = done.table()
    limit = case.requirements.settling_time_limit
    written = write_grid_sweep_outputs(table, study, out, run=current_run(), title=case.title,
                                       inputs=dict(case.inputs or {}), settling_limit=limit,
                                       wall_time_s=done.wall_time_s)
    click.echo(grid_sweep_text(grid_sweep_data(table, study, case.title, None, limit, done.wall_time_s)))
    where = "in this process" if done.workers == 0 else f"on {done.workers} workers"
    click.echo(wrote_line(out, [done.table_path, *written],
                          f" ({study.n_items} moves {where} in {done.wall_time_s:.1f} s"
                          + (f", {done.skipped} parts resumed" if done.skipped else "") + ")"))


@gantry.command("montecarlo", short_help="Tolerance Monte Carlo: the yield of built gantries.")
@click.argument("file")
@click.option("--samples", type=int, required=True, help="number of sampled gantries")
@click.option("--out", "out_dir", required=True,
              help="folder for montecarlo.parquet, summary.json, report.md and figures (parts/ while it runs)")
@click.option("--seed", type=int, default=0, show_default=True, help="seed of the samples' random numbers")
@_engine_options("samples")
@click.option("--quiet", is_flag=True, help="no progress bar")
def montecarlo(file, samples, out_dir, seed, workers, scheduler, chunk_size, resume, quiet):
    """Tolerance Monte Carlo over the file's [tolerances]: each sample's closed-form design
    quantities and simulated [move], the yield of each requirement with its 95 % interval and the
    tolerances ranked by their influence."""
    from ..gantry.montecarlo import MonteCarloResult
    from ..studies import run_study

    out = destination(out_dir)
    check_count(samples, "--samples", 1, 10**9)
    _check_engine_options(workers, chunk_size)
    if seed < 0:
        raise InputError(f"--seed: must be >= 0 (got {seed})")
    case = _load(file)
    study = case.montecarlo_study(samples, seed=seed, chunk_size=chunk_size)
    with _sample_bar(samples, quiet) as progress:
        done = run_study(study, out, workers=workers, scheduler=scheduler, resume=resume, progress=progress)
    result = MonteCarloResult.from_table(done.table(), study)
    written = result.save(out, run=current_run())
    from ..io.montecarlo_report import yield_lines
    click.echo("\n".join(yield_lines(result.summary())))
    where = "in this process" if done.workers == 0 else f"on {done.workers} workers"
    click.echo(wrote_line(out, [done.table_path, *written],
                          f" ({samples} samples {where} in {done.wall_time_s:.1f} s"
                          + (f", {done.skipped} parts resumed" if done.skipped else "") + ")"))


@contextlib.contextmanager
def _sample_bar(total: int, quiet: bool):
    """A progress callback for run_study: a bar over the finished samples with the time left,
    and the Dask dashboard's address once (None when quiet)."""
    if quiet:
        yield None
        return
    shown = {"done": 0, "dashboard": False}
    with click.progressbar(length=total, label="samples", file=sys.stderr, show_eta=True) as bar:
        def progress(done, total_items, elapsed_s, eta_s, dashboard):
            if dashboard and not shown["dashboard"]:
                click.echo(f"Dask dashboard: {dashboard}", err=True)
                shown["dashboard"] = True
            bar.update(done - shown["done"])
            shown["done"] = done
        yield progress
