"""MkDocs hooks: the pages' generated tables, made from the code at build time.

``{{ configuration_reference }}`` becomes every key of an experiment TOML
(:func:`cosim.reference.markdown`); ``{{ fmu_variables }}`` becomes the
variable table of the paper's FMU, read from its modelDescription.xml. Made at
build time, neither can drift from the code it describes.
"""

from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

from cosim.reference import markdown

ROOT = Path(__file__).resolve().parent.parent
MODEL_DESCRIPTION = ROOT / "fmu" / "DroopMicrogrid" / "modelDescription.xml"


def fmu_variables(path: Path = MODEL_DESCRIPTION) -> str:
    md = read_model_description(str(path), validate=False)
    rows = ["| name | causality | variability | type | unit | start | min | max | "
            "description |", "|---|---|---|---|---|---|---|---|---|"]
    for v in md.modelVariables:
        cells = [f"`{v.name}`", v.causality, v.variability, v.type,
                 v.declaredType.unit if v.declaredType is not None and not v.unit
                 else (v.unit or ""), v.start or "", v.min or "", v.max or "",
                 (v.description or "").replace("|", "\\|")]
        rows.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(rows) + "\n"


def on_page_markdown(markdown_text: str, **_) -> str:
    if "{{ configuration_reference }}" in markdown_text:
        markdown_text = markdown_text.replace("{{ configuration_reference }}", markdown())
    if "{{ fmu_variables }}" in markdown_text:
        markdown_text = markdown_text.replace("{{ fmu_variables }}", fmu_variables())
    return markdown_text
