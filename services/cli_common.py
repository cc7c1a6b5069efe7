"""CLI helpers every layer's ``cli.py`` shares (a leaf: it imports only the contracts)."""
from __future__ import annotations

import argparse
import sys
from importlib import metadata
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from .contracts.errors import ParameterError, describe_validation_error

M = TypeVar("M", bound=BaseModel)


def jsonable(value):
    """``json.dumps`` default: numpy arrays and scalars as lists and numbers."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value)}")


MESSAGE_CHARS = 2000  # the dispatcher prints at most this much of an error message


def brief(text: str, limit: int = MESSAGE_CHARS) -> str:
    """``text`` cut to ``limit`` characters, saying how much was left out: a message that
    quotes a 20 MB bad value is not printed in full."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}… ({len(text) - limit} more characters)"


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every flag's help ends with its default, unless the help states it already or there
    is none to show (``None``, a switch that is off); descriptions keep their line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if ("default" in text.lower() or default is None or default is False
                or default == argparse.SUPPRESS
                or (not action.option_strings and action.nargs not in ("?", "*"))):
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` with :class:`HelpFormatter`; subcommands made by
    ``add_subparsers`` are of this class too, so every command shows its defaults."""

    def __init__(self, *args, formatter_class=HelpFormatter, **kwargs):
        if formatter_class is argparse.ArgumentDefaultsHelpFormatter:  # ours refines it
            formatter_class = HelpFormatter
        super().__init__(*args, formatter_class=formatter_class, **kwargs)


def version() -> str:
    """The installed distribution's version (``grainheat --version``)."""
    try:
        return metadata.version("grainheat")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def add_json_flag(parser: argparse.ArgumentParser,
                  text: str = "print one JSON object on stdout and nothing else") -> None:
    """``--json``: print one JSON object on stdout and nothing else (DESIGN, Contracts);
    ``text`` says when, for a command that runs until stopped."""
    parser.add_argument("--json", action="store_true", help=text)


class Report(dict):
    """A command's result that also sets the exit code (e.g. 1 when a check found
    problems); the dispatcher prints it as any result, then exits with ``exit_code``."""

    def __init__(self, data: dict, exit_code: int = 0):
        super().__init__(data)
        self.exit_code = exit_code


def check_out_folder(path, flag: str = "--out") -> None:
    """A folder to write into must be a folder or not exist yet, and the nearest of its
    parents that exists must be a folder too: refused before any work."""
    if path is None:
        return
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag}: {path} is a file, not a folder")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag}: {parent} is a file, not a folder")
            break


def check_out_file(path, flag: str = "--out") -> None:
    """A file to write must not be a folder, and its folder must not be a file."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag}: {path} is a folder, not a file")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{flag}: {parent} is a file, not a folder")
            break


def from_flags(model: type[M], flags: dict[str, str], **values) -> M:
    """``model(**values)``, a bad value refused as :class:`ParameterError` naming the command
    line flag that gave it (``flags``: field name -> flag) and its allowed range."""
    try:
        return model(**values)
    except ValidationError as err:
        raise ParameterError(describe_validation_error(model, err, flags)) from None


def check_limit(value: float, limit: float, what: str, flag: str) -> None:
    """Refuse ``value`` above ``limit`` before anything is allocated (bad input, exit 2)."""
    if value > limit:
        raise ValueError(f"{what}: {value:g} is more than the limit {limit:g} "
                         f"(raise {flag} if you mean it)")


class _NoBar:
    """What :func:`progress_bar` gives when stderr is no terminal: a bar that draws nothing."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, n: float = 1) -> None:
        return None

    def close(self) -> None:
        return None


def progress_bar(**options):
    """A tqdm bar on stderr when it is a terminal; otherwise nothing is drawn and tqdm is
    not even imported (its import costs ~0.1-0.3 s of a short command's run)."""
    if not sys.stderr.isatty():
        return _NoBar()
    from tqdm import tqdm  # noqa: PLC0415 (start-up: ~0.05-0.3 s, only for a terminal)

    return tqdm(**options)
