"""A griffe extension for the docs site: the toolkit's reST docstrings read as Markdown.

The docstrings are written for ``help()`` and Sphinx: ``:param x:`` fields (which
mkdocstrings' "sphinx" style parses), inline roles such as ``:class:`~hprnnpb.PB```, double
backticks, ``::`` literal blocks and reST simple tables. Before mkdocstrings renders a
docstring, this turns the roles and double backticks into inline code, literal blocks into
fenced code and simple tables into Markdown tables. It changes nothing in the code.
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

from griffe import Extension

_ROLE = re.compile(r":(?:py:)?(?:func|meth|class|mod|attr|data|obj|exc|const):`~?([^`]+)`")
_RULE = re.compile(r"^(\s*)(=+)(\s+=+)+\s*$")


def _roles(text: str) -> str:
    text = _ROLE.sub(lambda m: f"`{m.group(1)}`", text)
    return re.sub(r"``([^`]+)``", r"`\1`", text)


def _table(lines: list[str], start: int) -> tuple[list[str], int]:
    """A reST simple table from ``lines[start]`` (its first rule) -> Markdown rows."""
    indent = _RULE.match(lines[start]).group(1)  # type: ignore[union-attr]
    rule = lines[start]
    spans = [(m.start(), m.end()) for m in re.finditer(r"=+", rule)]
    rows: list[list[str]] = []
    i, rules = start, 0
    while i < len(lines) and rules < 3:
        line = lines[i]
        if _RULE.match(line):
            rules += 1
            i += 1
            continue
        if not line.strip():
            i += 1
            continue
        cells = []
        for k, (a, _) in enumerate(spans):
            b = spans[k + 1][0] if k + 1 < len(spans) else len(line)
            cells.append(line[a:b].strip())
        if rows and not cells[0] and len(rows) > 1:  # a continuation line
            rows[-1] = [f"{x} {y}".strip() for x, y in zip(rows[-1], cells, strict=True)]
        else:
            rows.append(cells)
        i += 1
    if not rows:
        return [], i
    out = [
        indent + "| " + " | ".join(rows[0]) + " |",
        indent + "|" + "---|" * len(rows[0]),
    ]
    out += [indent + "| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows[1:]]
    return ["", *out, ""], i


def convert(text: str) -> str:
    """reST docstring text -> Markdown (roles, literal blocks, simple tables)."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if _RULE.match(line):
            rows, i = _table(lines, i)
            out += [_roles(r) for r in rows]
            continue
        if line.rstrip().endswith("::") and not line.strip().startswith(">>>"):
            head = line.rstrip()[:-2].rstrip()
            out.append(_roles(head + (":" if head and not head.endswith(":") else "")))
            i += 1
            block = []
            base = len(line) - len(line.lstrip())
            while i < len(lines) and (
                not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > base
            ):
                block.append(lines[i])
                i += 1
            body = [b for b in block]
            while body and not body[-1].strip():
                body.pop()
            strip = min((len(b) - len(b.lstrip()) for b in body if b.strip()), default=0)
            out += [
                "",
                " " * base + "```",
                *[" " * base + b[strip:] for b in body if b.strip() or True],
                " " * base + "```",
                "",
            ]
            continue
        if line.strip().startswith(">>>"):  # a doctest: fenced as a console session
            indent = line[: len(line) - len(line.lstrip())]
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i][len(indent) :] if lines[i].startswith(indent) else lines[i])
                i += 1
            out += ["", indent + "```pycon", *[indent + b for b in block], indent + "```", ""]
            continue
        out.append(_roles(line))
        i += 1
    return "\n".join(out)


class RstDocstrings(Extension):
    """Convert every docstring as griffe loads it (see the module docstring)."""

    def on_instance(self, *, obj: Any, **kwargs: Any) -> None:
        if obj.docstring is None:
            return
        text = obj.docstring.value
        if "{arguments}" in text:  # completed at import time (the env's manual): run it
            text = inspect.getdoc(_runtime(obj.path)) or text
        obj.docstring.value = convert(text)


def _runtime(path: str) -> Any:
    """The live object at a dotted ``path`` (module, then attributes)."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            value = getattr(value, name)
        return value
    raise ImportError(path)
