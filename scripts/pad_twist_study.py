#!/usr/bin/env python3
"""Random reachable box tasks, planned per mode and executed on the simulator:
does any plan the planner accepts twist the box in the grip?

    scripts/pad_twist_study.py [--count 32] [--seed 1] [--padgrip PATH]
                               [--runs DIR] [--doc docs/planner.md]

For each random task (box pose, mass, one via point or none, goal) the script
plans it in `rigid` mode and in `normal` mode (default
`constraints.max_pad_twist_deg`), and — to see what the refusal prevents —
in `normal` mode with the twist accepted (`max_pad_twist_deg: 180`). Every
plan that is written is executed on the simulator (hybrid controller, pads
aligned, simulator seed 1), and the run's slip figures at the contacts
(`slip.sliding_max_m`, `slip.twist_max_deg`, docs/execute.md) are compared
with the plan's largest relative pad twist (`segments[].pad_twist_deg`).
A task none of the modes can reach is drawn again.

Prints a markdown summary; with --doc, replaces the text between
`<!-- pad-twist-study:begin -->` and `<!-- pad-twist-study:end -->` in that
file. Python standard library only. Exit 1 if an accepted plan twists the
box beyond 2 mm / 2 deg at a contact.
"""
import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLIDE_LIMIT_M = 0.002
TWIST_LIMIT_DEG = 2.0


def task_yaml(rng_task, mode, twist_limit):
    t = rng_task
    lines = [
        "# pad_twist_study.py: a random task (not a bundled one)",
        f"robot: {os.path.join(ROOT, 'robots', 'nao.yaml')}",
        "box:",
        f"  mass: {t['mass']:.3f}",
        "  size: [0.10, 0.10, 0.10]",
        "  mu: 0.8",
        "grasp:",
        "  box_pose: {position: [%.4f, %.4f, %.4f], rpy_deg: [0.0, 0.0, %.2f]}"
        % (*t["position"], t["yaw_deg"]),
        "motion:",
    ]
    if t["via"] is not None:
        lines += ["  via:", "    - translation: [%.4f, %.4f, %.4f]" % tuple(t["via"])]
    lines += [
        "  goal:",
        "    translation: [%.4f, %.4f, %.4f]" % tuple(t["goal"]),
        "nodes: 20",
        "constraints:",
        f"  mode: {mode}",
    ]
    if twist_limit is not None:
        lines.append(f"  max_pad_twist_deg: {twist_limit}")
    lines += ["force:", "  initial: 2.0", ""]
    return "\n".join(lines)


def draw(rng):
    u = rng.uniform
    return {
        "position": [u(0.13, 0.19), u(-0.03, 0.03), u(-0.01, 0.05)],
        "yaw_deg": u(-10.0, 10.0),
        "mass": u(0.05, 0.15),
        "via": [u(-0.04, 0.04), u(-0.04, 0.04), u(-0.03, 0.03)] if rng.random() < 0.5 else None,
        "goal": [u(-0.04, 0.04), u(-0.04, 0.04), u(-0.03, 0.03)],
    }


def plan(padgrip, work, name, yaml_text):
    path = os.path.join(work, name + ".yaml")
    with open(path, "w") as f:
        f.write(yaml_text)
    out = os.path.join(work, name + ".plan.json")
    p = subprocess.run([padgrip, "plan", "--quiet", path, "-o", out],
                       capture_output=True, text=True)
    if p.returncode == 2:
        sys.exit(f"padgrip plan: bad input for {name}:\n{p.stderr}")
    if p.returncode != 0:
        return None, p.stderr.strip().splitlines()[0] if p.stderr.strip() else "failed"
    with open(out) as f:
        doc = json.load(f)
    return (out, max(s["pad_twist_deg"] for s in doc["segments"])), None


def execute(padgrip, plan_path):
    """The run's slip figures. `--support release`: the table is lowered away
    once the grasp holds, so the box is carried in the air and only the grip
    meets the plan (a random goal below the start height would otherwise push
    the box into the table the simulator keeps after a lift)."""
    metrics = plan_path.replace(".plan.json", ".metrics.json")
    p = subprocess.run([padgrip, "execute", plan_path, "--seed", "1", "-q", "--support", "release",
                        "--robot-config", os.path.join(ROOT, "robots", "nao.yaml"),
                        "--metrics", metrics], capture_output=True, text=True)
    if p.returncode not in (0, 1):
        sys.exit(f"padgrip execute failed (exit {p.returncode}) on {plan_path}:\n{p.stderr}")
    with open(metrics) as f:
        m = json.load(f)
    return {
        "held": not m["dropped"] and m["error"] is None,
        "sliding_mm": m["slip"]["sliding_max_m"] * 1e3,
        "twist_deg": m["slip"]["twist_max_deg"],
    }


