#!/usr/bin/env bash
# Deterministic x86-64 instruction counts of one embedded allocation, per airframe and case.
# Usage: scripts/allocation-instructions.sh [SPEC...]   (default: quad_x hexa_x coax_x8)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -q --release -p synth --example allocation_instructions
bin=target/release/examples/allocation_instructions
specs=("$@")
[ ${#specs[@]} -gt 0 ] || specs=(specs/quad_x.toml specs/hexa_x.toml specs/coax_x8.toml)
out=$(mktemp -d)
for spec in "${specs[@]}"; do
    for case in unsaturated worst; do
        valgrind --tool=callgrind --callgrind-out-file="$out/cg" \
            --toggle-collect='*measured_allocate*' "$bin" "$spec" "$case" >"$out/stdout" 2>"$out/stderr"
        count=$(grep -E '^summary:|^totals:' "$out/cg" | head -1 | awk '{print $2}')
        echo "$spec $case: $count instructions ($(cat "$out/stdout"))"
    done
done
rm -rf "$out"
