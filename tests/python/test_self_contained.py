"""Nothing a test, script or CI step reads may lie outside the repository: a user's fresh clone
in an empty directory has no sibling folder of shared material beside it and no `/work/`. This scans every tracked
test, script and CI file for references that leave the repository (the sibling `shared/`
folder, absolute paths of this workplace, `..` chains that climb above the root) and fails
naming the file, the line and the reference."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Absolute locations that exist on a developer's machine, never in a user's clone.
ABSOLUTE = re.compile(r"""["'](/work|/home|/root|/opt|/mnt)(/|["'])""")
# The sibling folder's name, spelled so that this file itself holds no reference to it.
SIBLING = "sha" + "red"
SHARED = re.compile(rf"""\.\./{SIBLING}|["']{SIBLING}["']\s*[,)]|/{SIBLING}/schemas""")
PY_PARENT = re.compile(r"\bROOT\.parent\b|\.parents\[(\d+)\]")
RUST_MANIFEST_UP = re.compile(r'CARGO_MANIFEST_DIR"\)\s*,\s*"/?((?:\.\./)+)')
RUST_JOIN_UP = re.compile(r'env!\("CARGO_MANIFEST_DIR"\)\)((?:\s*\.join\("\.\."\))+)')


def tracked_files():
    try:
        out = subprocess.run(
            ["git", "ls-files"], cwd=ROOT, check=True, capture_output=True, text=True
        ).stdout.split()
        files = [ROOT / f for f in out]
    except (OSError, subprocess.CalledProcessError):
        files = [p for p in ROOT.rglob("*") if p.is_file() and "target" not in p.parts]
    keep = []
    for p in files:
        rel = p.relative_to(ROOT)
        parts = rel.parts
        if parts[0] in ("target", ".venv", ".git") or "schemas" in parts:
            continue
        is_test_or_script = (
            parts[0] in ("tests", "scripts", ".ci", "examples")
            or "tests" in parts
            or "benches" in parts
            or p.name in ("build.rs",)
        )
        if is_test_or_script and p.suffix in (".py", ".rs", ".sh", ".toml", "") and p.exists():
            keep.append(p)
    return keep


def crate_depth(path: Path) -> int:
    """How many levels the nearest Cargo.toml above `path` lies below the repository root."""
    d = path.parent
    while d != ROOT and not (d / "Cargo.toml").exists():
        d = d.parent
    return len(d.relative_to(ROOT).parts)


def problems(path: Path, text: str):
    rel = path.relative_to(ROOT) if path.is_absolute() else path
    depth_of_file = len(rel.parts) - 1
    for n, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if stripped.startswith(("#", "//")):
            continue
        for pat in (ABSOLUTE, SHARED):
            m = pat.search(line)
            if m:
                yield f"{rel}:{n}: {m.group(0)!r} lies outside the repository"
        for m in PY_PARENT.finditer(line):
            if m.group(0).startswith("ROOT.parent"):
                yield f"{rel}:{n}: ROOT.parent is outside the repository"
            elif int(m.group(1)) > depth_of_file:
                yield f"{rel}:{n}: {m.group(0)} climbs above the repository root"
        for pat in (RUST_MANIFEST_UP, RUST_JOIN_UP):
            for m in pat.finditer(line):
                ups = m.group(1).count("..")
                if ups > crate_depth(ROOT / rel if not path.is_absolute() else path):
                    yield f"{rel}:{n}: {ups} levels up from the crate leave the repository"


def test_the_checker_flags_references_outside_the_repository():
    # The references this suite once made (tests/python/test_fmus.py, test_master.py).
    fake = ROOT / "tests" / "python" / "test_x.py"
    bad = [
        f'XSD = ROOT.parent / "{SIBLING}" / "schemas" / "fmi2" / "fmi2ModelDescription.xsd"',
        f'    Path("/work/{SIBLING}/schemas/ssp"),',
        'p = Path(__file__).resolve().parents[3] / "x"',
    ]
    for line in bad:
        assert list(problems(fake, line)), line
    rust = ROOT / "crates" / "nsa-plant" / "tests" / "x.rs"
    assert list(problems(rust, f'concat!(env!("CARGO_MANIFEST_DIR"), "/../../../{SIBLING}/x")'))
    # Legitimate references stay allowed.
    good = [
        'ROOT = Path(__file__).resolve().parents[2]',
        'XSD = ROOT / "tests" / "schemas" / "fmi2" / "fmi2ModelDescription.xsd"',
    ]
    for line in good:
        assert not list(problems(fake, line)), line
    assert not list(problems(rust, 'concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/x.toml")'))


def test_no_test_or_script_refers_outside_the_repository():
    files = tracked_files()
    assert len(files) > 10, "the scan found almost no test files: is the layout still the same?"
    found = []
    for p in files:
        try:
            text = p.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        if p.name == "test_self_contained.py":
            continue
        found.extend(problems(p, text))
    assert not found, "\n".join(found)
