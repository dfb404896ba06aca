#!/usr/bin/env python3
"""Figures of tracking runs: the drone's trajectory over the observer's top-down view, with the
plume's contour and mean line, axes in metres, a legend, the scenario and metrics in the title.

    scripts/plot_eval.py run DIR        one run of plume_sim / launch_sim.sh: DIR/report.json,
                                        timeseries.csv, observer.json, observer.png -> DIR/topdown.png
    scripts/plot_eval.py matrix DIR     a plume_eval output folder: one figure per scenario and
                                        controller, a panel per seed over its observer photo
                                        -> DIR/<scenario>-<controller>.png

The observer view is the one at the end of the run (the plume moves during it: in the unsteady
scenarios the trajectory crosses where the plume was earlier). The image is drawn in the
observer's frame: downwind distance from the source upward, crosswind to the right of downwind.
"""
import argparse
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load_view(d: Path):
    meta = json.loads((d / "observer.json").read_text())
    img = mpimg.imread(d / meta["image"])
    return meta, img


def to_frame(meta, xy):
    """ENU (x, y) points -> (station, cross) of the observer frame."""
    o = meta["frame"]["origin_enu_m"]
    dw = meta["frame"]["downwind"]
    cw = (dw[1], -dw[0])
    d = np.asarray(xy, dtype=float) - np.asarray(o)
    return d @ np.asarray(dw), d @ np.asarray(cw)


def draw_view(ax, meta, img, station, cross, inside, legend=True, photo=False):
    """`meta`: observer.json (or its "photo" part with photo=True: an RGB photo whose row 0 is the
    most downwind station)."""
    g = meta["grid"]
    s0, c0, cell = g["station0_m"], g["cross0_m"], g["cell_m"]
    extent = (c0, c0 + g["cols"] * cell, s0, s0 + g["rows"] * cell)
    if photo:
        ax.imshow(img, origin="upper", extent=extent, interpolation="nearest")
        label = f"plume contour (photo grey > Otsu {meta['otsu_threshold_grey']})"
    else:
        ax.imshow(img, cmap="gray", vmin=0.0, vmax=1.0, origin="lower", extent=extent, interpolation="nearest")
        label = f"plume contour (optical depth ≥ {meta['optical_depth']:.1f})"
    if meta["contour_m"]:
        c = np.asarray(meta["contour_m"])
        ax.plot(c[:, 1], c[:, 0], "s", ms=1.2, mew=0, color="tab:cyan", alpha=0.9)
        ax.plot([], [], "s", ms=3, color="tab:cyan", label=label)
    if meta["mean_line_m"]:
        m = np.asarray(meta["mean_line_m"])
        ax.plot(m[:, 1], m[:, 0], "-", color="tab:green", lw=1.2, label="mean line")
    inside = np.asarray(inside, dtype=bool)
    station, cross = np.asarray(station), np.asarray(cross)
    if len(station):
        ax.plot(cross, station, "-", color="tab:red", lw=0.8, alpha=0.7)
        ax.plot(cross[inside], station[inside], ".", ms=3, color="tab:red", label="drone, inside")
        ax.plot(cross[~inside], station[~inside], ".", ms=3, color="tab:orange", label="drone, outside")
        ax.plot(cross[0], station[0], "o", mfc="none", mec="yellow", ms=7, label="start")
    ax.plot(0.0, 0.0, "*", color="tab:purple", ms=10, label="source")
    if len(station):
        lo, hi = min(station.min(), 0.0) - 10.0, station.max() + 20.0
        mid = np.median(cross)
        half = max(25.0, (hi - lo) * 0.35)
        ax.set_xlim(max(extent[0], mid - half), min(extent[1], mid + half))
        ax.set_ylim(max(extent[2], lo), min(extent[3], hi))
    ax.set_xlabel("crosswind (m, right of downwind)")
    ax.set_ylabel("downwind of the source (m)")
    ax.set_aspect("equal")
    if legend:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)


def pct(v):
    return "—" if v is None else f"{v:.1f}"


def metrics_line(m):
    return f"t_R {pct(m.get('t_r_pct'))} %, μ_m {pct(m.get('mean_dm_pct'))} %, d_m,max {pct(m.get('max_dm_pct'))} %"


