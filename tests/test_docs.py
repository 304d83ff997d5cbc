"""The documentation: a short front page, a current CLI reference and no picture in docs/ that nothing shows.

``mkdocs build --strict`` (in .ci/run) checks the site's links and anchors; these tests check what it cannot.
"""

import importlib.util
import re
from pathlib import Path
from urllib.parse import unquote

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
IMAGES = {".png", ".jpg", ".jpeg", ".gif", ".svg"}
# Markdown links and images, and HTML src / href attributes
LINK = re.compile(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)|(?:src|href)=\"([^\"]+)\"")


def test_the_readme_is_a_front_page_of_at_most_200_lines():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 200


def test_the_cli_reference_is_what_the_app_generates_now():
    spec = importlib.util.spec_from_file_location("make_cli_page", DOCS / "make_cli_page.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    stale = "docs/reference/cli.md is stale: run python docs/make_cli_page.py"
    assert module.PAGE.read_text() == module.cli_page(), stale


def linked_files(page: Path) -> set[Path]:
    """The local files ``page`` links to or shows, resolved from its folder."""
    found = set()
    for match in LINK.finditer(page.read_text()):
        target = unquote((match.group(1) or match.group(2)).split("#", 1)[0])
        if target and "://" not in target:
            found.add((page.parent / target).resolve())
    return found


def test_every_image_in_docs_is_shown_by_a_page_or_the_readme():
    pages = [ROOT / "README.md", *DOCS.rglob("*.md")]
    shown = set().union(*(linked_files(p) for p in pages))
    images = {p.resolve() for p in DOCS.rglob("*") if p.suffix.lower() in IMAGES}
    unused = sorted(str(p.relative_to(ROOT)) for p in images - shown)
    assert not unused, f"images nothing shows (link them from a page, or delete them): {unused}"


def test_the_image_check_sees_markdown_and_html_links(tmp_path):
    page = tmp_path / "page.md"
    page.write_text('![a](images/a.png) [![b](b.png)](b.gif) <img src="c.jpg"> [t](other.md#anchor "title")')
    names = {p.name for p in linked_files(page)}
    assert names == {"a.png", "b.png", "b.gif", "c.jpg", "other.md"}
