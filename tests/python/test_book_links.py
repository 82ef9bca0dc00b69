"""The book's link checker (scripts/check_book_links.py) finds what it is for: a link to a page
that does not exist and a link to an anchor its page does not have, in built HTML, and a
README link to a missing file; a book whose links are all good passes. (The suite runs the
checker on the real book in scripts/build-book.sh.)"""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("check_book_links", ROOT / "scripts" / "check_book_links.py")
check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check)


def _book(tmp_path, guide_body):
    book = tmp_path / "book"
    (book / "guide").mkdir(parents=True)
    (book / "css").mkdir()
    (book / "css" / "book.css").write_text("")
    (book / "index.html").write_text(
        '<html><head><link rel="stylesheet" href="css/book.css"></head><body>'
        '<h1 id="intro">Intro</h1><a href="guide/run.html#steps">run</a>'
        '<a href="https://example.org/x.html#nowhere">external</a><a href="#intro">top</a>'
        "</body></html>"
    )
    (book / "guide" / "run.html").write_text(
        f'<html><body><h2 id="steps">Steps</h2><a href="../index.html">back</a>{guide_body}</body></html>'
    )
    # print.html rewrites every chapter's links; it is not checked itself
    (book / "print.html").write_text('<a href="nowhere.html">x</a>')
    return book


def test_a_book_whose_links_are_good_passes(tmp_path):
    book = _book(tmp_path, '<a href="../index.html#intro">intro</a>')
    assert check.broken_links(book) == []
    assert check.main([str(book)]) == 0


def test_a_link_to_a_missing_page_is_reported(tmp_path):
    book = _book(tmp_path, '<a href="../reference/cli.html">cli</a>')
    assert check.broken_links(book) == [("guide/run.html", "../reference/cli.html", "no such file")]
    assert check.main([str(book)]) == 1


def test_a_link_to_a_missing_anchor_is_reported(tmp_path):
    book = _book(tmp_path, '<a href="../index.html#no-such-heading">x</a><a href="#steps">ok</a>')
    [(page, link, reason)] = check.broken_links(book)
    assert (page, link) == ("guide/run.html", "../index.html#no-such-heading")
    assert "no id 'no-such-heading'" in reason


def test_links_out_of_the_book_and_absolute_paths_are_reported(tmp_path):
    book = _book(tmp_path, '<a href="../../README.md">readme</a><img src="/logo.png">')
    reasons = sorted(r for _, _, r in check.broken_links(book))
    assert reasons == ["absolute path", "outside the book"]


def test_a_readme_link_to_a_missing_file_is_reported(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# a\n")
    readme = tmp_path / "README.md"
    readme.write_text("[a](docs/a.md) [b](docs/b.md) [web](https://example.org/c.md) [top](#x)\n")
    assert check.broken_readme_links(readme) == [("README.md", "docs/b.md", "no such file")]
