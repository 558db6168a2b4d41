"""Figures: every one is written by cosim.analyses.plots.save_as, at its resolution.

A style context's ``savefig.dpi`` no longer applies once the context has closed,
and most figures are saved after theirs: a figure saved any other way came out
at matplotlib's default 100 dpi. So the source holds one ``savefig`` call, and a
figure written by it is as wide as its size in inches times ``DPI``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from project import PACKAGES  # noqa: E402

from cosim.analyses import plots  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def test_savefig_is_called_in_one_place():
    calls = []
    for folder in (*PACKAGES, "scripts", "benchmarks"):
        for path in sorted((REPO / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                        and node.func.attr == "savefig"):
                    calls.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert calls == ["cosim/analyses/plots.py:" + calls[0].split(":")[1]] and len(calls) == 1, (
        calls)


def column_figure():
    """A figure made as the run and study figures are: 3.5 in wide, in the style's
    context, saved after it has closed."""
    with plt.rc_context(plots.STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 4.0), sharex=True)
        for ax in axes:
            ax.plot([0, 24], [0, 1], label="$p_{PV}$")
            ax.set_ylabel("power (pu)")
            ax.legend()
        axes[-1].set_xlabel("time (h)")
        fig.tight_layout()
    return fig


def test_a_figure_saved_after_its_style_closed_is_at_full_resolution(tmp_path):
    png, pdf = plots.save(column_figure(), tmp_path / "fig3")
    assert pdf.stat().st_size > 0 and png.suffix == ".png"
    height, width = mpimg.imread(png).shape[:2]
    # bbox "tight" trims the margins: at least 90 % of 3.5 in
    assert width >= 1500 and width >= 0.9 * 3.5 * plots.DPI, (width, height)
    assert not plt.get_fignums()  # closed


def test_a_figure_saved_to_a_named_file_is_at_full_resolution(tmp_path):
    (path,) = plots.save_as(column_figure(), tmp_path / "one.png")
    assert mpimg.imread(path).shape[1] >= 1500


@pytest.mark.parametrize("png", sorted((REPO / "docs" / "figures").glob("*.png")),
                         ids=lambda p: p.name)
def test_every_figure_of_the_manual_is_at_full_resolution(png):
    """What a reader sees: each figure the manual shows is at least 1500 px wide
    (read from the PNG's header)."""
    from PIL import Image

    with Image.open(png) as im:
        assert im.size[0] >= 1500, im.size
