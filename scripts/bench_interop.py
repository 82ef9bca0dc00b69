"""Benchmark: the same co-simulation through nsa-master (`nsa-cosim cosim`), through a loop
written with FMPy's FMU2Slave, and through OMSimulator where it is there; whole process each,
interleaved, median of N; like with like: every tool once recording nothing and once recording
every output of both FMUs to CSV, each pair reported with its ratios.

    python scripts/bench_interop.py [--system models/robot-circle-tsm.system.toml]
        [--runs 5] [--cosim target/release/nsa-cosim] [--stop T]

`bash scripts/bench-interop.sh` builds what this needs and runs it. Every run is a fresh
process (interpreter or binary start, FMU unpacking, instantiation, initialisation, the
stepping loop, termination), timed from the parent with time.perf_counter around
subprocess.run (wall), and by the child's user + system CPU time. The rounds are interleaved
(every tool and mode, then again) so that a change of the machine's load hits every tool alike.

Modes (the system file is copied with its `record` list replaced and its FMU paths absolute):
  none  nothing recorded: nsa-cosim with `record = []` and no --out; the FMPy loop only steps;
        OMSimulator through its Python API with an empty result file name (no result file; its
        command line always writes one, so it is in the `all` pair only);
  all   every output variable of both FMUs sampled every `output_interval` and written to a
        CSV: nsa-cosim `--out`; the FMPy loop keeps the rows and writes them with the csv
        module; OMSimulator's command line (`-r=FILE.csv`, `--intervals` so that its
        interval is the output interval) and its Python API (`setResultFile`,
        `setLoggingInterval`), which record every variable they have, inputs and parameters
        included, so their files are wider.

The FMPy loop is what an FMPy user writes for this system (the same Jacobi scheme as
examples/fmpy_closed_loop.py: at every communication point the connections whose source has
no direct feedthrough first, then the others, then both doStep). OMSimulator gets the system
as an SSP written by `nsa-cosim cosim --export-ssp`; it is found by
examples/omsimulator_ssp.py's find_omsimulator (the build of scripts/build-omsimulator.sh,
else an `OMSimulator` on PATH); without it this prints why and benchmarks the others.

No timing is asserted: this prints numbers only.
"""

import argparse
import csv
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def fmpy_loop(system_path, stop=None, out=None):
    """One co-simulation with FMPy's FMU2Slave; returns the steps taken. With `out`, every
    output of the system file's `record` list is sampled every output interval (and at the
    stop time) and written to `out` as CSV. The instances and connections are set up by
    examples/fmpy_closed_loop.py's open_system."""
    sys.path.insert(0, str(ROOT / "examples"))
    from fmpy_closed_loop import open_system

    system = tomllib.loads(system_path.read_text())
    sim = system["simulation"]
    t0, h = float(sim.get("start", 0.0)), float(sim["step"])
    stop = float(sim["stop"]) if stop is None else stop
    every = max(1, round(float(sim.get("output_interval", h)) / h))
    unpacked = []
    try:
        fmus, _, connections, vr = open_system(system, system_path.parent, None, t0, unpacked)
        instances = [fmu for fmu, _ in fmus.values()]
        probes = []
        if out is not None:
            probes = [(name, *vr(name)) for name in sim.get("record", [])]
        rows = []

        def sample(t):
            rows.append([t, *(fmu.getReal([vr])[0] for _, fmu, vr in probes)])

        n = round((stop - t0) / h)
        for k in range(n):
            t = t0 + k * h
            for (src, svr), (dst, dvr) in connections:
                dst.setReal([dvr], src.getReal([svr]))
            if probes and k % every == 0:
                sample(t)
            for fmu in instances:
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        if probes:
            sample(t0 + n * h)
            with open(out, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["time", *(name for name, _, _ in probes)])
                w.writerows([repr(x) for x in r] for r in rows)
        for fmu in instances:
            fmu.terminate()
            fmu.freeInstance()
        return n
    finally:
        for d in unpacked:
            shutil.rmtree(d, ignore_errors=True)


