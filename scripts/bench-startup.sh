#!/usr/bin/env bash
# Start-up benchmark (not a test): the whole `nsa-cosim cosim` process for ONE macro step of the
# 3-DOF circle through the two NSA FMUs (models/robot-circle-tsm.system.toml, --stop 0.001),
# i.e. an upper bound of the time from process start to the first step (it also includes the
# system check, writing a one-row CSV, freeing the FMUs and exiting). Three modes, interleaved,
# N runs each (default 21), median and range in ms:
#   off   NSA_FMU_CACHE=off: each run unpacks both FMUs into a temporary directory (as before);
#   cold  a new, empty cache directory per run: unpack into the cache, then load;
#   warm  one cache directory reused by every run: hash, stat, load.
# Usage: bash scripts/bench-startup.sh [N]   (builds the CLI and the FMUs first if needed;
# with `perf` installed it also prints the CPU time per run, which the load of the machine does
# not inflate)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
n=${1:-21}
bin=target/release/nsa-cosim
[ -x "$bin" ] || cargo build --release --bin nsa-cosim
[ -f target/fmu/NsaRobot.fmu ] && [ -f target/fmu/NsaController.fmu ] || "$bin" fmu --out target/fmu
sys=models/robot-circle-tsm.system.toml
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
warm="$work/warm"
run() { # mode -> elapsed ms
  local cache
  case "$1" in
    off) cache=off ;;
    cold) cache="$work/cold-$RANDOM$RANDOM" ;;
    warm) cache="$warm" ;;
  esac
  local t0 t1
  t0=$(date +%s%N)
  NSA_FMU_CACHE="$cache" "$bin" cosim "$sys" --stop 0.001 --out "$work/run.csv" >/dev/null 2>&1
  t1=$(date +%s%N)
  [ "$1" = cold ] && rm -rf "$cache"
  echo $(( (t1 - t0) / 1000 ))
}
NSA_FMU_CACHE="$warm" "$bin" cosim "$sys" --stop 0.001 --out "$work/run.csv" >/dev/null 2>&1 # fill
declare -A all
for _ in $(seq "$n"); do
  for m in off cold warm; do all[$m]+="$(run $m) "; done
done
echo "nsa-cosim cosim $sys --stop 0.001 (1 macro step), whole process, $n interleaved runs:"
for m in off cold warm; do
  # shellcheck disable=SC2086
  printf '%s\n' ${all[$m]} | sort -n | awk -v m="$m" '{v[NR]=$1} END {
    printf "  %-4s median %6.1f ms   min %6.1f   max %6.1f\n", m, v[int((NR+1)/2)]/1000, v[1]/1000, v[NR]/1000 }'
done
# CPU time (task-clock) is what the process itself costs, whatever the load on the machine.
if command -v perf >/dev/null 2>&1; then
  echo "CPU time of the whole process (perf stat task-clock, mean of $n):"
  for m in off warm; do
    cache="$warm"; [ "$m" = off ] && cache=off
    ms=$(NSA_FMU_CACHE="$cache" perf stat -x, -r "$n" -e task-clock \
      "$bin" cosim "$sys" --stop 0.001 --out "$work/run.csv" 2>&1 >/dev/null | grep task-clock | cut -d, -f1)
    printf '  %-4s %6.1f ms\n' "$m" "$ms"
  done
fi
echo "(machine: $(nproc) cores, $(uname -m), load average $(cut -d' ' -f1-3 /proc/loadavg); $(date -u +%F))"
