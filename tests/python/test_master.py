"""The co-simulation master (`nsa-cosim cosim`) against third-party FMUs built with pythonfmu
(sources in tests/python/fixtures/) and against FMPy, plus its MCAP output read back with the
`mcap` package, its SSP export validated against the SSP XSD with lxml and read with FMPy's
SSD reader, SSP files written as other tools write them, and bad input.

pythonfmu's binaries do not link libpython; they expect the host process to provide it (FMPy
runs inside Python, so it does). Our master is a Rust program, so the tests pass
`--preload <libpython3.x.so>` (see nsa_fmi2::import::OpenOptions::preload).
"""

import csv
import io
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).resolve().parent / "fixtures"
SSP_SCHEMAS = ROOT / "tests" / "schemas" / "ssp"


def libpython():
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip("this Python has no shared libpython; pythonfmu FMUs cannot load in a non-Python host")
    libdir = sysconfig.get_config_var("LIBDIR")
    name = sysconfig.get_config_var("LDLIBRARY")
    path = Path(libdir) / name
    if not path.exists():
        pytest.skip(f"{path} not found")
    return str(path)


@pytest.fixture(scope="session")
def cli():
    exe = ROOT / "target" / "release" / "nsa-cosim"
    if os.environ.get("NSA_COSIM_BIN"):
        exe = Path(os.environ["NSA_COSIM_BIN"])
    if not exe.exists():
        subprocess.run(
            ["cargo", "build", "--release", "--bin", "nsa-cosim"], cwd=ROOT, check=True
        )
    return exe


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("pyfmus")
    pythonfmu = Path(sys.executable).parent / "pythonfmu"
    for name in ["PyPlant", "PyController"]:
        subprocess.run(
            [str(pythonfmu), "build", "-f", str(FIXTURES / f"{name}.py"), "-d", str(out)],
            check=True,
            capture_output=True,
        )
    return out


def run_cli(cli, args, tmpdir=None, check=True):
    env = dict(os.environ)
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
        env["NSA_FMU_CACHE"] = "off"  # these runs check the uncached temporary unpack
    p = subprocess.run(
        [str(cli), "cosim", *map(str, args)], capture_output=True, text=True, env=env
    )
    if check and p.returncode != 0:
        raise AssertionError(f"cosim failed ({p.returncode}):\n{p.stderr}")
    return p


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return header, data


def write_system(path, text):
    path.write_text(text)
    return path


def loop_system(tmp_path, fmus, algorithm="gauss-seidel", stop=2.0, step=0.05):
    return write_system(
        tmp_path / f"loop-{algorithm}.toml",
        f"""connections = ["plant.y -> ctrl.e", "ctrl.y -> plant.u"]
[instances.plant]
fmu = "{fmus / 'PyPlant.fmu'}"
start = {{ a = 0.5, x0 = 1.0 }}
[instances.ctrl]
fmu = "{fmus / 'PyController.fmu'}"
start = {{ r = 1.0, kp = 2.0 }}
[simulation]
stop = {stop}
step = {step}
algorithm = "{algorithm}"
record = ["plant.y", "ctrl.y"]
""",
    )


def test_a_pythonfmu_fmu_without_preload_says_what_to_preload(cli, fmus, tmp_path):
    """Without libpython loaded first, a pythonfmu binary cannot resolve Python's symbols; the
    error names the missing symbol and points at --preload."""
    if os.environ.get("NSA_FMI2_PRELOAD"):
        pytest.skip("NSA_FMI2_PRELOAD is set")
    sysfile = write_system(
        tmp_path / "plant.toml",
        f"""[instances.plant]
fmu = "{fmus / 'PyPlant.fmu'}"
[simulation]
stop = 0.2
step = 0.1
""",
    )
    p = run_cli(cli, [sysfile], check=False)
    assert p.returncode != 0
    if "undefined symbol" not in p.stderr:
        pytest.skip("this libpython is linked into the binary's process already: " + p.stderr[-300:])
    assert "--preload" in p.stderr and "libpython" in p.stderr, p.stderr


