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
# The Python controller's test needs the iceoryx2 package from PyPI, in a virtual environment
# of its own (without it, that one test is skipped and says so; .ci/run makes it a failure).
if [ ! -x target/pyenv/bin/python ] && command -v python3 >/dev/null 2>&1; then
  python3 -m venv target/pyenv && target/pyenv/bin/pip install -q iceoryx2==0.10.0 \
    || { echo "test.sh: no Python virtual environment; the Python agent test will be skipped" >&2; rm -rf target/pyenv; }
fi
# Every run removes its files (docs/design.md): anything new under /dev/shm of chapar's after the
# suite is a run's leftover, and fails it (tests name most of their runs and check them
# themselves; this catches the runs they do not name). A chapar run of your own going on at the
# same time would show up here too.
shm() { ls /dev/shm 2>/dev/null | grep -E '^(chapar-|chp)' | sort || true; }
before=$(shm)
status=0
cargo nextest run --workspace "$@" || status=$?
left=$(comm -13 <(echo "$before") <(shm))
if [ -n "$left" ]; then
  echo "test.sh: the suite left these in /dev/shm (a run's files outlived it):" >&2
  echo "$left" >&2
  status=1
fi
exit $status
