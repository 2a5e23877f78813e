"""Support of the property-based tests (tests/test_properties.py) and of the long fuzz run
(benchmarks/fuzz.py): configurations generated from the pydantic schemas, run through every
command in-process, and judged against the project's standard.

How configurations are made
---------------------------
A case is a shipped example (examples/*.toml, parsed with tomllib) plus one or a few
*mutations*, written back with :func:`toml_dumps` (a small TOML writer; tomli_w is not a
dependency). The places a mutation can hit are not listed by hand: :func:`slots` walks the
pydantic models (``model_fields``, each field's annotation and its ``Field``/``Annotated``
constraints: gt, ge, lt, le, min_length, max_length, allow_inf_nan, Literal choices, nested
models, lists of models, tables of models under names from a known set: MAPPING_KEYS)
alongside the example's data, so a new field is fuzzed as soon as it is declared, and a field
type this module cannot generate fails ``spec_of`` loudly.

A mutation sets a field to a value drawn from its spec (valid, at a boundary of its range,
extreme magnitudes such as 1e300 / 1e-300 / 5e-324, or invalid: out of range, nan / inf, wrong
type, wrong list length, empty list), deletes a key or a whole table, adds an unknown key, or
removes / duplicates an element of a list of tables. Each mutation records whether the field's
own constraints certainly refuse it (:func:`refuses`): such a case must end in exit 2 with a
message naming the key. Two mixes of categories: MIX_BROAD (much bad input, for the cheap
commands) and MIX_VALID (mostly accepted values, the ones that can crash a computation, for
the full runs); ``cheap=True`` (the bounded run) keeps integers such as element and mode counts
and iteration limits small, since they set a run's cost rather than what it tests.

How runs are judged
-------------------
:func:`run_case` runs ``flexmotion.cli.main`` in-process with stdout and stderr captured at the
Python and the file-descriptor level (a C library's messages count: a user would see them),
Python warnings shown as a user would see them (not DeprecationWarning and kin), a hang guard
(an alarm) and an address-space cap (a config that allocates gigabytes ends in MemoryError
instead of taking the shared machine down). :func:`classify` gives one outcome:

    exit 0        success: every output file present, CSVs finite (an empty field is a
                  missing value, as writers.write_csv documents; JSON's null likewise), no
                  result marked unusable, JSON strict, PNGs PNG
    exit 2        bad input: exactly one stderr line "flexmotion: error: ...", empty stdout,
                  nothing at --out and no temporary ``.NAME.*`` beside it
    exit 1        a solver failure: one line "flexmotion: solver failed: ..."
    exit 3        (arm solve) not converged: one line "flexmotion: not converged: ...",
                  the outputs present, finite, and each CSV marked "# NOT CONVERGED" (or
                  another of writers.UNUSABLE_MARKS)
and the failures
    traceback     an exception escaped main(), or a traceback was printed
    timeout       the run exceeded the hang guard
    half-written  a temporary folder left, --out written by a failed run, or files missing
    non-finite    a success (or an unconverged result) with NaN/inf in a CSV, non-strict JSON,
                  a null where a number belongs in printed JSON, or "nan" in the printed text
    accepted-bad  not exit 2 although a mutation is one the schema's own field constraints
                  refuse (a wrong type, out of range, a missing required or an unknown key)
    bad-message   the stderr of an exit 1/2/3 is not the one line the standard asks for, or,
                  for a single refused mutation, the line does not name the mutated key
    bad-exit      any other exit status
On exit 1 and 3, stderr may also carry "flexmotion: warning: ..." lines (arm solve prints
them by design); nothing else.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import dataclasses
import datetime
import io
import json
import math
import os
import re
import resource
import shutil
import signal
import sys
import tempfile
import threading
import time
import tomllib
import traceback
import types
import typing
import warnings
from pathlib import Path
from typing import Any

from hypothesis import strategies as st
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from flexmotion.cli import main
from flexmotion.gantry.tolerances import PARAMETERS
from flexmotion.io.arm_config import ArmConfig
from flexmotion.io.gantry_config import GantryConfig, ToleranceConfig

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES_DIR = ROOT / "examples"
SCHEMAS = {"gantry": GantryConfig, "arm": ArmConfig}


# --- the shipped examples --------------------------------------------------------------------

def _kind_of(data: dict) -> str | None:
    for kind, model in SCHEMAS.items():
        try:
            model.model_validate(data)
            return kind
        except Exception:       # noqa: BLE001 - any refusal means "not this schema"
            pass
    return None


def _discover() -> dict[str, tuple[str, dict]]:
    found = {}
    for path in sorted(EXAMPLES_DIR.glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        kind = _kind_of(data)
        if kind is not None:
            found[path.stem] = (kind, data)
    return found


EXAMPLES: dict[str, tuple[str, dict]] = _discover()   # name -> (schema kind, parsed data)


def example_names(kind: str) -> list[str]:
    return [n for n, (k, _) in EXAMPLES.items() if k == kind]


def example_data(name: str) -> dict:
    return copy.deepcopy(EXAMPLES[name][1])


# --- a small TOML writer ---------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else _toml_string(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)          # '1e+300', '5e-324', '0.75': all TOML floats
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (datetime.datetime, datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {type(v).__name__}: {v!r}")


def _is_table_array(v) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def toml_dumps(data: dict) -> str:
    """TOML text of nested dicts / lists / numbers / strings / bools (nan and inf as TOML's
    nan and inf); tomllib.loads gives ``data`` back."""
    lines: list[str] = []

    def table(d: dict, path: tuple[str, ...], array: bool) -> None:
        if path:
            name = ".".join(_toml_key(p) for p in path)
            lines.append(f"[[{name}]]" if array else f"[{name}]")
        for k, v in d.items():
            if not isinstance(v, dict) and not _is_table_array(v):
                lines.append(f"{_toml_key(str(k))} = {_toml_value(v)}")
        for k, v in d.items():
            if isinstance(v, dict):
                table(v, path + (str(k),), False)
        for k, v in d.items():
            if _is_table_array(v):
                for item in v:
                    table(item, path + (str(k),), True)

    table(data, (), False)
    return "\n".join(lines) + "\n"


# --- field specs from the pydantic models ----------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Number:
    integer: bool
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    finite: bool = False            # allow_inf_nan=False

    # the valid range as (lo, lo_open, hi, hi_open); None for an open end
    @property
    def lo(self):
        return (self.gt, True) if self.gt is not None else (self.ge, False)

    @property
    def hi(self):
        return (self.lt, True) if self.lt is not None else (self.le, False)

    def accepts(self, v) -> bool:
        """Whether the value passes this field's own constraints (not cross-field rules)."""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
        if self.integer and not isinstance(v, int):
            return False
        if isinstance(v, float) and math.isnan(v):
            return not self.finite and all(b is None for b in (self.gt, self.ge, self.lt, self.le))
        if isinstance(v, float) and math.isinf(v) and self.finite:
            return False
        (lo, lo_open), (hi, hi_open) = self.lo, self.hi
        if lo is not None and (v <= lo if lo_open else v < lo):
            return False
        if hi is not None and (v >= hi if hi_open else v > hi):
            return False
        return True


