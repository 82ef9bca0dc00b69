"""The pip wheel (scripts/build-wheel.sh, maturin with bindings = "bin") installs into a fresh
venv without network (`pip install --no-index`, the wheel has no dependencies) and works there
without Rust: from a working directory outside the source tree, with a PATH holding only the
venv's bin/ (no cargo), `nsa-cosim fmu --out DIR` packages the shipped FMU libraries, the
`nsa_cosim` helper returns the installed FMUs, `nsa-cosim verify` runs on the shipped model
files, and examples/fmpy_closed_loop.py (FMPy from the project venv) run on the installed FMUs
is bitwise equal to the installed `nsa-cosim cosim`."""

import csv
import json
import os
import pathlib
import shutil
import struct
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel():
    out = subprocess.run(["bash", str(ROOT / "scripts" / "build-wheel.sh")], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    path = pathlib.Path(out.stdout.strip().splitlines()[-1])
    assert path.is_file() and path.suffix == ".whl", out.stdout
    return path


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory):
    """A fresh venv (outside the source tree) with only the wheel installed, and the
    environment its commands run in: PATH = its bin/ alone, no CARGO."""
    d = tmp_path_factory.mktemp("wheel-venv")
    env_dir = d / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    py = env_dir / "bin" / "python"
    out = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-index", str(wheel)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    env = {k: v for k, v in os.environ.items()
           if k not in ("CARGO", "NSA_COSIM_FMU_DIR", "NSA_COSIM_MODELS_DIR", "VIRTUAL_ENV")}
    env["PATH"] = str(env_dir / "bin")
    assert shutil.which("cargo", path=env["PATH"]) is None
    work = d / "work"
    work.mkdir()
    return {"py": py, "bin": env_dir / "bin", "env": env, "work": work}


def run(venv, args, **kw):
    return subprocess.run(args, cwd=venv["work"], env=venv["env"], capture_output=True,
                          text=True, **kw)


def test_the_wheel_carries_no_dependency_and_the_command(wheel):
    import zipfile
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "Requires-Dist" not in meta
    assert any(n.endswith(".data/scripts/nsa-cosim") for n in names)
    for f in ["fmu/NsaController.fmu", "fmu/NsaRobot.fmu", "models/single-joint-sine.toml"]:
        assert any(n.endswith(f"/share/nsa-cosim/{f}") for n in names), f


def test_installed_command_packages_the_fmus_without_cargo(venv):
    out = run(venv, ["nsa-cosim", "fmu", "--out", "fmus"])
    assert out.returncode == 0, out.stderr
    got = sorted(p.name for p in (venv["work"] / "fmus").glob("*.fmu"))
    assert got == ["NsaController.fmu", "NsaRobot.fmu"]
    assert "cargo" not in out.stderr


def fmu_paths(venv):
    out = run(venv, [str(venv["py"]), "-c",
                     "import json, nsa_cosim; print(json.dumps({k: str(v) for k, v in "
                     "nsa_cosim.fmu_paths().items()} | {'models': str(nsa_cosim.models_dir())}))"])
    assert out.returncode == 0, out.stderr
    return {k: pathlib.Path(v) for k, v in json.loads(out.stdout).items()}


def test_helper_returns_the_installed_fmus(venv):
    paths = fmu_paths(venv)
    prefix = venv["bin"].parent
    assert paths["controller"].name == "NsaController.fmu"
    assert paths["plant"].name == "NsaRobot.fmu"
    for p in paths.values():
        assert p.exists() and prefix in p.parents, p


def test_installed_verify_runs_on_the_shipped_models(venv):
    out = run(venv, ["nsa-cosim", "verify", "--no-robot", "--cases", "40", "--out", "verify"])
    assert out.returncode == 0, out.stderr[-3000:]
    assert (venv["work"] / "verify" / "claims.json").is_file()


def read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], [[struct.pack("<d", float(x)) for x in r] for r in rows[1:]]


def test_fmpy_example_on_the_installed_fmus_is_bitwise_the_installed_master(venv):
    paths = fmu_paths(venv)
    fmu_dir = paths["controller"].parent
    system = paths["models"] / "single-joint-tsm.system.toml"
    ours = venv["work"] / "fmpy.csv"
    # FMPy comes from the project venv (the wheel's venv has nothing but nsa-cosim).
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "fmpy_closed_loop.py"), str(system),
                          "--fmu-dir", str(fmu_dir), "--out", str(ours), "--stop", "1.0"],
                         cwd=venv["work"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    sysfile = venv["work"] / system.name
    sysfile.write_text(system.read_text().replace("../target/fmu/", f"{fmu_dir}/"))
    master = venv["work"] / "master.csv"
    out = run(venv, ["nsa-cosim", "cosim", str(sysfile), "--stop", "1.0", "--out", str(master)])
    assert out.returncode == 0, out.stderr
    h1, r1 = read(ours)
    h2, r2 = read(master)
    assert h1 == h2
    assert len(r1) == len(r2) == 101
    for k, (a, b) in enumerate(zip(r1, r2)):
        assert a == b, f"row {k} differs (t = {struct.unpack('<d', a[0])[0]})"
