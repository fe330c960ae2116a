#!/usr/bin/env bash
# The Cortex-M4F proof for generated crates (default: every crate under generated/):
#   1. builds a bare-metal image per crate for thumbv7em-none-eabihf whose panic handler calls
#      an undefined symbol, so the link fails if any panicking path survives (no-panic check);
#   2. runs it under QEMU (mps2-an386) on a scripted sequence and compares every output with
#      the host build of the same crate (f32 within 1e-5 relative);
#   3. counts executed instructions per step (nominal, saturated) and per allocation on the M4
#      (QEMU plugin) and on x86-64 (callgrind), and measures flash and RAM;
#   4. builds each crate's C ABI static library (ffi/) for the M4 and checks its entry points.
# Writes the figures as JSON (target/m4/figures-<opt>.json), prints them as the markdown table of
# docs/benchmarks.md, and fails when one exceeds its budget in firmware/m4-budgets.json
# (scripts/m4-figures.py). M4_RECORD=1 also records them in firmware/m4-figures.json (the
# speed profile only), which `rotorgen generate` quotes in each generated README.
# Exits non-zero on any failure. See docs/firmware.md.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
scripts/m4-toolchain.sh >/dev/null
work=$root/target/m4
# Optimisation level of the firmware images: 3 (speed, the default) or "s" / "z" (size).
opt=${M4_OPT:-3}
[[ $opt =~ ^[0-3]$ ]] || opt="\"$opt\""
# M4_COMPACT=1 builds the crates' `compact` feature (the allocator's rotor loops not unrolled);
# its figures are labelled "<opt>-compact" and not gated (the budgets describe the default).
label=${M4_OPT:-3}
features_line=
if [ "${M4_COMPACT:-0}" = 1 ]; then
    label=$label-compact
    features_line=', features = ["compact"]'
fi
mkdir -p "$work"
cc -shared -fPIC -O2 -o "$work/insn-count.so" firmware/insn-count.c

manifest() { # name kind
    cat <<TOML
[package]
name = "$2-$1"
version = "0.0.0"
edition = "2024"
publish = false

[workspace]

[features]
baseline = []
no-estimator = []
find-panics = []

[dependencies]
airframe = { package = "$1", path = "$root/generated/$1"$features_line }

[[bin]]
name = "$2"
path = "src/main.rs"
test = false
bench = false

[profile.release]
opt-level = $opt
lto = "fat"
codegen-units = 1
panic = "abort"
debug = false
TOML
}

