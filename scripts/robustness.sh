#!/usr/bin/env bash
# The figures of docs/robustness.md: the paper's arm swept with its parameters off by up
# to 20 % (paper-parameters.toml on paper.toml) and with the servo pendulum's load as
# well (paper-robustness.toml on paper-perturbed.toml), 2000 runs each, every controller;
# the tables to standard output, the plots to docs/robustness/.
#   scripts/robustness.sh [RUNS]      (default: 2000)
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-2000}
cargo build --release -q -p liectl-targets --bin liectl
mkdir -p docs/robustness
for pair in "paper-parameters paper" "paper-robustness paper-perturbed"; do
    set -- $pair
    echo "## liectl sweep examples/flexible_joint.lie --controller all --scenario examples/scenarios/$2.toml --sweep examples/sweeps/$1.toml --runs $runs"
    /usr/bin/time -f "(%e s, %M kB peak)" target/release/liectl sweep examples/flexible_joint.lie --controller all \
        --scenario "examples/scenarios/$2.toml" --sweep "examples/sweeps/$1.toml" --runs "$runs" \
        --plot "docs/robustness/$1.png"
done
