"""The examples run as printed: `examples/fmpy_closed_loop.py` couples both FMUs with FMPy's
FMU2Slave and its CSV is bitwise the one `nsa-cosim cosim` writes for the same system file; with
`--fmi-version 3` it couples the FMI 3.0 archives with FMU3Slave, and over the full 12 s of both
experiments the CSV is bitwise that of the FMI 2.0 pair through nsa-cosim."""

import csv
import os
import pathlib
import struct
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CARGO = os.environ.get("CARGO", "cargo")


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("example-fmus")
    subprocess.run([CARGO, "run", "--release", "--", "fmu", "--out", str(d)], cwd=ROOT, check=True)
    return d


def read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], [[struct.pack("<d", float(x)) for x in r] for r in rows[1:]]


@pytest.mark.parametrize("system", ["single-joint-tsm", "robot-circle-tsm"])
def test_fmpy_closed_loop_is_bitwise_nsa_master(fmu_dir, tmp_path, system):
    src = ROOT / "models" / f"{system}.system.toml"
    ours = tmp_path / "fmpy.csv"
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "fmpy_closed_loop.py"), str(src),
         "--fmu-dir", str(fmu_dir), "--out", str(ours), "--stop", "1.0"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "rows" in out.stdout
    sysfile = tmp_path / f"{system}.system.toml"
    sysfile.write_text(src.read_text().replace("../target/fmu/", f"{fmu_dir}/"))
    master = tmp_path / "master.csv"
    subprocess.run(
        [CARGO, "run", "--release", "--", "cosim", str(sysfile), "--stop", "1.0", "--out", str(master)],
        cwd=ROOT, check=True, capture_output=True,
    )
    h1, r1 = read(ours)
    h2, r2 = read(master)
    assert h1 == h2
    assert len(r1) == len(r2) == 101
    for k, (a, b) in enumerate(zip(r1, r2)):
        assert a == b, f"{system}: row {k} differs (t = {struct.unpack('<d', a[0])[0]})"


@pytest.mark.parametrize("system", ["single-joint-tsm", "robot-circle-tsm"])
def test_fmi3_pair_through_fmpy_is_bitwise_the_fmi2_pair(fmu_dir, tmp_path, system):
    """The FMI 3.0 pair (fmi3/NsaController.fmu, fmi3/NsaRobot.fmu) driven by FMPy's FMU3Slave
    in the example's loop, 12 s of the experiment, gives bit for bit the CSV of the FMI 2.0
    pair through nsa-cosim (itself bitwise FMPy's FMU2Slave loop, above)."""
    src = ROOT / "models" / f"{system}.system.toml"
    ours = tmp_path / "fmpy3.csv"
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "fmpy_closed_loop.py"), str(src),
         "--fmu-dir", str(fmu_dir), "--out", str(ours), "--fmi-version", "3"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    sysfile = tmp_path / f"{system}.system.toml"
    sysfile.write_text(src.read_text().replace("../target/fmu/", f"{fmu_dir}/"))
    master = tmp_path / "master.csv"
    subprocess.run(
        [CARGO, "run", "--release", "--", "cosim", str(sysfile), "--out", str(master)],
        cwd=ROOT, check=True, capture_output=True,
    )
    h1, r1 = read(ours)
    h2, r2 = read(master)
    assert h1 == h2
    assert len(r1) == len(r2) == 1201
    for k, (a, b) in enumerate(zip(r1, r2)):
        assert a == b, f"{system}: row {k} differs (t = {struct.unpack('<d', a[0])[0]})"


