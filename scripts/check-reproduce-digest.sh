#!/usr/bin/env bash
# Checks that a reproduction's deterministic outputs are bitwise the recorded ones:
# summary.json without provenance and wall times, and every run's CSV
# (see crates/nsa-report/src/digest.rs).
#
#   scripts/check-reproduce-digest.sh [--quick] [DIR]
#
# With DIR: checks an existing output directory of `nsa-cosim reproduce [--quick] --out DIR`
# (its digests.sha256, or, for an output of an older build without one, the digests computed
# by `cargo run -p nsa-report --example digest`). Without DIR: runs the reproduction first
# (`cargo run --release -- reproduce [--quick] --out target/reproduce-digest`, about 1 min
# quick, 5 min full on 2 cores). Compares against tests/digests/reproduce-full.sha256
# (reproduce-quick.sha256 with --quick); the CSV lines are also checked with sha256sum.
set -euo pipefail
cd "$(dirname "$0")/.."

mode=full
if [[ "${1:-}" == "--quick" ]]; then
    mode=quick
    shift
fi
recorded="tests/digests/reproduce-$mode.sha256"
dir="${1:-}"
if [[ -z "$dir" ]]; then
    dir=target/reproduce-digest
    args=(reproduce --out "$dir")
    [[ "$mode" == quick ]] && args+=(--quick)
    cargo run --release --bin nsa-cosim -- "${args[@]}"
fi
if [[ ! -d "$dir" ]]; then
    echo "error: $dir is not a directory" >&2
    exit 2
fi

if [[ -f "$dir/digests.sha256" ]]; then
    actual="$(cat "$dir/digests.sha256")"
else
    echo "note: $dir has no digests.sha256 (an older build); computing it" >&2
    actual="$(cargo run --quiet --release -p nsa-report --example digest -- "$dir")"
fi

# The CSV lines, independently of the Rust code.
(cd "$dir" && grep -v ':deterministic$' <<<"$actual" | sha256sum --check --quiet -) || {
    echo "error: $dir/digests.sha256 does not match the CSV files themselves" >&2
    exit 1
}
if diff -u "$recorded" <(printf '%s\n' "$actual"); then
    echo "ok: the $mode reproduction's deterministic outputs are bitwise those in $recorded"
else
    echo "error: the $mode reproduction's deterministic outputs differ from $recorded (above)" >&2
    exit 1
fi
