"""Typed TOML files: parse, validate with a pydantic model in strict mode (a string or a
boolean is not a number, a float is not an integer), and report every bad field."""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)
MAX_DEPTH = 64     # tables and arrays nested deeper are refused (the scenes need 4)
SHOWN_CHARS = 200  # a bad value is quoted up to this many characters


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
        raise error(f"{path}: not valid TOML: {shown(str(err))}") from None
    except RecursionError:  # tomllib recurses per level: 5·10⁴ nested arrays exhaust the stack
        raise error(f"{path}: tables or arrays nested too deep to read (more than "
                    f"{MAX_DEPTH} levels are refused)") from None
    where = _too_deep(raw)
    if where is not None:
        raise error(f"{path}: {shown(where)}: tables or arrays nested more than "
                    f"{MAX_DEPTH} levels deep") from None
    try:
        return model.model_validate(raw, strict=True)  # "0.12" and true are not numbers
    except ValidationError as err:
        raise error(f"{path}: " + validation_lines(err)) from None


def _too_deep(value, depth: int = 0, where: str = "") -> str | None:
    """The path of the first value nested more than :data:`MAX_DEPTH` deep, or None
    (iterative: a deep value must not exhaust the stack here either)."""
    stack = [(value, depth, where)]
    while stack:
        item, level, at = stack.pop()
        if level > MAX_DEPTH:
            return at
        if isinstance(item, dict):
            stack.extend((v, level + 1, f"{at}.{k}" if at else str(k)) for k, v in item.items())
        elif isinstance(item, list):
            stack.extend((v, level + 1, f"{at}[{i}]") for i, v in enumerate(item))
    return None


def shown(text: str, limit: int = SHOWN_CHARS) -> str:
    """``text`` cut to ``limit`` characters, saying how much was left out (a 20 MB bad
    string is not echoed in full)."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}… ({len(text) - limit} more characters)"


def validation_lines(err: ValidationError) -> str:
    """``field.path: message (got value)`` for each error, joined by '; '; a model's own
    check names its field in the message."""
    return "; ".join(_line(e) for e in err.errors())


def _line(e) -> str:
    """One error: the field's path, the message, the value given (not a whole table)."""
    where = ".".join(map(str, e["loc"]))
    message = e["msg"].removeprefix("Value error, ")
    got = "" if isinstance(e.get("input"), dict) else f" (got {shown(repr(e.get('input')))})"
    return f"{where}: {shown(message)}{got}" if where else f"{shown(message)}{got}"
