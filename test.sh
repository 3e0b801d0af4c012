#!/usr/bin/env bash
# Every test of the project, on a fresh machine too: installs what the tests need when it is
# missing (cargo-nextest from crates.io; the DejaVu font the figures are drawn with, from
# Debian), then runs the suite. Extra arguments go to `cargo nextest run`.
set -euo pipefail
cd "$(dirname "$0")"
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
  apt-get update -qq && apt-get install -y -qq fonts-dejavu-core
fi
if ! command -v cargo-nextest >/dev/null 2>&1; then
  cargo install --locked cargo-nextest
fi
exec cargo nextest run --workspace "$@"
