"""The FMU binaries load on glibc 2.17 and later (manylinux2014): `nsa-cosim fmu --portable yes`
builds them with cargo-zigbuild and zig (installed by scripts/setup-zig.sh, which the test
script runs), and no dynamic symbol of either `.so` requires a glibc symbol version above
GLIBC_2.17. The portable FMUs also pass FMPy's validation and run."""

import os
import pathlib
import re
import subprocess
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CARGO = os.environ.get("CARGO", "cargo")
NAMES = ["NsaController", "NsaRobot"]
LIMIT = (2, 17)


def glibc_versions(so):
    """The GLIBC_x.y versions the library's dynamic symbols need (readelf's version needs)."""
    out = subprocess.run(["readelf", "--version-info", "--wide", str(so)],
                         capture_output=True, text=True, check=True).stdout
    return {tuple(int(p) for p in m.group(1).split(".")) for m in re.finditer(r"GLIBC_(\d+(?:\.\d+)+)", out)}


@pytest.fixture(scope="module")
def portable(tmp_path_factory):
    d = tmp_path_factory.mktemp("portable")
    out = subprocess.run([CARGO, "run", "--release", "--", "fmu", "--portable", "yes", "--out", str(d)],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    return d


def test_the_checker_sees_a_native_library_needing_a_newer_glibc():
    # The libc of this machine itself exports symbols of its own (newer) version: the reader
    # finds versions above the limit where there are some.
    libc = next(p for p in ["/lib/x86_64-linux-gnu/libc.so.6", "/lib64/libc.so.6",
                            "/lib/aarch64-linux-gnu/libc.so.6"] if os.path.exists(p))
    out = subprocess.run(["readelf", "--dyn-syms", "--wide", libc], capture_output=True, text=True).stdout
    newest = max(tuple(int(p) for p in m.group(1).split(".")) for m in re.finditer(r"@@?GLIBC_(\d+(?:\.\d+)+)", out))
    assert newest > LIMIT


@pytest.mark.parametrize("name", NAMES)
def test_portable_binaries_need_at_most_glibc_2_17(portable, tmp_path, name):
    fmu = portable / f"{name}.fmu"
    with zipfile.ZipFile(fmu) as z:
        so = tmp_path / f"{name}.so"
        so.write_bytes(z.read(f"binaries/linux64/{name}.so"))
    need = glibc_versions(so)
    assert need, f"{name}.so needs no GLIBC version at all? readelf output not understood"
    too_new = sorted(v for v in need if v > LIMIT)
    assert not too_new, f"{name}.so needs " + ", ".join("GLIBC_" + ".".join(map(str, v)) for v in too_new)


@pytest.mark.parametrize("name", NAMES)
def test_portable_fmus_validate_and_run(portable, name):
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    fmu = str(portable / f"{name}.fmu")
    assert validate_fmu(fmu) == []
    res = simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=0.05, output_interval=1e-3)
    assert len(res) > 10
