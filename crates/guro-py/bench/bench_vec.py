"""Steps per second of the vector environment from Python against `guro bench sim` (the same
Worlds pipeline driven from Rust), in one run: the overhead of the binding.

    GURO_BIN=target/release/guro python crates/guro-py/bench/bench_vec.py --worlds 8
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import time

import numpy as np

import guro


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="flat")
    p.add_argument("--worlds", type=int, default=8)
    p.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per world per repetition")
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()

    envs = guro.make_vec(args.task, num_envs=args.worlds, seed=0)
    envs.reset(seed=0)
    core = envs._core.task
    steps = round(args.seconds / core.ctrl_dt)
    actions = np.zeros(envs.action_space.shape)
    rates = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            envs.step(actions)
        rates.append(args.worlds * steps * core.substeps / (time.perf_counter() - t0))
    python = statistics.median(rates)

    guro_bin = os.environ.get("GURO_BIN") or shutil.which("guro")
    rust = None
    if guro_bin:
        out = subprocess.run(
            [guro_bin, "bench", "sim", "--task", args.task, "--worlds", str(args.worlds), "--seconds",
             str(args.seconds), "--repeats", str(args.repeats), "--json"],
            check=True, capture_output=True, text=True,
        )
        rust = json.loads(out.stdout.strip().splitlines()[-1])["physics_steps_per_sec"]
    report = {"task": args.task, "worlds": args.worlds, "python_physics_steps_per_sec": python,
              "rust_physics_steps_per_sec": rust, "python_over_rust": python / rust if rust else None}
    print(f"python vector env {python:12.0f} physics steps/s")
    if rust:
        print(f"guro bench sim    {rust:12.0f} physics steps/s  (python / rust = {python / rust:.3f})")
    print(json.dumps(report))


if __name__ == "__main__":
    main()
