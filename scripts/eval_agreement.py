#!/usr/bin/env python3
"""The harness against the process graph: the same scenarios and seeds through
scripts/launch_sim.sh (every node a process, DDS and MAVLink between them) and through
plume_eval (in-process), side by side.

    scripts/eval_agreement.py [--scenario S --scenario UH] [--seeds 1,2,3] [--duration 60]
                              [--out runs/agreement] [--check]

Each graph run draws its start from its seed (--random-start) exactly as the harness does; the
graph hands the vehicle over in GUIDED once its nodes are up, a few seconds into the simulation,
so the harness is given that hand-over time (the first observer sample of the graph's run) and
holds in LOITER until then. Agreement, per scenario over the seeds: |t_R| within 7 points and the
mean d_m within 1.5 % of L_ref (the issue's bar). With --check the script exits 1 when a scenario
falls outside it.
"""
import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
T_R_POINTS = 7.0
MEAN_DM_PCT = 1.5


def graph_run(scenario, seed, duration, out):
    cmd = [str(ROOT / "scripts/launch_sim.sh"), "--scenario", scenario, "--seed", str(seed), "--random-start",
           "--duration", str(duration), "--out", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    (out / "agreement_launch.txt").write_text(r.stdout)
    if r.returncode != 0:
        raise SystemExit(f"eval_agreement: launch_sim.sh {scenario} seed {seed} failed ({r.returncode}):\n{r.stdout[-3000:]}")
    report = json.loads((out / "report.json").read_text())
    with open(out / "timeseries.csv") as f:
        first = next(csv.DictReader(f))
    return report, float(first["t_s"])


def harness_run(scenario, seed, duration, handover_s, out):
    args = ["--scenario", scenario, "--seed-list", str(seed), "--duration", str(duration),
            "--handover-s", f"{handover_s:.3f}", "--jobs", "1", "--out", str(out)]
    # in the environment the launch scripts use (.local/env.sh: ORT_DYLIB_PATH, PLUME_BIN_DIR)
    cmd = ["bash", "-c", 'source .local/env.sh && exec "$PLUME_BIN_DIR/plume_eval" "$@"', "plume_eval", *args]
    r = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    (out / "agreement_harness.txt").write_text(r.stdout)
    if r.returncode != 0:
        raise SystemExit(f"eval_agreement: plume_eval {scenario} seed {seed} failed ({r.returncode}):\n{r.stdout[-3000:]}")
    return json.loads((out / "results.json").read_text())["runs"][0]


def mean(xs):
    xs = [x for x in xs if x is not None]
    return sum(xs) / len(xs) if xs else None


def fmt(v):
    return "—" if v is None else f"{v:.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", action="append", help="scenario name (repeat; default S and UH)")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/agreement")
    ap.add_argument("--check", action="store_true", help="exit 1 when a scenario disagrees beyond the bar")
    a = ap.parse_args()
    scenarios = a.scenario or ["S", "UH"]
    seeds = [int(s) for s in a.seeds.split(",")]
    rows, ok = [], True
    print(f"{'scenario':8} {'seed':>4} {'hand-over s':>11} | {'t_R graph':>9} {'t_R harness':>11} | {'mu_m graph':>10} {'mu_m harness':>12}")
    for sc in scenarios:
        per = []
        for seed in seeds:
            g_out = a.out / f"{sc}-{seed}-graph"
            h_out = a.out / f"{sc}-{seed}-harness"
            g_out.mkdir(parents=True, exist_ok=True)
            h_out.mkdir(parents=True, exist_ok=True)
            report, handover = graph_run(sc, seed, a.duration, g_out)
            h = harness_run(sc, seed, a.duration, handover, h_out)
            g = report["metrics"]
            hs = h["observer"]["summary"]
            per.append((g["t_r_pct"], hs["t_r_pct"], g["mean_dm_pct"], hs["mean_dm_pct"]))
            print(f"{sc:8} {seed:>4} {handover:>11.2f} | {fmt(g['t_r_pct']):>9} {fmt(hs['t_r_pct']):>11} | "
                  f"{fmt(g['mean_dm_pct']):>10} {fmt(hs['mean_dm_pct']):>12}", flush=True)
        tg, th, dg, dh = (mean([p[i] for p in per]) for i in range(4))
        agree = None not in (tg, th, dg, dh) and abs(tg - th) <= T_R_POINTS and abs(dg - dh) <= MEAN_DM_PCT
        ok &= agree
        rows.append({"scenario": sc, "seeds": seeds, "t_r_graph": tg, "t_r_harness": th, "mean_dm_graph": dg,
                     "mean_dm_harness": dh, "agree": agree})
        print(f"{sc:8} {'mean':>4} {'':>11} | {fmt(tg):>9} {fmt(th):>11} | {fmt(dg):>10} {fmt(dh):>12}   "
              f"{'agree' if agree else 'DISAGREE'} (bar: t_R ±{T_R_POINTS:g} points, mean d_m ±{MEAN_DM_PCT:g} % L_ref)")
    (a.out / "agreement.json").write_text(json.dumps(rows, indent=2) + "\n")
    if a.check and not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