def test_single_fmu_equals_fmpy(cli, fmus, tmp_path):
    from fmpy import simulate_fmu

    lp = libpython()
    fmu = fmus / "PyPlant.fmu"
    sysfile = write_system(
        tmp_path / "plant.toml",
        f"""[instances.plant]
fmu = "{fmu}"
[simulation]
stop = 3.0
step = 0.1
record = ["plant.y"]
""",
    )
    out = tmp_path / "plant.csv"
    run_cli(
        cli,
        [sysfile, "--preload", lp, "--set", "plant.u=0.75", "--set", "plant.a=0.3", "--out", out],
    )
    header, ours = read_csv(out)
    assert header == ["time", "plant.y"]
    ref = simulate_fmu(
        str(fmu),
        start_time=0.0,
        stop_time=3.0,
        output_interval=0.1,
        start_values={"u": 0.75, "a": 0.3},
        output=["y"],
    )
    assert len(ref) == len(ours) == 31
    np.testing.assert_allclose(ours[:, 0], ref["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours[:, 1], ref["y"], rtol=1e-12, atol=1e-14)
    # Not trivially constant: the state moved from x0 = 1 towards u/a = 2.5.
    assert ours[-1, 1] > 1.5


def fmpy_reference_loop(fmus, tmp_path, stop, step, gauss_seidel):
    """The same coupled loop driven by FMPy's FMU2Slave: propagate at t_k (plant output to
    controller, then the controller's feedthrough output to the plant), step the plant, (for
    Gauss-Seidel: pass its new output on), step the controller."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    inst = {}
    for name, file, starts in [
        ("plant", "PyPlant.fmu", {"a": 0.5, "x0": 1.0}),
        ("ctrl", "PyController.fmu", {"r": 1.0, "kp": 2.0}),
    ]:
        md = read_model_description(str(fmus / file))
        d = extract(str(fmus / file), unzipdir=str(tmp_path / f"ref-{name}"))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        f = FMU2Slave(
            guid=md.guid,
            unzipDirectory=d,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        f.instantiate()
        f.setupExperiment(startTime=0.0, stopTime=stop)
        for k, v in starts.items():
            f.setReal([vr[k]], [v])
        f.enterInitializationMode()
        f.exitInitializationMode()
        inst[name] = (f, vr)
    (p, pv), (c, cv) = inst["plant"], inst["ctrl"]

    def p2c():
        c.setReal([cv["e"]], p.getReal([pv["y"]]))

    def c2p():
        p.setReal([pv["u"]], c.getReal([cv["y"]]))

    rows = []
    n = round(stop / step)
    p2c()
    c2p()
    rows.append((0.0, p.getReal([pv["y"]])[0], c.getReal([cv["y"]])[0]))
    for k in range(n):
        t = k * step
        p.doStep(t, step)
        if gauss_seidel:
            p2c()
        c.doStep(t, step)
        p2c()
        c2p()
        rows.append(((k + 1) * step, p.getReal([pv["y"]])[0], c.getReal([cv["y"]])[0]))
    for f, _ in inst.values():
        f.terminate()
        f.freeInstance()
    return np.array(rows)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_coupled_pythonfmus_equal_fmpy_driven_loop(cli, fmus, tmp_path, algorithm):
    lp = libpython()
    sysfile = loop_system(tmp_path, fmus, algorithm)
    out = tmp_path / "loop.csv"
    p = run_cli(cli, [sysfile, "--preload", lp, "--out", out, "--json"])
    summary = json.loads(p.stdout)
    assert summary["steps"] == 40
    assert summary["steps_per_s"] > 0
    header, ours = read_csv(out)
    assert header == ["time", "plant.y", "ctrl.y"]
    ref = fmpy_reference_loop(fmus, tmp_path, 2.0, 0.05, algorithm == "gauss-seidel")
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-14)
    assert summary["outputs"]["plant.y"] == pytest.approx(ref[-1, 1], rel=1e-12)
    # The loop is stable and settles near the closed-loop equilibrium kp r / (a + kp) = 0.8.
    assert abs(ours[-1, 1] - 0.8) < 0.05


def test_mcap_output_is_readable(cli, fmus, tmp_path):
    from mcap.reader import make_reader

    lp = libpython()
    sysfile = loop_system(tmp_path, fmus, stop=1.0, step=0.1)
    out = tmp_path / "loop.mcap"
    run_cli(cli, [sysfile, "--preload", lp, "--out", out])
    csv_out = tmp_path / "loop.csv"
    run_cli(cli, [sysfile, "--preload", lp, "--out", csv_out])
    _, ours = read_csv(csv_out)
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"plant", "ctrl"}
        for c in topics.values():
            assert c.message_encoding == "json"
            schema = summary.schemas[c.schema_id]
            assert schema.encoding == "jsonschema"
            js = json.loads(schema.data)
            assert js["type"] == "object" and "time" in js["properties"]
        msgs = {"plant": [], "ctrl": []}
        for schema, channel, message in reader.iter_messages():
            body = json.loads(message.data)
            assert message.log_time == round(body["time"] * 1e9)
            msgs[channel.topic].append(body)
    assert len(msgs["plant"]) == len(ours) == 11
    np.testing.assert_array_equal([m["y"] for m in msgs["plant"]], ours[:, 1])
    np.testing.assert_array_equal([m["y"] for m in msgs["ctrl"]], ours[:, 2])


def find_ssp_schemas():
    if not (SSP_SCHEMAS / "SystemStructureDescription.xsd").exists():
        pytest.fail(f"SSP schemas not found in {SSP_SCHEMAS}")
    return SSP_SCHEMAS


def test_ssp_export_validates_and_runs_the_same(cli, fmus, tmp_path):
    from lxml import etree

    lp = libpython()
    sysfile = loop_system(tmp_path, fmus, stop=1.0, step=0.1)
    ssp = tmp_path / "loop.ssp"
    run_cli(cli, [sysfile, "--export-ssp", ssp])
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        assert {"SystemStructure.ssd", "resources/PyPlant.fmu", "resources/PyController.fmu"} <= names
        ssd = z.read("SystemStructure.ssd")
    d = find_ssp_schemas()
    schema = etree.XMLSchema(etree.parse(str(d / "SystemStructureDescription.xsd")))
    doc = etree.parse(io.BytesIO(ssd))
    assert schema.validate(doc), schema.error_log
    pv = etree.XMLSchema(etree.parse(str(d / "SystemStructureParameterValues.xsd")))
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    sets = doc.findall(".//ssv:ParameterSet", ns)
    assert len(sets) == 2
    for s in sets:
        assert pv.validate(etree.ElementTree(s)), pv.error_log
    check_omsimulator_view(doc, "loop_gauss_seidel", step=0.1, start=0.0, stop=1.0)
    read_with_fmpy(ssp)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run_cli(cli, [sysfile, "--preload", lp, "--out", a])
    run_cli(cli, [ssp, "--preload", lp, "--out", b])
    assert a.read_text() == b.read_text()


SSD_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}


def check_omsimulator_view(doc, name, step, start, stop):
    """What OMSimulator's oms_importFile reads: identifier names, the system type and step from
    its own annotation on the system (first ssc:Annotation, oms: prefix), start and stop from
    DefaultExperiment. (OMSimulator itself is not installed here; this checks the XML.)"""
    import re

    root = doc.getroot()
    ident = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
    assert root.get("name") == name
    system = root.find("ssd:System", SSD_NS)
    assert system.get("name") == name
    for c in system.findall("ssd:Elements/ssd:Component", SSD_NS):
        assert ident.match(c.get("name")), c.get("name")
    ann = system.find("ssd:Annotations/ssc:Annotation", SSD_NS)
    assert ann.get("type") == "org.openmodelica"
    master = ann.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", SSD_NS)
    assert master is not None and master.prefix == "oms"
    assert master.get("description") == "oms-ma"
    assert float(master.get("stepSize")) == step
    de = root.find("ssd:DefaultExperiment", SSD_NS)
    assert (float(de.get("startTime")), float(de.get("stopTime"))) == (start, stop)


def read_with_fmpy(ssp):
    """FMPy's SSD reader, which validates against the SSP 1.0 XSD it ships."""
    from fmpy.ssp.ssd import read_ssd

    return read_ssd(str(ssp), validate=True)


def test_ssp_export_of_every_fmi_type_is_valid_with_enumerations_and_units(cli, tmp_path):
    from lxml import etree

    fmu = make_zip(
        tmp_path / "AllTypes.fmu",
        {"modelDescription.xml": (FIXTURES / "AllTypes" / "modelDescription.xml").read_bytes()},
    )
    sysfile = write_system(
        tmp_path / "all-types.toml",
        f"""[instances.block]
fmu = "{fmu}"
start = {{ mode = 2, gain = 1.5, on = true, text = "a<b" }}
[simulation]
stop = 1.0
step = 0.1
""",
    )
    ssp = tmp_path / "types.ssp"
    run_cli(cli, [sysfile, "--export-ssp", ssp])
    with zipfile.ZipFile(ssp) as z:
        doc = etree.parse(io.BytesIO(z.read("SystemStructure.ssd")))
    d = find_ssp_schemas()
    schema = etree.XMLSchema(etree.parse(str(d / "SystemStructureDescription.xsd")))
    assert schema.validate(doc), schema.error_log
    types = {}
    for c in doc.iterfind(".//ssd:Component/ssd:Connectors/ssd:Connector", SSD_NS):
        (t,) = list(c)
        types[c.get("name")] = (etree.QName(t).localname, t.get("name") or t.get("unit"))
    assert types == {
        "mode": ("Enumeration", "Mode"),
        "mode_out": ("Enumeration", "Mode"),
        "angle": ("Real", "rad"),
        "torque": ("Real", "N.m"),
        "gain": ("Real", None),
        "label_unit": ("Real", None),
        "count": ("Integer", None),
        "on": ("Boolean", None),
        "text": ("String", None),
    }
    (enum,) = doc.findall("ssd:Enumerations/ssc:Enumeration", SSD_NS)
    assert enum.get("name") == "Mode"
    assert [(i.get("name"), i.get("value")) for i in enum] == [("off", "1"), ("slow", "2"), ("fast", "3")]
    ssd = read_with_fmpy(ssp)
    units = {u.name: (u.kg, u.m, u.s, u.rad, u.factor, u.offset) for u in ssd.units}
    assert units == {"N.m": (1, 2, -2, 0, 1.0, 0.0), "rad": (0, 0, 0, 1, 1.0, 0.0)}
    (component,) = ssd.system.elements
    assert component.name == "block"


def third_party_ssp(path, fmus, system_annotation="", experiment=""):
    """The loop of loop_system as an SSP written by another tool: no nsa-cosim annotation."""
    ssd = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS['ssd']}" xmlns:ssc="{SSD_NS['ssc']}"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:oms="{SSD_NS['oms']}" version="1.0" name="loop">
  <ssd:System name="Root">
    <ssd:Elements>
      <ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="resources/PyPlant.fmu">
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
            <ssv:Parameter name="a"><ssv:Real value="0.5"/></ssv:Parameter>
            <ssv:Parameter name="x0"><ssv:Real value="1.0"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="ctrl" type="application/x-fmu-sharedlibrary" source="resources/PyController.fmu">
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="c"><ssv:Parameters>
            <ssv:Parameter name="r"><ssv:Real value="1.0"/></ssv:Parameter>
            <ssv:Parameter name="kp"><ssv:Real value="2.0"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="y" endElement="ctrl" endConnector="e"/>
      <ssd:Connection startElement="ctrl" startConnector="y" endElement="plant" endConnector="u"/>
    </ssd:Connections>
    {system_annotation}
  </ssd:System>
  {experiment}
</ssd:SystemStructureDescription>
"""
    return make_zip(
        path,
        {
            "SystemStructure.ssd": ssd,
            "resources/PyPlant.fmu": (fmus / "PyPlant.fmu").read_bytes(),
            "resources/PyController.fmu": (fmus / "PyController.fmu").read_bytes(),
        },
    )


def test_third_party_ssp_runs_with_cli_step_and_stop(cli, fmus, tmp_path):
    lp = libpython()
    ssp = third_party_ssp(tmp_path / "plain.ssp", fmus)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run_cli(cli, [loop_system(tmp_path, fmus, stop=1.0, step=0.1), "--preload", lp, "--out", a])
    run_cli(cli, [ssp, "--step", "0.1", "--stop", "1.0", "--preload", lp, "--out", b])
    ha, da = read_csv(a)
    hb, db = read_csv(b)
    for name in ["time", "plant.y", "ctrl.y"]:
        np.testing.assert_array_equal(da[:, ha.index(name)], db[:, hb.index(name)])
    p = run_cli(cli, [ssp, "--preload", lp], check=False)
    assert p.returncode != 0
    assert "plain.ssp" in p.stderr and "--step" in p.stderr and "--stop" in p.stderr, p.stderr
    assert "panicked" not in p.stderr

    # As OMSimulator writes it: the step from oms:FixedStepMaster, start/stop from
    # DefaultExperiment.
    oms = third_party_ssp(
        tmp_path / "oms.ssp",
        fmus,
        system_annotation="""<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>
          <oms:SimulationInformation><oms:FixedStepMaster description="oms-ma" stepSize="0.100000"
            absoluteTolerance="0.000100" relativeTolerance="0.000100"/></oms:SimulationInformation>
        </oms:Annotations></ssc:Annotation></ssd:Annotations>""",
        experiment='<ssd:DefaultExperiment startTime="0.000000" stopTime="1.000000"/>',
    )
    c = tmp_path / "c.csv"
    run_cli(cli, [oms, "--preload", lp, "--out", c])
    hc, dc = read_csv(c)
    for name in ["time", "plant.y", "ctrl.y"]:
        np.testing.assert_array_equal(da[:, ha.index(name)], dc[:, hc.index(name)])


def make_zip(path, entries):
    with zipfile.ZipFile(path, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return path


def broken_fmus(fmus, d):
    """(label, fmu path, expected text in the error) for each kind of bad FMU."""
    with zipfile.ZipFile(fmus / "PyPlant.fmu") as z:
        md = z.read("modelDescription.xml").decode()
        so = z.read("binaries/linux64/PyPlant.so")
    cases = []
    cases.append(("missing file", d / "nope.fmu", "nope.fmu"))
    (d / "text.fmu").write_text("plain text")
    cases.append(("not a zip", d / "text.fmu", "not a zip"))
    cases.append(
        ("no modelDescription.xml", make_zip(d / "nomd.fmu", {"binaries/linux64/PyPlant.so": so}), "modelDescription.xml")
    )
    cases.append(
        (
            "malformed XML",
            make_zip(d / "bad.fmu", {"modelDescription.xml": md.replace("</ModelVariables>", "")}),
            "line",
        )
    )
    cases.append(
        ("missing binary", make_zip(d / "nobin.fmu", {"modelDescription.xml": md}), "binaries/linux64/PyPlant.so")
    )
    src = d / "partial.c"
    src.write_text('const char* fmi2GetVersion(void) { return "2.0"; }\n')
    lib = d / "PyPlant.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    cases.append(
        (
            "missing symbol",
            make_zip(d / "nosym.fmu", {"modelDescription.xml": md, "binaries/linux64/PyPlant.so": lib.read_bytes()}),
            "fmi2GetTypesPlatform",
        )
    )
    return cases


def test_bad_fmus_fail_cleanly(cli, fmus, tmp_path):
    lp = libpython()
    d = tmp_path / "bad"
    d.mkdir()
    for label, fmu, expected in broken_fmus(fmus, d):
        sysfile = write_system(
            d / "sys.toml",
            f"""[instances.p]
fmu = "{fmu}"
[simulation]
stop = 1.0
step = 0.1
""",
        )
        tmp = tmp_path / f"tmp-{label.replace(' ', '-')}"
        tmp.mkdir()
        p = run_cli(cli, [sysfile, "--preload", lp], tmpdir=tmp, check=False)
        assert p.returncode != 0, label
        assert "error:" in p.stderr and expected in p.stderr, f"{label}: {p.stderr}"
        assert "instance 'p'" in p.stderr, f"{label}: {p.stderr}"
        assert "panicked" not in p.stderr, f"{label}: {p.stderr}"
        assert list(tmp.iterdir()) == [], f"{label}: temporary files left behind"


@pytest.mark.parametrize(
    "connection, expected",
    [
        ("plant.nope -> ctrl.e", "instance 'plant' has no variable 'nope'"),
        ("nobody.y -> ctrl.e", "no instance named 'nobody'"),
        ("plant.u -> ctrl.e", "causality 'input', expected 'output'"),
        ("plant.y -> ctrl.y", "causality 'output', expected 'input'"),
        ("ctrl.steps -> plant.u", "type mismatch (Integer -> Real)"),
    ],
)
def test_bad_connections_fail_cleanly(cli, fmus, tmp_path, connection, expected):
    sysfile = write_system(
        tmp_path / "badconn.toml",
        f"""connections = ["{connection}"]
[instances.plant]
fmu = "{fmus / 'PyPlant.fmu'}"
[instances.ctrl]
fmu = "{fmus / 'PyController.fmu'}"
[simulation]
stop = 1.0
step = 0.1
""",
    )
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = run_cli(cli, [sysfile], tmpdir=tmp, check=False)
    assert p.returncode != 0
    assert expected in p.stderr, p.stderr
    assert "badconn.toml" in p.stderr, p.stderr
    assert "panicked" not in p.stderr
    assert list(tmp.iterdir()) == []


def test_missing_system_file_and_bad_flags(cli, tmp_path):
    p = run_cli(cli, [tmp_path / "none.toml"], check=False)
    assert p.returncode != 0 and "none.toml" in p.stderr
    p = run_cli(cli, [tmp_path / "none.toml", "--algorithm", "euler"], check=False)
    assert p.returncode != 0 and "euler" in p.stderr


@pytest.fixture(scope="session")
def our_fmus(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("ourfmus")
    subprocess.run([str(cli), "fmu", "--out", str(out)], check=True, capture_output=True)
    return out


def test_pythonfmu_controller_drives_our_plant_fmu(cli, fmus, our_fmus, tmp_path):
    """Third-party controller (pythonfmu, P law) coupled to our NsaRobot FMU (single-joint rig):
    the master's Jacobi run equals the same loop driven by FMPy."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    lp = libpython()
    plant_fmu = our_fmus / "NsaRobot.fmu"
    sysfile = write_system(
        tmp_path / "mixed.toml",
        f"""connections = ["plant.q_l[1] -> ctrl.e", "ctrl.y -> plant.tau_m[1]"]
[instances.ctrl]
fmu = "{fmus / 'PyController.fmu'}"
start = {{ r = 0.2, kp = 0.5 }}
[instances.plant]
fmu = "{plant_fmu}"
start = {{ configuration = 0 }}
[simulation]
stop = 0.5
step = 0.001
algorithm = "jacobi"
record = ["plant.q_l[1]", "ctrl.y"]
""",
    )
    out = tmp_path / "mixed.csv"
    run_cli(cli, [sysfile, "--preload", lp, "--out", out])
    _, ours = read_csv(out)

    def open_fmu(path, name):
        md = read_model_description(str(path))
        d = extract(str(path), unzipdir=str(tmp_path / f"x-{name}"))
        f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate()
        f.setupExperiment(startTime=0.0, stopTime=0.5)
        return f, {v.name: v.valueReference for v in md.modelVariables}

    c, cv = open_fmu(fmus / "PyController.fmu", "ctrl")
    p, pv = open_fmu(plant_fmu, "plant")
    c.setReal([cv["r"], cv["kp"]], [0.2, 0.5])
    p.setInteger([pv["configuration"]], [0])
    for f in (c, p):
        f.enterInitializationMode()
        f.exitInitializationMode()
    rows = []
    h = 0.001
    for k in range(501):
        t = k * h
        c.setReal([cv["e"]], p.getReal([pv["q_l[1]"]]))
        p.setReal([pv["tau_m[1]"]], c.getReal([cv["y"]]))
        rows.append((t, p.getReal([pv["q_l[1]"]])[0], c.getReal([cv["y"]])[0]))
        if k < 500:
            c.doStep(t, h)
            p.doStep(t, h)
    for f in (c, p):
        f.terminate()
        f.freeInstance()
    ref = np.array(rows)
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-15)
    # The joint moved towards r = 0.2 rad.
    assert ours[-1, 1] > 0.01
