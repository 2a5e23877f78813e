"""The long fuzz run of the command line (issue 9, section 6): many configurations generated
from the schemas by the strategies of tests/fuzz_support.py (the ones the bounded property
tests in tests/test_properties.py use), randomised with a seed, run through every command, and
counted by outcome.

    .venv/bin/python benchmarks/fuzz.py --examples 300 --seed 1
    .venv/bin/python benchmarks/fuzz.py --examples 50 --seed 7 --commands "gantry design,arm solve"

Each example draws a command, a shipped example of that command's kind with 1 to
--max-mutations mutations, and the command's varying options. Prints one table: per command,
the number of runs by outcome (exit 0 / 2 / 1 / 3, and the failures: traceback, timeout,
half-written, non-finite, accepted-bad, bad-message, bad-exit: see tests/fuzz_support.py) and
the mean time; then the distinct failures with their counts. Every run is logged in
--save/runs.tsv (number, command, options, outcome, seconds, case, first problem or last stderr
line); the first --keep distinct failures are written to --save, one folder each: config.toml,
the torque file when one was used, and case.txt with the mutations, the command line to
reproduce it and what happened. Exit status 0 when nothing failed, 1 otherwise.
Ctrl-C (or --time-limit) stops early and still prints the counts so far.
"""

from __future__ import annotations

import os

# as flexmotion.cli and tests/conftest.py: small dense problems, single-threaded BLAS; no display
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import collections  # noqa: E402
import random  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fuzz_support as fs  # noqa: E402
from hypothesis import HealthCheck, Phase, Verbosity, given, seed, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

COLUMNS = ("exit 0", "exit 2", "exit 1", "exit 3") + fs.FAILURES
# the terminal, whatever a run in progress has redirected file descriptors 1 and 2 to
OUT = os.fdopen(os.dup(1), "w", buffering=1)
ERR = os.fdopen(os.dup(2), "w", buffering=1)


class Stop(BaseException):
    """Ctrl-C: stop after the counts so far (passes through the in-process runner)."""


def signature(outcome: fs.Outcome) -> str:
    """What distinguishes one failure from another: command, kind, and the exception line or
    the first problem, with numbers and paths blurred."""
    if outcome.error:
        summary = fs.tb_summary(outcome.error, frames=1)      # the innermost frame of flexmotion
        where = re.sub(r":\d+ in ", " in ", summary[0]) if len(summary) > 1 else ""
        where = where.split(": ", 1)[0]
        what = summary[-1]
    else:
        where, what = "", (outcome.problems[0] if outcome.problems else "")
    what = re.sub(r"/tmp/[^\s'\"]+", "PATH", what)
    what = re.sub(r"-?\d+(\.\d+)?(e[+-]?\d+)?", "N", what)
    return f"{outcome.command} | {outcome.kind} | {what[:160]}" + (f" | {where[-120:]}" if where else "")


