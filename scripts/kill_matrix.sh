#!/usr/bin/env bash
# The kill matrix: every node of the graph but the simulator killed with SIGKILL mid-mission and
# started again (tests/python/test_mission_faults.py: perception, controller, supervisor, bridge
# in the tracking mission, the flow node in the full mission's flow survey), --runs times, in a
# private network namespace. Prints each node's reaction, its time after the kill (min / median /
# max over the runs) and what the mission did once the node was back.
#
#   scripts/kill_matrix.sh [--runs 3] [--out DIR] [--results]
#
# Writes DIR (default runs/kill-matrix-<date>)/rows.jsonl (one row per kill) and kill_matrix.json;
# --results writes the table into docs/results.md (between its kill-matrix markers). Exits 0 when
# every run of every test passed, 1 otherwise, 2 on bad arguments.
usage() { sed -n '2,/^set -e/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
set -euo pipefail
cd "$(dirname "$0")/.."
args=("$@")
runs=3 out="" results=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --runs) runs=${2:?}; shift 2 ;;
    --out) out=${2:?}; shift 2 ;;
    --results) results=1; shift ;;
    -h|--help) usage ;;
    *) echo "kill_matrix: unknown argument '$1'" >&2; usage ;;
  esac
done
[[ $runs =~ ^[0-9]+$ && $runs -ge 1 ]] || { echo "kill_matrix: --runs wants a whole number >= 1, got $runs" >&2; exit 2; }
out=${out:-runs/kill-matrix-$(date +%Y%m%d-%H%M%S)}
ifaces=$(tail -n +3 /proc/net/dev | cut -d: -f1 | tr -d ' ' | sort | tr '\n' ' ')
if [[ $ifaces != "lo " ]]; then
  exec scripts/netns.sh "$0" "${args[@]}" --out "$out"
fi
# shellcheck source=/dev/null
source .local/env.sh
mkdir -p "$out"
: >"$out/rows.jsonl"
failed=0
for r in $(seq "$runs"); do
  echo "kill_matrix: run $r of $runs"
  PLUME_KILL_MATRIX_OUT="$out/rows.jsonl" .venv/bin/python -m pytest -q -p no:cacheprovider \
    tests/python/test_mission_faults.py -k "killed or link_cut" >"$out/pytest-$r.log" 2>&1 || { failed=1; tail -n 30 "$out/pytest-$r.log"; }
done
.venv/bin/python - "$out" "$runs" "$failed" "$results" <<'PY'
import json, re, statistics, sys
from pathlib import Path

out, runs, failed, results = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1", sys.argv[4] == "1"
rows = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines() if line.strip()]
order = ["smoke_perception", "plume_controller", "mission_supervisor", "mavlink_bridge", "smoke_flow"]
by = {n: [r for r in rows if r["node"] == n] for n in order}
def spread(values):
    v = [x for x in values if x is not None]
    return f"{min(v):.3g} / {statistics.median(v):.3g} / {max(v):.3g}" if v else "–"
table = {}
for n, rs in by.items():
    if not rs:
        continue
    table[n] = {"kills": len(rs), "reaction": rs[0]["reaction"], "reaction_s": spread(r["reaction_s"] for r in rs),
                "after_restart": sorted({r["after_restart"] for r in rs}), "recovered_s": spread(r.get("recovered_s") for r in rs),
                "extra": {k: spread(r[k] for r in rs) for k in rs[0] if k in ("last_setpoint_age_s", "vehicle_stopped_s", "held_s")}}
missing = [n for n in order if n not in table]
(out / "kill_matrix.json").write_text(json.dumps({"runs": runs, "failed": failed, "missing": missing, "nodes": table}, indent=1))
print(f"kill_matrix: {runs} run(s){', some FAILED' if failed else ''}{', no rows for ' + ', '.join(missing) if missing else ''}")
for n, t in table.items():
    print(f"  {n:<20} {t['kills']} kills: {t['reaction']}: {t['reaction_s']} s; back: {', '.join(t['after_restart'])} in {t['recovered_s']} s; {t['extra']}")
if results:
    limits = {"smoke_perception": "≤ 0.65 s (perception_timeout_s 0.5)", "plume_controller": "≤ 0.65 s (perception_timeout_s 0.5)",
              "mission_supervisor": "≤ 0.65 s (safety.timeout_s 0.5)", "mavlink_bridge": "≤ 1.6 s (link_timeout_s 1.0)",
              "smoke_flow": "no transition while it is dead"}
    notes = {"mission_supervisor": "last setpoint's age at the trip {last_setpoint_age_s} s; ",
             "mavlink_bridge": "the vehicle below 10 % of its speed {vehicle_stopped_s} s after the kill; ",
             "smoke_flow": "dead {held_s} s; "}
    lines = ["<!-- kill-matrix:begin -->",
             f"`scripts/kill_matrix.sh --runs {runs} --results` ({len(rows)} kills; {'every test passed' if not failed else 'SOME TESTS FAILED'}). "
             "Times are min / median / max over the runs, from the SIGKILL to the reaction seen from outside (supervisor/state, "
             "or the bridge's log line for its watchdog), and from the restart to the mission's next state:", "",
             "| node killed | what the rest does | within | required | after the restart | within (s) | also |", "|---|---|---|---|---|---|---|"]
    for n, t in table.items():
        extra = notes.get(n, "").format(**t["extra"]) if n in notes else ""
        within = "–" if t["reaction_s"] == "–" else f"{t['reaction_s']} s"
        lines.append(f"| {n} | {t['reaction']} | {within} | {limits[n]} | {', '.join(t['after_restart'])} | {t['recovered_s']} | {extra.rstrip('; ')} |")
    lines.append("<!-- kill-matrix:end -->")
    res = Path("docs/results.md")
    text = res.read_text()
    block = "\n".join(lines)
    if "<!-- kill-matrix:begin -->" in text:
        text = re.sub(r"<!-- kill-matrix:begin -->.*<!-- kill-matrix:end -->", lambda _: block, text, flags=re.S)
    else:
        text += "\n## Kill matrix (issue 23)\n\n" + block + "\n"
    res.write_text(text)
sys.exit(1 if failed or missing else 0)
PY
