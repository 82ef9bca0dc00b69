"""Benchmark: the same co-simulation through nsa-master (`nsa-cosim cosim`), through a loop
written with FMPy's FMU2Slave, and through OMSimulator where it is installed; whole process
each, interleaved, median of N; prints the times and the ratios.

    python scripts/bench_interop.py [--system models/robot-circle-tsm.system.toml]
        [--runs 5] [--cosim target/release/nsa-cosim]

`bash scripts/bench-interop.sh` builds what this needs and runs it. Every run is a fresh
process (interpreter or binary start, FMU unpacking, instantiation, initialisation, the
stepping loop, termination), timed from the parent with time.perf_counter around
subprocess.run (wall), and by the child's user + system CPU time. The rounds are interleaved (nsa-master, FMPy, OMSimulator, then again) so
that a change of the machine's load hits every tool alike.

The FMPy loop is what an FMPy user writes for this system (the same Jacobi scheme as
examples/fmpy_closed_loop.py: at every communication point the connections whose source has
no direct feedthrough first, then the others, then both doStep), recording nothing. nsa-cosim
runs without --out (it still samples the system file's `record` list every output interval,
which the FMPy loop does not do). OMSimulator gets the system as an SSP written by
`nsa-cosim cosim --export-ssp` and its command-line driver; where no `OMSimulator` executable
is on PATH this prints "OMSimulator: not installed".

No timing is asserted: this prints numbers only.
"""

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def fmpy_loop(system_path, stop=None):
    """One co-simulation with FMPy's FMU2Slave, nothing recorded; returns the steps taken.
    The instances and connections are set up by examples/fmpy_closed_loop.py's open_system."""
    sys.path.insert(0, str(ROOT / "examples"))
    from fmpy_closed_loop import open_system

    system = tomllib.loads(system_path.read_text())
    sim = system["simulation"]
    t0, h = float(sim.get("start", 0.0)), float(sim["step"])
    stop = float(sim["stop"]) if stop is None else stop
    unpacked = []
    try:
        fmus, _, connections, _ = open_system(system, system_path.parent, None, t0, unpacked)
        instances = [fmu for fmu, _ in fmus.values()]
        n = round((stop - t0) / h)
        for k in range(n):
            t = t0 + k * h
            for (src, svr), (dst, dvr) in connections:
                dst.setReal([dvr], src.getReal([svr]))
            for fmu in instances:
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        for fmu in instances:
            fmu.terminate()
            fmu.freeInstance()
        return n
    finally:
        for d in unpacked:
            shutil.rmtree(d, ignore_errors=True)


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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--system", type=Path, default=ROOT / "models/robot-circle-tsm.system.toml")
    ap.add_argument("--runs", type=int, default=5, help="interleaved rounds (median of these)")
    ap.add_argument("--cosim", type=Path, default=ROOT / "target/release/nsa-cosim")
    ap.add_argument("--stop", type=float, help="stop time (default: the system file's)")
    ap.add_argument("--fmpy-once", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    system = args.system.resolve()
    if args.fmpy_once:
        fmpy_loop(system, args.stop)
        return 0
    args.cosim = args.cosim.resolve()
    if not args.cosim.exists():
        raise SystemExit(f"{args.cosim} missing: cargo build --release --bin nsa-cosim")
    stop = [] if args.stop is None else ["--stop", str(args.stop)]
    tools = {
        "nsa-master": [str(args.cosim), "cosim", str(system), *stop],
        "FMPy": [sys.executable, str(Path(__file__).resolve()), "--fmpy-once",
                 "--system", str(system), *(["--stop", str(args.stop)] if stop else [])],
    }
    tmp = Path(tempfile.mkdtemp(prefix="nsa-bench-"))
    try:
        omsim = shutil.which("OMSimulator")
        if omsim:
            ssp = tmp / "system.ssp"
            subprocess.run([str(args.cosim), "cosim", str(system), *stop, "--export-ssp",
                            str(ssp)], check=True, stdout=subprocess.DEVNULL)
            sim = tomllib.loads(system.read_text())["simulation"]
            end = args.stop if args.stop is not None else float(sim["stop"])
            tools["OMSimulator"] = [omsim, f"--stopTime={end}", f"--tempDir={tmp / 'oms'}",
                                    f"-r={tmp / 'oms.csv'}", str(ssp)]
        else:
            import importlib.util
            also = (" (its Python package is importable, but this benchmark drives the "
                    "executable)" if importlib.util.find_spec("OMSimulator") else "")
            print(f"OMSimulator: not installed (no OMSimulator executable on PATH){also}")
        walls = {name: [] for name in tools}
        cpus = {name: [] for name in tools}
        load0 = os.getloadavg()[0]
        for r in range(args.runs):
            for name, cmd in tools.items():
                wall, cpu = timed(cmd, cwd=tmp)
                walls[name].append(wall)
                cpus[name].append(cpu)
        med = {name: statistics.median(w) for name, w in walls.items()}
        cpu = {name: statistics.median(w) for name, w in cpus.items()}
        print(f"{system.name}, whole process, median of {args.runs} interleaved runs "
              f"({os.cpu_count()} CPUs, load average {load0:.1f} before, "
              f"{os.getloadavg()[0]:.1f} after)")
        for name, w in walls.items():
            ratio = "" if name == "nsa-master" else (
                f"   {med[name] / med['nsa-master']:5.1f}x wall, "
                f"{cpu[name] / cpu['nsa-master']:5.1f}x CPU")
            print(f"  {name:12} wall {med[name]:7.3f} s (min {min(w):.3f}, max {max(w):.3f})"
                  f"   CPU {cpu[name]:7.3f} s{ratio}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
