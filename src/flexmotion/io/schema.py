"""Pieces shared by the configuration schemas: strict models, SI number types, reading TOML,
and turning a validation error into the one-line message the command line prints."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from .errors import InputError

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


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


def describe(err: dict) -> str:
    """One pydantic error as 'key.path: problem (got value)'."""
    loc = ".".join(str(p) for p in err["loc"])
    kind, msg = err["type"], err["msg"]
    if kind == "missing":
        return f"{loc}: required key is missing"
    if kind == "extra_forbidden":
        return f"{loc}: unknown key"
    got = err.get("input")
    shown = "" if isinstance(got, dict) else f" (got {got!r})"
    msg = msg.removeprefix("Value error, ")
    return f"{loc}: {msg}{shown}" if loc else f"{msg}{shown}"
