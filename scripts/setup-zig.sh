#!/usr/bin/env bash
# Installs what the portable FMU build (`nsa-cosim fmu --portable`, binaries for glibc 2.17 and
# later, manylinux2014) needs: zig from PyPI (the `ziglang` package) into the project's venv
# `.venv`, and cargo-zigbuild from crates.io into cargo's bin directory. Idempotent: what is
# already there at the pinned version is left alone. `nsa-cosim fmu` finds zig in `.venv`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
ZIGLANG_VERSION=0.17.1
ZIGBUILD_VERSION=0.25.0

bash "$root/scripts/setup-venv.sh"
py="$root/.venv/bin/python"
if ! "$py" -c "import importlib.metadata as m, sys; sys.exit(m.version('ziglang') != '$ZIGLANG_VERSION')" 2>/dev/null; then
  "$py" -m pip install -q "ziglang==$ZIGLANG_VERSION"
fi
cargo=${CARGO:-cargo}
if ! cargo-zigbuild --version 2>/dev/null | grep -q "$ZIGBUILD_VERSION"; then
  "$cargo" install --locked --version "$ZIGBUILD_VERSION" cargo-zigbuild
fi
echo "zig $("$py" -m ziglang version), $(cargo-zigbuild --version)"
