"""Run an SSP that `nsa-cosim` exported (both NSA FMUs and their connections) in OMSimulator,
and optionally compare its result with the CSV `nsa-cosim cosim` wrote for the same system.

UNTESTED IN CI: OMSimulator is not installable from PyPI on the project's machines (its PyPI
package is a source distribution whose build downloads the binaries from build.openmodelica.org,
which those machines cannot reach). `bash scripts/build-omsimulator.sh CHECKOUT` builds it from
an OMSimulator checkout into a cache directory (about 25 minutes on two cores); this script uses
that build when it is there (`find_omsimulator`: $NSA_OMSIMULATOR, else the default cache),
else an `OMSimulator` Python package on the path. `tests/python/test_examples.py` checks what
can be checked without it: the script reads the exported SSD (model, system and component
names, step, stop) and, with no OMSimulator, exits with status 2 and says so; with one, its
result must agree with nsa-cosim's.

    cargo run --release -- cosim models/single-joint-tsm.system.toml \
        --export-ssp single_joint.ssp --out nsa.csv
    python examples/omsimulator_ssp.py single_joint.ssp --result oms.csv --compare nsa.csv

It uses OMSimulator's classic Python API (`from OMSimulator import OMSimulator`: `importFile`,
`setResultFile`, `instantiate`, `initialize`, `simulate`, `getReal`, `terminate`, `delete`),
which OMSimulator 2.x and 3.0 both ship (not the later releases, whose Python API is new). The
system's step comes from the `oms:FixedStepMaster` annotation our exporter writes; the stop time
from `ssd:DefaultExperiment`. `--no-result` records nothing (an empty result file name, which
OMSimulator takes as no result file), for timing the simulation alone.
"""

import argparse
import csv
import os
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


STAMP = ".nsa-omsimulator"


def omsimulator_cache():
    """The cache directory scripts/build-omsimulator.sh builds into: $NSA_OMSIMULATOR, else
    ${XDG_CACHE_HOME:-$HOME/.cache}/nsa-cosim/omsimulator."""
    if os.environ.get("NSA_OMSIMULATOR"):
        return Path(os.environ["NSA_OMSIMULATOR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "nsa-cosim" / "omsimulator"


def find_omsimulator():
    """(executable, directory holding the `OMSimulator` Python package, where they come from) of
    a complete build of scripts/build-omsimulator.sh (its stamp written last), else the
    `OMSimulator` executable on PATH and no package directory; (None, None, why) when neither."""
    import shutil  # noqa: PLC0415

    prefix = omsimulator_cache() / "install"
    if (prefix / STAMP).is_file():
        exe = prefix / "bin" / "OMSimulator"
        # lib/, or the multiarch lib/x86_64-linux-gnu/ that OMSimulator's install uses
        # whatever CMAKE_INSTALL_LIBDIR says (its capi.py finds libOMSimulator.so beside it).
        pkgs = [prefix / "lib"] + sorted((prefix / "lib").glob("*-linux-gnu"))
        pkg = next((d for d in pkgs if (d / "OMSimulator" / "__init__.py").is_file()), None)
        return (exe if os.access(exe, os.X_OK) else None, pkg, f"the build in {prefix}")
    exe = shutil.which("OMSimulator")
    if exe:
        return Path(exe), None, "PATH"
    return None, None, (f"no build in {prefix} (bash scripts/build-omsimulator.sh CHECKOUT makes "
                        "one) and no OMSimulator executable on PATH")


def load_omsimulator():
    """OMSimulator's classic Python API, from the cached build if there is one, else from the
    path; None if neither imports."""
    _, pkg, _ = find_omsimulator()
    if pkg is not None and str(pkg) not in sys.path:
        sys.path.insert(0, str(pkg))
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
    ap.add_argument("--no-result", action="store_true", help="record nothing (no result file)")
    ap.add_argument("--interval", type=float,
                    help="result (logging) interval in s (default: OMSimulator's)")
    args = ap.parse_args(argv)
    if args.no_result and args.compare:
        ap.error("--compare needs a result: drop --no-result")

    try:
        ssd = read_ssd(args.ssp)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"model {ssd['model']}, system {ssd['system']}, components {', '.join(ssd['components'])}, "
          f"step {ssd['step']} s, stop {ssd['stop']} s")

    oms = load_omsimulator()
    if oms is None:
        print("OMSimulator is not installed (`from OMSimulator import OMSimulator` failed: "
              f"{find_omsimulator()[2]}); nothing was simulated", file=sys.stderr)
        return 2
    model, status = oms.importFile(str(args.ssp))
    if status != 0:
        print(f"error: OMSimulator could not import {args.ssp} (status {status})", file=sys.stderr)
        return 1
    stop = args.stop if args.stop is not None else ssd["stop"]
    if stop is not None:
        oms.setStopTime(model, stop)
    oms.setResultFile(model, "" if args.no_result else str(args.result))
    if args.interval is not None:
        oms.setLoggingInterval(model, args.interval)
    for call in (oms.instantiate, oms.initialize, oms.simulate):
        status = call(model)
        if status not in (0, 1):
            print(f"error: OMSimulator {call.__name__} returned status {status}", file=sys.stderr)
            oms.delete(model)
            return 1
    oms.terminate(model)
    oms.delete(model)
    if not args.no_result:
        print(f"wrote {args.result}")
    if args.compare:
        worst, n = compare(args.result, args.compare)
        print(f"max |OMSimulator - nsa-cosim| = {worst:.3e} over {n} values")
    return 0


if __name__ == "__main__":
    sys.exit(main())
