#!/usr/bin/env bash
# The benchmark family's table of docs/performance.md: for the N-link arm with elastic
# joints (tests/chain.rs), N = 1..6, explicit and as a Lagrangian, the wall time and peak
# memory of `liectl inspect --json` and `liectl emit` (the best of 3 runs each; the
# generator's three controllers, and the `fl` block alone, the one law the CasADi
# comparison derives), the emitted file's size and the operations of its `fl` step.
#   scripts/family-costs.sh [N...]      (default: 1 2 3 4 5 6)
set -euo pipefail
cd "$(dirname "$0")/.."
work=target/family-costs
mkdir -p "$work"
cargo build --release -q -p liectl-targets --bin liectl
cargo build --release -q -p liectl-tests --bin chain
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1 2 3 4 5 6)
# best of 3: "seconds KB" of the fastest run
best() {
    local out=""
    for _ in 1 2 3; do
        /usr/bin/time -f "%e %M" -o "$work/time.txt" "$@" >/dev/null 2>&1
        out+="$(cat "$work/time.txt")"$'\n'
    done
    printf '%s' "$out" | sort -n | head -1
}
echo "| N (states) | form | \`inspect --json\`: s, MB | \`emit\`: s, MB | \`emit\`, \`fl\` only: s, MB | emitted file | \`fl\` operations per step |"
echo "|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
    for form in explicit lagrangian; do
        flag=""; [ "$form" = lagrangian ] && flag="--lagrangian"
        model="$work/chain$n-$form.lie"
        target/release/chain "$n" $flag > "$model"
        read -r is im < <(best target/release/liectl inspect "$model" --json)
        read -r es em < <(best target/release/liectl emit "$model" -o "$work/chain$n-$form.rs")
        grep -v -e '^controller ifl' -e '^controller sta' "$model" > "$work/chain$n-$form-fl.lie"
        read -r fs fm < <(best target/release/liectl emit "$work/chain$n-$form-fl.lie" -o "$work/chain$n-$form-fl.rs")
        bytes=$(wc -c < "$work/chain$n-$form.rs")
        ops=$(grep -m1 -oE '(v_i - L_f|v - L_f)[^:]*: [0-9]+ operations' "$work/chain$n-$form.rs" | grep -oE '[0-9]+ operations' | cut -d' ' -f1)
        printf '| %d (%d) | %s | %s, %d | %s, %d | %s, %d | %d kB | %s |\n' "$n" $((4 * n)) "$form" "$is" $((im / 1024)) \
            "$es" $((em / 1024)) "$fs" $((fm / 1024)) $((bytes / 1024)) "$ops"
    done
done
