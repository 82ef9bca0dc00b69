#!/usr/bin/env bash
# Builds the Modelica Reference FMUs (https://github.com/modelica/Reference-FMUs, BSD-2-Clause)
# that tests/python/test_reference_fmus.py runs through the master and through FMPy:
# BouncingBall, Dahlquist, Feedthrough, Resource, Stair and VanDerPol, for FMI 3.0 and FMI 2.0.
#
#   bash scripts/build-reference-fmus.sh CHECKOUT [OUT]
#
# CHECKOUT is a checkout of the Reference-FMUs repository (a work tree, not a bare git
# directory); OUT defaults to target/reference-fmus, where the test looks (or set
# NSA_REFERENCE_FMUS for both). The archives go to OUT/fmi3/NAME.fmu and OUT/fmi2/NAME.fmu,
# with OUT/COMMIT naming the commit they were built from when CHECKOUT is a git work tree.
# Nothing is written into CHECKOUT (the build directories are under OUT). cmake is installed
# with apt-get when it is missing. Only the six model targets are built (not fmusim or the
# examples, which need more libraries).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
if [ $# -lt 1 ] || [ $# -gt 2 ]; then
  echo "usage: $0 CHECKOUT [OUT]" >&2
  exit 2
fi
checkout=$(cd "$1" && pwd)
out=${2:-${NSA_REFERENCE_FMUS:-$root/target/reference-fmus}}
if [ ! -f "$checkout/CMakeLists.txt" ] || [ ! -d "$checkout/Feedthrough" ]; then
  echo "$checkout: not a checkout of the Reference FMUs (no CMakeLists.txt and Feedthrough/)" >&2
  exit 1
fi
if ! command -v cmake >/dev/null; then
  if command -v apt-get >/dev/null; then
    apt-get update -qq && apt-get install -y -qq cmake
  else
    echo "cmake is missing and there is no apt-get to install it" >&2
    exit 1
  fi
fi
models=(BouncingBall Dahlquist Feedthrough Resource Stair VanDerPol)
mkdir -p "$out"
out=$(cd "$out" && pwd)
for v in 3 2; do
  build="$out/build-fmi$v"
  # A fresh directory per version: the FMI version is a cache variable of the CMake project.
  rm -rf "$build" "$out/fmi$v"
  # The project compiles with -Werror; GCC 12 warns about a strncpy bound in Resource/model.c
  # (stringop-truncation), which stays a warning here.
  cmake -S "$checkout" -B "$build" -DFMI_VERSION=$v -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_C_FLAGS="-Wno-error=stringop-truncation" >/dev/null
  cmake --build "$build" --parallel 2 --target "${models[@]}" >/dev/null
  mkdir -p "$out/fmi$v"
  for m in "${models[@]}"; do
    cp "$build/fmus/$m.fmu" "$out/fmi$v/$m.fmu"
  done
done
if git -C "$checkout" rev-parse HEAD >/dev/null 2>&1; then
  git -C "$checkout" rev-parse HEAD > "$out/COMMIT"
fi
echo "Reference FMUs (FMI 3.0 and 2.0) in $out: ${models[*]}"
