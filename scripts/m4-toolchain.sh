#!/usr/bin/env bash
# Installs what the Cortex-M4F checks need and prints the directory of a private rustc/cargo
# that can build `thumbv7em-none-eabihf` with -Zbuild-std (see docs/firmware.md).
#
# rustup here has only the x86-64 target, so the compiler comes from Debian's `rustc-web`
# packages, unpacked (never installed: they conflict with rustup) into target/m4-toolchain.
# The linker driver, QEMU, valgrind and a C compiler (for the counting plugin) are ordinary
# Debian packages. Idempotent; a second run is instant.
set -euo pipefail
cd "$(dirname "$0")/.."
dest="$PWD/target/m4-toolchain"
need=()
command -v arm-none-eabi-gcc >/dev/null || need+=(gcc-arm-none-eabi)
command -v qemu-system-arm >/dev/null || need+=(qemu-system-arm)
command -v valgrind >/dev/null || need+=(valgrind)
command -v cc >/dev/null || need+=(gcc)
if [ ${#need[@]} -gt 0 ]; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2 || true
    apt-get install -y -qq "${need[@]}" >&2
fi
if [ ! -x "$dest/usr/bin/rustc" ]; then
    ver=$(apt-cache policy rustc-web | awk '/Candidate:/ {print $2}')
    mm=$(echo "$ver" | sed -E 's/^([0-9]+\.[0-9]+).*/\1/')
    llvm=$(apt-cache depends "libstd-rust-web-$mm" | awk '/Depends: libllvm/ {print $2; exit}')
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq "$llvm" libgit2-1.5 libcurl4 libssh2-1 libsqlite3-0 libssl3 >&2
    work=$(mktemp -d)
    (cd "$work" && apt-get download -qq rustc-web cargo-web rust-web-src \
        "libstd-rust-web-$mm" libstd-rust-web-dev >&2)
    rm -rf "$dest.partial" && mkdir -p "$dest.partial"
    for deb in "$work"/*.deb; do
        case "$deb" in
            *rust-web-src*)
                dpkg-deb --fsys-tarfile "$deb" | tar -x -C "$dest.partial" \
                    --wildcards './usr/lib/rustlib/src/*' './usr/src/rustc-*/library/*' 2>/dev/null \
                    || dpkg-deb -x "$deb" "$dest.partial" ;;
            *) dpkg-deb -x "$deb" "$dest.partial" ;;
        esac
    done
    rm -rf "$work" "$dest" && mv "$dest.partial" "$dest"
fi
echo "$dest"
