"""Pieces shared by the configuration schemas: strict models, SI number types, reading TOML,
and turning a validation error into the one-line message the command line prints."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field
from pydantic_core import PydanticUndefined

from .errors import InputError

__all__ = ["Positive", "NonNegative", "Finite", "MASS_RATIO", "bounded", "quantity", "in_range", "Strict",
           "read_text", "read_toml", "describe"]

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


# Physical ranges. Every number the schemas accept must compute (or be refused with a message
# naming it), so each physical quantity has a range: generous, orders of magnitude beyond any
# machine of the kind (a chip mounter's beam is about 1 m long; 1e300 m is not a gantry), so
# that nothing an engineer would type is refused, and narrow enough that the computations stay
# inside double precision. The range is part of the field's description, with its unit.

# A structure may carry at most this many times its own mass (a gantry's head, an arm's hubs
# and tips): beyond it a point mass hangs on a massless spring, and the finite-element modes
# lose their digits (the fundamental's error grows as about eps times the ratio: 2e-6 at 1e12,
# 2 % at 1e15 for a head on its beam, against the exact solution).
MASS_RATIO = 1e6


def _limits(lo: float, hi: float, lo_open: bool) -> dict:
    return {"gt" if lo_open else "ge": lo, "le": hi, "allow_inf_nan": False}


def _interval(lo: float, hi: float, lo_open: bool, unit: str) -> str:
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")


def bounded(lo: float, hi: float, *, lo_open: bool = False) -> Any:
    """The type of a finite number in [lo, hi] (in (lo, hi] with ``lo_open``), for the entries
    of a list; :func:`quantity` is the same for a field, with its description."""
    return Annotated[float, Field(**_limits(lo, hi, lo_open))]


def quantity(description: str, unit: str, lo: float, hi: float, default: Any = PydanticUndefined, *,
             lo_open: bool = False) -> Any:
    """A field holding a finite number in [lo, hi] (in (lo, hi] with ``lo_open``) in ``unit``
    ("" for a pure number); its description states the meaning, the unit and the range, e.g.
    "X-beam length [m], range [0.001, 1000] m"."""
    text = f"{description} [{unit}]" if unit else description
    return Field(default, description=f"{text}, range {_interval(lo, hi, lo_open, unit)}",
                 **_limits(lo, hi, lo_open))


def in_range(description: str, unit: str, lo: float, hi: float, *, lo_open: bool = False) -> str:
    """A description stating the range of every entry of a list field (see :func:`bounded`)."""
    text = f"{description} [{unit}]" if unit else description
    return f"{text}, each in {_interval(lo, hi, lo_open, unit)}"


class Strict(BaseModel):
    """Unknown keys are errors; no string-to-number coercion; immutable."""
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def read_text(path: str | Path) -> str:
    """A UTF-8 text file (a byte-order mark allowed), or an InputError naming it."""
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read file ({getattr(exc, 'strerror', None) or exc})") from None


def read_toml(path: str | Path) -> dict:
    try:
        return tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None


_BOUNDS = {"greater_than": ("gt", "greater than"), "greater_than_equal": ("ge", "greater than or equal to"),
           "less_than": ("lt", "less than"), "less_than_equal": ("le", "less than or equal to")}


def describe(err: dict, data: Any = None) -> str:
    """One pydantic error as 'key.path: problem (got value)'. List entries are counted from 1,
    as a person counts them ("links.2.area" is the second link's area); given the validated
    ``data``, an index into a single number where a list is accepted (``_as_list``) is left
    out ("ocp.position_weight", not "ocp.position_weight.0")."""
    loc = ".".join(_location(err["loc"], data))
    kind, msg = err["type"], err["msg"]
    if kind == "missing":
        return f"{loc}: required key is missing"
    if kind == "extra_forbidden":
        return f"{loc}: unknown key"
    got = err.get("input")
    shown = "" if isinstance(got, dict) else f" (got {got!r})"
    msg = msg.removeprefix("Value error, ")
    if kind in _BOUNDS:                   # pydantic writes 1e-10 as 0.0000000001
        ctx_key, words = _BOUNDS[kind]
        msg = f"Input should be {words} {err['ctx'][ctx_key]:g}"
    return f"{loc}: {msg}{shown}" if loc else f"{msg}{shown}"


_UNKNOWN = object()   # a part of the location that is not in the data (a union's tag)


def _location(loc: tuple, data: Any) -> list[str]:
    """The parts of a pydantic location as the user names them (see :func:`describe`)."""
    parts, node = [], _UNKNOWN if data is None else data
    for p in loc:
        if isinstance(p, int):
            if node is not _UNKNOWN and not isinstance(node, list):
                continue                      # a single value given where a list is accepted
            node = node[p] if isinstance(node, list) and p < len(node) else _UNKNOWN
            parts.append(str(p + 1))
        else:
            node = node[p] if isinstance(node, dict) and p in node else _UNKNOWN
            parts.append(str(p))
    return parts
