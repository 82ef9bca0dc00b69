"""Checks the internal links of the built book (mdbook itself does not fail on a broken link).

    python scripts/check_book_links.py target/book [--readme README.md]

Every relative `href` and `src` in every built page must name a file inside the book, and
every `#anchor` must be an `id` (or a `name`) of an element of the page it points into.
Links with a scheme (https:, mailto:, ...) are not followed. mdbook's own pages that rewrite
links (print.html, 404.html) are not checked: print.html holds every chapter, whose
links are checked on the chapter's own page. With --readme, the README's relative markdown
links must name files of the repository (the README links into docs/src/ as files).

Exits 1 and lists every broken link (page, target) when there is one.
"""

import argparse
import html.parser
import pathlib
import re
import sys
import urllib.parse

SKIPPED_PAGES = {"print.html", "404.html"}


class _Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.links = []
        self.ids = set()

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if value is None:
                continue
            if name in ("id", "name"):
                self.ids.add(value)
            elif name in ("href", "src") and tag != "base":
                self.links.append(value)


def _parse(path, cache):
    if path not in cache:
        page = _Page()
        page.feed(path.read_text(encoding="utf-8"))
        cache[path] = page
    return cache[path]


def broken_links(book):
    """[(page, link, reason)] for every broken internal link of the built book in `book`."""
    book = pathlib.Path(book).resolve()
    cache, broken = {}, []
    for page_path in sorted(book.rglob("*.html")):
        rel = page_path.relative_to(book)
        if str(rel) in SKIPPED_PAGES:
            continue
        for link in _parse(page_path, cache).links:
            parts = urllib.parse.urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith("//"):
                continue
            path = urllib.parse.unquote(parts.path)
            if path.startswith("/"):
                broken.append((str(rel), link, "absolute path"))
                continue
            target = (page_path.parent / path).resolve() if path else page_path
            if target.is_dir():
                target = target / "index.html"
            if book not in target.parents and target != book:
                broken.append((str(rel), link, "outside the book"))
                continue
            if not target.is_file():
                broken.append((str(rel), link, "no such file"))
                continue
            fragment = urllib.parse.unquote(parts.fragment)
            if fragment and target.suffix == ".html":
                if fragment not in _parse(target, cache).ids:
                    broken.append((str(rel), link, f"no id '{fragment}' in {target.relative_to(book)}"))
    return broken


_MD_LINK = re.compile(r"\]\(([^)\s]+)\)")


def broken_readme_links(readme):
    """[(readme, link, reason)] for every relative link of a markdown file to a missing file."""
    readme = pathlib.Path(readme).resolve()
    broken = []
    for link in _MD_LINK.findall(readme.read_text(encoding="utf-8")):
        parts = urllib.parse.urlsplit(link)
        if parts.scheme or parts.netloc or not parts.path:
            continue
        if not (readme.parent / urllib.parse.unquote(parts.path)).exists():
            broken.append((readme.name, link, "no such file"))
    return broken


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("book", type=pathlib.Path, help="the built book (mdbook's build directory)")
    ap.add_argument("--readme", type=pathlib.Path, help="also check this markdown file's relative links")
    args = ap.parse_args(argv)
    if not (args.book / "index.html").is_file():
        print(f"{args.book}: no built book here (index.html is missing)", file=sys.stderr)
        return 1
    broken = broken_links(args.book)
    if args.readme:
        broken += broken_readme_links(args.readme)
    for page, link, reason in broken:
        print(f"{page}: broken link {link!r}: {reason}", file=sys.stderr)
    pages = sum(1 for p in args.book.rglob("*.html") if str(p.relative_to(args.book)) not in SKIPPED_PAGES)
    if broken:
        print(f"{len(broken)} broken links in {pages} pages", file=sys.stderr)
        return 1
    print(f"book links: {pages} pages, no broken internal link")
    return 0


if __name__ == "__main__":
    sys.exit(main())
