#!/usr/bin/env bash
# Builds the book (docs/, mdbook) into target/book and checks its internal links: every page
# and #anchor a built page links to must exist (scripts/check_book_links.py; mdbook itself does
# not fail on a broken link), and so must every file the README links to. Installs the pinned
# mdbook first (scripts/setup-mdbook.sh, skipped when present). Exits non-zero on any problem.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
mdbook=$(bash scripts/setup-mdbook.sh)
python=${PYTHON:-}
if [ -z "$python" ]; then
  if [ -x "$root/.venv/bin/python" ]; then python="$root/.venv/bin/python"; else python=python3; fi
fi
rm -rf target/book
"$mdbook" build docs
"$python" scripts/check_book_links.py target/book --readme README.md