def classify(err):
    if "max_pad_twist_deg" in err:
        return "refused: pad twist"
    if "unreachable" in err:
        return "unreachable"
    return "failed: " + err.split(": ", 2)[-1][:60]


def summarise(rows, label):
    ran = rows
    if not ran:
        return f"| {label} | {len(rows)} | 0 | — | — | — | — |"
    sl = [r["run"]["sliding_mm"] for r in ran]
    tw = [r["run"]["twist_deg"] for r in ran]
    beyond = sum(1 for r in ran if not within(r["run"]))
    return (f"| {label} | {len(ran)} | {beyond} | {statistics.median(sl):.2f} / {max(sl):.2f} | "
            f"{statistics.median(tw):.2f} / {max(tw):.2f} | "
            f"{statistics.median([r['planned_twist_deg'] for r in ran]):.1f} / "
            f"{max(r['planned_twist_deg'] for r in ran):.1f} | "
            f"{sum(1 for r in ran if not r['run']['held'])} |")


def within(run):
    return run["held"] and run["sliding_mm"] <= SLIDE_LIMIT_M * 1e3 and run["twist_deg"] <= TWIST_LIMIT_DEG


def study(args):
    rng = random.Random(args.seed)
    labels = [("rigid", "rigid", None), ("normal", "normal", None),
              ("normal, twist accepted", "normal", 180)]
    results = {label: [] for label, _, _ in labels}
    refused = {label: {} for label, _, _ in labels}
    drawn = done = 0
    with tempfile.TemporaryDirectory() as tmp:
        work = args.runs or tmp
        os.makedirs(work, exist_ok=True)
        while done < args.count:
            drawn += 1
            if drawn > 20 * args.count:
                sys.exit("could not draw enough reachable tasks")
            t = draw(rng)
            outcome = {}
            for label, mode, limit in labels:
                name = f"task{drawn:03d}_{mode}{'_accepted' if limit else ''}"
                outcome[label] = plan(args.padgrip, work, name, task_yaml(t, mode, limit))
            if all(p is None and "unreachable" in err for p, err in outcome.values()):
                continue  # unreachable in every mode: draw again
            done += 1
            print(f"task {done}/{args.count}: " + ", ".join(
                f"{k}: {'plan %.1f deg' % p[1] if p else classify(err)}"
                for k, (p, err) in outcome.items()), file=sys.stderr)
            for label, (planned, err) in outcome.items():
                if planned is None:
                    refused[label].setdefault(classify(err), []).append(done)
                    continue
                path, twist = planned
                results[label].append({"task": done, "planned_twist_deg": twist,
                                       "run": execute(args.padgrip, path)})
    return results, refused, drawn


def report(args, results, refused, drawn):
    out = [
        f"`scripts/pad_twist_study.py --count {args.count} --seed {args.seed}`: "
        f"{args.count} random reachable tasks ({drawn} drawn), each planned in three ways "
        "and every written plan executed on the simulator (hybrid, aligned pads, `--support release`, seed 1). "
        "Slip at the contacts, median / worst over the runs:",
        "",
        "| plans | executed | beyond 2 mm / 2° | sliding, mm | twist at the contact, ° | planned pad twist, ° | lost |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, rows in results.items():
        out.append(summarise(rows, label))
    out.append("")
    for label, kinds in refused.items():
        for kind, tasks in sorted(kinds.items()):
            out.append(f"- `{label}` {kind}: {len(tasks)} task(s)")
    return "\n".join(out)


def replace_block(doc, text):
    begin, end = "<!-- pad-twist-study:begin -->", "<!-- pad-twist-study:end -->"
    with open(doc) as f:
        s = f.read()
    if begin not in s or end not in s:
        sys.exit(f"{doc}: markers {begin} / {end} not found")
    head, rest = s.split(begin, 1)
    _, tail = rest.split(end, 1)
    tmp = doc + ".tmp"
    with open(tmp, "w") as f:
        f.write(head + begin + "\n" + text + "\n" + end + tail)
    os.replace(tmp, doc)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=32)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--padgrip", default=os.path.join(ROOT, "target", "release", "padgrip"))
    ap.add_argument("--runs", default=None, help="keep the tasks, plans and metrics in DIR (default: a temporary directory)")
    ap.add_argument("--doc", default=None)
    args = ap.parse_args()
    if not os.access(args.padgrip, os.X_OK):
        sys.exit(f"{args.padgrip}: not an executable (cargo build --release first, or --padgrip)")
    results, refused, drawn = study(args)
    text = report(args, results, refused, drawn)
    print(text)
    if args.doc:
        replace_block(args.doc, text)
    bad = [r for label in ("rigid", "normal") for r in results[label] if not within(r["run"])]
    if bad:
        print(f"{len(bad)} accepted plan(s) twist the box beyond 2 mm / 2° at a contact: tasks "
              + ", ".join(str(r["task"]) for r in bad), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
