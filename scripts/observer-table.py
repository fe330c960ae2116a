#!/usr/bin/env python3
"""The disturbance observers' effect, side by side: every example spec flown through the
helix, circle, octagonal helix and turbulence scenarios with `--truth-aero typical` (and the
last column with `none`), once per `[control] disturbance_observer` choice. Prints the
Markdown table docs/control.md shows.

    cargo build --release -p codegen && python3 scripts/observer-table.py [specs/*.toml]
"""
import json
import pathlib
import re
import subprocess
import sys
import tempfile

ROTORGEN = "target/release/rotorgen"
SCENARIOS = ["helix", "circle", "octagonal_helix", "turbulence"]
CHOICES = ["off", "rate", "full"]


def with_choice(text: str, choice: str) -> str:
    line = f'disturbance_observer = "{choice}"'
    text = re.sub(r"(?m)^disturbance_observer\s*=.*$", "", text)
    if re.search(r"(?m)^\[control\]\s*$", text):
        return re.sub(r"(?m)^\[control\]\s*$", "[control]\n" + line, text, count=1)
    return text + "\n[control]\n" + line + "\n"


def fly(spec: pathlib.Path, scenario: str, truth: str) -> dict:
    out = subprocess.run(
        [ROTORGEN, "simulate", str(spec), "--scenario", scenario, "--truth-aero", truth, "--json"],
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        return {}
    return json.loads(out.stdout)


def main() -> None:
    specs = [pathlib.Path(p) for p in sys.argv[1:]] or sorted(pathlib.Path("specs").glob("*.toml"))
    print("| airframe | observers | helix max m | circle max m | octagonal helix max m | turbulence RMS m | helix max m (no aero) |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for spec in specs:
            for choice in CHOICES:
                path = pathlib.Path(tmp) / spec.name
                path.write_text(with_choice(spec.read_text(), choice))
                cells = []
                for scenario in SCENARIOS:
                    d = fly(path, scenario, "typical")
                    key = "rms_position_error_m" if scenario == "turbulence" else "max_position_error_m"
                    cells.append(f"{d[key]:.4f}" if d else "refused")
                d = fly(path, "helix", "none")
                cells.append(f"{d['max_position_error_m']:.4f}" if d else "refused")
                print(f"| {spec.stem} | {choice} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