@dataclasses.dataclass(frozen=True)
class Boolean:
    pass


@dataclasses.dataclass(frozen=True)
class Text:
    pass


@dataclasses.dataclass(frozen=True)
class Choice:
    values: tuple


@dataclasses.dataclass(frozen=True)
class Sequence:
    item: Any
    min_length: int = 0
    max_length: int | None = None
    coerces: bool = False           # a before-validator may accept other shapes (a scalar)


@dataclasses.dataclass(frozen=True)
class Table:
    model: type


@dataclasses.dataclass(frozen=True)
class Mapping:
    """A table of tables of ``value`` keyed by names from a known set ([tolerances]:
    "beam.EI" = { distribution = ... })."""
    keys: tuple
    value: Table


@dataclasses.dataclass(frozen=True)
class Either:
    options: tuple
    optional: bool                  # None allowed: in TOML, the key left out


Spec = Number | Boolean | Text | Choice | Sequence | Table | Mapping | Either

# the known keys of each dict[str, Model] field, by the model of its values
MAPPING_KEYS = {ToleranceConfig: tuple(PARAMETERS)}

_CONSTRAINTS = ("gt", "ge", "lt", "le", "min_length", "max_length", "allow_inf_nan")


def _constraints(metadata) -> tuple[dict, bool]:
    found, coerces = {}, False
    for m in metadata:
        if isinstance(m, FieldInfo):
            sub, c = _constraints(m.metadata)
            found.update(sub)
            coerces |= c
            continue
        for attr in _CONSTRAINTS:
            v = getattr(m, attr, None)
            if v is not None:
                found[attr] = v
        if type(m).__name__.endswith("Validator"):       # BeforeValidator, PlainValidator, ...
            coerces = True
    return found, coerces


