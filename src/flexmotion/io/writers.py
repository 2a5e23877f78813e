"""Writing results: JSON without non-standard numbers, CSV that carries a warning when its
numbers must not be used, and all-or-nothing output folders and files whose destination is
checked before any computation (:func:`check_destination`)."""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil
import tempfile
import uuid
from pathlib import Path

import numpy as np

from ..errors import OutputError

__all__ = ["to_jsonable", "UNUSABLE_MARKS", "write_csv", "dumps", "check_destination", "OutputFolder", "OutputFile",
           "OutputError"]


def to_jsonable(obj):
    """Plain JSON types; inf and nan become None (JSON has no such numbers)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


# The first comment line of a result file that must not be used as it is (an unconverged or a
# non-finite solution) starts with one of these: a reader that takes the first line for the
# header cannot miss it, and csv_rows (io/arm_config.py) refuses such a file.
UNUSABLE_MARKS = ("NOT CONVERGED", "NOT FINITE")


def write_csv(path, header: list[str], data: np.ndarray, marks: tuple[str, ...] = ()) -> None:
    """CSV with a header line; floats with 12 significant digits, a missing value (NaN: a
    quantity that does not exist, such as the settling time of an unstable loop) as an empty
    field, which spreadsheets and pandas read as missing. ``marks``: lines written first as
    ``# mark`` comments, each starting with one of :data:`UNUSABLE_MARKS`."""
    for m in marks:
        if not m.startswith(UNUSABLE_MARKS) or "\n" in m:
            raise ValueError(f"a mark is one line starting with one of {UNUSABLE_MARKS}, not {m!r}")
    buf = io.StringIO()
    np.savetxt(buf, np.asarray(data, float), delimiter=",", fmt="%.12g")
    body = _NAN_FIELD.sub("", buf.getvalue())
    Path(path).write_text("".join(f"# {m}\n" for m in marks) + ",".join(header) + "\n" + body)


_NAN_FIELD = re.compile(r"(?<![^,\n])nan(?![^,\n])")


def dumps(obj) -> str:
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False)




def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _existing_folder(path: Path, target: Path) -> Path:
    """The nearest of ``path`` and its ancestors that exists; OutputError if it is not a folder."""
    while not (path.exists() or path.is_symlink()):
        path = path.parent
    if not path.is_dir():
        raise OutputError(f"{str(target)!r} is not writable: {str(path)!r} is not a folder")
    return path


def _probe(place: Path, target: Path) -> None:
    """Create and remove a folder in ``place``: the one sure test that files can be made there
    (access() answers yes for root whatever the mode bits, and on a read-only mount)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{target.name}.probe.", dir=place))
    except OSError as exc:
        where = "" if place == target else f" in {str(place)!r}"
        raise OutputError(f"{str(target)!r} is not writable: {_reason(exc)}{where}") from None


def check_destination(target: str | Path, *, folder: bool = True) -> None:
    """Raise :class:`OutputError` unless ``target`` can be written as :class:`OutputFolder`
    (``folder``) or :class:`OutputFile` will write it: a temporary entry beside it, then the
    results inside it. Cheap, and meant to be called before any long computation."""
    target = Path(target)
    if folder and target.exists() and not target.is_dir():
        raise OutputError(f"{str(target)!r} exists and is not a folder")
    if not folder and target.is_dir():
        raise OutputError(f"{str(target)!r} is a folder; give a file name")
    _probe(_existing_folder(target.resolve().parent, target), target)
    if folder and target.is_dir():
        _probe(target, target)


def _failure(target: Path, exc: OSError, kept: Path | None = None) -> OutputError:
    """The one-line error for a write that failed, saying what ``target`` holds now."""
    where = f" ({Path(exc.filename).name})" if getattr(exc, "filename", None) else ""
    if kept is None:
        now = f"nothing was written, {str(target)!r} is as it was"
    else:
        now = f"{str(target)!r} is incomplete, its previous files are in {str(kept)!r}"
    return OutputError(f"writing {str(target)!r} failed: {_reason(exc)}{where}; {now}")


class OutputFolder:
    """Collects files in a temporary folder beside ``target`` and moves them in only when the
    whole run succeeded (``with`` block left without an exception): never half-written.

    ``managed`` names the files this kind of run writes; those of an earlier run that this run
    did not write again are removed, so no stale figure survives next to a new report.
    ``run`` (a :class:`~flexmotion.io.provenance.RunRecord`) is written as ``run.json`` with
    the other files, and marked written once they are in. An OSError while writing (a full
    disk, a folder made read-only meanwhile) becomes an :class:`OutputError`, with the folder
    left as it was."""

    def __init__(self, target: str | Path, managed: tuple[str, ...] = (), run=None):
        self.target = Path(target)
        self.managed = managed
        self.run = run
        self._keep = False      # set when the previous files could not be put back

    def __enter__(self) -> Path:
        parent = self.target.resolve().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=parent))
        except OSError as exc:
            raise _failure(self.target, exc) from None
        return self._tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None:
                if self.run is not None:
                    from .provenance import RUN_FILE
                    (self._tmp / RUN_FILE).write_text(dumps(self.run.as_dict()) + "\n")
                self._commit()
                if self.run is not None:
                    self.run.written = True
        except OSError as err:
            raise _failure(self.target, err) from None
        finally:
            if not self._keep:
                shutil.rmtree(self._tmp, ignore_errors=True)
        if exc_type is not None and issubclass(exc_type, OSError):
            raise _failure(self.target, exc) from None
        return False

    def _commit(self) -> None:
        """Move the target's managed files aside and the new ones in; if a move fails or is
        interrupted, move everything back (if even that fails, keep the previous files in the
        temporary folder and name it)."""
        created = not self.target.exists()
        self.target.mkdir(parents=True, exist_ok=True)
        new = sorted(f.name for f in self._tmp.iterdir())
        previous = Path(tempfile.mkdtemp(prefix=".previous.", dir=self._tmp))
        aside, moved = [], []
        try:
            for name in sorted(set(self.managed) | set(new)):
                dest = self.target / name
                if dest.exists() or dest.is_symlink():
                    dest.replace(previous / name)
                    aside.append(name)
            for name in new:
                (self._tmp / name).replace(self.target / name)
                moved.append(name)
        except BaseException as exc:
            try:
                for name in moved:
                    (self.target / name).replace(self._tmp / name)
                for name in aside:
                    (previous / name).replace(self.target / name)
                if created:
                    self.target.rmdir()
            except OSError:
                self._keep = True
                if isinstance(exc, OSError):
                    raise _failure(self.target, exc, kept=previous) from None
            raise


class OutputFile:
    """One file written under a temporary name beside ``target`` and renamed onto it at the
    end of the ``with`` block, if it was left without an exception: never half-written. An
    OSError becomes an :class:`OutputError`; ``run`` is marked written once the file is in."""

    def __init__(self, target: str | Path, run=None):
        self.target = Path(target)
        self.run = run

    def __enter__(self) -> Path:
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _failure(self.target, exc) from None
        # a fresh name, not a file made by mkstemp: that would be private (mode 0600)
        self._tmp = self.target.with_name(f".{self.target.name}.{uuid.uuid4().hex[:12]}.tmp")
        return self._tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None:
                self._tmp.replace(self.target)
                if self.run is not None:
                    self.run.written = True
        except OSError as err:
            raise _failure(self.target, err) from None
        finally:
            self._tmp.unlink(missing_ok=True)
        if exc_type is not None and issubclass(exc_type, OSError):
            raise _failure(self.target, exc) from None
        return False