crates=("$@")
if [ ${#crates[@]} -eq 0 ]; then
    for d in generated/*/; do crates+=("$(basename "$d")"); done
fi
status=0
rows=$work/figures-$label.jsonl
: >"$rows"
for name in "${crates[@]}"; do
    d=$work/$name
    for kind in m4 host; do
        mkdir -p "$d/$kind/src"
        manifest "$name" "$kind" >"$d/$kind/Cargo.toml.new"
        cmp -s "$d/$kind/Cargo.toml.new" "$d/$kind/Cargo.toml" 2>/dev/null \
            && rm "$d/$kind/Cargo.toml.new" || mv "$d/$kind/Cargo.toml.new" "$d/$kind/Cargo.toml"
        cp -p firmware/sequence.rs "$d/$kind/src/sequence.rs"
        cp -p "firmware/$kind/main.rs" "$d/$kind/src/main.rs"
    done
    log=$d/build.log
    for variant in baseline no-estimator full; do
        features=()
        [ $variant != full ] && features=(--features $variant)
        if ! scripts/m4-cargo.sh build -q --release --manifest-path "$d/m4/Cargo.toml" "${features[@]}" >"$log" 2>&1; then
            echo "$name: M4 $variant image failed to build or link (a panicking path?):" >&2
            cat "$log" >&2
            status=1
            continue 2
        fi
        cp "$work/target-m4/thumbv7em-none-eabihf/release/m4" "$d/$variant.elf"
    done
    cargo build -q --release --manifest-path "$d/host/Cargo.toml" --target-dir "$work/target-host"
    host=$work/target-host/release/host
    begin=$(arm-none-eabi-nm "$d/full.elf" | awk '/ rotorgen_mark_begin$/ {print $1}')
    end=$(arm-none-eabi-nm "$d/full.elf" | awk '/ rotorgen_mark_end$/ {print $1}')
    begin=$(printf '%x' $((0x$begin & ~1)))
    end=$(printf '%x' $((0x$end & ~1)))
    if ! timeout 300 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none \
        -serial none -semihosting-config enable=on,target=native \
        -plugin "$work/insn-count.so,begin=$begin,end=$end,out=$d/counts.txt" \
        -kernel "$d/full.elf" >"$d/qemu.out" 2>&1; then
        echo "$name: the M4 image failed under QEMU:" >&2
        tail -5 "$d/qemu.out" >&2
        status=1
        continue
    fi
    cp "$d/qemu.out" "$d/qemu-$label.out"
    # The compact build changes loop structure only: its outputs must be the default build's,
    # word for word, apart from the stack-use words (small integers) it measures.
    if [ "$label" != "${M4_OPT:-3}" ] && [ -f "$d/qemu-${M4_OPT:-3}.out" ]; then
        if ! python3 scripts/m4-figures.py same-outputs "$d/qemu-${M4_OPT:-3}.out" "$d/qemu.out"; then
            echo "$name: the $label build's outputs differ from the default build's" >&2
            status=1
            continue
        fi
    elif [ "$label" != "${M4_OPT:-3}" ]; then
        echo "$name: no default-build output to compare the $label build with (run scripts/m4-check.sh first)"
    fi
    if ! compare=$("$host" "$d/qemu.out" 2>"$d/compare.err"); then
        echo "$name: M4 and host outputs differ: $compare" >&2
        head -20 "$d/compare.err" >&2
        status=1
        continue
    fi
    calls=$(awk -v calls=300 'NR<=3 {if (c == "" || $1 < c) c = $1; next}
        {print int((NR - 4) / calls), $1 - c}' "$d/counts.txt")
    hover_median=$(echo "$calls" | awk '$1 == 0 {print $2}' | sort -n | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}')
    step_worst=$(echo "$calls" | awk '$1 <= 1 && $2 > m {m = $2} END {print m}')
    alloc_worst=$(echo "$calls" | awk '$1 == 2 && $2 > m {m = $2} END {print m}')
    median_of() { echo "$calls" | awk -v p="$1" '$1 == p {print $2}' | sort -n | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}'; }
    worst_of() { echo "$calls" | awk -v p="$1" '$1 == p && $2 > m {m = $2} END {print m}'; }
    imu_median=$(median_of 3)
    imu_worst=$(worst_of 3)
    fix_median=$(median_of 4)
    fix_worst=$(worst_of 4)
    x86=()
    for fn in measured_nominal_step measured_saturated_step; do
        valgrind --tool=callgrind --callgrind-out-file="$d/cg.out" \
            --toggle-collect="*$fn*" "$host" --print >/dev/null 2>"$d/cg.err"
        total=$(grep -E '^(summary|totals):' "$d/cg.out" | head -1 | awk '{print $2}')
        x86+=($((total / 300)))
    done
    read -r ftext fdata _ <<<"$(arm-none-eabi-size -A "$d/full.elf" | awk '$1 ~ /^\.(text|rodata|vector_table)$/ {t += $2} $1 == ".data" {dt += $2} END {print t, dt}')"
    read -r btext _ <<<"$(arm-none-eabi-size -A "$d/baseline.elf" | awk '$1 ~ /^\.(text|rodata|vector_table)$/ {t += $2} END {print t}')"
    read -r ntext _ <<<"$(arm-none-eabi-size -A "$d/no-estimator.elf" | awk '$1 ~ /^\.(text|rodata|vector_table)$/ {t += $2} END {print t}')"
    estimator_state=$(echo "$compare" | sed -E 's/.*Estimator ([0-9]+) bytes.*/\1/')
    state=$(echo "$compare" | sed -E 's/.*Controller ([0-9]+) bytes.*/\1/')
    stack=$(echo "$compare" | sed -E 's/.*step stack ([0-9]+) bytes.*/\1/')
    rotors=$(head -1 "$d/qemu.out" | tr -d '\r' | xargs -I{} printf '%d' 0x{})
    read -r words same worst <<<"$(echo "$compare" | sed -E 's/compared ([0-9]+) words: ([0-9]+) bit-identical, largest relative difference ([^,]+),.*/\1 \2 \3/')"
    hash=$(sed -nE 's/^pub const SPEC_SHA256: &str = "([0-9a-f]+)";/\1/p' "generated/$name/src/lib.rs")
    version=$(sed -nE 's/^pub const ROTORGEN_VERSION: &str = "([^"]+)";/\1/p' "generated/$name/src/lib.rs")
    printf '{"crate": "%s", "spec_sha256": "%s", "rotorgen_version": "%s", "rotors": %d, "step_hover_median": %d, "step_worst": %d, "allocate_worst": %d, "x86_step_mean_hover": %d, "x86_step_mean_saturated": %d, "flash_bytes": %d, "ram_state_bytes": %d, "ram_stack_bytes": %d, "compared_words": %d, "bit_identical_words": %d, "worst_relative_difference": "%s", "imu_update_median": %d, "imu_update_worst": %d, "fix_update_median": %d, "fix_update_worst": %d, "estimator_flash_bytes": %d, "ram_estimator_bytes": %d}\n' \
        "$name" "$hash" "$version" "$rotors" "$hover_median" "$step_worst" "$alloc_worst" "${x86[0]}" "${x86[1]}" \
        "$((ntext - btext))" "$state" "$stack" "$words" "$same" "$worst" \
        "$imu_median" "$imu_worst" "$fix_median" "$fix_worst" "$((ftext - ntext))" "$estimator_state" >>"$rows"
done
figures=$work/figures-$label.json
python3 scripts/m4-figures.py collect "$label" "$rows" >"$figures"
python3 scripts/m4-figures.py table "$figures"
if ! python3 scripts/m4-figures.py gate "$figures" firmware/m4-budgets.json; then
    status=1
fi
if [ "${M4_RECORD:-0}" = 1 ] && [ "$label" = 3 ]; then
    cp "$figures" firmware/m4-figures.json
fi
# The C ABI static libraries for the M4, with their entry points.
ffi=()
for name in "${crates[@]}"; do ffi+=(-p "${name}_ffi"); done
if scripts/m4-cargo.sh build -q --release --manifest-path "$root/Cargo.toml" "${ffi[@]}" \
    >"$work/ffi-build.log" 2>&1; then
    for name in "${crates[@]}"; do
        lib=$work/target-m4/thumbv7em-none-eabihf/release/lib${name}_ffi.a
        symbols=$(arm-none-eabi-nm "$lib" 2>/dev/null || true)
        for fn in init reset set_failed_rotors failed_rotors step step_with_jerk \
            step_with_rotor_speeds active_set_init allocate allocate_warm build_info \
            estimator_init estimator_reset estimator_update_imu estimator_update_mag \
            estimator_update_position estimator_update_baro estimator_state estimator_status; do
            if ! grep -q " T ${name}_$fn$" <<<"$symbols"; then
                echo "$name: ${name}_$fn missing from the M4 static library" >&2
                status=1
            fi
        done
    done
    echo
    echo "C ABI static libraries for thumbv7em-none-eabihf: built for ${crates[*]}"
else
    echo "the C ABI static libraries failed to build for thumbv7em-none-eabihf:" >&2
    cat "$work/ffi-build.log" >&2
    status=1
fi
exit $status
