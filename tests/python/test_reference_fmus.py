"""Third-party FMUs through the master: the Modelica Reference FMUs (BouncingBall, Dahlquist,
Feedthrough, Resource, Stair, VanDerPol), built for FMI 3.0 and for FMI 2.0 by
`scripts/build-reference-fmus.sh CHECKOUT`, each run by `nsa-cosim cosim` (a system file of one
instance) and by FMPy's `simulate_fmu` with the same communication step, stop time and start
values, and the recorded outputs compared.

Both importers call the FMU's DoStep from t_k = t0 + k*h with step h (the master computes t_k
from k, FMPy as start_time + k*output_interval): the FMU does the same arithmetic in both, so
every recorded value is compared for equality (bitwise), with no tolerance. Integers are
compared as the integers they are (the master's CSV writes them as f64, exact up to 2^53; the
Feedthrough start values beyond that are chosen to be exact in f64, and the master refuses
one that is not).

Stair asks to end the simulation when its counter reaches 10 (at t = 9 s): the master ends
the run there and says so; FMPy stops there too. FMPy's FMI 3.0 loop records the last sample at
the communication point it asked for, the master at the FMU's lastSuccessfulTime (FMI 3.0
§4.2.1); the Reference FMU accumulates its own time in steps of 0.2, so the two times are
compared to 1e-12 s, the values exactly.

The test is skipped (saying why) when the Reference FMUs are not built: CI has no checkout of
them. The build puts them in target/reference-fmus (or $NSA_REFERENCE_FMUS), where this test
looks.
"""

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILT = Path(os.environ.get("NSA_REFERENCE_FMUS", ROOT / "target" / "reference-fmus"))

# Start values for every Feedthrough input: each integer type at an end of its range, the
# 64-bit ones at values whose f64 is exact (-2^63, and 2^64 - 2048: read through the Int64
# getter it would come back as -2048), so a getter or setter of the wrong width shows.
FEEDTHROUGH3 = {
    "Float32_continuous_input": 0.1,  # becomes the nearest Float32 in both importers
    "Float32_discrete_input": -3.5,
    "Float64_continuous_input": 1.25,
    "Float64_discrete_input": -2.5e5,
    "Int8_input": -128,
    "UInt8_input": 255,
    "Int16_input": -32768,
    "UInt16_input": 65535,
    "Int32_input": -2147483648,
    "UInt32_input": 4294967295,
    "Int64_input": -(2**63),
    "UInt64_input": 2**64 - 2048,
    "Boolean_input": True,
    "Enumeration_input": 2,
}
FEEDTHROUGH2 = {
    "Float64_continuous_input": 1.25,
    "Float64_discrete_input": -2.5e5,
    "Int32_input": -2147483648,
    "Boolean_input": True,
    "Enumeration_input": 2,
}

# (model, FMI version, step, stop, start values, recorded outputs)
CASES = [
    ("BouncingBall", 3, 0.01, 3.0, {}, ["h", "v"]),
    ("BouncingBall", 2, 0.01, 3.0, {}, ["h", "v"]),
    ("Dahlquist", 3, 0.1, 10.0, {"k": 2.5}, ["x"]),
    ("Dahlquist", 2, 0.1, 10.0, {"k": 2.5}, ["x"]),
    ("Feedthrough", 3, 0.1, 2.0, FEEDTHROUGH3, [n.replace("input", "output") for n in FEEDTHROUGH3]),
    ("Feedthrough", 2, 0.1, 2.0, FEEDTHROUGH2, [n.replace("input", "output") for n in FEEDTHROUGH2]),
    ("Resource", 3, 0.1, 1.0, {}, ["y"]),
    ("Resource", 2, 0.1, 1.0, {}, ["y"]),
    ("Stair", 3, 0.2, 10.0, {}, ["counter"]),
    ("Stair", 2, 0.2, 10.0, {}, ["counter"]),
    ("VanDerPol", 3, 0.01, 20.0, {"mu": 1.5}, ["x0", "x1"]),
    ("VanDerPol", 2, 0.01, 20.0, {"mu": 1.5}, ["x0", "x1"]),
]


