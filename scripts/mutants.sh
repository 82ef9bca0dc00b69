#!/usr/bin/env bash
# Mutation benchmark: installs cargo-mutants from crates.io at a pinned version and
# runs it over nsa-control, the verification crate and nsa-plant's spring and joint. A benchmark,
# not part of the CI suite: it takes tens of minutes on two cores. Results land in
# target/mutants/<crate>/mutants.out (caught.txt, missed.txt, timeout.txt, unviable.txt).
#
#   bash scripts/mutants.sh                 # all three targets
#   bash scripts/mutants.sh nsa-control     # one target: nsa-control | verification | nsa-plant
#   MUTANTS_ARGS="--re tsm" bash scripts/mutants.sh nsa-control   # extra cargo-mutants flags
#   MUTANTS_SHARD=0/4 bash scripts/mutants.sh nsa-plant   # a round-robin sample: every 4th mutant
#   MUTANTS_PROFILE=release MUTANTS_JOBS=1 bash scripts/mutants.sh nsa-plant   # override defaults
#
# The tree is copied with its target/ (--copy-target), so a warm build is reused; the baseline
# run is skipped (the suite is green on main) and --timeout bounds a mutant that makes a test
# loop. Each mutant rebuilds the mutated crate and the test package in the fastest profile
# that still runs the real tests: `dev` (incremental) for nsa-control and nsa-plant, whose tests
# are short even unoptimized, and `release` for the verification crate, whose tests need
# optimized code (a separate incremental release profile would start cold:
# docs/src/development/mutants.md).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
MUTANTS_VERSION=27.1.0
cargo=${CARGO:-cargo}
if ! "$cargo" mutants --version 2>/dev/null | grep -q "$MUTANTS_VERSION"; then
  "$cargo" install --locked --version "$MUTANTS_VERSION" cargo-mutants
fi
cd "$root"
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(nsa-control verification nsa-plant)
jobs=${MUTANTS_JOBS:-2}
timeout=${MUTANTS_TIMEOUT:-120}
shard=()
[ -n "${MUTANTS_SHARD:-}" ] && shard=(--shard "$MUTANTS_SHARD" --sharding round-robin)
for t in "${targets[@]}"; do
  case "$t" in
    nsa-control)
      files=(-f 'crates/nsa-control/src/*.rs')
      tests=(--test-package nsa-control); profile=dev ;;
    verification)
      files=(-f verification/src/predictions.rs -f verification/src/perturbation.rs)
      tests=(--test-package nsa-verification); profile=release ;;
    nsa-plant)
      files=(-f crates/nsa-plant/src/spring.rs -f crates/nsa-plant/src/joint.rs)
      tests=(--test-package nsa-plant); profile=dev ;;
    *) echo "unknown target '$t' (nsa-control | verification | nsa-plant)" >&2; exit 2 ;;
  esac
  out="$root/target/mutants/$t"
  mkdir -p "$out"
  # shellcheck disable=SC2086
  cargo mutants --workspace --no-shuffle -j "$jobs" --timeout "$timeout" --build-timeout 900 \
    --copy-target true --baseline skip --profile "${MUTANTS_PROFILE:-$profile}" --output "$out" "${shard[@]}" \
    "${files[@]}" "${tests[@]}" ${MUTANTS_ARGS:-} || true
  m="$out/mutants.out"
  printf '%s: caught %s, missed %s, timeout %s, unviable %s\n' "$t" \
    "$(wc -l <"$m/caught.txt")" "$(wc -l <"$m/missed.txt")" \
    "$(wc -l <"$m/timeout.txt")" "$(wc -l <"$m/unviable.txt")"
done
