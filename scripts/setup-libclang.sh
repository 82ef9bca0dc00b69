#!/usr/bin/env bash
# Installs Debian's libclang-dev (libclang and clang's own headers) when it is missing. Only
# the second-importer test crate (tests/second-importer, the `fmi` crate, whose `fmi-sys`
# runs bindgen over the FMI headers at build time) needs it; the workspace does not.
set -euo pipefail
if ! dpkg-query -W -f='${Status}' libclang-dev 2>/dev/null | grep -q "install ok installed"; then
  if ! command -v apt-get >/dev/null; then
    echo "setup-libclang.sh: libclang-dev is missing and there is no apt-get to install it" >&2
    exit 1
  fi
  echo "installing Debian's libclang-dev" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libclang-dev >/dev/null
fi