def spec_of(tp, metadata=()) -> Spec:
    """The spec of a type annotation with its constraints (from ``metadata`` and any nested
    ``Annotated``). A type with no strategy here is an error, so that a new kind of field
    cannot go unfuzzed silently."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        base, *extra = typing.get_args(tp)
        return spec_of(base, list(metadata) + list(extra))
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        options = tuple(spec_of(a, metadata) for a in args if a is not type(None))
        return Either(options, optional=type(None) in args)
    if origin is typing.Literal:
        return Choice(tuple(typing.get_args(tp)))
    c, coerces = _constraints(metadata)
    if origin is list:
        (item,) = typing.get_args(tp)
        return Sequence(spec_of(item), c.get("min_length", 0), c.get("max_length"), coerces)
    if origin is dict and typing.get_args(tp)[0] is str and typing.get_args(tp)[1] in MAPPING_KEYS:
        model = typing.get_args(tp)[1]
        return Mapping(MAPPING_KEYS[model], Table(model))
    if tp is bool:
        return Boolean()
    if tp in (int, float):
        return Number(tp is int, c.get("gt"), c.get("ge"), c.get("lt"), c.get("le"),
                      c.get("allow_inf_nan") is False)
    if tp is str:
        return Text()
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return Table(tp)
    raise TypeError(f"fuzz_support.spec_of: no strategy for the annotation {tp!r}; teach it this type")


def field_specs(model: type[BaseModel]) -> dict[str, tuple[Spec, bool]]:
    """name -> (spec, required) for every field of a model."""
    return {name: (spec_of(f.annotation, f.metadata), f.is_required()) for name, f in model.model_fields.items()}


def _tables_in(spec: Spec) -> list[type]:
    if isinstance(spec, Table):
        return [spec.model]
    if isinstance(spec, Either):
        return [m for o in spec.options for m in _tables_in(o)]
    if isinstance(spec, Sequence):
        return _tables_in(spec.item)
    if isinstance(spec, Mapping):
        return _tables_in(spec.value)
    return []


def reachable_models(root: type[BaseModel]) -> list[type[BaseModel]]:
    seen, todo = [], [root]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.append(m)
        for spec, _ in field_specs(m).values():
            todo.extend(_tables_in(spec))
    return seen


@dataclasses.dataclass(frozen=True)
class Slot:
    """A place in a config: ``path`` as keys and list indices, e.g. ("links", 1, "area")."""
    path: tuple
    spec: Spec
    required: bool
    present: bool          # the key is in the data
    reachable: bool        # its parent table (or list) is in the data
    value: Any = None      # the data's value there (when present)
    model: type | None = None   # the model declaring it (None for a list element)


def dotted(path) -> str:
    return ".".join(str(p) for p in path) if path else "(top level)"


def _table_option(spec: Spec) -> type | None:
    if isinstance(spec, Table):
        return spec.model
    if isinstance(spec, Either):
        for o in spec.options:
            if isinstance(o, Table):
                return o.model
    return None


def _sequence_option(spec: Spec) -> Sequence | None:
    if isinstance(spec, Sequence):
        return spec
    if isinstance(spec, Either):
        for o in spec.options:
            if isinstance(o, Sequence):
                return o
    return None


def _mapping_option(spec: Spec) -> Mapping | None:
    if isinstance(spec, Mapping):
        return spec
    if isinstance(spec, Either):
        for o in spec.options:
            if isinstance(o, Mapping):
                return o
    return None


def slots(model: type[BaseModel], data, prefix: tuple = (), reachable: bool = True) -> list[Slot]:
    """Every field of ``model`` (and of its sub-models, also those absent from ``data``), every
    element of a list in ``data``; derived from ``model_fields``."""
    out: list[Slot] = []
    is_dict = isinstance(data, dict)
    for name, (spec, required) in field_specs(model).items():
        present = is_dict and name in data
        value = data[name] if present else None
        path = prefix + (name,)
        out.append(Slot(path, spec, required, present, reachable and is_dict, value, model))
        sub = _table_option(spec)
        seq = _sequence_option(spec)
        mapping = _mapping_option(spec)
        if mapping is not None:     # each entry's table, at path + (key,); a first known key's when none
            entries = {k: v for k, v in value.items() if isinstance(v, dict)} if isinstance(value, dict) else {}
            for k, v in entries.items():
                out.extend(slots(mapping.value.model, v, path + (k,), reachable))
            if not entries:
                out.extend(slots(mapping.value.model, {}, path + (mapping.keys[0],), False))
        if sub is not None:
            out.extend(slots(sub, value if isinstance(value, dict) else {}, path,
                             reachable and isinstance(value, dict)))
        if seq is not None and isinstance(value, list):
            for i, item in enumerate(value):
                out.append(Slot(path + (i,), seq.item, False, True, True, item, None))
                sub_item = _table_option(seq.item)
                if sub_item is not None and isinstance(item, dict):
                    out.extend(slots(sub_item, item, path + (i,), True))
        elif seq is not None and sub is None:
            for m in _tables_in(seq.item):          # the fields of list items not in the data
                out.extend(slots(m, {}, path + (0,), False))
    return out


def present_tables(model: type[BaseModel], data: dict) -> list[tuple[tuple, type]]:
    """The tables in ``data`` (the top level included) with their models: where an unknown
    key can go."""
    found = [((), model)]
    for s in slots(model, data):
        m = _table_option(s.spec)
        mapping = _mapping_option(s.spec)
        if s.present and m is not None and isinstance(s.value, dict):
            found.append((s.path, m))
        if s.present and mapping is not None and isinstance(s.value, dict):
            found += [(s.path + (k,), mapping.value.model) for k, v in s.value.items() if isinstance(v, dict)]
    return found


# --- values --------------------------------------------------------------------------------

EXTREMES = (1e300, -1e300, 1e-300, -1e-300, 5e-324, -5e-324, 1.7976931348623157e308, -1.7976931348623157e308,
            1e30, -1e30, 1e-30, -1e-30, 0.0, -0.0)
BIG_INTS = (1000, 10**6, 2**31, 2**63 - 1)
WRONG_TYPES = ("1.0", "", "abc", "nan", True, False, [1.0], {}, {"value": 1.0},
               datetime.datetime(1979, 5, 27, 7, 32, tzinfo=datetime.UTC), datetime.date(2003, 4, 1))


def _weighted(draw, table: dict):
    """One key of ``table`` drawn with the given integer weights."""
    items = [(k, w) for k, w in table.items() if w > 0]
    n = draw(st.integers(0, sum(w for _, w in items) - 1))
    for k, w in items:
        if n < w:
            return k
        n -= w
    raise AssertionError


def _number_boundaries(spec: Number) -> list:
    (lo, lo_open), (hi, hi_open) = spec.lo, spec.hi
    out = []
    if lo is not None:
        if spec.integer:
            out.append(int(math.floor(lo)) + 1 if lo_open else int(math.ceil(lo)))
        else:
            out.append(math.nextafter(float(lo), math.inf) if lo_open else float(lo))
            if lo == 0 and lo_open:
                out += [5e-324, 1e-300]
    if hi is not None:
        if spec.integer:
            out.append(int(math.ceil(hi)) - 1 if hi_open else int(math.floor(hi)))
        else:
            out.append(math.nextafter(float(hi), -math.inf) if hi_open else float(hi))
    return [v for v in out if spec.accepts(v)]


def _number_valid(spec: Number, example, category: str, cheap: bool = False) -> st.SearchStrategy:
    (lo, lo_open), (hi, hi_open) = spec.lo, spec.hi
    if spec.integer:
        lo_i = -(2**63) if lo is None else (int(math.floor(lo)) + 1 if lo_open else int(math.ceil(lo)))
        hi_i = 2**63 - 1 if hi is None else (int(math.ceil(hi)) - 1 if hi_open else int(math.floor(hi)))
        if cheap:       # counts (elements, modes, iterations) set the cost, not the physics
            ex = example if isinstance(example, int) and not isinstance(example, bool) else lo_i
            hi_i = max(lo_i, min(hi_i, max(lo_i + 30, 2 * ex)))
        near = st.integers(lo_i, min(hi_i, max(lo_i, 0) + 30))
        if category == "boundary":
            return st.sampled_from(sorted({lo_i, hi_i}) if cheap else (_number_boundaries(spec) or [lo_i, hi_i]))
        if category == "extreme":
            return st.sampled_from([v for v in BIG_INTS + (lo_i, hi_i) if spec.accepts(v) and lo_i <= v <= hi_i])
        if isinstance(example, int) and not isinstance(example, bool):
            return st.one_of(near, st.integers(max(lo_i, example - 5), min(hi_i, example + 5)))
        return near
    allow_pos_inf = not spec.finite and hi is None
    allow_neg_inf = not spec.finite and lo is None
    if category == "boundary":
        return st.sampled_from(_number_boundaries(spec) or [1.0])
    if category == "extreme":
        cands = [v for v in EXTREMES if spec.accepts(v)]
        cands += [v for v, ok in ((math.inf, allow_pos_inf), (-math.inf, allow_neg_inf)) if ok]
        return st.sampled_from(cands or _number_boundaries(spec) or [1.0])    # a narrow range: its ends
    # typical: a uniform draw in the range, or the example's value scaled by a power of ten
    uniform = st.floats(min_value=None if lo is None else float(lo), max_value=None if hi is None else float(hi),
                        exclude_min=lo is not None and lo_open, exclude_max=hi is not None and hi_open,
                        allow_nan=False, allow_infinity=allow_pos_inf or allow_neg_inf)
    if isinstance(example, (int, float)) and not isinstance(example, bool) and math.isfinite(example) and example:
        def scale(k):
            v = float(example) * 10.0 ** k
            return v if spec.accepts(v) else float(example)
        near = st.integers(-3, 3).map(scale)
        far = st.integers(-12, 12).map(scale) | st.sampled_from([-300, -100, 100, 300]).map(scale)
        return st.integers(0, 3).flatmap(lambda k: near if k < 2 else far if k == 2 else uniform)
    return uniform


def _number_invalid(spec: Number, category: str) -> st.SearchStrategy:
    (lo, lo_open), (hi, hi_open) = spec.lo, spec.hi
    out = []
    if category == "out-of-range":
        if lo is not None:
            if spec.integer:
                out += [int(math.ceil(lo)) - 1 if not lo_open else int(math.floor(lo)), -(2**63)]
            else:
                out += [float(lo)] if lo_open else [math.nextafter(float(lo), -math.inf)]
                out += [float(lo) - 1.0, -1e300, float(lo) - 1e-300]
        if hi is not None:
            if spec.integer:
                out += [int(math.floor(hi)) + 1 if not hi_open else int(math.ceil(hi)), 2**63 - 1]
            else:
                out += [float(hi)] if hi_open else [math.nextafter(float(hi), math.inf)]
                out += [float(hi) + 1.0, 1e300]
    elif category == "non-finite":
        out = [math.nan, math.inf, -math.inf]
    elif category == "wrong-type":
        out = list(WRONG_TYPES) + ([2.0, 1.5] if spec.integer else [])
    out = [v for v in out if not spec.accepts(v)]
    return st.sampled_from(out) if out else st.just("not a number")


def _text(draw_long: bool = False) -> st.SearchStrategy:
    return st.one_of(st.text(max_size=30), st.text(min_size=200, max_size=2000)) if draw_long else st.text(max_size=30)


def valid_value(spec: Spec, example=None, category: str = "valid", cheap: bool = False) -> st.SearchStrategy:
    """A value this field's own constraints accept (cross-field rules may still refuse it).
    ``category``: "valid" (typical), "boundary" (the ends of the range, the list lengths) or
    "extreme" (huge and tiny magnitudes, inf where allowed, big integers). ``cheap``: integers
    stay below max(lower bound + 30, twice the example's value) (the bounded run: element and
    mode counts, iteration limits set the cost of a run, not what it tests)."""
    if isinstance(spec, Number):
        return _number_valid(spec, example, category, cheap)
    if isinstance(spec, Boolean):
        return st.booleans()
    if isinstance(spec, Text):
        return _text(category == "extreme")
    if isinstance(spec, Choice):
        return st.sampled_from(spec.values)
    if isinstance(spec, Either):
        return st.one_of(*[valid_value(o, example, category, cheap) for o in spec.options])
    if isinstance(spec, Sequence):
        return _sequence_valid(spec, example, category, cheap)
    if isinstance(spec, Table):
        if isinstance(example, dict):
            return st.just(copy.deepcopy(example))
        return table_value(spec.model, category, cheap=cheap)
    if isinstance(spec, Mapping):       # one or two known keys (cross-field rules may refuse an entry)
        return st.dictionaries(st.sampled_from(spec.keys), valid_value(spec.value, None, category, cheap),
                               min_size=1, max_size=2)
    raise TypeError(spec)


def _sequence_valid(spec: Sequence, example, category: str, cheap: bool = False) -> st.SearchStrategy:
    lo = spec.min_length
    hi = spec.max_length if spec.max_length is not None else lo + 4
    if isinstance(example, list) and example and all(isinstance(x, dict) for x in example):
        # a list of tables: copies of the example's own items, shorter or longer
        def pick(idx):
            return [copy.deepcopy(example[i % len(example)]) for i in idx]
        n = st.sampled_from(sorted({lo, hi})) if category == "boundary" else st.integers(max(lo, 1), hi)
        return n.flatmap(lambda k: st.lists(st.integers(0, len(example) - 1), min_size=k, max_size=k)).map(pick)
    item_example = example[0] if isinstance(example, list) and example else example
    items = valid_value(spec.item, item_example, category, cheap)
    if category == "boundary":
        return st.sampled_from(sorted({lo, hi})).flatmap(lambda k: st.lists(items, min_size=k, max_size=k))
    lists = st.lists(items, min_size=lo, max_size=hi)
    if spec.coerces and not isinstance(example, list):
        return st.one_of(items, lists)          # the example's shape (a scalar) and a list
    return lists


@st.composite
def table_value(draw, model: type[BaseModel], category: str = "valid", depth: int = 0, cheap: bool = False):
    """A table for ``model`` built from its fields: every required field and some optional
    ones, each a valid value (cross-field rules may refuse the whole)."""
    out = {}
    for name, (spec, required) in field_specs(model).items():
        if depth > 3 and not required:
            continue
        if required or draw(st.integers(0, 3)) == 0:
            inner = _table_option(spec)
            if inner is not None and not isinstance(spec, Table) and draw(st.booleans()):
                continue
            if inner is not None:
                out[name] = draw(table_value(inner, category, depth + 1, cheap))
            else:
                out[name] = draw(valid_value(spec, None, category, cheap))
    return out


def invalid_value(spec: Spec, example=None) -> st.SearchStrategy:
    """(value, category): a value the field's own constraints refuse, or of the wrong shape."""
    if isinstance(spec, Either):
        return st.sampled_from(spec.options).flatmap(lambda o: invalid_value(o, example))
    if isinstance(spec, Number):
        cats = ["wrong-type", "non-finite"] + (["out-of-range"] if any(
            b is not None for b in (spec.gt, spec.ge, spec.lt, spec.le)) else [])
        return st.sampled_from(cats).flatmap(lambda c: _number_invalid(spec, c).map(lambda v: (v, c)))
    if isinstance(spec, Boolean):
        return st.sampled_from([1, 0, "true", "yes", 1.0, [True]]).map(lambda v: (v, "wrong-type"))
    if isinstance(spec, Text):
        return st.sampled_from([1, 1.5, True, [], {}, ["a"]]).map(lambda v: (v, "wrong-type"))
    if isinstance(spec, Choice):
        strs = [v for v in spec.values if isinstance(v, str)]
        bad = [s.upper() for s in strs] + [s + " " for s in strs] + ["", "none", 1, True, list(spec.values[:1])]
        bad = [b for b in bad if b not in spec.values]
        return st.one_of(st.sampled_from(bad), st.text(max_size=12).filter(lambda s: s not in spec.values)
                         ).map(lambda v: (v, "wrong-choice"))
    if isinstance(spec, Sequence):
        return _sequence_invalid(spec, example)
    if isinstance(spec, Table):
        bad = st.sampled_from([1, "x", 0.5, True, [], [{}]]).map(lambda v: (v, "wrong-type"))
        empty = st.just(({}, "empty-table"))
        return st.one_of(bad, empty)
    if isinstance(spec, Mapping):
        bad = st.sampled_from([1, "x", 0.5, True, [], [{}]]).map(lambda v: (v, "wrong-type"))
        entry = st.tuples(st.sampled_from(spec.keys), invalid_value(spec.value)).map(
            lambda t: ({t[0]: t[1][0]}, "bad-entry:" + t[1][1]))
        unknown = st.tuples(st.sampled_from(spec.keys).flatmap(lambda k: st.sampled_from(_near_miss(k))),
                            valid_value(spec.value)).map(lambda t: ({t[0]: t[1]}, "unknown-name"))
        return st.one_of(bad, entry, unknown)
    raise TypeError(spec)


