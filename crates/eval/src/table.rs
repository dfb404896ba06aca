//! The matrix's figures: per (scenario, controller) mean ± std over seeds for the default observer
//! and each comparison observer, printed in the paper's Table 1 layout beside the paper's rows,
//! and written as JSON and CSV.
use std::fmt::Write as _;

use plume_sim::metrics::{aggregate, paper_row, Aggregate, MeanStd, Summary};
use serde::Serialize;

use crate::run::{MissionFigures, ObserverSummary, RunResult};

/// One (scenario, controller) cell for one observer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    pub scenario: String,
    pub controller: String,
    /// The observer: "τ 1.0", "photo".
    pub observer: String,
    pub optical_depth: Option<f64>,
    pub threshold_kgpm2: Option<f64>,
    pub seeds: Vec<u64>,
    pub aggregate: Aggregate,
}

/// Scenario and controller pairs in first-seen order.
fn groups(runs: &[RunResult]) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for r in runs {
        let k = (r.scenario.clone(), r.controller.clone());
        if !out.contains(&k) {
            out.push(k);
        }
    }
    out
}

/// Cells of the default observer (`observer = None`) or of comparison observer `Some(i)`.
pub fn cells(runs: &[RunResult], observer: Option<usize>) -> Vec<Cell> {
    groups(runs)
        .into_iter()
        .filter_map(|(scenario, controller)| {
            let sel: Vec<&RunResult> = runs.iter().filter(|r| r.scenario == scenario && r.controller == controller).collect();
            fn pick(r: &RunResult, observer: Option<usize>) -> Option<&ObserverSummary> {
                match observer {
                    None => Some(&r.observer),
                    Some(i) => r.comparison.get(i),
                }
            }
            let first = pick(sel.first()?, observer)?;
            let summaries: Vec<Summary> = sel.iter().filter_map(|r| pick(r, observer).map(|o| o.summary.clone())).collect();
            Some(Cell {
                scenario,
                controller,
                observer: first.label.clone(),
                optical_depth: first.optical_depth,
                threshold_kgpm2: first.threshold_kgpm2,
                seeds: sel.iter().map(|r| r.seed).collect(),
                aggregate: aggregate(&summaries),
            })
        })
        .collect()
}

fn ms(v: Option<MeanStd>) -> String {
    v.map_or("—".to_owned(), |m| format!("{:.1} ± {:.1}", m.mean, m.std))
}

fn paper_ms(v: [f64; 2]) -> String {
    format!("{:.1} ± {:.1}", v[0], v[1])
}

/// Table 1 in the paper's layout, each of our rows followed by the paper's (Markdown).
pub fn table1(cells: &[Cell], title: &str) -> String {
    let mut s = format!("{title}\n\n| scenario | controller | runs | μ̃_m % | d̃_m,max % | μ̃_c % | d̃_c,max % | t̃_R % |\n|---|---|---|---|---|---|---|---|\n");
    for c in cells {
        let a = &c.aggregate;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            c.scenario,
            c.controller.to_uppercase(),
            a.runs,
            ms(a.mean_dm_pct),
            ms(a.max_dm_pct),
            ms(a.mean_dc_pct),
            ms(a.max_dc_pct),
            ms(a.t_r_pct)
        );
        if let Some(p) = paper_row(&c.scenario, &c.controller) {
            let _ = writeln!(
                s,
                "| {} | {} (paper) | 5 | {} | {} | {} | {} | {} |",
                c.scenario,
                p.controller,
                paper_ms(p.mean_dm_pct),
                paper_ms(p.max_dm_pct),
                paper_ms(p.mean_dc_pct),
                paper_ms(p.max_dc_pct),
                paper_ms(p.t_r_pct)
            );
        }
    }
    s
}

/// t_R and μ̃_m of each comparison observer side by side, one row per (scenario, controller)
/// (Markdown); the default observer's alone when there are none.
pub fn observer_comparison(default: &[Cell], compare: &[Vec<Cell>]) -> String {
    let observers: Vec<&[Cell]> = if compare.is_empty() { vec![default] } else { compare.iter().map(Vec::as_slice).collect() };
    let mut s = String::from("| scenario | controller |");
    let mut rule = String::from("|---|---|");
    for obs in &observers {
        if let Some(c) = obs.first() {
            let _ = write!(s, " t̃_R % ({}) | μ̃_m % ({}) |", c.observer, c.observer);
            rule.push_str("---|---|");
        }
    }
    s.push('\n');
    s.push_str(&rule);
    s.push('\n');
    for (i, c) in default.iter().enumerate() {
        let _ = write!(s, "| {} | {} |", c.scenario, c.controller.to_uppercase());
        for obs in &observers {
            if let Some(o) = obs.get(i) {
                let _ = write!(s, " {} | {} |", ms(o.aggregate.t_r_pct), ms(o.aggregate.mean_dm_pct));
            }
        }
        s.push('\n');
    }
    s
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.4}"))
}

