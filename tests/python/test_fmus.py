"""The two FMUs (NsaController, NsaRobot) and the export-layer fixture through FMPy and the
FMI 2.0 XSD.

The FMUs are built by the test itself: `cargo run --release -- fmu --out <tmp>` once per
session (a no-op build when target/ is up to date). Set NSA_FMU_DIR to a directory that already
holds NsaController.fmu and NsaRobot.fmu to skip that step.
"""

import ctypes
import os
import pathlib
import subprocess
import tomllib
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from lxml import etree

ROOT = pathlib.Path(__file__).resolve().parents[2]
XSD = ROOT / "tests" / "schemas" / "fmi2" / "fmi2ModelDescription.xsd"
NAMES = ["NsaController", "NsaRobot"]
CARGO = os.environ.get("CARGO", "cargo")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    given = os.environ.get("NSA_FMU_DIR")
    if given:
        d = pathlib.Path(given)
    else:
        d = tmp_path_factory.mktemp("fmus")
        subprocess.run(
            [CARGO, "run", "--release", "--", "fmu", "--out", str(d)],
            cwd=ROOT,
            check=True,
        )
    for n in NAMES:
        assert (d / f"{n}.fmu").is_file(), f"{n}.fmu missing in {d}"
    return d


@pytest.fixture(scope="session")
def schema():
    return etree.XMLSchema(etree.parse(str(XSD)))


