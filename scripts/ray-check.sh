#!/usr/bin/env bash
# The full-size check of the Ray driver (too long for CI; tests/python/test_ray.py is the small
# version): both shipped campaigns and `verify --cases 20000`, once in one process and once
# through python -m nsa_cosim_ray on a local Ray cluster (127.0.0.1, 2 CPUs, SHARDS shards),
# must print the same --json bytes and write the same results.csv / claims.json.
# Usage: bash scripts/ray-check.sh [SHARDS]   (default 4); prints one line per run and the
# wall times, exits non-zero on the first difference.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
shards=${1:-4}
bash scripts/setup-venv.sh
cargo build --release --bin nsa-cosim
bin="$root/target/release/nsa-cosim"
py="$root/.venv/bin/python"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" fmu --out "$tmp/fmu" >/dev/null
check() {
  local name=$1 file=$2; shift 2
  local t0 t1 t2
  t0=$(date +%s.%N)
  "$bin" "$@" --json --out "$tmp/$name-one" >"$tmp/$name-one.json" 2>"$tmp/$name-one.err"
  t1=$(date +%s.%N)
  "$py" -m nsa_cosim_ray "$@" --json --out "$tmp/$name-ray" --shards "$shards" --num-cpus 2 \
    --nsa-cosim "$bin" --work "$tmp/$name-work" >"$tmp/$name-ray.json" 2>"$tmp/$name-ray.err"
  t2=$(date +%s.%N)
  cmp "$tmp/$name-one.json" "$tmp/$name-ray.json"
  cmp "$tmp/$name-one/$file" "$tmp/$name-ray/$file"
  printf '%s: identical (--json %s bytes, %s): one process %.1f s, Ray %d shards %.1f s\n' \
    "$name" "$(wc -c <"$tmp/$name-one.json")" "$file" "$(awk "BEGIN{print $t1 - $t0}")" "$shards" \
    "$(awk "BEGIN{print $t2 - $t1}")"
}
check single-joint results.csv campaign models/campaigns/single-joint.toml --fmus "$tmp/fmu"
check robot-circle results.csv campaign models/campaigns/robot-circle.toml --fmus "$tmp/fmu"
check verify-20000 claims.json verify --cases 20000
echo "ray-check: all identical"
