#!/usr/bin/env bash
# Coverage-guided fuzzing of the decoders that face the outside (fuzz/src/lib.rs, docs/fuzzing.md)
# with AFL++ through cargo-afl.
#
#   scripts/fuzz.sh [--seconds N] [TARGET ...]
#
# Targets: mavlink cdr ros_args yolo image (default: all). Each runs N seconds (default 60) on one
# core, one after another, from fuzz/seeds/TARGET and fuzz/regressions/TARGET, into
# runs/fuzz/TARGET (AFL's output: queue, crashes, hangs, fuzzer_stats). Prints per target the
# executions, the corpus size, the crashes and the hangs. Needs cargo-afl
# (`cargo install cargo-afl`, scripts/setup.sh does); builds the harness into target/afl.
# Exits 1 if any target found a crash or a hang (replay one with
# target/release/plume_fuzz TARGET < FILE), 2 on bad arguments.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

usage() { sed -n '2,/^set -e/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
all=(mavlink cdr ros_args yolo image)
seconds=60 targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds=${2:?}; shift 2 ;;
    -h|--help) usage ;;
    -*) echo "fuzz: unknown option $1" >&2; usage ;;
    *) targets+=("$1"); shift ;;
  esac
done
[[ $seconds =~ ^[0-9]+$ && $seconds -gt 0 ]] || { echo "fuzz: --seconds wants a positive whole number, got $seconds" >&2; exit 2; }
[[ ${#targets[@]} -gt 0 ]] || targets=("${all[@]}")
for t in "${targets[@]}"; do
  [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz: no target $t (targets: ${all[*]})" >&2; exit 2; }
done
cargo afl --version >/dev/null 2>&1 || { echo "fuzz: cargo-afl is not installed (cargo install cargo-afl; scripts/setup.sh does)" >&2; exit 1; }

echo "fuzz: building the harness with AFL instrumentation (target/afl)"
CARGO_TARGET_DIR=target/afl cargo afl build --release --quiet -p plume_fuzz
bin=target/afl/release/plume_fuzz
# no UI; this machine's CPU governor and core dump handling are not AFL's business here
export AFL_NO_UI=1 AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_QUIET=1
status=0
printf '%-9s %8s %12s %10s %8s %8s %6s\n' target seconds executions execs/s corpus crashes hangs
for t in "${targets[@]}"; do
  in=$(mktemp -d)
  cp fuzz/seeds/"$t"/* "$in"/
  [[ ! -d fuzz/regressions/$t ]] || cp fuzz/regressions/"$t"/* "$in"/
  out=runs/fuzz/$t
  rm -rf "$out"
  mkdir -p "$out"
  cargo afl fuzz -i "$in" -o "$out" -V "$seconds" -- "$bin" "$t" >"$out/afl.log" 2>&1 \
    || { echo "fuzz: afl-fuzz failed on $t; its log:" >&2; tail -n 30 "$out/afl.log" >&2; rm -rf "$in"; exit 1; }
  rm -rf "$in"
  stats=$out/default/fuzzer_stats
  stat() { awk -F' *: *' -v k="$1" '$1 == k {print $2}' "$stats"; }
  crashes=$(stat saved_crashes) hangs=$(stat saved_hangs)
  printf '%-9s %8s %12s %10s %8s %8s %6s\n' "$t" "$(stat run_time)" "$(stat execs_done)" "$(stat execs_per_sec)" \
    "$(stat corpus_count)" "$crashes" "$hangs"
  if [[ $crashes != 0 || $hangs != 0 ]]; then
    status=1
    find "$out/default/crashes" "$out/default/hangs" -name 'id*' | sed "s|^|  replay: target/release/plume_fuzz $t < |"
  fi
done
exit $status
