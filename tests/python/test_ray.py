"""The Ray driver (python/nsa_cosim_ray) on a local Ray cluster that the tests start themselves
(127.0.0.1 only, no dashboard, 2 CPUs): its merged output is the unsharded run's, byte for
byte; a shard whose worker is killed mid-run is retried and the result is still identical
(no case lost or twice); a shard that fails on bad input is not retried and its error is
shown; a merge of incomplete or mixed partials fails naming the problem.

Kept to a few small runs (the suite runs on 2 cores); the full-size check (both shipped
campaigns and `verify --cases 20000`) is scripts/ray-check.sh."""

import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CARGO = os.environ.get("CARGO", "cargo")
SPEC = "models/campaigns/single-joint.toml"
CAMPAIGN = [SPEC, "--cases", "4", "--seed", "5", "--through", "monolithic"]
VERIFY = ["--cases", "1200", "--seed", "4", "--monolithic", "--no-robot"]


@pytest.fixture(scope="module")
def binary():
    subprocess.run([CARGO, "build", "--release", "--bin", "nsa-cosim"], cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    return str(target / "release" / "nsa-cosim")


def unsharded(binary, args):
    p = subprocess.run([binary, *args], cwd=ROOT, capture_output=True)
    assert p.returncode == 0, p.stderr.decode()
    return p.stdout


@pytest.fixture(scope="module")
def local_ray():
    import ray

    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    yield ray
    ray.shutdown()


def test_cli_output_equals_the_unsharded_run(binary, tmp_path):
    """`python -m nsa_cosim_ray campaign ... --shards 3` (its own local cluster): the same
    --json bytes and the same results.csv as `nsa-cosim campaign`; then merges of incomplete
    or mixed partials from its work dir fail naming the problem."""
    whole = unsharded(binary, ["campaign", *CAMPAIGN, "--json", "--out", str(tmp_path / "whole")])
    work = tmp_path / "work"
    p = subprocess.run(
        [sys.executable, "-m", "nsa_cosim_ray", "campaign", *CAMPAIGN, "--json",
         "--out", str(tmp_path / "ray"), "--shards", "3", "--num-cpus", "2",
         "--nsa-cosim", binary, "--work", str(work)],
        cwd=ROOT, capture_output=True,
    )
    err = p.stderr.decode()
    assert p.returncode == 0, err
    assert p.stdout == whole
    assert (tmp_path / "ray" / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()
    # Progress on stderr, one line per shard.
    for k in range(3):
        assert f"shard {k}/3 done" in err, err
    assert (work / "timing.json").exists()
    parts = [str(work / f"partial-{k}-of-3.json") for k in range(3)]
    m = subprocess.run([binary, "merge", parts[0], parts[2]], cwd=ROOT, capture_output=True, text=True)
    assert m.returncode != 0 and "shard(s) 1 of 3 missing" in m.stderr, m.stderr
    m = subprocess.run([binary, "merge", parts[0], parts[1], parts[1], parts[2]], cwd=ROOT,
                       capture_output=True, text=True)
    assert m.returncode != 0 and "given twice" in m.stderr, m.stderr
    other = tmp_path / "other"
    subprocess.run([binary, "campaign", SPEC, "--cases", "5", "--seed", "5", "--through",
                    "monolithic", "--shard", "1/3", "--out", str(other)], cwd=ROOT, check=True,
                   capture_output=True)
    m = subprocess.run([binary, "merge", parts[0], str(other / "partial-1-of-3.json"), parts[2]],
                       cwd=ROOT, capture_output=True, text=True)
    assert m.returncode != 0 and "not shards of the same run" in m.stderr, m.stderr


def test_a_killed_worker_is_retried_and_the_result_is_identical(binary, local_ray, tmp_path, capfdbinary):
    from nsa_cosim_ray import driver

    whole = unsharded(binary, ["verify", *VERIFY, "--json", "--out", str(tmp_path / "whole")])
    work = tmp_path / "work"
    attempts = work / "attempts"
    killed = []

    def kill_shard_1():
        # The first attempt of shard 1 records its worker's pid; kill that worker mid-run.
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if attempts.is_dir():
                pids = [a.name.split(".pid-")[1] for a in attempts.iterdir()
                        if a.name.startswith("shard-1-of-2.")]
                if pids:
                    time.sleep(0.1)  # the shard runs for seconds: this is mid-run
                    os.kill(int(pids[0]), signal.SIGKILL)
                    killed.append(int(pids[0]))
                    return
            time.sleep(0.02)

    t = threading.Thread(target=kill_shard_1)
    t.start()
    code, out = driver.run(
        "verify",
        [*VERIFY, "--json", "--out", str(tmp_path / "ray"), "--shards", "2",
         "--nsa-cosim", binary, "--work", str(work)],
    )
    t.join()
    assert killed, "shard 1's worker was never seen"
    assert code == 0
    assert out == whole
    runs = sorted(a.name for a in attempts.iterdir() if a.name.startswith("shard-1-of-2."))
    assert len(runs) == 2, runs
    assert f"shard-1-of-2.pid-{killed[0]}" in runs
    assert "attempt 2" in capfdbinary.readouterr().err.decode()
    for f in ["claims.json", "claims.md"]:
        assert (tmp_path / "ray" / f).read_bytes() == (tmp_path / "whole" / f).read_bytes(), f


def test_a_shard_failing_on_bad_input_is_not_retried(binary, local_ray, tmp_path, capfd):
    from nsa_cosim_ray import driver

    work = tmp_path / "work"
    code, out = driver.run(
        "campaign",
        ["models/campaigns/no-such-spec.toml", "--through", "monolithic", "--shards", "2",
         "--nsa-cosim", binary, "--work", str(work)],
    )
    assert code != 0 and out == b""
    err = capfd.readouterr().err
    assert "no-such-spec.toml" in err and "not retried" in err, err
    for k in range(2):
        tries = [a for a in (work / "attempts").iterdir() if a.name.startswith(f"shard-{k}-of-2.")]
        assert len(tries) <= 1, tries