def _sequence_invalid(spec: Sequence, example) -> st.SearchStrategy:
    lo, hi = spec.min_length, spec.max_length
    item_ex = example[0] if isinstance(example, list) and example else None
    items = valid_value(spec.item, item_ex)
    choices = [st.just(([], "empty-list"))]
    if lo > 1:
        choices.append(st.lists(items, min_size=lo - 1, max_size=lo - 1).map(lambda v: (v, "list-length")))
    if hi is not None:
        choices.append(st.lists(items, min_size=hi + 1, max_size=hi + 2).map(lambda v: (v, "list-length")))
    one_bad = st.tuples(st.lists(items, min_size=max(lo, 1) - 1, max_size=max(lo, 1) - 1),
                        invalid_value(spec.item, item_ex)).map(lambda t: (t[0] + [t[1][0]], "bad-element:" + t[1][1]))
    choices.append(one_bad)
    wrong = ["1.0", True, {}, [[1.0, 2.0]], 1.0]
    if spec.coerces:
        wrong.remove(1.0)       # a scalar may be this list's short form
    choices.append(st.sampled_from(wrong).map(lambda v: (v, "wrong-type")))
    return st.one_of(*choices)


def refuses(spec: Spec, value) -> bool | None:
    """True when the field's own constraints certainly refuse ``value`` (the type, the range,
    a list length, a missing or unknown key of a table), False when they accept it, None when
    only the model's cross-field rules can tell."""
    if isinstance(spec, Number):
        return not spec.accepts(value)
    if isinstance(spec, Boolean):
        return not isinstance(value, bool)
    if isinstance(spec, Text):
        return not isinstance(value, str)
    if isinstance(spec, Choice):
        return not any(type(value) is type(c) and value == c for c in spec.values)
    if isinstance(spec, Either):
        verdicts = [refuses(o, value) for o in spec.options]
        if all(v is True for v in verdicts):
            return True
        return False if any(v is False for v in verdicts) else None
    if isinstance(spec, Sequence):
        if not isinstance(value, list):
            return None if spec.coerces else True
        if len(value) < spec.min_length or (spec.max_length is not None and len(value) > spec.max_length):
            return True
        verdicts = [refuses(spec.item, v) for v in value]
        if any(v is True for v in verdicts):
            return True
        return False if all(v is False for v in verdicts) else None
    if isinstance(spec, Table):
        if not isinstance(value, dict):
            return True
        fields = field_specs(spec.model)
        forbid = spec.model.model_config.get("extra") == "forbid"
        unknown = forbid and any(k not in fields for k in value)
        if unknown or any(req and k not in value for k, (_, req) in fields.items()):
            return True
        verdicts = [refuses(fields[k][0], v) for k, v in value.items() if k in fields]
        return True if any(v is True for v in verdicts) else None
    if isinstance(spec, Mapping):       # an unknown name is the loader's refusal, not the field's
        if not isinstance(value, dict):
            return True
        return True if any(refuses(spec.value, v) is True for v in value.values()) else None
    return None


