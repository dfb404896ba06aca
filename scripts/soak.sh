#!/usr/bin/env bash
# A soak run of the whole graph: launch_sim.sh in scenario S for --minutes, the drone handed over
# 60 m downwind inside the plume and held there tracking (the controller's forward speed 0, the
# smoke-lost end off), while every node's resident memory is sampled every 10 s and the graph's
# topic rates followed (plumetrack status --watch).
#
#   scripts/soak.sh [--minutes 30] [--out DIR] [--results]
#
# Writes to DIR (default runs/soak-<date>): run/ (the launch's report and logs), rss.csv, status.json
# (phases and rates), soak.json (the figures), rss.png (memory against time). --results writes the
# figures into docs/results.md (between its soak markers). Exits 0 when the run lasted and held:
# each node's memory grew by at most 5 MiB after the first minute, every followed topic's rate
# stayed within 0.5-1.5 x its median (start-up and stop left out), no node logged more than 12
# warning or error lines in any minute (a storm: more than one throttled input's worth),
# and the run ended in DONE by its duration; 1 otherwise, 2 on bad arguments.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

usage() { sed -n '2,/^set -e/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
minutes=30 out="" results=0
args=("$@")
while [[ $# -gt 0 ]]; do
  case "$1" in
    --minutes) minutes=${2:?}; shift 2 ;;
    --out) out=${2:?}; shift 2 ;;
    --results) results=1; shift ;;
    -h|--help) usage ;;
    *) echo "soak: unknown argument $1" >&2; usage ;;
  esac
done
[[ $minutes =~ ^[0-9]+$ && $minutes -ge 2 ]] || { echo "soak: --minutes wants a whole number >= 2, got $minutes" >&2; exit 2; }
out=${out:-runs/soak-$(date +%Y%m%d-%H%M%S)}
ifaces=$(tail -n +3 /proc/net/dev | cut -d: -f1 | tr -d ' ' | sort | tr '\n' ' ')
if [[ $ifaces != "lo " ]]; then
  exec scripts/netns.sh "$0" "${args[@]}" --out "$out"
fi
mkdir -p "$out"
duration=$((minutes * 60))
nodes=(plume_sim mavlink_bridge smoke_perception plume_controller mission_supervisor)

scripts/launch_sim.sh --scenario S --duration "$duration" --out "$out/run" \
  --sim-param "start.position_m:=[0.0,60.0,4.0]" --param plume_controller:pid.forward_mps:=0.0 \
  --param "mission_supervisor:smoke_lost_timeout_s:=$duration.0" >"$out/launch.out" 2>&1 &
launch=$!
.venv/bin/python -m plumetrack_ros.cli status --watch "$((duration + 90))" --until DONE,FAILSAFE --out "$out/status.json" \
  >"$out/status.out" 2>&1 &
watcher=$!
echo "t_s,node,rss_kib" >"$out/rss.csv"
t0=$(date +%s)
while kill -0 "$launch" 2>/dev/null; do
  t=$(($(date +%s) - t0))
  for n in "${nodes[@]}"; do
    pid=$(pgrep -n -x "${n:0:15}" || true)  # a process name is its first 15 characters
    [[ -z $pid ]] || awk -v t="$t" -v n="$n" '/^VmRSS:/ {print t "," n "," $2}' "/proc/$pid/status" >>"$out/rss.csv" 2>/dev/null || true
  done
  sleep 10
done
launch_status=0
wait "$launch" || launch_status=$?
wait "$watcher" 2>/dev/null || true
.venv/bin/python - "$out" "$minutes" "$launch_status" "$results" <<'PY'
import collections, csv, json, re, sys
from pathlib import Path

# A warning storm: more lines in a minute from one node than the runtime's throttle lets one
# noisy input log (one line per 5 s).
STORM_PER_MINUTE = 12

out, minutes, launch_status, results = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1"
rss: dict[str, list[tuple[int, int]]] = {}
for row in csv.DictReader((out / "rss.csv").open()):
    rss.setdefault(row["node"], []).append((int(row["t_s"]), int(row["rss_kib"])))
