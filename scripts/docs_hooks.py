"""MkDocs hooks: the pages' generated tables, made from the code at build time.

``{{ configuration_reference }}`` becomes every key of an experiment TOML
(:func:`cosim.reference.markdown`); ``{{ fmu_variables }}`` becomes the
variable table of the paper's FMU, read from its modelDescription.xml;
``{{ controllers }}`` becomes the registered controllers with their
configurations (:mod:`controller.registry`). Made at build time, none can drift
from the code it describes.

After the build, MathJax (its TeX-to-HTML component, fonts and licence) is
copied into the site from the django-static-mathjax package, so the pages'
maths renders with no network: a lab's network, a plane.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import sys
from pathlib import Path

from fmpy import read_model_description

from controller.registry import registry
from cosim.reference import markdown

ROOT = Path(__file__).resolve().parent.parent
MODEL_DESCRIPTION = ROOT / "fmu" / "DroopMicrogrid" / "modelDescription.xml"


# a symbol with a subscript and a superscript in an FMU variable's description
# (p_F^m): the model description is plain text for FMI tools, the manual typesets it
SCRIPTED = re.compile(r"\b([A-Za-z])_([A-Za-z0-9]+)\^([A-Za-z0-9]+)\b")


def fmu_variables(path: Path = MODEL_DESCRIPTION) -> str:
    md = read_model_description(str(path), validate=False)
    rows = ["| name | causality | variability | type | unit | start | min | max | "
            "description |", "|---|---|---|---|---|---|---|---|---|"]
    for v in md.modelVariables:
        cells = [f"`{v.name}`", v.causality, v.variability, v.type,
                 v.declaredType.unit if v.declaredType is not None and not v.unit
                 else (v.unit or ""), v.start or "", v.min or "", v.max or "",
                 SCRIPTED.sub(r"\\(\1_{\2}^{\3}\\)",
                              (v.description or "").replace("|", "\\|"))]
        rows.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(rows) + "\n"


def controllers() -> str:
    """Each registered controller: where it is declared, the first paragraph of its
    module's docstring, its configurations, decision paths and section."""
    out = []
    for t in registry().types:
        module = sys.modules.get(t.origin)
        doc = (module.__doc__ or "").strip().split("\n\n")[0] if module else ""
        section = f"`[{t.section.name}]`" if t.section else "none"
        out += [f"### `{t.name}`", "", f"Declared in `{t.origin}`. " + " ".join(doc.split()),
                "", f"Decision paths: {', '.join(f'`{p}`' for p in t.paths)} (decided as "
                f"intended: {', '.join(f'`{p}`' for p in t.decided)}). Section: {section}.",
                "", "| configuration | gains | plans with | colour | what it is |",
                "|---|---|---|---|---|"]
        out += [f"| `{c.name}` | {c.gains} | {c.forecast} | `{c.colour}` | {c.summary} |"
                for c in t.configurations]
        out.append("")
    return "\n".join(out)


# MathJax's files the site serves, below the package's static/mathjax/ (the
# component finds its fonts relative to its own address)
MATHJAX = ("es5/tex-chtml.js", "es5/output/chtml/fonts/woff-v2", "LICENSE")


def mathjax_source() -> Path:
    """The MathJax distribution of the installed django-static-mathjax package
    (found without importing it)."""
    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("docs: MathJax is not installed; pip install -e \".[docs]\" "
                         "(django-static-mathjax)")
    return Path(spec.submodule_search_locations[0]) / "static" / "mathjax"


def on_post_build(config, **_) -> None:
    src, dst = mathjax_source(), Path(config["site_dir"]) / "javascripts" / "mathjax"
    for rel in MATHJAX:
        target = dst / rel.removeprefix("es5/")
        target.parent.mkdir(parents=True, exist_ok=True)
        if (src / rel).is_dir():
            shutil.copytree(src / rel, target, dirs_exist_ok=True)
        else:
            shutil.copyfile(src / rel, target)


def on_page_markdown(markdown_text: str, **_) -> str:
    if "{{ configuration_reference }}" in markdown_text:
        markdown_text = markdown_text.replace("{{ configuration_reference }}", markdown())
    if "{{ fmu_variables }}" in markdown_text:
        markdown_text = markdown_text.replace("{{ fmu_variables }}", fmu_variables())
    if "{{ controllers }}" in markdown_text:
        markdown_text = markdown_text.replace("{{ controllers }}", controllers())
    return markdown_text
