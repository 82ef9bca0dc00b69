#!/usr/bin/env bash
# Instruction counts (callgrind) of `nsa-cosim cosim` (not a test): per macro step and to the
# first step, by part (plant integration, plant outputs, controller, FMI layer, master;
# scripts/bench_instructions.py). Instruction counts do not depend on the machine's load, so
# they stand beside the wall times of `cargo bench -p nsa-master --bench coupled`.
#   bash scripts/bench-instructions.sh [--system models/robot-circle-tsm.system.toml]
#                                      [--t1 1] [--t2 2] [--keep DIR]
#                                      [--set INSTANCE.VAR=VALUE]...
# One step = (instructions of the run to t2 - those of the run to t1) / the steps between.
# The FMUs are packaged natively and unstripped (`nsa-cosim fmu --portable no`) into a
# temporary directory so that callgrind names the functions inside them; the system file is
# copied with its `fmu` paths pointing there, and the runs share one warm unpack cache (the
# first step is measured warm). --set passes a start value to every `cosim` run (e.g.
# `--set plant.integrator=1`, the event-locating RK4). Needs valgrind (apt-get install valgrind).
# Note: under valgrind the SHA-256 of the unpack cache runs without the CPU's SHA extensions,
# so its share of the first step is larger than on the hardware.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
system=models/robot-circle-tsm.system.toml
t1=1
t2=2
keep=
sets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --system) system=${2:?--system needs a file}; shift 2 ;;
    --t1) t1=${2:?--t1 needs a time}; shift 2 ;;
    --t2) t2=${2:?--t2 needs a time}; shift 2 ;;
    --keep) keep=${2:?--keep needs a directory}; shift 2 ;;
    --set) sets+=(--set "${2:?--set needs INSTANCE.VAR=VALUE}"); shift 2 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "bench-instructions.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[ -f "$system" ] || { echo "bench-instructions.sh: no system file '$system'" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "bench-instructions.sh: valgrind is not installed (apt-get install valgrind)" >&2; exit 2; }
awk -v a="$t1" -v b="$t2" 'BEGIN { exit !(a + 0 > 0 && b + 0 > a + 0) }' ||
  { echo "bench-instructions.sh: need 0 < t1 < t2 (got t1 = $t1, t2 = $t2)" >&2; exit 2; }
step=$(awk -F= '/^\[simulation\]/ { s = 1; next } /^\[/ { s = 0 } s && $1 ~ /^step *$/ { gsub(/[ "]/, "", $2); print $2 }' "$system")
[ -n "$step" ] || { echo "bench-instructions.sh: $system has no [simulation] step" >&2; exit 2; }
cargo build --release --bin nsa-cosim
bin=$root/target/release/nsa-cosim
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin" fmu --portable no --out "$work/fmu" >/dev/null
mkdir -p "$work/models"
sed -E "s#^(fmu = \")[^\"]*/([^/\"]+\.fmu\")#\1$work/fmu/\2#" "$system" > "$work/models/system.toml"
export NSA_FMU_CACHE="$work/cache"
"$bin" cosim "$work/models/system.toml" ${sets[@]+"${sets[@]}"} --stop "$step" >/dev/null # fill the cache
for run in first:"$step" short:"$t1" long:"$t2"; do
  valgrind --tool=callgrind --callgrind-out-file="$work/${run%%:*}.out" \
    "$bin" cosim "$work/models/system.toml" ${sets[@]+"${sets[@]}"} --stop "${run#*:}" >/dev/null 2>"$work/${run%%:*}.log" ||
    { cat "$work/${run%%:*}.log" >&2; exit 1; }
done
steps=$(awk -v a="$t1" -v b="$t2" -v h="$step" 'BEGIN { printf "%.0f", (b - a) / h }')
echo "$system${sets[@]+ ${sets[*]}}, t1 = $t1 s, t2 = $t2 s, step $step s (native unstripped FMUs, warm unpack cache):"
python3 scripts/bench_instructions.py --first "$work/first.out" --short "$work/short.out" \
  --long "$work/long.out" --steps "$steps"
echo "(valgrind $(valgrind --version | sed 's/valgrind-//'), $(uname -m), $(date -u +%F), commit $(git rev-parse --short HEAD)$(git diff --quiet || echo '+changes'))"
if [ -n "$keep" ]; then mkdir -p "$keep" && cp "$work"/*.out "$keep"/; fi
