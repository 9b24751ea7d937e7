#!/usr/bin/env python3
"""QP counts and plan times of padgrip on random reachable box tasks, for one
binary or two side by side (a planner change's effect on convergence):

    scripts/random_task_qps.py [--padgrip PATH] [--baseline PATH]
                               [--draws 160] [--seed 2] [--mode rigid]

Draws `--draws` random tasks (box pose, mass, one via point or none, goal:
the distribution of scripts/pad_twist_study.py), plans each in `--mode`
with every binary given (same task file, one after the other) and prints,
per binary, how many converged and the QP counts (median, worst, sum) and
printed plan times (median) over the tasks that every binary planned; with
`--baseline`, also every task whose QP count differs, and any task that one
binary planned and the other did not. Most draws are unreachable (a goal
outside the arms' workspace): those are counted, not planned again. Python
standard library only; exit 1 if the binaries disagree on which tasks they
can plan.
"""
import argparse
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pad_twist_study as study  # noqa: E402  (the task distribution)

SUMMARY = re.compile(r"converged in (\d+) QPs, ([0-9.]+) ms")


def plan(padgrip, task, out):
    p = subprocess.run([padgrip, "plan", "--quiet", task, "-o", out],
                       capture_output=True, text=True)
    if p.returncode == 2:
        sys.exit(f"padgrip plan: bad input for {task}:\n{p.stderr}")
    m = SUMMARY.search(p.stdout)
    return (int(m.group(1)), float(m.group(2))) if p.returncode == 0 and m else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--padgrip", default=os.path.join(study.ROOT, "target", "release", "padgrip"))
    ap.add_argument("--baseline", help="a second padgrip binary to compare with")
    ap.add_argument("--draws", type=int, default=160)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--mode", default="rigid", choices=["rigid", "normal", "exact"])
    args = ap.parse_args()
    bins = [args.padgrip] + ([args.baseline] if args.baseline else [])
    names = ["padgrip"] + (["baseline"] if args.baseline else [])
    rng = random.Random(args.seed)
    results = {n: [] for n in names}
    with tempfile.TemporaryDirectory() as work:
        for i in range(args.draws):
            path = os.path.join(work, f"task{i}.yaml")
            with open(path, "w") as f:
                f.write(study.task_yaml(study.draw(rng), args.mode, None))
            for n, b in zip(names, bins):
                results[n].append(plan(b, path, os.path.join(work, f"task{i}.plan.json")))
            if (i + 1) % 20 == 0:
                print(f"  {i + 1} of {args.draws} drawn", file=sys.stderr)
    both = [i for i in range(args.draws) if all(results[n][i] for n in names)]
    print(f"{args.draws} random {args.mode} tasks (seed {args.seed}); "
          f"{len(both)} planned by every binary")
    print("| binary | planned | QPs median | QPs worst | QPs sum | time median (ms) |")
    print("|---|---|---|---|---|---|")
    for n in names:
        q = [results[n][i][0] for i in both]
        t = [results[n][i][1] for i in both]
        planned = sum(r is not None for r in results[n])
        if q:
            print(f"| {n} | {planned} | {statistics.median(q)} | {max(q)} | {sum(q)} "
                  f"| {statistics.median(t):.1f} |")
        else:
            print(f"| {n} | {planned} | – | – | – | – |")
    if not args.baseline:
        return 0
    changed = [(i, results["baseline"][i][0], results["padgrip"][i][0])
               for i in both if results["baseline"][i][0] != results["padgrip"][i][0]]
    better = sum(1 for _, b, p in changed if p < b)
    print(f"QP count changed on {len(changed)} tasks ({better} fewer, "
          f"{len(changed) - better} more): "
          + ", ".join(f"task {i} {b} -> {p}" for i, b, p in changed))
    split = [i for i in range(args.draws)
             if (results["padgrip"][i] is None) != (results["baseline"][i] is None)]
    if split:
        print("planned by one binary only: " + ", ".join(
            f"task {i} ({'padgrip' if results['padgrip'][i] else 'baseline'})" for i in split))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
