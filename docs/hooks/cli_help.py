"""MkDocs hook: the command-line page shows the ``--help`` of every ``hylos`` command, taken
from the parser at build time (so the page cannot drift from the code)."""

from __future__ import annotations

import argparse
import os

MARKER = "<!-- hylos-cli-help -->"


def _commands(parser: argparse.ArgumentParser, prefix: str):
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, f"{prefix} {name}")


def cli_reference() -> str:
    from hylos.cli.main import build_parser

    os.environ["COLUMNS"] = "100"  # argparse wraps help text to the terminal width
    parts = []
    for name, parser in _commands(build_parser(), "hylos"):
        parts.append(f"## `{name}`\n\n```text\n{parser.format_help().rstrip()}\n```\n")
    return "\n".join(parts)


def on_page_markdown(markdown, page, config, files):
    if MARKER in markdown:
        return markdown.replace(MARKER, cli_reference())
    return markdown
