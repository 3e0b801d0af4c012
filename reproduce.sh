#!/usr/bin/env bash
# The paper's two experiments end to end, on a fresh machine too: installs the figures' font
# when it is missing, builds, and runs `chapar experiment paper` (CSV, summary.md and figures in
# results/paper/). Extra arguments go to the experiment (--runs 3, --out DIR, ...).
set -euo pipefail
cd "$(dirname "$0")"
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
  apt-get update -qq && apt-get install -y -qq fonts-dejavu-core
fi
cargo build --release
exec ./target/release/chapar experiment paper "$@"
