"""Every command's help: each flag explained with its default, no source markup, no source
paths (a wheel install has no source tree), and ``grainheat --version``."""
import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

from grainheat.clients.cli import build_parser

# flags whose help is still to be written in a module another change holds (clients/studies);
# remove an entry when its help is there: the test then checks it like every other flag
PENDING: set[tuple[str, str]] = set()  # (command, flag) pairs waiting for their help
# Sphinx/RST roles and literals, and paths into the source tree
MARKUP = re.compile(r"``|:(class|func|mod|data|meth|attr):|\.\. \w+::")
SOURCE_PATH = re.compile(r"\b(services|clients|db)/[\w/]*\.py\b")


def _parsers(parser=None, path=("grainheat",)):
    """(command path, parser) of the top parser and every subcommand below it."""
    parser = parser or build_parser()
    yield " ".join(path), parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


COMMANDS = dict(_parsers())


def test_the_walk_reaches_every_command():
    for command in ("grainheat rve", "grainheat homogenize", "grainheat fvm run",
                    "grainheat scene bed-map", "grainheat serve", "grainheat worker",
                    "grainheat db check", "grainheat bench serve", "grainheat validate"):
        assert command in COMMANDS


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_flag_has_help(command):
    parser = COMMANDS[command]
    missing = [a.option_strings[0] if a.option_strings else a.dest for a in parser._actions
               if not isinstance(a, argparse._SubParsersAction | argparse._HelpAction)
               and a.help in (None, "", argparse.SUPPRESS)
               and (command, a.option_strings[0] if a.option_strings else a.dest)
               not in PENDING]
    assert not missing, f"{command}: no help for {missing}"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_shows_defaults_without_markup_or_source_paths(command):
    parser = COMMANDS[command]
    text = parser.format_help()
    assert not MARKUP.search(text), f"{command} --help has markup: {MARKUP.search(text)[0]}"
    assert not SOURCE_PATH.search(text), (f"{command} --help points into the source tree: "
                                          f"{SOURCE_PATH.search(text)[0]}")
    assert "(default: None)" not in text
    for action in parser._actions:  # a flag with a value to show shows it
        if (action.option_strings and action.default is not None and action.default is not False
                and action.default != argparse.SUPPRESS
                and action.help and (command, action.option_strings[0]) not in PENDING):
            shown = parser._get_formatter()._expand_help(action)
            assert "default" in shown.lower(), f"{command} {action.option_strings[0]}: {shown}"


def test_rve_help_states_seed_and_ratio_defaults():
    text = COMMANDS["grainheat rve"].format_help()
    assert re.search(r"horizontal only\s+\(default:\s+1\.0\)", text)


def test_serve_help_is_plain_text():
    text = COMMANDS["grainheat serve"].format_help()
    assert "GRAINHEAT_API_TOKEN" in text and "``" not in text and ":class:" not in text


def test_version():
    out = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "--version"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    assert re.fullmatch(r"grainheat \d+\.\d+\.\d+\S*\n", out.stdout)


def test_the_readme_command_table_lists_every_command():
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith("| `grainheat ")]
    leaves = [name for name, parser in COMMANDS.items() if name != "grainheat" and not any(
        isinstance(a, argparse._SubParsersAction) for a in parser._actions)]
    missing = [name for name in leaves
               if not any(re.match(rf"\| `{re.escape(name)}( |`)", row) for row in rows)]
    assert not missing, f"README.md's command table lacks {missing}"
