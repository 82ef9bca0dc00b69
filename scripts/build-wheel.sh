#!/usr/bin/env bash
# Builds the pip wheel of nsa-cosim (packaging/wheel: maturin, bindings = "bin") into
# target/wheels/ and prints its path. The wheel carries the release binary, the two FMUs as
# `nsa-cosim fmu` packages them (portable for glibc 2.17 when scripts/setup-zig.sh has run,
# else native, with a note), their libraries and the experiment files (models/), all under
# <prefix>/share/nsa-cosim/ where the installed binary finds them without cargo
# (src/cmd/install.rs). Nothing is compiled twice: the binary and the FMU libraries are the
# ones `cargo build --release` made (maturin relinks nothing when target/release is fresh).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo=${CARGO:-cargo}
target=${CARGO_TARGET_DIR:-$root/target}
case "$target" in /*) ;; *) target="$root/$target" ;; esac
bash scripts/setup-venv.sh
py="$root/.venv/bin/python"

"$cargo" build --release --bin nsa-cosim
data="$root/packaging/wheel/nsa_cosim.data"
share="$data/data/share/nsa-cosim"
rm -rf "$data"
mkdir -p "$share/fmu"
# The source-tree binary builds the FMU libraries with cargo and packages them.
env -u NSA_COSIM_FMU_DIR -u NSA_COSIM_MODELS_DIR "$target/release/nsa-cosim" fmu --out "$share/fmu" >/dev/null
# The prebuilt libraries the installed `nsa-cosim fmu` packages: the FMUs' own binaries.
"$py" - "$share" <<'PY'
import pathlib, sys, zipfile
share = pathlib.Path(sys.argv[1])
for fmu in sorted((share / "fmu").glob("*.fmu")):
    with zipfile.ZipFile(fmu) as z:
        libs = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        if len(libs) != 1:
            sys.exit(f"{fmu}: expected one binaries/linux64/*.so, found {libs}")
        out = share / f"lib{pathlib.PurePosixPath(libs[0]).stem}.so"
        out.write_bytes(z.read(libs[0]))
        out.chmod(0o755)
PY
cp -r "$root/models" "$share/models"
mkdir -p "$target/wheels"
(cd packaging/wheel && "$py" -m maturin build --release --quiet --out "$target/wheels" >&2)
ls -t "$target"/wheels/nsa_cosim-*.whl | head -n 1