def reproduce_line(argv, work: Path, folder: Path) -> str:
    return ".venv/bin/flexmotion " + " ".join(a.replace(str(work), str(folder)) for a in argv)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--examples", type=int, default=200, help="examples to run (default 200)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: a fresh one, printed)")
    p.add_argument("--commands", default="all",
                   help="comma-separated commands, e.g. 'gantry modes,arm solve' (default all)")
    p.add_argument("--max-mutations", type=int, default=3, help="mutations per example (default 1..3)")
    p.add_argument("--save", default="out/fuzz", help="folder for the offending cases (default out/fuzz)")
    p.add_argument("--keep", type=int, default=12, help="distinct failures to save (default 12)")
    p.add_argument("--timeout", type=float, default=None, help="hang guard per run [s] (default: per command, 120-300)")
    p.add_argument("--time-limit", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--verbose", action="store_true", help="one line per run")
    args = p.parse_args(argv)

    names = list(fs.COMMANDS) if args.commands == "all" else [c.strip() for c in args.commands.split(",")]
    unknown = [n for n in names if n not in fs.COMMANDS]
    if unknown:
        p.error(f"unknown command(s) {unknown}; choose from {list(fs.COMMANDS)}")
    run_seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**32)
    save = Path(args.save)
    save.mkdir(parents=True, exist_ok=True)
    for old in [save / "runs.tsv", *save.glob("[0-9][0-9]-*")]:     # an earlier run's, only
        if old.is_dir() and (old / "case.txt").is_file():
            shutil.rmtree(old)
        elif old.name == "runs.tsv" and old.is_file():
            old.unlink()
    counts = {n: collections.Counter() for n in names}
    seconds = collections.defaultdict(float)
    failures = collections.Counter()
    saved: dict[str, Path] = {}
    state = {"n": 0, "stop": False, "t0": time.perf_counter(), "repeats": 0}
    seen: set[str] = set()

    def interrupt(signum, frame):
        state["stop"] = True
        raise Stop()
    old_handler = signal.signal(signal.SIGINT, interrupt)

    @st.composite
    def examples(draw):
        name = draw(st.sampled_from(names))
        cmd = fs.COMMANDS[name]
        mix = draw(st.sampled_from([fs.MIX_BROAD, fs.MIX_VALID]))
        case = draw(fs.cases(cmd.kind, args.max_mutations, mix))
        options = draw(st.sampled_from(fs.OPTIONS.get(name, [()])))
        return cmd, case, options

    def save_case(folder: Path, cmd, case, options, text: str, argv_line: str, what: str, torques: Path | None):
        folder.mkdir(parents=True)
        (folder / "config.toml").write_text(text, encoding="utf-8")
        if torques is not None and torques.exists():
            shutil.copy(torques, folder / "tau.csv")
        (folder / "case.txt").write_text(
            f"{case!r}\n\nexample: examples/{case.example}.toml\nmutations:\n"
            + "".join(f"  {m.describe()}\n" for m in case.mutations)
            + f"\nreproduce:\n  {argv_line}\n\n{what}", encoding="utf-8")

    def record(cmd, case, options, outcome: fs.Outcome, save_it) -> None:
        state["n"] += 1
        counts[cmd.name][outcome.kind] += 1
        seconds[cmd.name] += outcome.seconds
        if args.verbose:
            print(f"{state['n']:5d} {cmd.name:18s} {outcome.kind:12s} {outcome.seconds:6.2f} s  {case!r}"[:250],
                  file=OUT, flush=True)
        elif state["n"] % 10 == 0:
            print(f"... {state['n']} runs, {time.perf_counter() - state['t0']:.0f} s", file=ERR, flush=True)
        last = (outcome.stderr.strip().splitlines() or [""])[-1]
        with open(save / "runs.tsv", "a", encoding="utf-8") as log:
            log.write("\t".join([str(state["n"]), cmd.name, " ".join(options), outcome.kind,
                                 f"{outcome.seconds:.2f}", repr(case), (outcome.problems or [last])[0]])
                      .replace("\n", " ") + "\n")
        if state["n"] >= args.examples:
            state["stop"] = True        # that was the last one
        if outcome.failed:
            sig = signature(outcome)
            failures[sig] += 1
            if sig not in saved and len(saved) < args.keep:
                folder = save / f"{len(saved) + 1:02d}-{cmd.name.replace(' ', '-')}-{outcome.kind}"
                save_it(folder)
                saved[sig] = folder

    # The alarm of the in-process runner cannot interrupt compiled code (a factorisation, an
    # integrator): a watchdog records a run stuck past its guard, prints the counts and ends.
    current: dict = {}

    def watchdog():
        while True:
            time.sleep(1.0)
            job = dict(current)
            if not job or time.perf_counter() < job["deadline"]:
                continue
            cmd, case, options = job["item"]
            stuck = time.perf_counter() - job["start"]
            outcome = fs.Outcome(cmd.name, "timeout", None, "", "", "", stuck,
                                 [f"timeout: no result after {stuck:.0f} s, stuck where the alarm cannot "
                                  f"interrupt it (compiled code); the run was abandoned"])

            def save_it(folder, cmd=cmd, case=case, options=options, outcome=outcome):
                torques = folder / "tau.csv" if cmd.name == "arm simulate" else None
                argv = cmd.argv(folder / "config.toml", folder / "out", torques, options)
                save_case(folder, cmd, case, options, case.toml(), ".venv/bin/flexmotion " + " ".join(argv),
                          outcome.describe() + "\n", None)
                if torques is not None:
                    torques.write_text(fs.torque_csv(fs._n_joints(case.data)), encoding="utf-8")
            record(cmd, case, options, outcome, save_it)
            print(f"\nfuzz: run {state['n']} ({cmd.name}) stuck for {stuck:.0f} s: abandoning the fuzz run",
                  file=OUT, flush=True)
            status = report(stopped=True)
            OUT.flush()
            os._exit(status or 1)

    threading.Thread(target=watchdog, daemon=True).start()

    @settings(max_examples=20 * args.examples, database=None, deadline=None, phases=(Phase.generate,),
              suppress_health_check=list(HealthCheck), derandomize=False, print_blob=False,
              verbosity=Verbosity.quiet)
    @seed(run_seed)
    @given(examples())
    def explore(item):
        if state["stop"] or (args.time_limit and time.perf_counter() - state["t0"] > args.time_limit):
            state["stop"] = True
            raise Stop()                # ends Hypothesis's loop
        cmd, case, options = item
        key = f"{cmd.name} {options} {case!r}"
        if key in seen:                 # Hypothesis revisits examples near earlier ones: run each once
            state["repeats"] += 1
            return
        seen.add(key)
        guard = args.timeout if args.timeout is not None else cmd.timeout_s
        now = time.perf_counter()
        current.update(item=item, start=now, deadline=now + guard + max(60.0, guard / 2))
        try:
            outcome, run_argv, text = fs.run_case(cmd, case, options, timeout_s=args.timeout, keep=True,
                                                  reraise=(Stop,))
        except Stop:
            state["stop"] = True
            raise
        finally:
            current.clear()
        work = Path(run_argv[2]).parent
        try:
            def save_it(folder):
                save_case(folder, cmd, case, options, text, reproduce_line(run_argv, work, folder),
                          f"{outcome.describe()}\n\n" + (f"full traceback:\n{outcome.error}\n" if outcome.error else "")
                          + f"stdout:\n{outcome.stdout[:4000]}\n", work / "tau.csv")
            record(cmd, case, options, outcome, save_it)
        finally:
            shutil.rmtree(work, ignore_errors=True)

    def report(stopped: bool = False) -> int:
        wall = time.perf_counter() - state["t0"]
        width = max(len(n) for n in names)
        early = "  [stopped early]" if stopped or state["n"] < args.examples else ""
        print(f"\n{state['n']} runs in {wall:.0f} s (seed {run_seed}; "
              f"{state['repeats']} repeated examples skipped){early}", file=OUT)
        print(f"{'command':{width}s}  " + "  ".join(f"{c:>12s}" for c in COLUMNS) + f"  {'runs':>5s}  {'mean s':>6s}",
              file=OUT)
        total = collections.Counter()
        for n in names:
            c = counts[n]
            total.update(c)
            runs = sum(c.values())
            mean = seconds[n] / runs if runs else 0.0
            print(f"{n:{width}s}  " + "  ".join(f"{c[k]:12d}" for k in COLUMNS) + f"  {runs:5d}  {mean:6.2f}", file=OUT)
        print(f"{'all':{width}s}  " + "  ".join(f"{total[k]:12d}" for k in COLUMNS) + f"  {sum(total.values()):5d}",
              file=OUT)
        n_failed = sum(total[k] for k in fs.FAILURES)
        if failures:
            print(f"\n{n_failed} failed runs, {len(failures)} distinct:", file=OUT)
            for sig, k in failures.most_common():
                where = f"  -> {saved[sig]}" if sig in saved else ""
                print(f"{k:5d}  {sig}{where}", file=OUT)
        else:
            print("\nno failures", file=OUT)
        OUT.flush()
        return 1 if n_failed else 0

    print(f"fuzz: seed {run_seed}, up to {args.examples} examples, commands: {', '.join(names)}", file=OUT, flush=True)
    try:
        explore()
    except Stop:
        pass
    finally:
        signal.signal(signal.SIGINT, old_handler)
    current.clear()
    return report()


if __name__ == "__main__":
    sys.exit(main())