def fmu_path(model, version):
    path = BUILT / f"fmi{version}" / f"{model}.fmu"
    if not path.exists():
        pytest.skip(
            f"{path} is not built: run `bash scripts/build-reference-fmus.sh CHECKOUT` with a "
            "checkout of https://github.com/modelica/Reference-FMUs (CI has none)"
        )
    return path


@pytest.fixture(scope="session")
def cli():
    exe = Path(os.environ.get("NSA_COSIM_BIN", ROOT / "target" / "release" / "nsa-cosim"))
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "nsa-cosim"], cwd=ROOT, check=True)
    return exe


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int) and not -(2**63) <= v < 2**63:
        return f'"{v}"'  # beyond a TOML integer: a string of digits
    if isinstance(v, float):
        return repr(v)
    return str(v)


def run_master(cli, tmp_path, fmu, step, stop, starts, outputs, name="m"):
    lines = [f"[instances.{name}]", f'fmu = "{fmu}"']
    if starts:
        lines.append(f"[instances.{name}.start]")
        lines += [f'"{k}" = {toml_value(v)}' for k, v in starts.items()]
    lines += [
        "[simulation]",
        f"stop = {stop!r}",
        f"step = {step!r}",
        "record = [" + ", ".join(f'"{name}.{o}"' for o in outputs) + "]",
    ]
    system = tmp_path / "system.toml"
    system.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    p = subprocess.run([str(cli), "cosim", str(system), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(out) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time"] + [f"{name}.{o}" for o in outputs], rows[0]
    cols = {h: [float(r[j]) for r in rows[1:]] for j, h in enumerate(rows[0])}
    return cols, p.stderr


def run_fmpy(fmu, step, stop, starts, outputs):
    from fmpy import simulate_fmu

    return simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        stop_time=stop,
        output_interval=step,
        start_values=starts,
        output=outputs,
    )


def exact(ours, theirs):
    """Equal as numbers: a float bitwise, an integer as that integer."""
    if isinstance(theirs, (np.integer, int)) and not isinstance(theirs, (bool, np.bool_)):
        return float(ours).is_integer() and int(ours) == int(theirs)
    return float(ours) == float(theirs)


@pytest.mark.parametrize("model,version,step,stop,starts,outputs", CASES, ids=[f"{c[0]}-fmi{c[1]}" for c in CASES])
def test_reference_fmu_through_the_master_equals_fmpy(cli, tmp_path, model, version, step, stop, starts, outputs):
    fmu = fmu_path(model, version)
    ours, log = run_master(cli, tmp_path, fmu, step, stop, starts, outputs)
    theirs = run_fmpy(fmu, step, stop, starts, outputs)
    t = np.array(ours["time"])
    assert len(t) == len(theirs["time"]), (len(t), len(theirs["time"]))
    assert len(t) > 10
    if model == "Stair":
        # Ends itself at t = 9 s (counter 10): the master's last sample is the FMU's
        # lastSuccessfulTime; it says who ended the run.
        assert "terminated by instance 'm'" in log, log
        assert abs(t[-1] - 9.0) < 1e-12, t[-1]
        assert ours["m.counter"][-1] == 10
        assert np.array_equal(t[:-1], theirs["time"][:-1])
        assert abs(t[-1] - theirs["time"][-1]) < 1e-12
    else:
        assert np.array_equal(t, theirs["time"]), "the communication points differ"
        assert t[-1] == stop
    for o in outputs:
        mine, ref = ours[f"m.{o}"], theirs[o]
        bad = [k for k in range(len(mine)) if not exact(mine[k], ref[k])]
        assert not bad, f"{model} FMI {version}: {o} differs first at t = {t[bad[0]]}: {mine[bad[0]]!r} vs {ref[bad[0]]!r}"
    if model == "Feedthrough":
        # Not constant zero: the start values went in and came out.
        assert ours["m.Int32_output"][-1] == -(2**31) and ours["m.Float64_discrete_output"][-1] == -2.5e5
        if version == 3:
            assert ours["m.Int8_output"][-1] == -128
            assert int(ours["m.UInt64_output"][-1]) == 2**64 - 2048
            assert int(ours["m.Int64_output"][-1]) == -(2**63)
            assert ours["m.Enumeration_output"][-1] == 2
    if model == "Resource":
        assert ours["m.y"][-1] == ord("a"), "y is the first byte of resources/y.txt"
