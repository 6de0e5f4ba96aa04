#!/usr/bin/env bash
# The test command: installs what the tests need and is missing, then runs them.
#   - the `thumbv7em-none-eabihf` Rust target (for the no_std build of generated code);
#   - qemu-system-arm and binutils-arm-none-eabi (the firmware tests run the emitted
#     Cortex-M4F firmware on QEMU's mps2-an386; arm-none-eabi-size measures it);
#   - libcomedi0 (comedilib: `liectl run`'s tests run through the real library, with the
#     s626 fixture preloaded; liectl loads it at run time, so nothing links against it);
#   - `cargo test --workspace`;
#   - the no_std crate `tests/no-std` built for Cortex-M4F;
#   - a minute of the mutation fuzzer (`tests/bin/fuzz.rs`): an input that panics, hangs,
#     overruns the memory budget or compiles with a number that is not finite fails the
#     run, minimized into `tests/fuzz/crashers/` (`FUZZ_SEED` picks other inputs).
# A missing tool that cannot be installed is an error, never a skipped test.
set -euo pipefail
cd "$(dirname "$0")/.."

target=thumbv7em-none-eabihf
if ! rustup target list --installed | grep -qx "$target"; then
    echo "installing the Rust target $target"
    rustup target add "$target"
fi

missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v arm-none-eabi-size >/dev/null || missing+=(binutils-arm-none-eabi)
ldconfig -p | grep 'libcomedi\.so\.0 ' >/dev/null || missing+=(libcomedi0)
if [ ${#missing[@]} -gt 0 ]; then
    echo "installing ${missing[*]}"
    if [ "$(id -u)" -eq 0 ]; then sudo=(); else sudo=(sudo); fi
    "${sudo[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq "${missing[@]}"
fi

cargo test --workspace
cargo build --manifest-path tests/no-std/Cargo.toml --target "$target" --release --target-dir target
echo "no_std: the paper model's generated controllers build for $target"
cargo run -p liectl-tests --bin fuzz -- --seconds 60 --seed "${FUZZ_SEED:-1}"