# --- mutations ----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Mutation:
    op: str                 # "set", "delete", "unknown" (a new key), "duplicate" (a list element)
    path: tuple
    value: Any = None
    why: str = ""           # the category: valid, boundary, extreme, out-of-range, wrong-type, ...
    refused: bool = False   # the schema's own field constraints certainly refuse it (exit 2 expected)

    def __repr__(self) -> str:
        where = dotted(self.path)
        if self.op == "delete":
            return f"[{self.why}] delete {where}"
        if self.op == "duplicate":
            return f"[{self.why}] duplicate {where}"
        shown = repr(self.value)
        if len(shown) > 160:
            shown = shown[:150] + "...}" if isinstance(self.value, dict) else shown[:150] + "...]"
        return f"[{self.why}] {where} = {shown}"

    def describe(self) -> str:
        return repr(self) + (" (refused by the schema)" if self.refused else "")


def apply(data: dict, mutations) -> dict:
    """A deep copy of ``data`` with the mutations applied in order; one that no longer fits
    (its parent was replaced by an earlier one) is left out."""
    d = copy.deepcopy(data)
    for m in mutations:
        parent = d
        ok = True
        for p in m.path[:-1]:
            if isinstance(parent, dict) and isinstance(p, str):
                if p not in parent:
                    if m.op in ("delete", "duplicate"):
                        ok = False
                        break
                    parent[p] = {}
                parent = parent[p]
            elif isinstance(parent, list) and isinstance(p, int) and 0 <= p < len(parent):
                parent = parent[p]
            else:
                ok = False
                break
        if not ok:
            continue
        last = m.path[-1]
        if isinstance(parent, dict) and isinstance(last, str):
            if m.op == "delete":
                parent.pop(last, None)
            elif m.op in ("set", "unknown"):
                parent[last] = copy.deepcopy(m.value)
        elif isinstance(parent, list) and isinstance(last, int) and 0 <= last < len(parent):
            if m.op == "delete":
                del parent[last]
            elif m.op == "duplicate":
                parent.insert(last, copy.deepcopy(parent[last]))
            elif m.op == "set":
                parent[last] = copy.deepcopy(m.value)
    return d


# Mixes of mutation categories (integer weights): cheap runs see much bad input, full runs
# mostly values that validation accepts (the ones that can crash a computation).
# The first entry is what Hypothesis tries first (its simplest case): with the numbers first
# among the places (see `mutation`), a derandomised run opens with an extreme or an invalid
# number rather than an empty title.
MIX_BROAD = {"invalid": 26, "extreme": 22, "valid": 18, "boundary": 14, "delete": 8, "unknown": 6, "list": 6}
MIX_VALID = {"extreme": 35, "valid": 30, "boundary": 25, "invalid": 4, "delete": 3, "unknown": 1, "list": 2}


def _near_miss(name: str) -> list[str]:
    out = [name.upper(), name + "s", name.replace("_", "-"), name.capitalize(), name[:-1] or "x"]
    return [n for n in out if n != name]


def _is_number(spec: Spec) -> bool:
    return isinstance(spec, Number) or (isinstance(spec, Either) and any(isinstance(o, Number) for o in spec.options))


@st.composite
def mutation(draw, model: type[BaseModel], data: dict, mix: dict = MIX_BROAD, avoid=(), cheap: bool = False):
    """One mutation of ``data`` (a config of ``model``), not at the paths in ``avoid``
    (``cheap``: see :func:`valid_value`)."""
    places = sorted((s for s in slots(model, data) if s.reachable and s.path not in avoid),
                    key=lambda s: not _is_number(s.spec))      # numbers first: see MIX_BROAD
    kind = _weighted(draw, mix)
    if kind == "unknown":
        path, m = draw(st.sampled_from(present_tables(model, data)))
        names = set(m.model_fields)
        key = draw(st.one_of(st.from_regex(r"[a-z_][a-z0-9_]{0,10}", fullmatch=True),
                             st.sampled_from(sorted(names)).flatmap(lambda n: st.sampled_from(_near_miss(n)))
                             ).filter(lambda k: k not in names))
        value = draw(st.sampled_from([1, 1.0, "x", True, [1.0, 2.0], {"a": 1}]))
        return Mutation("unknown", path + (key,), value, "unknown-key", refused=m.model_config.get("extra") == "forbid")
    if kind == "list":
        elems = [s for s in places if s.path and isinstance(s.path[-1], int)]
        if elems:
            s = draw(st.sampled_from(elems))
            op = draw(st.sampled_from(["delete", "duplicate"]))
            owner = next(x for x in places if x.path == s.path[:-1])
            seq, items = _sequence_option(owner.spec), list(owner.value)
            items = items[:-1] if op == "delete" else items + items[-1:]
            return Mutation(op, s.path, None, "list-element", refused=bool(seq and refuses(seq, items)))
        kind = "invalid"
    if kind == "delete":
        present = [s for s in places if s.present and not isinstance(s.path[-1], int)]
        s = draw(st.sampled_from(present))
        return Mutation("delete", s.path, None, "missing-required" if s.required else "missing-optional",
                        refused=s.required)
    s = draw(st.sampled_from(places))
    if kind == "invalid":
        value, why = draw(invalid_value(s.spec, s.value))
        return Mutation("set", s.path, value, why, refused=refuses(s.spec, value) is True)
    if (_table_option(s.spec) or _mapping_option(s.spec)) is not None and isinstance(s.value, dict):
        # a present table (or mapping): change one of its fields instead (the walk lists them too)
        inner = [x for x in places if x.path[:len(s.path)] == s.path and len(x.path) > len(s.path)]
        if inner:
            s = draw(st.sampled_from(inner))
    value = draw(valid_value(s.spec, s.value, kind, cheap))
    return Mutation("set", s.path, value, kind, refused=refuses(s.spec, value) is True)


