#!/usr/bin/env bash
# Regenerates the README's report figure, docs/figures/hexa_x_attainable.png: the attainable
# roll/pitch moments of hexa_x at hover, nominal and per rotor failure, from its report,
# rendered to PNG by headless chromium (apt-get install chromium).
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
cargo run -q --release -p codegen --bin rotorgen -- report specs/hexa_x.toml --out "$out/report" --runs 0 >/dev/null
chromium --headless --no-sandbox --disable-gpu --window-size=500,500 \
    --screenshot="$PWD/docs/figures/hexa_x_attainable.png" \
    "file://$out/report/figures/attainable-roll-pitch.svg" 2>/dev/null
rm -rf "$out"
echo "docs/figures/hexa_x_attainable.png"
