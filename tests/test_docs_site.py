"""The manual as a reader gets it: the built site, and the code names it cites.

The site is built as the test command builds it (``mkdocs build --strict``) into a
scratch folder. Its pages load no script from another host (MathJax is served by
the site itself, so the maths renders offline), and no Sphinx role is left raw.
Every file path and every dotted name of droopmpc's packages that a page of
``docs/`` or the README cites in code exists.
"""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest
from project import PACKAGES

REPO = Path(__file__).resolve().parent.parent
PAGES = sorted([*(REPO / "docs").rglob("*.md"), REPO / "README.md"])


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                          str(out)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


def text_of(html: str) -> str:
    html = re.sub(r"<(script|style)\b.*?</\1>", " ", html, flags=re.S)
    return re.sub(r"<[^>]+>", " ", html)


def test_no_page_loads_a_script_or_style_from_another_host(site):
    pages = sorted(site.rglob("*.html"))
    assert len(pages) > 20
    for page in pages:
        html = page.read_text()
        remote = re.findall(r'<(?:script|link)\b[^>]*(?:src|href)="(https?:)?//[^"]*"', html)
        assert not remote, page
    js = site / "javascripts" / "mathjax"
    assert (js / "tex-chtml.js").stat().st_size > 500_000
    assert any((js / "output" / "chtml" / "fonts" / "woff-v2").glob("MathJax_Main-Regular.*"))
    html = (site / "controller" / "index.html").read_text()
    assert 'src="../javascripts/mathjax/tex-chtml.js"' in html
    assert html.count('class="arithmatex"') > 20  # the maths MathJax typesets


def test_no_sphinx_role_is_left_raw(site):
    raw = {}
    for page in sorted(site.rglob("*.html")):
        found = re.findall(r":(?:func|class|meth|mod|data|attr|paper):`?", text_of(
            page.read_text()))
        if found:
            raw[str(page.relative_to(site))] = len(found)
    assert not raw


def cited(page: Path) -> tuple[set[str], set[str]]:
    """(file paths, dotted names of our packages) a page writes in code."""
    spans = re.findall(r"`([^`\n]+)`", page.read_text())
    files = {s for s in spans if re.fullmatch(r"[\w.-]+(/[\w.-]+)+\.(py|c|h|toml|md|yml)", s)
             and not s.startswith(("build/", "results/", "my"))}
    names = {s for s in spans if re.fullmatch(rf"({'|'.join(PACKAGES)})(\.\w+)+", s)
             and not re.search(r"\.(gz|csv|json|md|png|pdf|toml|py)$", s)}
    return files, names


def resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_file_and_name_a_page_cites_exists(page):
    files, names = cited(page)
    # a path is from the repository's root, or from a package's or fmu/'s folder
    missing = sorted(f for f in files if not any((REPO / root / f).exists() for root in (
        ".", *PACKAGES, "fmu")))
    unknown = sorted(n for n in names if not resolves(n))
    assert not missing and not unknown, (missing, unknown)


# constants the pages name that are not droopmpc's: CMake's options of fmu/, the
# dynamic loader's flags, the licence file, a unit's generated parameter name
NOT_OURS = {"MODEL", "SOLVER", "RTLD_GLOBAL", "RTLD_NOW", "LICENSE", "X_F2",
            "W_SF"}  # SunSpec's name of a register (docs/bench.md)


def test_every_constant_a_page_names_is_defined():
    sources = "\n".join(p.read_text() for root in (*PACKAGES, "fmu", "scripts", "benchmarks")
                        for p in (REPO / root).rglob("*") if p.suffix in (".py", ".c", ".h",
                                                                          ".in", ".xml"))
    defined = {n.strip() for names in re.findall(
        r"^\s*([A-Z][A-Z0-9_]*(?:\s*,\s*[A-Z][A-Z0-9_]*)*)\s*(?::[^=\n]*)?=", sources, re.M)
        for n in names.split(",")}
    defined |= set(re.findall(r'name="([A-Za-z][A-Za-z0-9_]*)"', sources))  # FMU variables
    defined |= set(re.findall(r"#define ([A-Z][A-Z0-9_]+)", sources))
    unknown = {}
    for page in PAGES:
        names = set(re.findall(r"`([A-Z][A-Z0-9_]{3,})`", page.read_text())) - NOT_OURS
        if names - defined:
            unknown[str(page.relative_to(REPO))] = sorted(names - defined)
    assert not unknown


def prose_of(html: str) -> str:
    """A page's text without its code, its typeset maths and the API reference's
    signatures: what a reader reads as prose."""
    html = re.sub(r"<(script|style|pre|code)\b.*?</\1>", " ", html, flags=re.S)
    html = re.sub(r'<(span|div) class="arithmatex">.*?</\1>', " ", html, flags=re.S)
    return re.sub(r"<[^>]+>", " ", html)


# maths written in ASCII or Unicode stand-ins: a Greek letter or a symbol with a
# sub- or superscript written as _ or ^ (chi_max, p_i^low, mu^sigma, dtheta/dt)
STAND_IN = re.compile(r"[\u0370-\u03ff][_^]|\b[A-Za-z]{1,4}_[A-Za-z0-9]{1,6}\^|\^\{|"
                      r"\b[A-Za-z]_\{")
# LaTeX that MathJax never sees: a command or a delimiter outside the maths
RAW_LATEX = re.compile(r"\\(?:frac|chi|mu|delta|sigma|theta|Delta|sum|in|le|ge|max|min|"
                       r"mathrm|text|left|right|cdot|omega|tau|beta|gamma)\b|\$\$?|\\[()[\]]")


def test_no_page_shows_raw_latex_or_ascii_maths(site):
    found = {}
    for page in sorted(site.rglob("*.html")):
        if "api" in page.relative_to(site).parts:  # docstrings: code, by their own rules
            continue
        text = prose_of(page.read_text())
        bad = [m.group(0) for m in (*STAND_IN.finditer(text), *RAW_LATEX.finditer(text))]
        if bad:
            found[str(page.relative_to(site))] = bad[:6] + ([f"... {len(bad)}"] if len(bad) > 6
                                                           else [])
    assert not found, found
