"""Typed TOML files: parse, validate with a pydantic model in strict mode (a string or a
boolean is not a number, a float is not an integer), and report every bad field."""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


def load_toml_model(path: Path, model: type[M], error: type[Exception]) -> M:
    """``model(**toml)``; a missing file, bad TOML or bad field raises ``error`` naming it."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: a folder, not a TOML file") from None
    except OSError as err:
        raise error(f"{path}: cannot read it ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise error(f"{path}: not a UTF-8 text file (byte {err.start})") from None
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: not valid TOML: {err}") from None
    try:
        return model.model_validate(raw, strict=True)  # "0.12" and true are not numbers
    except ValidationError as err:
        raise error(f"{path}: " + validation_lines(err)) from None


def validation_lines(err: ValidationError) -> str:
    """``field.path: message (got value)`` for each error, joined by '; '; a model's own
    check names its field in the message."""
    return "; ".join(_line(e) for e in err.errors())


def _line(e) -> str:
    """One error: the field's path, the message, the value given (not a whole table)."""
    where = ".".join(map(str, e["loc"]))
    message = e["msg"].removeprefix("Value error, ")
    got = "" if isinstance(e.get("input"), dict) else f" (got {e.get('input')!r})"
    return f"{where}: {message}{got}" if where else f"{message}{got}"