def test_omsimulator_script_reads_our_ssp(fmu_dir, tmp_path):
    """`examples/omsimulator_ssp.py` reads the names, step and stop from an SSP we export; with
    no OMSimulator (CI) it says so and exits 2, and the test is skipped saying why; where
    OMSimulator is there (a build of scripts/build-omsimulator.sh, or an installed Python
    package) it runs the SSP and its result must agree with nsa-cosim's CSV to 1e-9."""
    src = ROOT / "models" / "single-joint-tsm.system.toml"
    sysfile = tmp_path / "single-joint-tsm.system.toml"
    sysfile.write_text(src.read_text().replace("../target/fmu/", f"{fmu_dir}/"))
    ssp, nsa = tmp_path / "single_joint.ssp", tmp_path / "nsa.csv"
    # `--export-ssp` exports and exits without simulating: the CSV is a run of its own.
    for out_args in (["--export-ssp", str(ssp)], ["--out", str(nsa)]):
        subprocess.run(
            [CARGO, "run", "--release", "--", "cosim", str(sysfile), "--stop", "0.5", *out_args],
            cwd=ROOT, check=True, capture_output=True,
        )
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "omsimulator_ssp.py"), str(ssp),
         "--result", str(tmp_path / "oms.csv"), "--compare", str(nsa)],
        capture_output=True, text=True, cwd=tmp_path,
    )
    assert "model single_joint_tsm, system single_joint_tsm, components controller, plant" in out.stdout, out
    assert "step 0.001 s" in out.stdout
    sys.path.insert(0, str(ROOT / "examples"))
    import omsimulator_ssp  # noqa: PLC0415

    if omsimulator_ssp.load_omsimulator() is None:
        assert out.returncode == 2, out
        assert "OMSimulator is not installed" in out.stderr
        pytest.skip("OMSimulator is absent, the comparison with nsa-cosim was not run: "
                    f"{omsimulator_ssp.find_omsimulator()[2]}")
    assert out.returncode == 0, out.stderr
    worst = float(out.stdout.split("max |OMSimulator - nsa-cosim| = ")[1].split()[0])
    assert worst <= 1e-9


def test_omsimulator_script_refuses_a_non_ssp(tmp_path):
    bad = tmp_path / "not.ssp"
    bad.write_text("hello")
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "omsimulator_ssp.py"), str(bad)],
        capture_output=True, text=True,
    )
    assert out.returncode == 1
    assert f"{bad}: not an SSP archive" in out.stderr


def test_fmpy_with_no_start_values_runs_the_single_joint_experiment_bitwise(fmu_dir, tmp_path):
    """With no start values the FMUs run the paper's single-joint experiment: the FMPy example on a system file with the
    connections and no start value at all gives, over the full 12 s, bitwise the CSV that
    `nsa-cosim cosim` writes for the committed single-joint TSM system (every start value set,
    bitwise the monolithic loop: tests/cosim/master_models.rs)."""
    import tomllib

    src = ROOT / "models" / "single-joint-tsm.system.toml"
    text = src.read_text()
    system = tomllib.loads(text)
    assert system["instances"]["controller"]["start"], "the committed system sets start values"
    bare = tmp_path / "defaults.system.toml"
    lines = ["connections = ["] + [f'  "{c}",' for c in system["connections"]] + ["]", ""]
    for name, inst in system["instances"].items():
        lines += [f"[instances.{name}]", f'fmu = "{fmu_dir}/{pathlib.Path(inst["fmu"]).name}"', ""]
    sim = system["simulation"]
    lines += ["[simulation]", f"start = {sim['start']!r}", f"stop = {sim['stop']!r}",
              f"step = {sim['step']!r}", f"output_interval = {sim['output_interval']!r}",
              "record = ["] + [f'  "{r}",' for r in sim["record"]] + ["]", ""]
    bare.write_text("\n".join(lines))
    assert "start]" not in bare.read_text()
    ours = tmp_path / "fmpy-defaults.csv"
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "fmpy_closed_loop.py"), str(bare),
         "--out", str(ours)],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    sysfile = tmp_path / "single-joint-tsm.system.toml"
    sysfile.write_text(text.replace("../target/fmu/", f"{fmu_dir}/"))
    master = tmp_path / "master.csv"
    subprocess.run(
        [CARGO, "run", "--release", "--", "cosim", str(sysfile), "--out", str(master)],
        cwd=ROOT, check=True, capture_output=True,
    )
    h1, r1 = read(ours)
    h2, r2 = read(master)
    assert h1 == h2
    assert len(r1) == len(r2) == 1201
    for k, (a, b) in enumerate(zip(r1, r2)):
        assert a == b, f"row {k} differs (t = {struct.unpack('<d', a[0])[0]})"