def setting(example: str, path: tuple, value, why: str = "explicit") -> Mutation:
    """A mutation setting ``path`` of a shipped example to ``value``, with its ``refused`` flag
    from the field's spec (for cases written by hand)."""
    kind, data = EXAMPLES[example]
    slot = next((s for s in slots(SCHEMAS[kind], data) if s.path == tuple(path)), None)
    if slot is None:
        raise KeyError(f"{dotted(path)} is not a field of {example}")
    return Mutation("set", tuple(path), value, why, refused=refuses(slot.spec, value) is True)


@dataclasses.dataclass(frozen=True)
class Case:
    """A shipped example and the mutations made to it."""
    example: str
    mutations: tuple

    @property
    def kind(self) -> str:
        return EXAMPLES[self.example][0]

    @property
    def data(self) -> dict:
        return apply(EXAMPLES[self.example][1], self.mutations)

    def toml(self) -> str:
        return toml_dumps(self.data)

    def __repr__(self) -> str:
        return f"Case({self.example}: {'; '.join(map(repr, self.mutations)) or 'unchanged'})"


@st.composite
def cases(draw, kind: str, max_mutations: int = 2, mix: dict = MIX_BROAD, min_mutations: int = 1,
          cheap: bool = False):
    """A shipped example of ``kind`` ("gantry" or "arm") with min_mutations..max_mutations
    mutations (with 0 allowed, the simplest case, the one Hypothesis tries first, is the
    example unchanged). ``cheap``: integers kept small (see :func:`valid_value`)."""
    name = draw(st.sampled_from(example_names(kind)))
    model = SCHEMAS[kind]
    muts: list[Mutation] = []
    for _ in range(draw(st.integers(min_mutations, max_mutations))):
        muts.append(draw(mutation(model, apply(EXAMPLES[name][1], muts), mix, {m.path for m in muts}, cheap)))
    return Case(name, tuple(muts))


# --- commands -------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Command:
    name: str                           # "gantry design"
    kind: str                           # the schema of its config
    out: str | None                     # "folder", "file" or None (prints only)
    files: tuple = ()                   # what a success must write
    extra: tuple = ()                   # fixed options
    unconverged_ok: bool = False        # exit 3 is a legitimate outcome
    stdout_json: bool = False           # --json: the printed JSON is checked
    timeout_s: float = 120.0            # hang guard

    def argv(self, config: Path, out: Path | None, torques: Path | None, options=()) -> list[str]:
        a = self.name.split() + [str(config)]
        if self.out is not None:
            a += ["--out", str(out)]
        if torques is not None:
            a += ["--torques", str(torques)]
        return a + list(self.extra) + list(options)


COMMANDS = {c.name: c for c in [
    Command("gantry design", "gantry", "folder", ("design.json", "report.md"), ("--quiet",), timeout_s=300),
    Command("gantry modes", "gantry", None, (), ("--json",), stdout_json=True, timeout_s=120),
    Command("gantry error", "gantry", None, (), ("--beta", "1", "--json"), stdout_json=True, timeout_s=120),
    Command("gantry simulate", "gantry", "folder", ("timeseries.csv", "summary.json"), ("--quiet",), timeout_s=300),
    Command("gantry sweep", "gantry", "folder", ("sweep.csv", "sweep.json", "sweep.png"),
            ("--beta", "0.5:2:2", "--quiet"), timeout_s=300),
    Command("arm rigid-torques", "arm", "file", (), (), timeout_s=120),
    Command("arm simulate", "arm", "folder", ("sim.csv", "sim.json", "sim.png"), (), timeout_s=120),
    Command("arm solve", "arm", "folder", ("trajectory.csv", "summary.json"), ("--quiet",), unconverged_ok=True,
            timeout_s=300),
]}

# options that vary between runs (the long run draws them; the bounded run takes the first)
OPTIONS = {
    "arm simulate": [("--t-end", "0.05"), ("--t-end", "0.2"), ()],
    "arm solve": [("--no-figures", "--no-verify"), ("--no-verify",), ("--no-figures",), ()],
}


def torque_csv(n_joints: int, t_end: float = 0.2, dt: float = 0.01) -> str:
    """Smooth small torques t, tau1..tauN on [0, t_end] for ``arm simulate``."""
    n = int(round(t_end / dt))
    rows = ["t," + ",".join(f"tau{j + 1}" for j in range(n_joints))]
    for k in range(n + 1):
        t = k * dt
        s = math.sin(math.pi * t / t_end) ** 2
        rows.append(f"{t:.6g}," + ",".join(f"{0.2 * s * (-1) ** j:.6g}" for j in range(n_joints)))
    return "\n".join(rows) + "\n"


def _n_joints(data: dict) -> int:
    links = data.get("links")
    return len(links) if isinstance(links, list) and links else 2


# --- running in-process -------------------------------------------------------------------

class RunTimeout(BaseException):
    """The hang guard fired (a BaseException: no `except Exception` in the code stops it)."""


@contextlib.contextmanager
def _alarm(seconds: float | None):
    if not seconds or not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread():
        yield
        return

    def fire(signum, frame):
        raise RunTimeout(f"no result after {seconds:g} s")
    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _vm_bytes() -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


@contextlib.contextmanager
def _memory_cap(extra_bytes: int | None):
    """At most ``extra_bytes`` more address space while the run lasts (MemoryError beyond)."""
    vm = _vm_bytes() if extra_bytes else None
    if vm is None:
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = vm + extra_bytes
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


try:
    _LIBC = ctypes.CDLL(None)
except OSError:         # pragma: no cover
    _LIBC = None


def _flush_c() -> None:
    if _LIBC is not None:
        _LIBC.fflush(None)


@contextlib.contextmanager
def _fd_capture(result: dict):
    """What C code writes to file descriptors 1 and 2 (casadi, BLAS, ...)."""
    for f in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(Exception):
            f.flush()
    _flush_c()
    saved, files = {}, {}
    try:
        for fd in (1, 2):
            files[fd] = tempfile.TemporaryFile()
            saved[fd] = os.dup(fd)
            os.dup2(files[fd].fileno(), fd)
    except OSError:     # no such descriptors (an unusual host): Python-level capture only
        for fd, s in saved.items():
            os.dup2(s, fd)
            os.close(s)
        result.update({1: "", 2: ""})
        yield
        return
    try:
        yield
    finally:
        _flush_c()
        for fd in (1, 2):
            os.dup2(saved[fd], fd)
            os.close(saved[fd])
            files[fd].seek(0)
            result[fd] = files[fd].read().decode("utf-8", "replace")
            files[fd].close()


_QUIET_BY_DEFAULT = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


@dataclasses.dataclass
class Raw:
    rc: int | None
    stdout: str
    stderr: str
    error: str          # the traceback of an exception that escaped main(), or ""
    timed_out: bool
    seconds: float