status = json.loads((out / "status.json").read_text()) if (out / "status.json").exists() else {}
problems, nodes = [], {}
for node, samples in sorted(rss.items()):
    after = [v for t, v in samples if t >= 60]
    if not after:
        problems.append(f"{node}: no memory sample after the first minute")
        continue
    growth = (max(after) - after[0]) / 1024
    log = out / "run" / "logs" / f"{node}.log"
    text = log.read_text(errors="replace") if log.exists() else ""
    stamps = [int(m) for m in re.findall(r"^\[(?:WARN|ERROR)\] \[(\d+)\.", text, re.M)]
    noisy = len(stamps)
    per_minute = max(collections.Counter(t // 60 for t in stamps).values(), default=0)
    nodes[node] = {"rss_start_mib": round(samples[0][1] / 1024, 1), "rss_1min_mib": round(after[0] / 1024, 1),
                   "rss_end_mib": round(samples[-1][1] / 1024, 1), "growth_after_1min_mib": round(growth, 2),
                   "warn_error_lines": noisy, "most_in_a_minute": per_minute}
    if growth > 5.0:
        problems.append(f"{node}: memory grew {growth:.1f} MiB after the first minute")
    if per_minute > STORM_PER_MINUTE:
        problems.append(f"{node}: {per_minute} warning/error lines in one minute")
rates = {}
for topic, r in status.get("rates_hz", {}).items():
    st = r.get("steady")
    if not st or st["median"] <= 0:
        continue
    rates[topic] = st
    # the steady state: start-up, handover and stopping left out (RunRecord.steady)
    if not (0.5 * st["median"] <= st["min"] and st["max"] <= 1.5 * st["median"]):
        problems.append(f"{topic}: rate {st['min']}-{st['max']} Hz about a median of {st['median']} Hz")
final = status.get("final_phase")
launch_log = (out / "run" / "launch.log").read_text() if (out / "run" / "launch.log").exists() else ""
if launch_status != 0 or "DONE (duration of" not in launch_log:
    problems.append(f"the run did not end by its duration (launch exit {launch_status}, last phase {final})")
report = {"minutes": minutes, "nodes": nodes, "rates_hz": rates, "final_phase": final, "phases_s": status.get("phases_s"),
          "problems": problems}
(out / "soak.json").write_text(json.dumps(report, indent=1))

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
fig, ax = plt.subplots(figsize=(8, 4.5))
for node, samples in sorted(rss.items()):
    ax.plot([t / 60 for t, _ in samples], [v / 1024 for _, v in samples], label=node)
ax.set_xlabel("time since launch (min)")
ax.set_ylabel("resident memory (MiB)")
ax.set_title(f"Soak: resident memory of each node, {minutes} min in scenario S")
ax.grid(alpha=0.3)
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out / "rss.png", dpi=100)

print(f"soak: {minutes} min, last phase {final}")
print(f"  {'node':<20} {'RSS 0 s':>8} {'1 min':>8} {'end':>8} {'growth':>8} {'warn+err':>9}")
for node, n in nodes.items():
    print(f"  {node:<20} {n['rss_start_mib']:>8} {n['rss_1min_mib']:>8} {n['rss_end_mib']:>8} {n['growth_after_1min_mib']:>8} {n['warn_error_lines']:>9} {n['most_in_a_minute']:>6}")
for topic, r in sorted(rates.items()):
    print(f"  {topic:<40} {r['min']:>6} / {r['median']:>6} / {r['max']:>6} Hz (min / median / max, steady state)")
for p in problems:
    print(f"soak: PROBLEM: {p}")
if results:
    lines = [f"<!-- soak:begin -->", f"`scripts/soak.sh --minutes {minutes} --results` (scenario S, the drone held tracking 60 m downwind; "
             f"last phase {final}; {'no problems' if not problems else '; '.join(problems)}). Memory in MiB (VmRSS, sampled every 10 s); "
             f"growth = the largest sample after the first minute less the one at it:", "",
             "| node | RSS at start | at 1 min | at the end | growth after 1 min | warning/error lines | most in a minute |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {k} | {n['rss_start_mib']} | {n['rss_1min_mib']} | {n['rss_end_mib']} | {n['growth_after_1min_mib']} | {n['warn_error_lines']} | {n['most_in_a_minute']} |"
              for k, n in nodes.items()]
    lines += ["", "| topic | rate, Hz: min / median / max (a 5 s window sampled every second, start-up and stop left out) |", "|---|---|"]
    lines += [f"| `{t}` | {r['min']} / {r['median']} / {r['max']} |" for t, r in sorted(rates.items())]
    lines += ["", "![resident memory against time](img/soak_rss.png)", "<!-- soak:end -->"]
    res = Path("docs/results.md")
    text = res.read_text()
    block = "\n".join(lines)
    if "<!-- soak:begin -->" in text:
        text = re.sub(r"<!-- soak:begin -->.*<!-- soak:end -->", lambda _: block, text, flags=re.S)
    else:
        text += "\n## Soak (issue 23)\n\n" + block + "\n"
    res.write_text(text)
    import shutil
    shutil.copy(out / "rss.png", "docs/img/soak_rss.png")
sys.exit(1 if problems else 0)
PY