def plot_run(d: Path, dpi: int) -> Path:
    report = json.loads((d / "report.json").read_text())
    meta, img = load_view(d)
    with open(d / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    xy = [(float(r["x_m"]), float(r["y_m"])) for r in rows]
    station, cross = to_frame(meta, xy) if xy else ([], [])
    inside = [r["inside"] == "1" for r in rows]
    photo = meta.get("photo")
    fig, axes = plt.subplots(1, 2 if photo else 1, figsize=(12.0 if photo else 6.5, 7.5), squeeze=False)
    draw_view(axes[0][0], meta, img, station, cross, inside)
    axes[0][0].set_title(f"column observer (optical depth {meta['optical_depth']:.1f}): {metrics_line(report['metrics'])}", fontsize=9)
    if photo:
        pimg = mpimg.imread(d / photo["image"])
        ph = next((c for c in report.get("observer_comparison", []) if c.get("method") == "photo"), None)
        draw_view(axes[0][1], photo, pimg, station, cross, inside, photo=True)
        axes[0][1].set_title(f"photo observer (the authors' method): {metrics_line(ph['metrics']) if ph else '—'}\n"
                             "(trajectory coloured by the column observer's inside/outside)", fontsize=9)
    fig.suptitle(f"{report['scenario']}, {report['controller'] or 'controller ?'}: L_ref {report['l_ref_m']:.1f} m, "
                 f"{report['samples']} samples; observer views at the run's end", fontsize=10)
    out = d / "topdown.png"
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def plot_matrix(d: Path, dpi: int) -> list[Path]:
    res = json.loads((d / "results.json").read_text())
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in res["runs"]:
        groups.setdefault((r["scenario"], r["controller"]), []).append(r)
    cells = {(c["scenario"], c["controller"]): c for c in res["table"]}
    written = []
    for (scenario, controller), runs in groups.items():
        n = len(runs)
        cols = min(n, 5)
        rows_n = (n + cols - 1) // cols
        fig, axes = plt.subplots(rows_n, cols, figsize=(3.6 * cols, 4.6 * rows_n + 0.6), squeeze=False)
        for k, r in enumerate(runs):
            ax = axes[k // cols][k % cols]
            run_dir = d / "runs" / f"{scenario}-{controller}-{r['seed']}"
            meta, img = load_view(run_dir)
            t = np.asarray(r["trajectory"]) if r["trajectory"] else np.zeros((0, 4))
            station, cross = to_frame(meta, t[:, 1:3]) if len(t) else ([], [])
            inside = t[:, 3] > 0.5 if len(t) else []
            if meta.get("photo"):
                # the observer photo (the authors' view), with its Otsu contour and mean line
                draw_view(ax, meta["photo"], mpimg.imread(run_dir / meta["photo"]["image"]), station, cross, inside, legend=(k == 0), photo=True)
            else:
                draw_view(ax, meta, img, station, cross, inside, legend=(k == 0))
            s = r["observer"]["summary"]
            ax.set_title(f"seed {r['seed']}: t_R {pct(s['t_r_pct'])} %, μ_m {pct(s['mean_dm_pct'])} %", fontsize=8)
        for k in range(n, rows_n * cols):
            axes[k // cols][k % cols].axis("off")
        agg = cells.get((scenario, controller), {}).get("aggregate", {})
        tr = agg.get("t_r_pct") or {}
        dm = agg.get("mean_dm_pct") or {}
        c = res["config"]
        fig.suptitle(f"{scenario}, {controller.upper()}, perception {c['perception']}, {n} seeds: "
                     f"t_R {pct(tr.get('mean'))} ± {pct(tr.get('std'))} %, μ_m {pct(dm.get('mean'))} ± {pct(dm.get('std'))} % "
                     f"(scored at optical depth {runs[0]['observer']['optical_depth']:.1f}; inside/outside by that observer;"
                     f" the observer photo at each run's end)", fontsize=10)
        fig.tight_layout()
        out = d / f"{scenario}-{controller}.png"
        fig.savefig(out, dpi=dpi)
        plt.close(fig)
        written.append(out)
    return written


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    for name, dpi in (("run", 110), ("matrix", 100)):
        p = sub.add_parser(name)
        p.add_argument("dir", type=Path)
        p.add_argument("--dpi", type=int, default=dpi, help=f"resolution of the figure (default {dpi})")
    a = ap.parse_args()
    try:
        outs = [plot_run(a.dir, a.dpi)] if a.what == "run" else plot_matrix(a.dir, a.dpi)
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"plot_eval: {a.dir}: {e}")
    for o in outs:
        print(o)


if __name__ == "__main__":
    main()
