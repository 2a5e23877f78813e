"""Helpers of the study-engine tests (tests/test_study_engine.py): a study whose chunk raises,
a deadline that turns a hung cluster into a failed test, and a driver run as a subprocess for
the Ctrl-C test (``python tests/study_support.py OUT N_ITEMS CHUNK DELAY``).

The worker processes of a LocalCluster are spawned with the test process's sys.path, which
holds tests/, so they import this module (test_a_chunk_that_raises_... checks it, on workers)."""

from __future__ import annotations

import contextlib
import hashlib
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from flexmotion.studies import DemoStudy, run_study

__all__ = ["FailingStudy", "deadline", "digest", "main"]


@dataclass(frozen=True)
class FailingStudy(DemoStudy):
    """DemoStudy whose chunk ``fail_chunk`` raises ValueError after ``fail_after`` s."""

    fail_chunk: int = -1
    fail_after: float = 0.0

    def run_chunk(self, start, stop):
        if start // self.chunk_size == self.fail_chunk:
            time.sleep(self.fail_after)
            raise ValueError(f"bad sample {start} (injected)")
        return super().run_chunk(start, stop)


@contextlib.contextmanager
def deadline(seconds: float, what: str = "the study"):
    """Raise TimeoutError in the main thread after ``seconds`` (a hung cluster fails the test;
    the engine cancels and shuts down on any exception, as on Ctrl-C)."""
    def expire(signum, frame):
        raise TimeoutError(f"{what} took more than {seconds:g} s")
    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def digest(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def main(argv: list[str]) -> int:
    """The Ctrl-C driver: run a slow DemoStudy on a LocalCluster of 2; exit 130 on Ctrl-C."""
    out, n, chunk, delay = argv[0], int(argv[1]), int(argv[2]), float(argv[3])
    print("started", flush=True)
    try:
        run = run_study(DemoStudy(n_items=n, chunk_size=chunk, delay=delay), out, workers=2)
    except KeyboardInterrupt:
        kept = len(list((Path(out) / "parts").glob("*.parquet")))
        print(f"interrupted: {kept} parts kept", flush=True)
        return 130
    print(f"finished: {run.computed} parts", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
