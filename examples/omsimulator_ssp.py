"""Run an SSP that `nsa-cosim` exported (both NSA FMUs and their connections) in OMSimulator,
and optionally compare its result with the CSV `nsa-cosim cosim` wrote for the same system.

UNTESTED IN CI: OMSimulator is not installable on the project's machines (its PyPI package is a
source distribution whose build downloads the binaries from build.openmodelica.org, which those
machines cannot reach), so this script has never run against a real
OMSimulator in our CI. `tests/python/test_examples.py` checks only what can be checked without
it: the script reads the exported SSD (model, system and component names, step, stop) and, with
no OMSimulator installed, exits with status 2 and says so.

    cargo run --release -- cosim models/single-joint-tsm.system.toml \
        --export-ssp single_joint.ssp --out nsa.csv
    python examples/omsimulator_ssp.py single_joint.ssp --result oms.csv --compare nsa.csv

It uses OMSimulator's classic Python API (`from OMSimulator import OMSimulator`: `importFile`,
`setResultFile`, `instantiate`, `initialize`, `simulate`, `getReal`, `terminate`, `delete`),
which OMSimulator 2.x and 3.0 both ship. The system's step comes from the `oms:FixedStepMaster`
annotation our exporter writes; the stop time from `ssd:DefaultExperiment`.
"""

import argparse
import csv
import sys
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"


def read_ssd(ssp):
    """Names, step and stop from an exported SSP's SystemStructure.ssd (ValueError on a file that
    is not one of ours or not an SSP)."""
    try:
        with zipfile.ZipFile(ssp) as z:
            text = z.read("SystemStructure.ssd")
    except (OSError, zipfile.BadZipFile, KeyError) as e:
        raise ValueError(f"{ssp}: not an SSP archive with a SystemStructure.ssd ({e})") from None
    root = ET.fromstring(text)
    system = root.find(f"{{{SSD_NS}}}System")
    if system is None:
        raise ValueError(f"{ssp}: SystemStructure.ssd has no ssd:System")
    components = [c.get("name") for c in system.iter() if c.tag.endswith("}Component")]
    step = None
    for el in system.iter():
        if el.tag.endswith("}FixedStepMaster"):
            step = float(el.get("stepSize"))
    exp = root.find(f"{{{SSD_NS}}}DefaultExperiment")
    stop = float(exp.get("stopTime")) if exp is not None and exp.get("stopTime") else None
    return {"model": root.get("name"), "system": system.get("name"), "components": components,
            "step": step, "stop": stop}


def load_omsimulator():
    try:
        from OMSimulator import OMSimulator  # noqa: PLC0415 (optional dependency)
    except ImportError:
        return None
    return OMSimulator()


def compare(oms_csv, nsa_csv):
    """Largest absolute difference over the columns both CSVs have (OMSimulator names a column
    `model.root.inst.var`, nsa-cosim `inst.var`), at the rows whose times agree."""
    def rows(path):
        with open(path) as f:
            r = list(csv.reader(f))
        return r[0], r[1:]

    h_oms, r_oms = rows(oms_csv)
    h_nsa, r_nsa = rows(nsa_csv)
    by_time = {float(r[0]): r for r in r_oms}
    worst, n = 0.0, 0
    for j, name in enumerate(h_nsa[1:], start=1):
        k = next((i for i, h in enumerate(h_oms) if h.endswith("." + name)), None)
        if k is None:
            continue
        for r in r_nsa:
            o = by_time.get(float(r[0]))
            if o is not None:
                worst = max(worst, abs(float(o[k]) - float(r[j])))
                n += 1
    return worst, n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ssp", type=Path, help="an SSP written by `nsa-cosim cosim --export-ssp`")
    ap.add_argument("--result", type=Path, default=Path("oms.csv"), help="OMSimulator's result CSV")
    ap.add_argument("--stop", type=float, help="stop time (default: the SSP's DefaultExperiment)")
    ap.add_argument("--compare", type=Path, help="nsa-cosim's CSV of the same system")
    args = ap.parse_args(argv)

    try:
        ssd = read_ssd(args.ssp)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"model {ssd['model']}, system {ssd['system']}, components {', '.join(ssd['components'])}, "
          f"step {ssd['step']} s, stop {ssd['stop']} s")

    oms = load_omsimulator()
    if oms is None:
        print("OMSimulator is not installed (`from OMSimulator import OMSimulator` failed); "
              "nothing was simulated", file=sys.stderr)
        return 2
    model, status = oms.importFile(str(args.ssp))
    if status != 0:
        print(f"error: OMSimulator could not import {args.ssp} (status {status})", file=sys.stderr)
        return 1
    stop = args.stop if args.stop is not None else ssd["stop"]
    if stop is not None:
        oms.setStopTime(model, stop)
    oms.setResultFile(model, str(args.result))
    for call in (oms.instantiate, oms.initialize, oms.simulate):
        status = call(model)
        if status not in (0, 1):
            print(f"error: OMSimulator {call.__name__} returned status {status}", file=sys.stderr)
            oms.delete(model)
            return 1
    oms.terminate(model)
    oms.delete(model)
    print(f"wrote {args.result}")
    if args.compare:
        worst, n = compare(args.result, args.compare)
        print(f"max |OMSimulator - nsa-cosim| = {worst:.3e} over {n} values")
    return 0


if __name__ == "__main__":
    sys.exit(main())
