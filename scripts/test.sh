#!/usr/bin/env bash
# The test command: setup if needed, format and lint checks (cargo fmt, clippy -D warnings),
# build, then every Rust and Python test. Tests that start DDS participants run inside a private
# loopback-only network namespace (scripts/netns.sh). Ends with a short fuzzing run of every
# decoder that faces the outside (scripts/fuzz.sh).
# Exits non-zero on any failure.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup.sh --no-build
# shellcheck source=/dev/null
source .local/env.sh
echo "test: cargo fmt --check (rustfmt.toml), cargo clippy -D warnings"
cargo fmt --check
cargo clippy --release --workspace --all-targets --locked --quiet -- -D warnings
echo "test: building (release)"
cargo build --release --workspace --locked --quiet
cargo test --release --workspace --locked --no-run --quiet
scripts/netns.sh bash -c '
  set -euo pipefail
  echo "test: cargo test (private network namespace)"
  cargo test --release --workspace --locked --offline --quiet
  echo "test: pytest (private network namespace)"
  .venv/bin/python -m pytest -q --durations=25 tests/python
'
echo "test: fuzzing every target for a few seconds (scripts/fuzz.sh)"
scripts/fuzz.sh --seconds 5
echo "test: all passed"
