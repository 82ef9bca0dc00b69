#!/usr/bin/env bash
# The whole test suite: formatting, lints, rustdoc, the book (built, its internal links
# checked), every Rust test of the workspace, the Python interop tests (FMPy, XSD, pythonfmu,
# mcap) in the project's own venv, and the fmi crate as a second importer of both FMUs.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
export CARGO_TERM_COLOR=never
# The tests' FMU unpack cache inside the repository (not ~/.cache), unless one is given.
export NSA_FMU_CACHE="${NSA_FMU_CACHE:-$root/target/fmu-cache}"

echo "== cargo fmt --check"
cargo fmt --all --check
# The second importer is a crate of its own outside the workspace (tests/second-importer).
second_importer=(--manifest-path tests/second-importer/Cargo.toml)
cargo fmt "${second_importer[@]}" --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --release -- -D warnings
echo "== cargo doc (rustdoc warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release
# The Python venv and the portable-build tools first: the FMUs the tests package are then
# built for glibc 2.17 (cargo-zigbuild + zig), as users get them.
echo "== python venv, zig and cargo-zigbuild"
bash scripts/setup-zig.sh
echo "== the book: mdbook build, internal links and anchors"
bash scripts/build-book.sh
# One codegen build of everything (libraries, the CLI, both FMU cdylibs, every test target),
# in the feature resolution of the whole workspace; the tests, the FMU packager and the tests'
# own FMU builds (`cargo build --release --workspace --lib`) then find it all fresh.
echo "== build (release): CLI, both FMU libraries, every test target"
cargo build --workspace --release --all-targets
echo "== cargo test"
cargo test --workspace --release
if [ -d tests/python ] && ls tests/python/test_*.py >/dev/null 2>&1; then
  echo "== pytest"
  "$root/.venv/bin/python" -m pytest -q tests/python
fi
# After the workspace's tests: it runs the release nsa-cosim built above. Its own lock file and
# target directory, so bindgen (which needs libclang) is never part of the workspace's build.
echo "== the fmi crate as a second importer (tests/second-importer)"
bash scripts/setup-libclang.sh
cargo clippy "${second_importer[@]}" --release --all-targets --locked \
  --target-dir target/second-importer -- -D warnings
cargo test "${second_importer[@]}" --release --locked --target-dir target/second-importer