/// Header of [`runs_csv`].
pub const CSV_HEADER: &str = "scenario,controller,perception,seed,start_downwind_m,start_offset_m,start_height_m,start_heading_error_deg,end,sim_time_s,samples,l_ref_m,mean_dm_pct,max_dm_pct,mean_dc_pct,max_dc_pct,t_r_pct,frame_to_setpoint_p50_ms";

/// One row per run, the default observer's metrics, then `t_r_pct_tau<τ>` / `mean_dm_pct_tau<τ>`
/// per comparison observer and `t_r_pct_photo` / `mean_dm_pct_photo` for the photo observer.
pub fn runs_csv(runs: &[RunResult]) -> String {
    let mut s = String::from(CSV_HEADER);
    if let Some(r) = runs.first() {
        for c in &r.comparison {
            let name = c.optical_depth.map_or(c.method.to_owned(), |od| format!("tau{od:.1}"));
            let _ = write!(s, ",t_r_pct_{name},mean_dm_pct_{name}");
        }
    }
    s.push('\n');
    for r in runs {
        let o = &r.observer.summary;
        let st = r.start;
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{:.2},{},{:.3},{},{},{},{},{},{:.1}",
            r.scenario,
            r.controller,
            r.perception,
            r.seed,
            opt(st.map(|s| s.downwind_m)),
            opt(st.map(|s| s.crosswind_offset_m)),
            opt(st.map(|s| s.position_m[2])),
            opt(st.map(|s| s.heading_error_deg)),
            r.end.name(),
            r.sim_time_s,
            o.samples,
            o.l_ref_m,
            opt(o.mean_dm_pct),
            opt(o.max_dm_pct),
            opt(o.mean_dc_pct),
            opt(o.max_dc_pct),
            opt(o.t_r_pct),
            r.frame_to_setpoint_ms[0],
        );
        for c in &r.comparison {
            let _ = write!(s, ",{},{}", opt(c.summary.t_r_pct), opt(c.summary.mean_dm_pct));
        }
        s.push('\n');
    }
    s
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The full missions' descending phase per scenario: how many reached TRACKING, how many of those
/// inside the plume, the median time to TRACKING, the survey's heading error against the true
/// upwind, and the mean time in each state.
pub fn full_mission(runs: &[RunResult]) -> String {
    let mut out = String::from(
        "\nFull missions (start above the plume; Table 1 above scores the tracking from TRACKING on):\n\n\
         | scenario | controller | runs | reached TRACKING | inside at TRACKING | median time to TRACKING s | median upwind error ° (surveyed runs) | search / survey / align / descend / reacquire s (mean) |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for (sc, ctrl) in groups(runs) {
        let group: Vec<&MissionFigures> = runs.iter().filter(|r| r.scenario == sc && r.controller == ctrl).filter_map(|r| r.mission.as_ref()).collect();
        let n = group.len();
        let reached = group.iter().filter(|m| m.reached_tracking).count();
        let inside = group.iter().filter(|m| m.inside_at_tracking == Some(true)).count();
        let t = median(group.iter().filter_map(|m| m.time_to_tracking_s).collect());
        let err: Vec<f64> = group.iter().filter_map(|m| m.upwind_rad.map(|u| plume_sim::vehicle::wrap_pi(u - m.true_upwind_rad).abs().to_degrees())).collect();
        let surveyed = err.len();
        let e = median(err);
        let phases: Vec<String> = (0..5).map(|i| format!("{:.1}", group.iter().map(|m| m.phase_s[i]).sum::<f64>() / n.max(1) as f64)).collect();
        let pct = |k: usize| format!("{k}/{n} ({:.0} %)", 100.0 * k as f64 / n.max(1) as f64);
        out.push_str(&format!(
            "| {sc} | {ctrl} | {n} | {} | {} | {} | {} ({surveyed}) | {} |\n",
            pct(reached),
            pct(inside),
            t.map_or("—".into(), |t| format!("{t:.1}")),
            e.map_or("—".into(), |e| format!("{e:.1}")),
            phases.join(" / ")
        ));
    }
    out
}