def fixture_xml():
    subprocess.run(
        # The workspace's libraries, as every other FMU build of the suite does (the same
        # feature resolution, so nothing is compiled a second time).
        [CARGO, "build", "--release", "--workspace", "--lib"],
        cwd=ROOT,
        check=True,
    )
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    lib = ctypes.CDLL(str(target / "release" / "libnsa_fmi2_fixture_oscillator.so"))
    lib.nsa_fmu_model_description.restype = ctypes.c_char_p
    return lib.nsa_fmu_model_description()


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problem(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []
    # FMPy reads the display units (FMI 2.0 section 2.2.2): deg of rad, mm of m, the factor
    # that shows a value of the unit in the display unit; the variables name them.
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    shown = {
        u.name: {d.name: (d.factor, d.offset) for d in u.displayUnits} for u in md.unitDefinitions
    }
    assert shown["rad"] == {"deg": (180 / np.pi, 0.0)}, shown
    assert shown["m"] == {"mm": (1000.0, 0.0)}, shown
    assert shown["N.m"] == {}, shown
    by_name = {v.name: v for v in md.modelVariables}
    assert (by_name["enc_l[1]"].unit, by_name["enc_l[1]"].displayUnit) == ("rad", "deg")
    assert (by_name["enc_l[3]"].unit, by_name["enc_l[3]"].displayUnit) == ("m", "mm")


@pytest.mark.parametrize("name", NAMES)
def test_model_description_validates_against_the_xsd(fmu_dir, schema, name):
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        names = z.namelist()
        assert f"binaries/linux64/{name}.so" in names
        assert "documentation/index.html" in names
        xml = z.read("modelDescription.xml")
    doc = etree.fromstring(xml)
    assert schema.validate(doc), schema.error_log
    assert doc.find("CoSimulation").get("modelIdentifier") == name


def test_fixture_model_description_validates_against_the_xsd(schema):
    doc = etree.fromstring(fixture_xml())
    assert schema.validate(doc), schema.error_log


@pytest.mark.parametrize("name", NAMES)
def test_initial_unknowns_declare_dependencies_without_the_inputs_they_do_not_feed(fmu_dir, name):
    """An InitialUnknown without a dependency list depends on every known, inputs included, so
    an importer sees an algebraic loop through each plant-controller connection at
    initialisation. Each one lists parameters and, at most, the inputs its output depends on
    directly at a communication point."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    direct = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}
    assert md.initialUnknowns, name
    for u in md.initialUnknowns:
        v = u.variable
        assert u.dependencies is not None, f"{name}: InitialUnknown {v.name} declares no dependencies"
        inputs = {d.name for d in u.dependencies if d.causality == "input"}
        assert inputs <= direct.get(v.name, set()), f"{name}: {v.name} at initialisation on {inputs}"
        others = [d.name for d in u.dependencies if d.causality not in ("input", "parameter")]
        assert not others, f"{name}: {v.name} depends on non-knowns {others}"
    if name == "NsaRobot":
        # The plant's outputs depend on no input directly: none at initialisation either.
        assert all(
            not any(d.causality == "input" for d in u.dependencies) for u in md.initialUnknowns
        )


def _const_input(names, values, stop, dt=1e-3):
    t = np.arange(0.0, stop + dt / 2, dt)
    dtype = [("time", np.float64)] + [(n, np.float64) for n in names]
    sig = np.zeros(len(t), dtype=dtype)
    sig["time"] = t
    for n, v in zip(names, values):
        sig[n] = v
    return sig


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_plant_rig_constant_torque_moves_link_and_deflects_spring_with_its_sign(fmu_dir, sign):
    r = simulate_fmu(
        str(fmu_dir / "NsaRobot.fmu"),
        fmi_type="CoSimulation",
        stop_time=0.3,
        step_size=1e-3,
        output_interval=1e-3,
        start_values={"configuration": 0},
        input=_const_input(["tau_m[1]"], [sign * 0.05], 0.3),
        output=["q_l[1]", "qd_l[1]", "phi[1]", "tau_k[1]"],
    )
    end = r[-1]
    assert sign * end["q_l[1]"] > 1e-3, end
    assert sign * end["qd_l[1]"] > 0.0, end
    assert sign * end["phi[1]"] > 0.0, end
    assert sign * end["tau_k[1]"] > 0.0, end
    # Starts at rest.
    assert r[0]["q_l[1]"] == 0.0


def test_plant_robot_yaw_torque_turns_the_yaw_joint(fmu_dir):
    r = simulate_fmu(
        str(fmu_dir / "NsaRobot.fmu"),
        fmi_type="CoSimulation",
        start_values={"configuration": 1},  # the default is the single-joint rig
        stop_time=0.3,
        step_size=1e-3,
        output_interval=1e-3,
        input=_const_input(["tau_m[1]"], [0.05], 0.3),
        output=["q_l[1]", "phi[1]", "p_ee[2]"],
    )
    end = r[-1]
    assert end["q_l[1]"] > 1e-3 and end["phi[1]"] > 0.0
    assert abs(end["p_ee[2]"]) > 0.0  # the end effector swings out of its start plane


def _rig_drive_ratio():
    p = tomllib.loads((ROOT / "models" / "nsa-joint.toml").read_text())
    return p["joint"]["motor"]["r1"] * p["joint"]["motor"]["r2"]


@pytest.mark.parametrize("law", [0, 1, 3])  # TSM, pd-cascade, pd-paper
@pytest.mark.parametrize("offset", [0.1, -0.1])
def test_controller_position_error_gives_a_restoring_torque(fmu_dir, law, offset):
    # Reference held at 0; link measured at `offset`, motor consistent with zero deflection.
    ratio = _rig_drive_ratio()
    r = simulate_fmu(
        str(fmu_dir / "NsaController.fmu"),
        fmi_type="CoSimulation",
        stop_time=0.02,
        step_size=1e-3,
        output_interval=1e-3,
        start_values={
            "configuration": 0,
            "law": law,
            "ref_amplitude[1]": 0.0,
            "ref_offset[1]": 0.0,
        },
        input=_const_input(["enc_l[1]", "enc_m[1]"], [offset, offset * ratio], 0.02),
        output=["tau_m[1]", "e[1]", "tau_k_star[1]"],
    )
    for row in r:
        assert row["e[1]"] == pytest.approx(-offset)
        if law == 3:
            # pd-paper commands the motor torque directly: no spring-torque command.
            assert row["tau_k_star[1]"] == 0.0, row
        else:
            assert np.sign(row["tau_k_star[1]"]) == -np.sign(offset), row
        assert np.sign(row["tau_m[1]"]) == -np.sign(offset), row


@pytest.mark.parametrize("name", NAMES)
def test_documentation_inside_the_fmu_explains_and_its_example_runs(fmu_dir, tmp_path, name):
    """documentation/index.html carries the equations, the ports, how to couple the FMU and a
    minimal FMPy example; the example runs as printed (paths aside) and prints what it says."""
    import html
    import re
    import zipfile

    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        page = z.read("documentation/index.html").decode()
    for section in ["What it implements", "Ports", "How to couple it", "Minimal example", "Variables"]:
        assert f"<h2>{section}" in page, f"{name}: no section {section!r}"
    assert "Eq. (1)" in page
    code = html.unescape(re.search(r"<pre>\n(.*?)</pre>", page, flags=re.S).group(1))
    for n in NAMES:
        code = code.replace(f'"{n}.fmu"', repr(str(fmu_dir / f"{n}.fmu")))
    scope = {}
    exec(compile(code, f"{name}/documentation/index.html", "exec"), scope)
    if name == "NsaController":
        e = scope["c"].getReal([scope["cv"]["e[1]"]])[0]
        assert 5e-4 < abs(e) < 2e-3, e  # "about -1e-3 rad"
    else:
        assert abs(scope["res"]["q_l[1]"][-1] - 29.88) < 0.01  # "about 29.88 rad"
