#!/usr/bin/env bash
# Installs what plumetrack needs on a fresh Debian 12 machine, idempotently:
#   - apt packages the tests use (iproute2 for `ip`, util-linux for `unshare`, python3-venv, and
#     chromium, the real browser the dashboard's test drives through Playwright)
#   - .venv: a Python venv with the pinned requirements.txt (no torch)
#   - .local/lib/libonnxruntime.so.1.31.1, taken from the pinned onnxruntime wheel, and
#     .local/env.sh, which exports ORT_DYLIB_PATH for the nodes
#   - plumetrack_ros (python/), the ground station, installed into .venv editable with its
#     `plumetrack` command
#   - plumetrack_sim, the simulator's Python binding and gymnasium env (nodes/sim/python), built
#     with maturin and installed into .venv (editable), on every run: part of the venv, so
#     --no-build builds it too; cargo's incremental build makes it quick when nothing changed
#   - cargo-afl, the AFL++ fuzzing front end scripts/fuzz.sh runs (pinned to the afl crate of fuzz/)
#   - the Rust workspace, release profile (skipped with --no-build: the caller builds it)
# Usage: scripts/setup.sh [--no-build]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
build=1
[[ ${1:-} == --no-build ]] && build=0

need_apt=()
command -v ip >/dev/null || need_apt+=(iproute2)
command -v unshare >/dev/null || need_apt+=(util-linux)
python3 -c 'import ensurepip, venv' 2>/dev/null || need_apt+=(python3-venv)
command -v chromium >/dev/null || need_apt+=(chromium)
if ((${#need_apt[@]})); then
  echo "setup: apt-get install ${need_apt[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}"
fi

stamp=.venv/.requirements.sha256
want=$(sha256sum requirements.txt | cut -d' ' -f1)
if [[ ! -x .venv/bin/python || ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  echo "setup: creating .venv from requirements.txt"
  python3 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r requirements.txt
  echo "$want" > "$stamp"
fi

ort_version=1.31.1
lib=.local/lib/libonnxruntime.so.$ort_version
if [[ ! -f $lib ]]; then
  src=$(.venv/bin/python - <<'PY'
import pathlib, onnxruntime
capi = pathlib.Path(onnxruntime.__file__).parent / "capi"
print(next(capi.glob("libonnxruntime.so.*")))
PY
)
  mkdir -p .local/lib
  cp "$src" "$lib"
  echo "setup: ONNX Runtime library at $lib"
fi
cat > .local/env.sh <<ENV
# Sourced by scripts/test.sh and the launch scripts.
export ORT_DYLIB_PATH="$root/$lib"
export PLUME_BIN_DIR="\${PLUME_BIN_DIR:-$root/target/release}"
ENV

afl_version=0.18.2
if ! cargo afl --version 2>/dev/null | grep -q "^cargo-afl $afl_version "; then
  echo "setup: cargo install cargo-afl $afl_version (builds AFL++ from its source)"
  cargo install cargo-afl --version "$afl_version" --locked --quiet
fi

echo "setup: pip install -e python (plumetrack_ros, the ground station, with its plumetrack command)"
.venv/bin/python -m pip install -q --no-deps --no-build-isolation -e python

echo "setup: maturin develop --release (plumetrack_sim into .venv)"
VIRTUAL_ENV="$root/.venv" .venv/bin/maturin develop --release --locked --quiet -m nodes/sim/python/Cargo.toml

if ((build)); then
  echo "setup: cargo build --release --workspace --locked"
  cargo build --release --workspace --locked --quiet
fi
echo "setup: done"
