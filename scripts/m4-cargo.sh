#!/usr/bin/env bash
# Runs the private Debian cargo (scripts/m4-toolchain.sh) for thumbv7em-none-eabihf with the
# link flags of firmware/m4/link.x, e.g.
#   scripts/m4-cargo.sh build --release --manifest-path target/m4/quad_x/m4/Cargo.toml
# Target directory: target/m4/target-m4.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tc=$("$root/scripts/m4-toolchain.sh")
export LD_LIBRARY_PATH="$tc/usr/lib/x86_64-linux-gnu:$tc/usr/lib"
export RUSTC_BOOTSTRAP=1 RUSTC="$tc/usr/bin/rustc" CARGO_TARGET_DIR="$root/target/m4/target-m4"
export RUSTFLAGS="-C linker=arm-none-eabi-gcc -C link-arg=-nostartfiles -C link-arg=-nostdlib \
-C link-arg=-mcpu=cortex-m4 -C link-arg=-mthumb -C link-arg=-mfloat-abi=hard \
-C link-arg=-mfpu=fpv4-sp-d16 -C link-arg=-T$root/firmware/m4/link.x ${M4_RUSTFLAGS:-}"
verb=$1
shift
exec "$tc/usr/bin/cargo" "$verb" --target thumbv7em-none-eabihf \
    -Zbuild-std=core,compiler_builtins -Zbuild-std-features=compiler-builtins-mem "$@"
