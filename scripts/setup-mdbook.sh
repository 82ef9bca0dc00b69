#!/usr/bin/env bash
# Installs mdbook (the book under docs/) from crates.io, pinned, into target/tools/bin, and
# prints the binary's path. Skipped when that version is already there. Only the HTML
# renderer and its search index are built (no `serve`/`watch`: no web server, no file
# watcher).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
version=0.5.4
tools="$root/target/tools"
bin="$tools/bin/mdbook"
if ! { [ -x "$bin" ] && [ "$("$bin" --version 2>/dev/null)" = "mdbook v$version" ]; }; then
  echo "installing mdbook $version into $tools" >&2
  cargo install --quiet --locked --root "$tools" mdbook --version "$version" \
    --no-default-features --features search >&2
fi
echo "$bin"