def invoke(argv, timeout_s: float | None = 120.0, memory_bytes: int | None = 4 << 30, reraise=()) -> Raw:
    """``flexmotion ARGV`` in-process; stdout and stderr as a user would see them. An exception
    of a type in ``reraise`` (the fuzz run's Ctrl-C) is not a finding: it propagates."""
    out, err, fds = io.StringIO(), io.StringIO(), {}
    rc, error, timed_out = None, "", False
    t0 = time.perf_counter()
    with _fd_capture(fds), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                with _memory_cap(memory_bytes), _alarm(timeout_s):
                    rc = main([str(a) for a in argv])
            except RunTimeout:
                timed_out = True
            except BaseException as exc:       # noqa: BLE001 - whatever escapes main() is a finding
                if reraise and isinstance(exc, reraise):
                    raise
                error = traceback.format_exc()
    seconds = time.perf_counter() - t0
    shown, seen = [], set()
    for w in caught:
        if issubclass(w.category, _QUIET_BY_DEFAULT):
            continue
        key = (w.category, str(w.message), w.filename, w.lineno)
        if key not in seen:
            seen.add(key)
            shown.append(warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line))
    stderr = err.getvalue() + fds.get(2, "") + "".join(shown)
    return Raw(rc, out.getvalue() + fds.get(1, ""), stderr, error, timed_out, seconds)


# --- judging -------------------------------------------------------------------------------

FAILURES = ("traceback", "timeout", "half-written", "non-finite", "accepted-bad", "bad-message", "bad-exit")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_NAN_WORD = re.compile(r"(?<![\w.])nan(?![\w])", re.IGNORECASE)


@dataclasses.dataclass
class Outcome:
    command: str
    kind: str               # "exit 0", "exit 2", "exit 1", "exit 3" or one of FAILURES
    rc: int | None
    stdout: str
    stderr: str
    error: str
    seconds: float
    problems: list

    @property
    def failed(self) -> bool:
        return self.kind in FAILURES

    def describe(self) -> str:
        head = f"{self.command}: {self.kind} (exit status {self.rc}, {self.seconds:.2f} s)"
        lines = [head] + [f"  problem: {p}" for p in self.problems]
        if self.error:
            lines += ["  traceback (the project's frames, innermost last):"]
            lines += ["    " + ln for ln in tb_summary(self.error)]
        if self.stderr.strip():
            lines += ["  stderr:"] + ["    " + ln for ln in self.stderr.strip().splitlines()[:12]]
        return "\n".join(lines)


_FRAME = re.compile(r'^\s*File "([^"]+)", line (\d+), in (.+)$')


def tb_summary(error: str, frames: int = 4) -> list[str]:
    """The last few frames of a traceback inside flexmotion (or the last frames at all when none
    is), as 'module.py:LINE in function: source', and the exception line."""
    lines = error.rstrip().splitlines()
    found = []
    for i, ln in enumerate(lines):
        m = _FRAME.match(ln)
        if m:
            src = lines[i + 1].strip() if i + 1 < len(lines) and not _FRAME.match(lines[i + 1]) else ""
            found.append((m.group(1), m.group(2), m.group(3), src))
    ours = [f for f in found if "/flexmotion/" in f[0] and "fuzz_support" not in f[0]] or found
    shown = [f"{f[0].split('/src/')[-1]}:{f[1]} in {f[2]}: {f[3]}" for f in ours[-frames:]]
    return shown + [lines[-1] if lines else ""]


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def _nulls(obj, path="") -> list[str]:
    """Paths of nulls in printed JSON, except under a "beta" key (beta = inf prints as null)."""
    if obj is None:
        return [path or "(top)"]
    if isinstance(obj, dict):
        return [p for k, v in obj.items() if k != "beta" for p in _nulls(v, f"{path}.{k}" if path else k)]
    if isinstance(obj, list):
        return [p for i, v in enumerate(obj) for p in _nulls(v, f"{path}[{i}]")]
    return []


try:                    # the marks of a result file not to be used as it is (io/writers.py)
    from flexmotion.io.writers import UNUSABLE_MARKS
except ImportError:     # pragma: no cover - an older writer
    UNUSABLE_MARKS = ("NOT CONVERGED", "NOT FINITE")


def _csv_problems(path: Path, marked_ok: bool) -> list[str]:
    """Cells that are not finite numbers. An empty field is a missing value (writers.write_csv:
    a quantity that does not exist, e.g. the settling time of an unstable loop), as JSON's null
    is; "nan", "inf" or any other text is not. A first comment line marking the result unusable
    (UNUSABLE_MARKS) is a problem unless ``marked_ok`` (exit 3); with ``marked_ok`` the mark is
    required: an unconverged result file must say so itself."""
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = text.splitlines()
    comments = [ln.lstrip("# ").strip() for ln in lines if ln.lstrip().startswith("#")]
    marked = any(c.startswith(UNUSABLE_MARKS) for c in comments)
    bad = []
    if marked and not marked_ok:
        bad.append(f"{path.name}: a success marked unusable: {comments[0][:120]!r}")
    if marked_ok and not marked:
        bad.append(f"{path.name}: an unconverged result without a mark ({' or '.join(UNUSABLE_MARKS)})")
    rows = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if len(rows) < 2:
        return bad + [f"{path.name}: no data rows"]
    for n, line in enumerate(rows[1:], start=2):
        for cell in line.split(","):
            if not cell.strip():
                continue
            try:
                v = float(cell)
            except ValueError:
                return bad + [f"{path.name}: row {n}: not a number {cell.strip()!r}"]
            if not math.isfinite(v):
                bad.append(f"{path.name}: row {n}: {cell.strip()}")
                break
        if len(bad) >= 3:
            break
    return bad


def _output_problems(command: Command, out: Path, unconverged: bool = False) -> tuple[list[str], list[str]]:
    """(missing or broken files, non-finite contents) of a written result (``unconverged``: of
    an exit 3, whose CSVs must carry the mark)."""
    missing, nonfinite = [], []
    if command.out == "file":
        if not out.is_file():
            return [f"{out.name} was not written"], []
        return [], _csv_problems(out, unconverged)
    if not out.is_dir():
        return [f"--out {out.name} was not written"], []
    for name in command.files:
        if not (out / name).is_file():
            missing.append(f"{name} missing")
    for f in sorted(out.iterdir()):
        if f.suffix == ".csv":
            nonfinite += _csv_problems(f, unconverged)
        elif f.suffix == ".json":
            try:
                _strict_json(f.read_text(encoding="utf-8"))
            except ValueError as exc:
                nonfinite.append(f"{f.name}: not strict JSON ({exc})")
        elif f.suffix == ".png" and not f.read_bytes().startswith(PNG_SIGNATURE):
            missing.append(f"{f.name} is not a PNG")
    return missing, nonfinite


def _strings(obj) -> list[str]:
    if isinstance(obj, str):
        return [obj]
    if isinstance(obj, dict):
        return [t for k, v in obj.items() for t in [str(k), *_strings(v)]]
    if isinstance(obj, list):
        return [t for v in obj for t in _strings(v)]
    return []


def _leftovers(out: Path | None) -> list[str]:
    if out is None or not out.parent.exists():
        return []
    return [p.name for p in out.parent.glob(f".{out.name}.*")]


_MISSING = object()


def _at(data, path):
    for p in path:
        if isinstance(data, dict) and isinstance(p, str) and p in data:
            data = data[p]
        elif isinstance(data, list) and isinstance(p, int) and 0 <= p < len(data):
            data = data[p]
        else:
            return _MISSING
    return data


