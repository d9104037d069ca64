"""What ``auvplan COMMAND --help`` shows: click-style metavars, rounded defaults, option groups; and choice suggestions.

Typer's plain help (the CLI keeps it: rich's help panels import markdown-it) writes ``{out_dir}``, ``<list[Path]>`` and
``[default: 0.16666666666666666]``, and ignores ``rich_help_panel``. :class:`HelpCommand` writes ``OUT_DIR``, ``PATH``,
``[default: 0.1667]`` and one section per ``rich_help_panel``. Light on purpose: a help screen imports typer alone.
"""

from __future__ import annotations

import re

from typer.core import TyperCommand

# typer's type labels (the part inside <…>) → click's metavars
_METAVARS = {"path": "PATH", "file": "FILE", "directory": "DIR", "int": "INTEGER", "int range": "INTEGER", "float": "FLOAT",
             "float range": "FLOAT", "str": "TEXT", "Path": "PATH", "bool": "BOOLEAN"}
_LONG_FLOAT = re.compile(r"(?<=default: )(-?\d+\.\d{5,}(?:e[-+]?\d+)?)")


def metavar(label: str) -> str:
    """Click's metavar of one of typer's type labels: ``path`` → ``PATH``, ``list[Path]`` → ``PATH``, ``a|b`` → ``[a|b]``."""
    inner = label[5:-1] if label.startswith("list[") and label.endswith("]") else label
    if inner in _METAVARS:
        return _METAVARS[inner]
    return f"[{inner}]" if "|" in inner else inner.upper()


def rounded_defaults(text: str) -> str:
    """``[default: 0.16666666666666666]`` as ``[default: 0.1667]`` (4 significant digits; shorter numbers as they are)."""
    return _LONG_FLOAT.sub(lambda m: f"{float(m[1]):.4g}", text)


class HelpCommand(TyperCommand):
    """A typer command whose help names arguments and option values as click does and groups options by ``rich_help_panel``."""

    def collect_usage_pieces(self, ctx) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if param.param_type_name == "argument":
                name = _argument_name(param)
                pieces.append(name if param.required else f"[{name}]")
        return pieces

    def format_options(self, ctx, formatter) -> None:
        arguments, sections = [], {}
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            name, text = record
            if param.param_type_name == "argument":
                arguments.append((_argument_name(param), rounded_defaults(text)))
                continue
            if " <" in name and name.endswith(">"):
                opts, label = name.rsplit(" <", 1)
                name = f"{opts} {metavar(label[:-1])}"
            sections.setdefault(getattr(param, "rich_help_panel", None) or "Options", []).append((name, rounded_defaults(text)))
        if arguments:
            with formatter.section("Arguments"):
                formatter.write_dl(arguments)
        for title in ["Options", *(t for t in sections if t != "Options")]:
            if title in sections:
                with formatter.section(title):
                    formatter.write_dl(sections[title])


def examples(*lines: str) -> str:
    """An epilog of example command lines, each kept on its own line (click's ``\\b``)."""
    return "\b\nExamples:\n" + "\n".join(f"  {line}" for line in lines)


def _argument_name(param) -> str:
    return param.name.upper() + ("..." if param.nargs != 1 else "")


def suggestion(message: str, param) -> str:
    """``message`` of a refused choice with ``"did you mean 'greedy'?"`` when a choice of ``param`` is close to the value given."""
    import difflib

    given = re.search(r"'([^']*)' is not one of", message)
    descriptor = getattr(param, "type_descriptor", None)
    choices = [str(getattr(c, "value", c)) for c in (getattr(descriptor, "choices", None) or ())]
    message = message.replace("Value error, ", "")
    if given is None or not choices:
        return message
    close = difflib.get_close_matches(given[1], choices, n=1)
    return f"{message.rstrip('.')}; did you mean '{close[0]}'?" if close else message
