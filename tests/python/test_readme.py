"""The README's FMPy snippet runs as printed (so the documentation cannot rot).

The snippet reads target/fmu/NsaRobot.fmu, so the test packages the FMUs there first with the
README's own command, `cargo run --release -- fmu` (default output directory target/fmu).
"""

import os
import pathlib
import re
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
CARGO = os.environ.get("CARGO", "cargo")


def python_blocks():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_fmpy_snippet_runs_and_the_plant_responds(capsys):
    blocks = python_blocks()
    assert blocks, "README.md has no python code block"
    subprocess.run([CARGO, "run", "--release", "--", "fmu"], cwd=ROOT, check=True)
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        scope = {}
        exec(compile(blocks[0], "README.md", "exec"), scope)
    finally:
        os.chdir(cwd)
    res = scope["res"]
    # A constant positive motor torque turns the link forward and loads the spring positively.
    assert res["q_l[1]"][-1] > 0.1
    assert res["tau_k[1]"][-1] > 0.0
    assert res["phi[1]"][-1] > 0.0
