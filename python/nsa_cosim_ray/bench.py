"""Benchmark of the Ray path: cases per second with 1 and 2 local workers, and Ray's overhead
per task.

    python -m nsa_cosim_ray.bench [--cases N] [--spec SPEC] [--nsa-cosim PATH] [--out FILE]

* Ray's overhead per task: on a local cluster (127.0.0.1, 2 CPUs), the round trip of an empty
  task one at a time (submit + get: the latency a shard pays at least once) and the rate of
  400 empty tasks submitted together; then the shard task itself on a shard with no case
  (`verify --cases 1 --shard 1/2`: the nsa-cosim process start, its setup and the partial's
  transfer), which is the fixed cost of every real shard.
* Cases per second: the campaign SPEC (default the robot circle, through the FMUs) with
  `--cases N` sampled cases on top of its corners, through the driver with `--shards 1` on a
  1-CPU cluster and `--shards 4` on a 2-CPU cluster (4 shards balance uneven case lengths),
  against `nsa-cosim campaign --threads 1` and `--threads 2` in one process. The time of the
  shards is Ray's submit-to-last-result (the driver's timing record); the merge is timed
  apart. The CPU seconds (user + system) of nsa-cosim per case are reported too: on a machine
  shared with other work the wall-time speed-up shows the cores that were free, the CPU time
  per case what a free core costs.

Prints a table and writes the numbers as JSON to FILE (default target/nsa-cosim-ray/bench.json).
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

from . import driver


def _local(ray, cpus):
    ray.init(num_cpus=cpus, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)


def overhead(ray, binary):
    _local(ray, 2)
    try:
        @ray.remote(num_cpus=1)
        def empty():
            return None

        ray.get(empty.remote())  # start the workers
        lat = []
        for _ in range(50):
            t = time.perf_counter()
            ray.get(empty.remote())
            lat.append(time.perf_counter() - t)
        t = time.perf_counter()
        ray.get([empty.remote() for _ in range(400)])
        batch = (time.perf_counter() - t) / 400
        task = ray.remote(driver.shard_task).options(num_cpus=1)
        shard = []
        with tempfile.TemporaryDirectory() as d:
            for _ in range(10):
                t = time.perf_counter()
                ray.get(task.remote(binary, os.getcwd(),
                                    ["verify", "--cases", "1", "--threads", "1", "--out", d],
                                    1, 2, os.path.join(d, "attempts")))
                shard.append(time.perf_counter() - t)
    finally:
        ray.shutdown()
    lat.sort()
    shard.sort()
    return {
        "empty_task_round_trip_s_median": lat[len(lat) // 2],
        "empty_task_batch_s_per_task": batch,
        "empty_shard_round_trip_s_median": shard[len(shard) // 2],
    }


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one_process(binary, args, threads):
    t, c = time.perf_counter(), _children_cpu()
    p = subprocess.run([binary, *args, "--threads", str(threads), "--json"], capture_output=True)
    if p.returncode != 0:
        raise SystemExit(p.stderr.decode())
    return time.perf_counter() - t, _children_cpu() - c, p.stdout


def through_ray(ray, binary, args, cpus, shards, work):
    _local(ray, cpus)
    try:
        t = time.perf_counter()
        code, out = driver.run(args[0], [*args[1:], "--json", "--shards", str(shards),
                                         "--nsa-cosim", binary, "--work", work],
                               log=open(os.devnull, "w"))
        total = time.perf_counter() - t
    finally:
        ray.shutdown()
    if code != 0:
        raise SystemExit(f"the Ray run failed ({code})")
    with open(os.path.join(work, "timing.json")) as f:
        timing = json.load(f)
    cpu = sum(x["cpu_seconds"] for x in timing["shards"])
    return timing["shards_seconds"], timing["merge_seconds"], total, cpu, out


def main(argv=None):
    import ray

    p = argparse.ArgumentParser(prog="python -m nsa_cosim_ray.bench")
    p.add_argument("--cases", type=int, default=8)
    p.add_argument("--spec", default="models/campaigns/robot-circle.toml")
    p.add_argument("--nsa-cosim")
    p.add_argument("--out", default="target/nsa-cosim-ray/bench.json")
    a = p.parse_args(argv)
    binary = driver.find_binary(a.nsa_cosim)
    res = {"overhead": overhead(ray, binary)}
    with tempfile.TemporaryDirectory() as d:
        fmus = os.path.join(d, "fmu")
        subprocess.run([binary, "fmu", "--out", fmus], check=True, stdout=subprocess.DEVNULL)
        args = ["campaign", a.spec, "--cases", str(a.cases), "--fmus", fmus]
        t1, c1, ref = one_process(binary, args, 1)
        t2, c2, ref2 = one_process(binary, args, 2)
        cases = json.loads(ref)["cases"]
        s1, m1, w1, rc1, out1 = through_ray(ray, binary, args, 1, 1, os.path.join(d, "r1"))
        s2, m2, w2, rc2, out2 = through_ray(ray, binary, args, 2, 4, os.path.join(d, "r2"))
    if not (ref == ref2 == out1 == out2):
        raise SystemExit("the outputs differ: not bitwise the single-process run")
    res["campaign"] = {
        "spec": a.spec, "cases": cases,
        "one_process_1_thread_s": t1, "one_process_2_threads_s": t2,
        "ray_1_worker_shards_s": s1, "ray_1_worker_merge_s": m1, "ray_1_worker_total_s": w1,
        "ray_2_workers_shards_s": s2, "ray_2_workers_merge_s": m2, "ray_2_workers_total_s": w2,
        "cases_per_s_ray_1": cases / s1, "cases_per_s_ray_2": cases / s2,
        "speedup_ray_2_over_1": s1 / s2,
        "cases_per_s_one_process_1": cases / t1, "cases_per_s_one_process_2": cases / t2,
        "identical_output": True,
        # CPU seconds per case (user + system of nsa-cosim): what the machine's load does not
        # change, and what the cluster estimate scales.
        "cpu_s_per_case_one_process_1": c1 / cases, "cpu_s_per_case_one_process_2": c2 / cases,
        "cpu_s_per_case_ray_1": rc1 / cases, "cpu_s_per_case_ray_2": rc2 / cases,
        "busy_cores_ray_1": rc1 / s1, "busy_cores_ray_2": rc2 / s2,
        "load_average_1min_at_end": os.getloadavg()[0],
    }
    o = res["overhead"]
    c = res["campaign"]
    print(f"Ray overhead: empty task round trip {o['empty_task_round_trip_s_median'] * 1e3:.2f} ms "
          f"(median of 50), {o['empty_task_batch_s_per_task'] * 1e3:.2f} ms per task in a batch of 400; "
          f"empty shard (nsa-cosim start + partial) {o['empty_shard_round_trip_s_median'] * 1e3:.0f} ms")
    print(f"{a.spec}, {cases} cases x 3 controllers (output identical in all four runs):")
    print(f"  one process:  1 thread {t1:.1f} s ({cases / t1:.2f} cases/s), "
          f"2 threads {t2:.1f} s ({cases / t2:.2f} cases/s, {t1 / t2:.2f}x)")
    print(f"  Ray shards:   1 worker {s1:.1f} s ({c['cases_per_s_ray_1']:.2f} cases/s), "
          f"2 workers {s2:.1f} s ({c['cases_per_s_ray_2']:.2f} cases/s, {s1 / s2:.2f}x); "
          f"merge {m2:.2f} s")
    print(f"  CPU per case: one process {c1 / cases:.3f} s (1 thread), {c2 / cases:.3f} s (2); "
          f"Ray {rc1 / cases:.3f} s (1 worker), {rc2 / cases:.3f} s (2); cores busy: Ray 1 worker "
          f"{rc1 / s1:.2f}, 2 workers {rc2 / s2:.2f} (load average {os.getloadavg()[0]:.1f})")
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(res, f, indent=1)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
