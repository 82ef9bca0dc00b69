"""Instructions per co-simulation step and to the first step, by part, from callgrind profiles.

    python3 scripts/bench_instructions.py --first FIRST.out --short SHORT.out --long LONG.out
        --steps N

`bash scripts/bench-instructions.sh` runs the three profiles (`nsa-cosim cosim` of one system
to its first step, to t1 and to t2, under `valgrind --tool=callgrind`) and calls this. The cost
of one step is the difference of the long and the short run over the N steps between them, so
everything before the loop (loading, instantiation, initialisation) and after it cancels out.

Parts are the inclusive costs of the calls into each part's entry functions from outside it
(names as the symbols of unstripped libraries give them; a part whose entry is not found, e.g.
because the compiler inlined it, is printed as such):

  plant integration   the plant FMU's CoSimModel::do_step (Plant::advance)
  plant outputs       Plant::outputs, Plant::encoders, Plant::energy (wherever called from)
  controller          every CoSimModel method of the controller FMU (the control law)
  FMI layer           the fmi2* functions of both FMUs, without the model code above
  master              the rest (coupling, divergence checks, recording, the loop)

No timing is asserted; this prints numbers only. Instruction counts do not depend on the
machine's load, so they stand beside the wall times of the benchmarks.
"""

import argparse
import os
import re
import sys
from collections import defaultdict


def parse(path):
    """(self cost, call edges, total) of a callgrind output file (event Ir only).

    Functions are (name, object file name); an edge (caller, callee) holds the inclusive cost
    of the calls."""
    names = {"ob": {}, "fn": {}, "fl": {}}

    def name(kind, rest):
        m = re.match(r"\((\d+)\)(?: (.*))?$", rest.strip())
        if not m:
            return rest.strip()
        table = names[kind]
        if m.group(2) is not None:
            table[m.group(1)] = m.group(2)
        return table.get(m.group(1), "?")

    self_cost = defaultdict(int)
    edges = defaultdict(int)
    ob = cob = fn = cfn = None
    pending = False
    total = None
    with open(path) as f:
        for line in f:
            if not line.strip() or line[0] == "#":
                continue
            c0 = line[0]
            if c0.isdigit() or c0 in "+-*":
                parts = line.split()
                if len(parts) < 2:
                    continue
                cost = int(parts[1])
                if pending:
                    callee = (cfn, cob or ob)
                    if callee != fn:
                        edges[(fn, callee)] += cost
                    pending = False
                else:
                    self_cost[fn] += cost
                continue
            if line.startswith(("summary:", "totals:")):
                total = int(line.split(":", 1)[1].split()[0])
                continue
            key, _, rest = line.partition("=")
            if key == "ob":
                ob, cob = os.path.basename(name("ob", rest)), None
            elif key == "fn":
                fn, cob = (name("fn", rest), ob), None
            elif key == "cob":
                cob = os.path.basename(name("ob", rest))
            elif key == "cfn":
                cfn = name("fn", rest)
            elif key in ("fl", "fi", "fe", "cfi", "cfl"):
                name("fl", rest)
            elif key == "calls":
                pending = True
    return self_cost, edges, total


def entered(edges, is_entry):
    """Inclusive cost of the calls into functions with is_entry(f) from functions without."""
    return sum(c for (a, b), c in edges.items() if is_entry(b) and not is_entry(a))


PLANT_STEP = re.compile(r"^<nsa_plant_fmu::RobotFmu as nsa_fmi2::export::model::CoSimModel>::do_step$")
PLANT_OUT = re.compile(r"^nsa_plant::plant::Plant::(outputs|encoders|energy)$")
CONTROLLER = re.compile(r"^<nsa_controller_fmu::ControllerFmu as nsa_fmi2::export::model::CoSimModel>::")
FMI = re.compile(r"^fmi2[A-Z]\w*$")
DETAIL = [
    ("  reference (Reference::sample)", r"^nsa_control::reference::Reference::sample$"),
    ("    inverse kinematics", r"^nsa_plant::kinematics::Kinematics::inverse_motion$"),
    ("  control law (compute_with_reference)", r"^nsa_control::controller::Controller::compute_with_reference$"),
    ("  encoders (Plant::encoders)", r"^nsa_plant::plant::Plant::encoders$"),
    ("  energy (Plant::energy)", r"^nsa_plant::plant::Plant::energy$"),
    ("  connections (Bus::run_batch, with its fmi2Get/SetReal)", r"^nsa_master::algorithm::Bus::run_batch$"),
    ("  recording (Stepper::record, with its fmi2GetReal)", r"^nsa_master::algorithm::Stepper::record$"),
]
FIRST = [
    ("SHA-256 of the archives (unpack cache key)", r"^nsa_fmi2::import::cache::sha256_hex$"),
    ("reading the model descriptions", r"^nsa_fmi2::import::read_described$"),
    ("fmi2Instantiate (both FMUs)", r"^fmi2Instantiate$"),
    ("  of which the variable tables", r"^nsa_fmi2::export::instance::build_table$"),
    ("checking the system", r"^nsa_master::check::check$"),
]


def by_name(pattern):
    rx = re.compile(pattern)
    return lambda f: f is not None and bool(rx.search(f[0]))


def per_step(short, long_, steps):
    (_, e1, t1), (_, e2, t2) = short, long_
    d = lambda is_entry: (entered(e2, is_entry) - entered(e1, is_entry)) / steps
    total = (t2 - t1) / steps
    plant = d(by_name(PLANT_STEP.pattern))
    outputs = d(by_name(PLANT_OUT.pattern))
    ctrl = d(by_name(CONTROLLER.pattern))
    fmi = d(by_name(FMI.pattern))
    rows = [
        ("total per step", total),
        ("plant integration", plant),
        ("plant outputs", outputs),
        ("controller", ctrl),
        ("FMI layer", fmi - plant - outputs - ctrl),
        ("master", total - fmi),
    ]
    rows += [(label, d(by_name(p))) for label, p in DETAIL]
    return rows


def first_step(first):
    _, e, total = first
    rows = [("total to the first step (whole process)", total)]
    rows += [(label, entered(e, by_name(p))) for label, p in FIRST]
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--first", required=True, help="profile of the run to the first step")
    ap.add_argument("--short", required=True, help="profile of the run to t1")
    ap.add_argument("--long", required=True, help="profile of the run to t2")
    ap.add_argument("--steps", type=float, required=True, help="macro steps from t1 to t2")
    args = ap.parse_args(argv)
    short, long_ = parse(args.short), parse(args.long)
    print(f"instructions per macro step ({args.steps:.0f} steps between the two runs):")
    for label, v in per_step(short, long_, args.steps):
        print(f"  {label:42} {v:10.0f}")
    print("instructions to the first step:")
    for label, v in first_step(parse(args.first)):
        print(f"  {label:42} {v / 1e6:10.1f} M")
    return 0


if __name__ == "__main__":
    sys.exit(main())
