"""Errors of bad input that every layer raises or reports the same way (exit code 2, a 4xx)."""
from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ValidationError


class ParameterError(ValueError):
    """A parameter is out of its allowed range; the message names the field and the range."""


def describe_validation_error(model: type[BaseModel], err: ValidationError,
                              names: dict[str, str] | None = None) -> str:
    """One line per bad field: ``Model.field: allowed range (got value)``; a field in
    ``names`` is called by that name instead (e.g. the command-line flag that gave it)."""
    lines = []
    for e in err.errors():
        field = ".".join(str(p) for p in e["loc"]) or "(model)"
        top = str(e["loc"][0]) if e["loc"] else ""
        info = model.model_fields.get(top) if e["loc"] else None
        allowed = _allowed_range(info) if info is not None else ""
        got = e.get("input")
        msg = e["msg"].removeprefix("Value error, ")
        desc = f" [{info.description}]" if info is not None and info.description else ""
        where = names[top] if names and top in names else f"{model.__name__}.{field}"
        lines.append(f"{where}: {msg}{allowed} (got {got!r}){desc}")
    return "; ".join(lines)


def _allowed_range(info: Any) -> str:
    bounds = []
    for m in info.metadata:
        for name, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            value = getattr(m, name, None)
            if value is not None:
                bounds.append(f"{sym} {value}")
    return f"; allowed: {' and '.join(bounds)}, finite" if bounds else ""