def _in_effect(m: Mutation, data: dict) -> bool:
    """Whether a mutation still shows in the final data (a later one may have undone it)."""
    if m.op in ("set", "unknown"):
        got = _at(data, m.path)
        return got is not _MISSING and same_document(got, m.value)
    if m.op == "delete" and isinstance(m.path[-1], str):
        return _at(data, m.path) is _MISSING and isinstance(_at(data, m.path[:-1]), dict)
    return False


def _key_named(line: str, path: tuple) -> bool:
    """The message names the mutated key: its dotted path (list positions counted from 0 or
    from 1), or a key under it, or, for a list element, the list."""
    def forms(p):
        for base in (0, 1):
            yield ".".join(str(x + base) if isinstance(x, int) else x for x in p)
    candidates = list(forms(path))
    if path and isinstance(path[-1], int):
        candidates += list(forms(path[:-1]))
    return any(re.search(rf"(?<![\w.-]){re.escape(c)}(?![\w-])", line) for c in candidates if c)


def classify(command: Command, raw: Raw, out: Path | None, case: Case | None = None) -> Outcome:
    problems: dict[str, list[str]] = {k: [] for k in FAILURES}
    rc, err_lines = raw.rc, raw.stderr.splitlines()
    if raw.error:
        problems["traceback"].append(raw.error.strip().splitlines()[-1])
    if "Traceback (most recent call last)" in raw.stderr:
        problems["traceback"].append("a traceback was printed on stderr")
    if raw.timed_out:
        problems["timeout"].append(f"no result after {command.timeout_s:g} s")
    left = _leftovers(out)
    if left:
        problems["half-written"].append(f"temporary output left beside --out: {left}")
    if rc == 0:
        if out is not None:
            missing, nonfinite = _output_problems(command, out)
            problems["half-written"] += missing
            problems["non-finite"] += nonfinite
        if command.stdout_json:
            try:
                nulls = _nulls(_strict_json(raw.stdout))
                if nulls:
                    problems["non-finite"].append(f"null (a non-finite number) in the printed JSON at {nulls[:3]}")
            except ValueError as exc:
                problems["non-finite"].append(f"stdout is not strict JSON ({exc})")
        elif _NAN_WORD.search(raw.stdout) and not (case is not None and _NAN_WORD.search(
                " ".join(_strings(case.data)))):          # not a title that says "nan"
            problems["non-finite"].append("'nan' in the printed result")
    elif rc == 2:
        if out is not None and out.exists():
            problems["half-written"].append("bad input wrote --out")
        if len(err_lines) != 1 or not raw.stderr.endswith("\n") or not err_lines[0].startswith("flexmotion: error: "):
            problems["bad-message"].append(
                f"bad input: stderr is not one 'flexmotion: error: ' line: {raw.stderr[:300]!r}")
        if raw.stdout:
            problems["bad-message"].append(f"bad input printed on stdout: {raw.stdout[:200]!r}")
    elif rc in (1, 3) and (rc == 1 or command.unconverged_ok):
        prefix = "flexmotion: solver failed: " if rc == 1 else "flexmotion: not converged: "
        status = [ln for ln in err_lines if ln.startswith(prefix)]
        other = [ln for ln in err_lines if not ln.startswith(prefix) and not ln.startswith("flexmotion: warning: ")]
        if len(status) != 1 or other:
            problems["bad-message"].append(
                f"exit {rc}: stderr is not one {prefix.strip()!r} line: {raw.stderr[:300]!r}")
        if out is not None and out.exists():
            missing, nonfinite = _output_problems(command, out, unconverged=rc == 3)
            problems["half-written"] += [f"exit {rc} left an incomplete --out: {m}" for m in missing]
            if rc == 3:
                problems["non-finite"] += nonfinite
        elif rc == 3 and out is not None:
            problems["half-written"].append("exit 3 (not converged) wrote no marked result")
    elif not (raw.error or raw.timed_out):
        problems["bad-exit"].append(f"exit status {rc!r}; stderr {raw.stderr[:200]!r}")
    if case is not None and rc is not None and not raw.error:
        data = case.data
        refused = [m for m in case.mutations if m.refused and (len(case.mutations) == 1 or _in_effect(m, data))]
        if refused and rc != 2:
            problems["accepted-bad"].append(f"exit {rc} for input the schema refuses: {refused[0]!r}")
        if rc == 2 and len(case.mutations) == 1 and refused and err_lines:
            m = refused[0]
            where = m.path[:-1] if m.op == "duplicate" or (m.op == "delete" and isinstance(m.path[-1], int)) else m.path
            if not _key_named(err_lines[0], where):
                problems["bad-message"].append(f"the message does not name {dotted(where)}: {err_lines[0][:300]!r}")
    kind = next((k for k in FAILURES if problems[k]), f"exit {rc}")
    flat = [f"{k}: {p}" for k in FAILURES for p in problems[k]]
    return Outcome(command.name, kind, rc, raw.stdout, raw.stderr, raw.error, raw.seconds, flat)


def run_case(command: Command | str, case: Case, options=None, *, workdir: Path | None = None,
             timeout_s: float | None = None, memory_bytes: int | None = 4 << 30, keep: bool = False,
             reraise=()):
    """Write the case's config, run the command on it in a fresh folder, judge the result.
    ``options``: extra options (default: the first of OPTIONS for the command). Returns
    (outcome, argv, config text)."""
    command = COMMANDS[command] if isinstance(command, str) else command
    if options is None:
        options = OPTIONS.get(command.name, [()])[0]
    work = Path(tempfile.mkdtemp(prefix="fm-fuzz-", dir=workdir))
    try:
        text = case.toml()
        config = work / "config.toml"
        config.write_text(text, encoding="utf-8")
        out = {"folder": work / "out", "file": work / "torques.csv", None: None}[command.out]
        torques = None
        if command.name == "arm simulate":
            torques = work / "tau.csv"
            torques.write_text(torque_csv(_n_joints(case.data)), encoding="utf-8")
        argv = command.argv(config, out, torques, options)
        raw = invoke(argv, timeout_s if timeout_s is not None else command.timeout_s, memory_bytes, reraise)
        outcome = classify(command, raw, out, case)
        return outcome, argv, text
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)


# --- documents for the writer's own test -----------------------------------------------------

_scalars = st.one_of(
    st.booleans(), st.integers(-(2**63), 2**63 - 1), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.datetimes(timezones=st.just(datetime.UTC)), st.dates())
_keys = st.text(max_size=8)


def _values(leaves):
    return st.one_of(leaves, st.lists(leaves, max_size=4), st.dictionaries(_keys, leaves, max_size=4))


toml_documents = st.dictionaries(_keys, st.recursive(_scalars, _values, max_leaves=12), max_size=6)
"""Nested dicts and lists (lists of tables among them) of TOML's scalar types."""


def same_document(a, b) -> bool:
    """Equality that counts nan as equal to nan."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_document(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_document(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b
