#!/usr/bin/env bash
# Deterministic x86-64 instruction counts of the embedded allocation, per airframe and case.
# Usage: scripts/allocation-instructions.sh [SPEC...]
#   (default: quad_x, hexa_x, coax_x8 and the 12-rotor synth/benches/specs/coax_hexa12.toml)
#
# unsaturated: hover plus a small torque (the precomputed fast path).
# worst:       the nominal demand (no failure, no rate box) with the most iterations from a cold
#              start among 2,000 certification demands.
# sweep:       every one of the certification test's 10,000 demands in its order (failures,
#              rate boxes, runs of 50 warm then 50 cold calls), each call counted on its own
#              (callgrind dumps after every call); prints the median, 99th percentile and
#              maximum over the calls that needed the active-set solver.
# comparison:  the allocation-cost issue's set (2,000 demands, fz = -weight * U(0.6, 1.4),
#              torques within +-1.5 times the smaller side of each axis's authority), in
#              order, each from a cold start as <name>_allocate solves it; the same
#              statistics plus the mean.
# ALLOC_CASES (default "unsaturated worst sweep comparison") picks the cases, e.g.
#   ALLOC_CASES=comparison scripts/allocation-instructions.sh specs/hexa_x.toml
set -euo pipefail
cd "$(dirname "$0")/.."
# ALLOC_BIN: count another build of the example (say, one built before a change) instead.
if [ -n "${ALLOC_BIN:-}" ]; then
    bin=$ALLOC_BIN
else
    cargo build -q --release -p synth --example allocation_instructions
    bin=target/release/examples/allocation_instructions
fi
specs=("$@")
[ ${#specs[@]} -gt 0 ] || specs=(specs/quad_x.toml specs/hexa_x.toml specs/coax_x8.toml synth/benches/specs/coax_hexa12.toml)
out=$(mktemp -d)
trap '[ -n "${ALLOC_KEEP:-}" ] && cp "$out/joined" "$ALLOC_KEEP"; rm -rf "$out"' EXIT
measured='allocation_instructions::measured_allocate'
# Counts every call of CASE on its own and prints the statistics of the constrained calls (and
# the mean of the unconstrained ones).
per_call() {
    local spec=$1 case=$2
    mkdir "$out/calls.d"
    valgrind --tool=callgrind --callgrind-out-file="$out/calls.d/cg" --toggle-collect="$measured" \
        --dump-after="$measured" "$bin" "$spec" "$case" >"$out/calls" 2>"$out/stderr"
    # Dump k (cg.k) holds call k-1; the final dump at exit (cg) is empty.
    find "$out/calls.d" -name 'cg.*' -print0 | xargs -0 awk '/^totals:/ {
        n = FILENAME; sub(/.*\./, "", n); print n - 1, $2; nextfile }' | sort -n >"$out/counts"
    join <(sort -k1,1 "$out/calls") <(sort -k1,1 "$out/counts") >"$out/joined"
    awk '$3 != "Unconstrained" { print $4, $2 }' "$out/joined" | sort -n >"$out/constrained"
    local n median p99 max iterations mean free
    n=$(wc -l <"$out/constrained")
    median=$(sed -n "$(((n + 1) / 2))p" "$out/constrained" | cut -d' ' -f1)
    p99=$(sed -n "$((n * 99 / 100))p" "$out/constrained" | cut -d' ' -f1)
    read -r max iterations < <(tail -1 "$out/constrained")
    mean=$(awk '{ s += $1 } END { printf "%.0f", s / NR }' "$out/constrained")
    free=$(awk '$3 == "Unconstrained" { s += $4; n++ } END { printf "%.0f", n ? s / n : 0 }' "$out/joined")
    echo "$spec $case: $n constrained calls of $(wc -l <"$out/calls"), mean $mean, median $median, p99 $p99, max $max ($iterations iterations); unconstrained mean $free"
    rm -rf "$out/calls.d"
}
cases=" ${ALLOC_CASES:-unsaturated worst sweep comparison} "
for spec in "${specs[@]}"; do
    for case in unsaturated worst; do
        [[ $cases == *" $case "* ]] || continue
        valgrind --tool=callgrind --callgrind-out-file="$out/cg" \
            --toggle-collect="$measured" "$bin" "$spec" "$case" >"$out/stdout" 2>"$out/stderr"
        count=$(grep -E '^summary:|^totals:' "$out/cg" | head -1 | awk '{print $2}')
        echo "$spec $case: $count instructions ($(cat "$out/stdout"))"
    done
    for case in sweep comparison; do
        [[ $cases == *" $case "* ]] || continue
        per_call "$spec" "$case"
    done
done
