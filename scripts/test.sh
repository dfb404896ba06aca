#!/usr/bin/env bash
# The test command: setup if needed, build, then every Rust and Python test. Tests that start
# DDS participants run inside a private loopback-only network namespace (scripts/netns.sh).
# Exits non-zero on any failure.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh --no-build
# shellcheck source=/dev/null
source .local/env.sh
echo "test: building (release)"
cargo build --release --workspace --locked --quiet
cargo test --release --workspace --locked --no-run --quiet
scripts/netns.sh bash -c '
  set -euo pipefail
  echo "test: cargo test (private network namespace)"
  cargo test --release --workspace --locked --offline --quiet
  echo "test: pytest (private network namespace)"
  .venv/bin/python -m pytest -q tests/python
'
echo "test: all passed"
