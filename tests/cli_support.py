"""Shared helpers of the command-line tests: edited copies of the shipped examples, running
``flexmotion`` in-process, and the project's bad-input standard."""

from __future__ import annotations

import json
import re
from pathlib import Path

from flexmotion.cli import main

_HEADER = re.compile(r"^\[([A-Za-z_][\w.]*)\]\s*(#.*)?$")
_ARRAY_HEADER = re.compile(r"^\[\[([A-Za-z_][\w.]*)\]\]\s*(#.*)?$")
_KEY = re.compile(r"^([A-Za-z_][\w-]*)\s*=")


def edit_toml(example: Path, tmp_path: Path, *, set: dict | None = None, remove=(), add: dict | None = None,
              rename: dict | None = None, append: str = "", name: str = "config.toml") -> Path:
    """A modified copy of ``example`` in ``tmp_path`` (the example itself is not touched).

    Tables are named as the error messages name them: "beam", "model.damping", and "links.1",
    "links.2" for the [[links]] entries in order (counted from 1).
    set:    {"table.key": "TOML value"} replaces the value of an existing key;
    remove: ["table.key", or "table" for the whole table];
    add:    {"table": "key = value"} inserts a line at the top of a table ("" = top level);
    rename: {"old": "new"} renames a [table] header;
    append: TOML text added at the end.
    Every edit must hit the example, so a test cannot pass because its edit went nowhere.
    """
    set, add, rename = dict(set or {}), dict(add or {}), dict(rename or {})
    remove, used = list(remove), []
    out, table, skipping, counts = [], "", False, {}
    lines = example.read_text(encoding="utf-8").splitlines()
    first_header = next(i for i, ln in enumerate(lines) if _HEADER.match(ln) or _ARRAY_HEADER.match(ln))
    for i, line in enumerate(lines):
        if i == first_header and "" in add:
            out.append(add[""]), used.append(("add", ""))
        m = _ARRAY_HEADER.match(line) or _HEADER.match(line)
        if m:
            table = m.group(1)
            if _ARRAY_HEADER.match(line):
                counts[table] = counts.get(table, 0) + 1
                table = f"{table}.{counts[table]}"
            elif table in rename:
                line = f"[{rename[table]}]"
                used.append(("rename", table))
            skipping = table in remove
            if skipping:
                used.append(("remove", table))
                continue
            out.append(line)
            if table in add:
                out.append(add[table]), used.append(("add", table))
            continue
        if skipping:
            continue
        k = _KEY.match(line)
        full = f"{table}.{k.group(1)}" if k and table else (k.group(1) if k else None)
        if full in remove:
            used.append(("remove", full))
            continue
        if full in set:
            line = f"{k.group(1)} = {set[full]}"
            used.append(("set", full))
        out.append(line)
    wanted = ([("set", k) for k in set] + [("remove", k) for k in remove] + [("add", k) for k in add]
              + [("rename", k) for k in rename])
    missed = [w for w in wanted if w not in used]
    assert not missed, f"edits did not match the example: {missed}"
    path = tmp_path / name
    path.write_text("\n".join(out) + "\n" + append, encoding="utf-8")
    return path


def run(argv, capsys) -> tuple[int, str, str]:
    """``flexmotion ARGV`` in-process: (exit status, stdout, stderr)."""
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def named(name: str, line: str) -> bool:
    """The name as a whole dotted name or option, not a fragment of a longer word."""
    return re.search(rf"(?<![\w.-]){re.escape(name)}(?![\w-])", line) is not None


def assert_bad_input(rc: int, out: str, err: str, *, names, problem: str, out_path: Path | None = None,
                     out_dir: Path | None = None):
    """The project standard for bad input: exit 2, one stderr line naming the item (``names``:
    one name or a tuple of acceptable ones) and the problem, no traceback, nothing at --out."""
    out_path = out_path if out_path is not None else out_dir
    assert "Traceback" not in err
    assert rc == 2, f"exit status {rc}, stderr: {err!r}"
    lines = err.splitlines()
    assert len(lines) == 1 and err.endswith("\n"), f"stderr is not exactly one line: {err!r}"
    line = lines[0]
    assert line.startswith("flexmotion: error: "), line
    alternatives = (names,) if isinstance(names, str) else tuple(names)
    assert any(named(n, line) for n in alternatives), f"{alternatives!r} not named in {line!r}"
    assert problem in line, f"{problem!r} not in {line!r}"
    assert out == "", f"stdout not empty: {out!r}"
    if out_path is not None:
        assert not out_path.exists(), "bad input wrote --out"
        assert not list(out_path.parent.glob(f".{out_path.name}.*")), "a temporary output folder was left"


def strict_json(text: str):
    """json.loads refusing NaN and Infinity (not JSON)."""
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)