def outputs_of(fmu):
    """The names of the output variables in an FMU's modelDescription.xml."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return [v.get("name") for v in root.iter("ScalarVariable") if v.get("causality") == "output"]


def system_copy(system, dest, record):
    """`system` written to `dest` with its FMU paths made absolute and its `record` list
    replaced by `record` (a list of "instance.variable")."""
    text = system.read_text()
    def absolute(m):
        return f'fmu = "{(system.parent / m.group(1)).resolve()}"'
    text = re.sub(r'^fmu = "([^"]+)"', absolute, text, flags=re.M)
    listed = "record = [\n" + "".join(f'  "{r}",\n' for r in record) + "]"
    # The list ends at the first line that is only "]" (its elements hold brackets: "q[1]").
    text, n = re.subn(r"^record = \[.*?^\][ \t]*$", lambda _: listed, text, count=1,
                      flags=re.M | re.S)
    if n == 0:
        text, n = re.subn(r"^\[simulation\]\n", lambda m: m.group(0) + listed + "\n", text,
                          count=1, flags=re.M)
    if n == 0:
        raise SystemExit(f"{system}: no [simulation] table")
    dest.write_text(text)
    return dest


def every_output(system):
    """Every output of every instance of `system`, as "instance.variable"."""
    spec = tomllib.loads(system.read_text())
    names = []
    for inst, entry in spec["instances"].items():
        names += [f"{inst}.{v}" for v in outputs_of((system.parent / entry["fmu"]).resolve())]
    return names


def cpu_children():
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


def timed(cmd, **kw):
    """(wall, CPU) seconds of one run of cmd; CPU is user + system time of the child, which
    other processes on a loaded machine inflate much less than the wall time."""
    c = cpu_children()
    t = time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kw)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n{r.stderr}")
    return wall, cpu_children() - c


def tools_for(args, tmp, systems, stop):
    """{(mode, tool): command} of every tool available, for both modes."""
    cosim = [str(args.cosim), "cosim"]
    me = [sys.executable, str(Path(__file__).resolve())]
    stop_fmpy = [] if args.stop is None else ["--stop", str(args.stop)]
    tools = {}
    for mode, system in systems.items():
        out = [] if mode == "none" else ["--out", str(tmp / f"nsa-{mode}.csv")]
        tools[(mode, "nsa-master")] = [*cosim, str(system), *stop, *out]
        rec = [] if mode == "none" else ["--fmpy-out", str(tmp / f"fmpy-{mode}.csv")]
        tools[(mode, "FMPy")] = [*me, "--fmpy-once", "--system", str(system), *stop_fmpy, *rec]
    sys.path.insert(0, str(ROOT / "examples"))
    import omsimulator_ssp  # noqa: PLC0415

    exe, pkg, where = omsimulator_ssp.find_omsimulator()
    if exe is None and pkg is None:
        print(f"OMSimulator: not there ({where}); benchmarking the others")
        return tools, {}
    ssp = tmp / "system.ssp"
    subprocess.run([*cosim, str(systems["all"]), *stop, "--export-ssp", str(ssp)], check=True,
                   stdout=subprocess.DEVNULL)
    sim = tomllib.loads(systems["all"].read_text())["simulation"]
    end = args.stop if args.stop is not None else float(sim["stop"])
    interval = float(sim.get("output_interval", sim["step"]))
    intervals = max(2, round((end - float(sim.get("start", 0.0))) / interval))
    env = dict(os.environ)
    if exe is not None:
        tools[("all", "OMSimulator CLI")] = [
            str(exe), f"--stopTime={end}", f"--tempDir={tmp / 'oms'}", f"--intervals={intervals}",
            f"-r={tmp / 'oms-cli.csv'}", str(ssp)]
    if pkg is not None:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(
            p for p in (str(pkg), env.get("LD_LIBRARY_PATH", "")) if p)
        example = [sys.executable, str(ROOT / "examples" / "omsimulator_ssp.py"), str(ssp),
                   "--stop", str(end)]
        tools[("none", "OMSimulator Python")] = [*example, "--no-result"]
        tools[("all", "OMSimulator Python")] = [*example, "--result", str(tmp / "oms-py.csv"),
                                                "--interval", str(interval)]
    print(f"OMSimulator: {where}")
    return tools, env


def report(system, args, walls, cpus, load0):
    """The medians per mode, each tool against nsa-master of the same mode."""
    print(f"{system.name}, whole process, median of {args.runs} interleaved runs "
          f"({os.cpu_count()} CPUs, load average {load0:.1f} before, "
          f"{os.getloadavg()[0]:.1f} after)")
    for mode, label in (("none", "nothing recorded"), ("all", "every output to CSV")):
        print(f" {label}:")
        keys = [k for k in walls if k[0] == mode]
        base_w = statistics.median(walls[(mode, "nsa-master")])
        base_c = statistics.median(cpus[(mode, "nsa-master")])
        for key in keys:
            w, c = statistics.median(walls[key]), statistics.median(cpus[key])
            ratio = "" if key[1] == "nsa-master" else (
                f"   {w / base_w:5.1f}x wall, {c / base_c:5.1f}x CPU")
            print(f"  {key[1]:19} wall {w:7.3f} s (min {min(walls[key]):.3f}, max "
                  f"{max(walls[key]):.3f})   CPU {c:7.3f} s{ratio}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--system", type=Path, default=ROOT / "models/robot-circle-tsm.system.toml")
    ap.add_argument("--runs", type=int, default=5, help="interleaved rounds (median of these)")
    ap.add_argument("--cosim", type=Path, default=ROOT / "target/release/nsa-cosim")
    ap.add_argument("--stop", type=float, help="stop time (default: the system file's)")
    ap.add_argument("--fmpy-once", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--fmpy-out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    system = args.system.resolve()
    if args.fmpy_once:
        fmpy_loop(system, args.stop, args.fmpy_out)
        return 0
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    args.cosim = args.cosim.resolve()
    if not args.cosim.exists():
        raise SystemExit(f"{args.cosim} missing: cargo build --release --bin nsa-cosim")
    stop = [] if args.stop is None else ["--stop", str(args.stop)]
    tmp = Path(tempfile.mkdtemp(prefix="nsa-bench-"))
    try:
        systems = {
            "none": system_copy(system, tmp / "none.system.toml", []),
            "all": system_copy(system, tmp / "all.system.toml", every_output(system)),
        }
        tools, env = tools_for(args, tmp, systems, stop)
        walls = {k: [] for k in tools}
        cpus = {k: [] for k in tools}
        load0 = os.getloadavg()[0]
        for _ in range(args.runs):
            for key, cmd in tools.items():
                wall, cpu = timed(cmd, cwd=tmp, env=env or None)
                walls[key].append(wall)
                cpus[key].append(cpu)
        report(system, args, walls, cpus, load0)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
