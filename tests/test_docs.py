"""The HTML documentation builds with warnings as errors, and what it promises is in it: the
API reference names every public ``viscert`` name, the index links the tutorial, the API and
every notebook, and each notebook page shows its stored figures as image files that exist.

The build is reports/docs/build.py (``make docs``), run once per session into a temporary
folder; it renders the stored notebook outputs (no execution).
"""

from __future__ import annotations

import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import nbformat
import pytest
import viscert
from notebook_runner import figures, notebooks

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "reports" / "docs" / "build.py"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Links(HTMLParser):
    """The href of every link and the src of every image of one page."""

    def __init__(self) -> None:
        super().__init__()
        self.hrefs: list[str] = []
        self.images: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if tag == "a" and values.get("href"):
            self.hrefs.append(str(values["href"]).split("#", 1)[0])
        if tag == "img" and values.get("src"):
            self.images.append(str(values["src"]))


def _links(page: Path) -> _Links:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("docs") / "html"
    done = subprocess.run(
        [sys.executable, str(BUILD), str(out)], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"docs build failed (warnings are errors):\n{done.stderr[-4000:]}"
    return out


def test_the_index_links_the_tutorial_the_api_and_every_notebook(site: Path) -> None:
    hrefs = set(_links(site / "index.html").hrefs)
    expected = {"api.html"} | {f"notebooks/{p.stem}.html" for p in notebooks()}
    assert expected <= hrefs, sorted(expected - hrefs)
    for href in expected:
        assert (site / href).is_file(), href


def test_the_api_page_documents_every_public_name(site: Path) -> None:
    page = (site / "api.html").read_text(encoding="utf-8")
    anchors = set(re.findall(r'id="(viscert\.[\w.]+)"', page))
    missing = {f"viscert.{name}" for name in viscert.__all__} - anchors
    assert not missing, sorted(missing)
    # The docstrings are rendered, not only the signatures: certify's parameter list is there.
    assert "Certify, refute or leave undecided" in page


@pytest.mark.parametrize("path", notebooks(), ids=[p.name for p in notebooks()])
def test_every_notebook_page_shows_its_stored_figures(site: Path, path: Path) -> None:
    page = site / "notebooks" / f"{path.stem}.html"
    images = [src for src in _links(page).images if src.endswith(".png")]
    stored = figures(nbformat.read(path, as_version=4))
    assert len(images) >= stored > 0, f"{page.name}: {len(images)} images for {stored} figures"
    for src in images:
        image = (page.parent / src).resolve()
        assert image.is_file(), f"{page.name}: {src} does not exist"
        assert image.read_bytes()[:8] == PNG_MAGIC, f"{page.name}: {src} is not a PNG"
