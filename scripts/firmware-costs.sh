#!/usr/bin/env bash
# The Cortex-M4F cost table of docs/performance.md: for each controller of the paper
# model, the emitted firmware's instructions per step (QEMU TCG plugin between the marker
# functions, over the paper run), the step's code size, its stack, the whole .text.
#   scripts/firmware-costs.sh [CONTROLLER...]     (default: fl ifl sm ism pid)
# Another model and scenario: MODEL=examples/two_link_flexible_arm.lie
#   SCENARIO=examples/scenarios/two_link.toml scripts/firmware-costs.sh fl ifl sta
# Needs what scripts/test.sh installs (qemu-system-arm, binutils-arm-none-eabi, the
# thumbv7em-none-eabihf target) and a C compiler for the plugin.
set -euo pipefail
cd "$(dirname "$0")/.."
work=target/firmware-costs
mkdir -p "$work"
cc -shared -fPIC -O2 -o "$work/insn_count.so" targets/src/firmware/qemu-plugin/insn_count.c
cargo build --release -q -p liectl-targets --bin liectl
model=${MODEL:-examples/flexible_joint.lie}
scenario=${SCENARIO:-examples/scenarios/paper.toml}
name=$(basename "$model" .lie)
controllers=("$@")
[ ${#controllers[@]} -gt 0 ] || controllers=(fl ifl sm ism pid)
echo "| controller | instructions per step: min / mean / max | \`.text\` of the step | stack | whole firmware \`.text\` |"
echo "|---|---|---|---|---|"
for c in "${controllers[@]}"; do
    dir="$work/$name-$c"
    rm -rf "$dir"
    target/release/liectl emit "$model" --target cortex-m4f --controller "$c" \
        --scenario "$scenario" -o "$dir" >/dev/null 2>&1
    (cd "$dir" && CARGO_TARGET_DIR=../target cargo build --release -q)
    elf="$work/target/thumbv7em-none-eabihf/release/${name//_/-}-$c-firmware"
    address() { arm-none-eabi-nm "$elf" | awk -v s="$1" '$3 == s { print "0x" $1 }'; }
    step_size=$((16#$(arm-none-eabi-nm -S -C "$elf" | awk '$4 ~ /::liectl_controller_step$/ { print $2 }')))
    text=$(arm-none-eabi-size "$elf" | awk 'NR == 2 { print $1 }')
    out=$(qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
        -semihosting-config enable=on,target=native -d plugin \
        -plugin "$work/insn_count.so,begin=$(address liectl_step_begin),end=$(address liectl_step_end)" \
        -kernel "$elf" 2>&1 || true)
    counts=$(sed -n 's/^insn_count: //p' <<<"$out")
    min=$(sed -n 's/.*min = \([0-9]*\).*/\1/p' <<<"$counts")
    mean=$(sed -n 's/.*mean = \([0-9.]*\).*/\1/p' <<<"$counts")
    max=$(sed -n 's/.*max = \([0-9]*\).*/\1/p' <<<"$counts")
    stack=$(sed -n 's/^step_stack_bytes = //p' <<<"$out")
    printf '| `%s` | %s / %.0f / %s | %s B | %s B | %s B |\n' "$c" "$min" "$mean" "$max" "$step_size" "$stack" "$text"
done
