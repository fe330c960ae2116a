#!/usr/bin/env python3
"""The Cortex-M4F figures of scripts/m4-check.sh: collected as JSON, printed as the markdown
table of docs/benchmarks.md, and gated against the per-airframe budgets in
firmware/m4-budgets.json.

  m4-figures.py collect OPT ROWS.jsonl        > FIGURES.json
  m4-figures.py table FIGURES.json            (markdown, as in docs/benchmarks.md)
  m4-figures.py gate FIGURES.json BUDGETS.json
  m4-figures.py update-doc FIGURES.json DOC   (rewrites the table between its markers)
  m4-figures.py same-outputs A.out B.out       (two builds' QEMU outputs agree word for word,
                                                the final stack-use word aside)

Budgets: {"<opt>": {"<crate>": {"<figure>": limit, ...}}}; a figure above its limit fails the
gate, and so does a crate measured in a profile that has budgets but no entry for it (a new
example must be given a budget deliberately). Figures: step_hover_median, step_worst,
allocate_worst, flash_bytes, ram_state_bytes, ram_stack_bytes, imu_update_worst,
fix_update_worst, estimator_flash_bytes (instructions and bytes).
"""
import json
import sys

GATED = ["step_hover_median", "step_worst", "allocate_worst", "flash_bytes",
         "ram_state_bytes", "ram_stack_bytes", "imu_update_worst", "fix_update_worst",
         "estimator_flash_bytes"]


def collect(opt, rows_path):
    crates = {}
    with open(rows_path) as rows:
        for line in rows:
            if line.strip():
                row = json.loads(line)
                crates[row.pop("crate")] = row
    return {"opt": opt, "crates": dict(sorted(crates.items()))}


def table(figures):
    lines = [
        "| Airframe | Rotors | M4 step, hover (median) | M4 step, worst of hover and saturated "
        "| M4 allocate alone, worst | x86-64 step, mean hover / saturated "
        "| Flash: controller + constants | RAM: controller state + step stack | M4 vs host |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, c in figures["crates"].items():
        lines.append(
            f"| {name} | {c['rotors']} | {c['step_hover_median']} | {c['step_worst']} "
            f"| {c['allocate_worst']} | {c['x86_step_mean_hover']} / {c['x86_step_mean_saturated']} "
            f"| {c['flash_bytes']} B | {c['ram_state_bytes']} + {c['ram_stack_bytes']} B "
            f"| {c['bit_identical_words']} of {c['compared_words']} bit-identical, "
            f"worst {c['worst_relative_difference']} |")
    lines += [
        "",
        "| Airframe | M4 estimator IMU update, median / worst | M4 fix update, median / worst "
        "| Flash: estimator + gains | RAM: estimator state |",
        "|---|---|---|---|---|",
    ]
    for name, c in figures["crates"].items():
        if "imu_update_worst" not in c:
            continue
        lines.append(
            f"| {name} | {c['imu_update_median']} / {c['imu_update_worst']} "
            f"| {c['fix_update_median']} / {c['fix_update_worst']} "
            f"| {c['estimator_flash_bytes']} B | {c['ram_estimator_bytes']} B |")
    return "\n".join(lines)


def gate(figures, budgets):
    profile = budgets.get(figures["opt"])
    if profile is None:
        print(f"m4 budgets: none for opt-level {figures['opt']}; nothing gated")
        return []
    failures = []
    for name, c in figures["crates"].items():
        limits = profile.get(name)
        if limits is None:
            failures.append(f"{name}: no budget in firmware/m4-budgets.json "
                            f"(opt-level {figures['opt']})")
            continue
        for key in GATED:
            if key in limits and c[key] > limits[key]:
                failures.append(f"{name}: {key} = {c[key]} exceeds its budget of {limits[key]} "
                                f"(opt-level {figures['opt']})")
    return failures


def update_doc(figures, doc_path):
    begin = f"<!-- m4-table opt={figures['opt']} begin: scripts/m4-figures.py update-doc -->"
    end = f"<!-- m4-table opt={figures['opt']} end -->"
    with open(doc_path) as f:
        text = f.read()
    if begin not in text or end not in text:
        sys.exit(f"{doc_path}: no markers for opt-level {figures['opt']}: {begin}")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(doc_path, "w") as f:
        f.write(head + begin + "\n" + table(figures) + "\n" + end + tail)


def same_outputs(a_path, b_path):
    """The words two builds emitted over the same sequence, equal but for the last one (the
    deepest stack use, which firmware/sequence.rs emits last and which the build may change)."""
    with open(a_path) as f:
        a = f.read().split()
    with open(b_path) as f:
        b = f.read().split()
    if len(a) != len(b) or len(a) < 2:
        print(f"{b_path}: {len(b)} words, {a_path}: {len(a)}", file=sys.stderr)
        return False
    differ = [i for i, (x, y) in enumerate(zip(a[:-1], b[:-1])) if x != y]
    for i in differ[:5]:
        print(f"word {i}: {a[i]} in {a_path}, {b[i]} in {b_path}", file=sys.stderr)
    if differ:
        print(f"{len(differ)} of {len(a) - 1} words differ", file=sys.stderr)
        return False
    print(f"{len(a) - 1} words identical to {a_path} (stack use {int(a[-1], 16)} -> {int(b[-1], 16)} B)")
    return True


def load(path):
    with open(path) as f:
        return json.load(f)


def main(argv):
    if len(argv) == 4 and argv[1] == "collect":
        json.dump(collect(argv[2], argv[3]), sys.stdout, indent=1)
        print()
    elif len(argv) == 3 and argv[1] == "table":
        print(table(load(argv[2])))
    elif len(argv) == 4 and argv[1] == "gate":
        failures = gate(load(argv[2]), load(argv[3]))
        for f in failures:
            print(f"m4 budget exceeded: {f}", file=sys.stderr)
        if failures:
            return 1
        print(f"m4 budgets: every figure within its budget ({argv[3]})")
    elif len(argv) == 4 and argv[1] == "update-doc":
        update_doc(load(argv[2]), argv[3])
    elif len(argv) == 4 and argv[1] == "same-outputs":
        if not same_outputs(argv[2], argv[3]):
            return 1
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
