"""A griffe extension for the API reference: the docstrings' Sphinx roles as links.

The code's docstrings name objects as Sphinx does (``:class:`~plant.FMUPlant```,
``:func:`cosim.config.sections```) and write placeholders such as
``delta_<name>``. Markdown shows the first as raw text and swallows the second
as an HTML tag. Before mkdocstrings renders a docstring, this turns a role into
a cross-reference when its target is on the API page (``docs/api.md``'s
``:::`` lines) and into code otherwise, and escapes ``<...>`` outside code.
"""

from __future__ import annotations

import re
from pathlib import Path

from griffe import Extension

API_PAGE = Path(__file__).resolve().parent.parent / "docs" / "api.md"
ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|obj|exc|paper):`(~?)([^`]+)`")
# a code span (`x` or ``x``) or a fenced block: left as written
CODE = re.compile(r"(```.*?```|``.+?``|`[^`\n]+`)", re.S)
ANGLE = re.compile(r"<([A-Za-z_][\w ,.-]*)>")


def documented(page: Path = API_PAGE) -> set[str]:
    """The objects the API page renders (its ``::: path`` lines)."""
    return {m.group(1) for m in re.finditer(r"^::: *([\w.]+)", page.read_text(), re.M)}


def convert(text: str, targets: set[str]) -> str:
    """``text`` with its roles as links or code and its placeholders escaped."""
    def role(m: re.Match) -> str:
        short, path = m.group(1), m.group(2).strip()
        label = path.rsplit(".", 1)[-1] if short else path
        return f"[`{label}`][{path}]" if path in targets else f"`{label}`"

    parts = CODE.split(ROLE.sub(role, text))
    for i in range(0, len(parts), 2):  # the text between code spans
        parts[i] = ANGLE.sub(r"&lt;\1&gt;", parts[i])
    return "".join(parts)


class SphinxRoles(Extension):
    """Rewrites every docstring as :func:`convert` says."""

    def __init__(self) -> None:
        super().__init__()
        self.targets = documented()

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value, self.targets)
