#!/usr/bin/env bash
# Optional: builds OpenModelica's OMSimulator (its command-line executable, library and Python
# package) from a checkout you provide, into a cache directory, for the interop benchmark
# (scripts/bench-interop.sh) and examples/omsimulator_ssp.py, which use it when it is there.
# Nothing else in the project needs it, and no test builds it.
#   bash scripts/build-omsimulator.sh CHECKOUT [CACHE] [--configure-only] [--jobs N]
# CHECKOUT  a clone of https://github.com/OpenModelica/OMSimulator with its 3rdParty submodule
#           (git clone --recurse-submodules ..., or git submodule update --init --recursive);
#           examples/omsimulator_ssp.py uses the classic Python API (`from OMSimulator import
#           OMSimulator`), which the releases up to v3.0.0 ship (git checkout v3.0.0).
# CACHE     where to build and install (default: $NSA_OMSIMULATOR, else
#           ${XDG_CACHE_HOME:-$HOME/.cache}/nsa-cosim/omsimulator): CACHE/build is CMake's build
#           directory, CACHE/install the prefix (bin/OMSimulator, lib/OMSimulator/ the Python
#           package, or lib/x86_64-linux-gnu/OMSimulator/: OMSimulator's install puts its
#           libraries in the multiarch directory whatever CMAKE_INSTALL_LIBDIR says). The stamp CACHE/install/.nsa-omsimulator (the checkout's commit) is written
#           last: an interrupted build leaves no stamp, and what has none is never used.
# --configure-only  runs CMake's configure step only (a quick check of the flags).
# Needs cmake (>= 3.14), a C++17 compiler and make. A full build takes about 25 minutes on two
# cores (it runs under `nice`); the interop benchmark and the example find it through
# NSA_OMSIMULATOR or the default CACHE.
set -euo pipefail
usage() { sed -n '2,/^set /p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; }
die() { echo "build-omsimulator.sh: $*" >&2; exit 2; }
checkout=
cache=
configure_only=
jobs=$(nproc 2>/dev/null || echo 2)
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --configure-only) configure_only=1; shift ;;
    --jobs) [ $# -ge 2 ] || die "--jobs needs a number"; jobs=$2; shift 2 ;;
    -*) die "unknown option '$1' (see --help)" ;;
    *)
      if [ -z "$checkout" ]; then checkout=$1
      elif [ -z "$cache" ]; then cache=$1
      else die "unexpected argument '$1': give CHECKOUT and at most one CACHE (see --help)"
      fi
      shift ;;
  esac
done
[ -n "$checkout" ] || { usage >&2; die "no CHECKOUT given"; }
case "$jobs" in ''|*[!0-9]*|0) die "--jobs needs a positive number, not '$jobs'" ;; esac
[ -d "$checkout" ] || die "CHECKOUT '$checkout' is not a directory"
checkout=$(cd "$checkout" && pwd)
grep -qs 'project(OMSimulator' "$checkout/CMakeLists.txt" ||
  die "'$checkout' is not an OMSimulator checkout (no project(OMSimulator...) in its CMakeLists.txt)"
[ -f "$checkout/3rdParty/CMakeLists.txt" ] ||
  die "'$checkout/3rdParty' is empty: the 3rdParty submodule is not checked out (git -C '$checkout' submodule update --init --recursive)"
if [ -z "$cache" ]; then
  cache=${NSA_OMSIMULATOR:-${XDG_CACHE_HOME:-$HOME/.cache}/nsa-cosim/omsimulator}
fi
for tool in cmake make c++; do
  command -v "$tool" >/dev/null || die "'$tool' is not installed (apt-get install cmake g++ make)"
done
mkdir -p "$cache" || die "cannot create CACHE '$cache'"
cache=$(cd "$cache" && pwd)
case "$cache/" in "$checkout"/*) die "CACHE '$cache' is inside the checkout; choose a directory outside it" ;; esac
build=$cache/build
prefix=$cache/install
stamp=$prefix/.nsa-omsimulator
commit=$(git -C "$checkout" rev-parse HEAD 2>/dev/null || echo unknown)
rm -f "$stamp"
nice cmake -S "$checkout" -B "$build" \
  -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$prefix" \
  -DCMAKE_INSTALL_LIBDIR=lib \
  -DOMS_ENABLE_OMSimulator=ON \
  -DOMS_ENABLE_OMSimulatorGui=OFF \
  -DOMS_ENABLE_TESTSUITE=OFF \
  -DOMS_ENABLE_PIP=OFF
if [ -n "$configure_only" ]; then
  echo "configured $checkout ($commit) in $build; not built (--configure-only)"
  exit 0
fi
nice cmake --build "$build" --parallel "$jobs" --target install
[ -x "$prefix/bin/OMSimulator" ] || die "the build finished but $prefix/bin/OMSimulator is missing"
"$prefix/bin/OMSimulator" --version || die "$prefix/bin/OMSimulator does not run"
printf 'commit %s\nbuilt %s\n' "$commit" "$(date -u +%FT%TZ)" > "$stamp.tmp"
mv "$stamp.tmp" "$stamp"
echo "OMSimulator ($commit) installed in $prefix; scripts/bench-interop.sh and examples/omsimulator_ssp.py use it"
[ "$cache" = "${XDG_CACHE_HOME:-$HOME/.cache}/nsa-cosim/omsimulator" ] ||
  echo "(they look in the default cache: export NSA_OMSIMULATOR=$cache)"
