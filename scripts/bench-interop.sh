#!/usr/bin/env bash
# Benchmark: the same system through nsa-master, an FMPy FMU2Slave loop and (where built by
# scripts/build-omsimulator.sh, or on PATH) OMSimulator's command line and Python API, whole
# process, interleaved, median of N, in two like-with-like pairs: nothing recorded, and every
# output to CSV (scripts/bench_interop.py).
#   bash scripts/bench-interop.sh [--system models/robot-circle-tsm.system.toml] [--runs 5]
#                                 [--stop T]
# Builds the CLI and the FMUs if needed and uses the project's venv (scripts/setup-venv.sh).
# Prints numbers only; nothing here is a test.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --bin nsa-cosim
if [ ! -f target/fmu/NsaController.fmu ] || [ ! -f target/fmu/NsaRobot.fmu ]; then
  target/release/nsa-cosim fmu
fi
python=${PYTHON:-}
if [ -z "$python" ]; then
  bash scripts/setup-venv.sh
  python="$root/.venv/bin/python"
fi
exec "$python" scripts/bench_interop.py --cosim target/release/nsa-cosim "$@"
