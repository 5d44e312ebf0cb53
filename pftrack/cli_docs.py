"""The CLI reference (``docs/cli.md``), generated from the argparse parser so it cannot drift.

Regenerate with ``python -m pftrack.cli_docs > docs/cli.md``; a test checks the file equals
:func:`render_cli_reference`.
"""

from __future__ import annotations

import argparse
import sys

WIDTH = 100  # help text width, fixed so the output does not depend on the terminal


def _fixed_width(cls):
    """The parser's own formatter class (so raw epilogs keep their lines) at a fixed width."""
    return lambda prog: cls(prog, width=WIDTH, max_help_position=32)


def _subparsers(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    for action in parser._actions:  # argparse has no public accessor for the subcommands
        if isinstance(action, argparse._SubParsersAction):
            return list(action.choices.items())
    return []


def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...]):
    yield path, parser
    for name, sub in _subparsers(parser):
        yield from _walk(sub, path + (name,))


def render_cli_reference() -> str:
    """Markdown text: every command's and subcommand's ``--help``, in the parser's order."""
    from .cli import build_parser

    parts = ["# Command-line reference\n",
             "Generated from the argument parser by `python -m pftrack.cli_docs > docs/cli.md`; "
             "do not edit by hand (a test compares this file with the generated text).\n",
             "Errors a user can cause (bad file, bad argument) print one line `pftrack: error: ...` "
             "and exit with status 2; `--debug` shows the traceback instead.\n"]
    for path, parser in _walk(build_parser(), ()):
        parser.formatter_class = _fixed_width(parser.formatter_class)
        title = " ".join(("pftrack",) + path)
        parts.append(f"## `{title}`\n")
        parts.append("```text\n" + parser.format_help().rstrip() + "\n```\n")
    return "\n".join(parts)


def main() -> int:
    sys.stdout.write(render_cli_reference())
    return 0


if __name__ == "__main__":
    sys.exit(main())
