"""`nsa-cosim reproduce --quick --out <tmp>`: the report has every section with numbers in it,
summary.json parses with the expected keys, the plots are valid PNGs of non-trivial size, and
every MCAP recording reads back with the Python `mcap` package with the expected channels,
schemas and message counts (one message per channel per recorded sample, 12 s at 1 kHz plus the
initial sample), its messages carrying the recorded variables.

Builds the CLI itself (`cargo build --release --bin nsa-cosim`); `reproduce` builds the FMUs.
"""

import json
import os
import re
import struct
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ["single-joint-sine", "robot-circle"]
# Run labels (file names runs/<experiment>-<label>.*); summary.json's keys are SUMMARY_KEYS.
CONTROLLERS = ["tsm", "pd-paper", "pd-cascade"]
SUMMARY_KEYS = ["tsm", "pd", "pd_cascade"]
SAMPLES = 12_001  # t = 0, 1 ms, ..., 12 s
HEADINGS = [
    "# Reproduction report",
    "## Results at a glance",
    "## Single joint: sine tracking",
    "## 3-DOF robot: Cartesian circle",
    "## Sliding variable and the Lyapunov predictions",
    "## Claims table (verification)",
    "## Co-simulation vs the monolithic loop",
    "## Where we differ from the paper, and why",
    "## Files",
    "## Timings",
]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    env = dict(os.environ)
    cargo = env.get("CARGO", "cargo")
    subprocess.run(
        [cargo, "build", "--release", "--bin", "nsa-cosim"], cwd=ROOT, check=True
    )
    target = Path(env.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    out = tmp_path_factory.mktemp("reproduce") / "out"
    res = subprocess.run(
        [str(target / "release" / "nsa-cosim"), "reproduce", "--quick", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    return out, res


def test_exit_status_matches_summary(reproduced):
    out, res = reproduced
    summary = json.loads((out / "summary.json").read_text())
    if res.returncode == 0:
        assert summary["status"] == "complete"
        assert summary["verification"]["unexpected_failures"] == []
    else:
        # The only failure that still writes a report: a verification check that should hold.
        assert summary["status"] == "verification-failed", res.stderr
        assert summary["verification"]["unexpected_failures"], res.stderr
        assert "verification checks expected to hold failed" in res.stderr


def test_report_has_all_sections_with_numbers(reproduced):
    out, _ = reproduced
    report = (out / "report.md").read_text()
    for h in HEADINGS:
        assert h in report, h
    number = r"([0-9.]+(?:e-?[0-9]+)?)"
    single = re.search(
        r"^\| single joint.*?\| ≈ 0\.001 \| " + number + r" \| < 0\.002 \| " + number,
        report,
        re.M,
    )
    assert single, "single-joint row without numbers"
    tsm, pd = float(single.group(1)), float(single.group(2))
    assert 0 < tsm < 0.05 and 0 < pd < 0.05
    circle = re.search(
        r"^\| 3-DOF robot.*?\| 1\.23 \| " + number + r" \| 2\.37 \| " + number, report, re.M
    )
    assert circle, "circle row without numbers"
    # The PD column is the paper's baseline (pd-paper), which on this plant does not hold joint 2
    # against gravity (about 110 mm): positive and finite. The cascaded PD's row of the circle
    # table (the second PD-CASCADE row) tracks like the TSM.
    assert 0 < float(circle.group(1)) < 20 and 0 < float(circle.group(2)) < float("inf")
    cascade = [l for l in report.splitlines() if l.startswith("| PD-CASCADE | ")]
    assert len(cascade) == 2, cascade
    assert 0 < float(cascade[1].strip("|").split("|")[1]) < 20


def test_summary_keys(reproduced):
    out, _ = reproduced
    s = json.loads((out / "summary.json").read_text())
    for key in [
        "status",
        "quick",
        "single_joint",
        "circle",
        "cosim_vs_monolithic",
        "verification",
        "runs",
        "timings_s",
    ]:
        assert key in s, key
    assert s["quick"] is True
    assert s["single_joint"]["pd_law"] == "pd-paper"
    for c in SUMMARY_KEYS:
        assert s["single_joint"][c]["max_abs_error_rad"] > 0
        assert s["single_joint"][c]["rms_error_rad"] > 0
        assert s["circle"][c]["cartesian_rmse_mm"] > 0
        assert len(s["circle"][c]["rms_error"]) == 3
    assert s["single_joint"]["paper"] == {
        "tsm_max_abs_error_rad": 0.001,
        "pd_max_abs_error_rad": 0.002,
    }
    assert s["circle"]["paper"] == {"tsm_rmse_mm": 1.23, "pd_rmse_mm": 2.37}
    assert {(r["experiment"], r["controller"]) for r in s["runs"]} >= {
        (e, c) for e in EXPERIMENTS for c in CONTROLLERS
    }
    assert len(s["cosim_vs_monolithic"]) == len(s["runs"])
    for d in s["cosim_vs_monolithic"]:
        assert d["samples"] == SAMPLES - 1
        assert isinstance(d["bitwise_identical"], bool)
    assert s["verification"]["checks"] > 0


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    w, h = struct.unpack(">II", data[16:24])
    return w, h, len(data)


@pytest.mark.parametrize(
    "name",
    ["single_joint_tracking", "sliding_surface", "circle_cartesian", "circle_joint_errors"],
)
def test_plots_are_real_pngs(reproduced, name):
    out, _ = reproduced
    w, h, size = png_size(out / "plots" / f"{name}.png")
    assert w >= 1000 and h >= 800
    assert size > 50_000


@pytest.mark.parametrize("exp", EXPERIMENTS)
@pytest.mark.parametrize("ctrl", CONTROLLERS)
def test_mcap_reads_back(reproduced, exp, ctrl):
    out, _ = reproduced
    joints = 1 if exp == "single-joint-sine" else 3
    path = out / "runs" / f"{exp}-{ctrl}.mcap"
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "MCAP without summary section (not finished?)"
        topics = {c.id: c.topic for c in summary.channels.values()}
        assert sorted(topics.values()) == ["controller", "plant"]
        for c in summary.channels.values():
            assert c.message_encoding == "json"
            schema = summary.schemas[c.schema_id]
            assert schema.encoding == "jsonschema"
            props = json.loads(schema.data)["properties"]
            assert "time" in props
        counts = summary.statistics.channel_message_counts
        assert {topics[i]: n for i, n in counts.items()} == {
            "controller": SAMPLES,
            "plant": SAMPLES,
        }
    expect = {
        "controller": [f"{v}[{j}]" for v in ("q_exp", "e", "s", "tau_m") for j in range(1, joints + 1)],
        "plant": [f"{v}[{j}]" for v in ("q_l", "enc_l", "tau_k") for j in range(1, joints + 1)]
        + ([f"p_ee[{j}]" for j in (1, 2, 3)] if joints == 3 else []),
    }
    last = {}
    seen = {"controller": 0, "plant": 0}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            msg = json.loads(message.data)
            topic = channel.topic
            for v in expect[topic]:
                assert v in msg, f"{topic} message lacks {v}"
            assert abs(message.log_time - round(msg["time"] * 1e9)) <= 1
            if topic in last:
                assert message.log_time > last[topic]
            last[topic] = message.log_time
            seen[topic] += 1
    assert seen == {"controller": SAMPLES, "plant": SAMPLES}
    assert last["plant"] == 12_000_000_000
    # Metadata, read by an independent MCAP reader: provenance, units, the system file.
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert set(meta) == {"provenance", "units", "system"}, meta.keys()
    summary = json.loads((out / "summary.json").read_text())
    assert meta["provenance"]["commit"] == summary["provenance"]["commit"]
    # The binary was built in this checkout, so it names its HEAD (not "unknown").
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:
        assert summary["provenance"]["commit"] == head.stdout.strip()
    assert meta["provenance"]["version"] == summary["provenance"]["version"]
    assert meta["units"]["plant.q_l[1]"] == "rad"
    assert meta["units"]["controller.tau_m[1]"] == "N.m"
    system = out / "systems" / f"{exp}-{ctrl}.toml"
    assert meta["system"]["text"] == system.read_text()
