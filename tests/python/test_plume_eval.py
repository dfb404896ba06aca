"""plume_eval, the multi-seed evaluation harness, from the command line as a user runs it:
- the same arguments give byte-identical results.json (two workers, runs finishing in any order);
- one seed x S x PID with the shipped ONNX model in the loop: a complete run, Table 1 printed
  beside the paper's row, results.json / runs.csv / table.md / timing.json written, every
  observer definition reported;
- a wind file of one's own runs, and a malformed one fails with one line naming the file and the
  key, in plume_eval and in launch_sim.sh (--scenario-file);
- agreement with the process graph: S, seed 1, through launch_sim.sh and plume_eval
  (scripts/eval_agreement.py --check), in the private network namespace."""
import json
import subprocess
import sys

from conftest import ROOT, binary


def plume_eval(*args, timeout=600):
    return subprocess.run([binary("plume_eval"), *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_same_arguments_give_byte_identical_results(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = plume_eval("--scenario", "S", "--scenario", "UH", "--seeds", "2", "--perception", "ideal", "--duration", "8", "--jobs", "2", "--out", str(out))
        assert r.returncode == 0, r.stderr
        outs.append((out / "results.json").read_bytes())
    assert outs[0] == outs[1]
    runs = json.loads(outs[0])["runs"]
    assert [(r["scenario"], r["seed"]) for r in runs] == [("S", 1), ("S", 2), ("UH", 1), ("UH", 2)]
    starts = [r["start"] for r in runs]
    assert starts[0] != starts[1], "each seed draws its own start"
    for s in starts:
        assert 30.0 <= s["downwind_m"] <= 70.0 and 2.0 <= s["position_m"][2] <= 6.0 and abs(s["heading_error_deg"]) <= 15.0, s
    # the figures: one per scenario, a panel per seed, from the runs' observer views
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_eval.py"), "matrix", str(tmp_path / "run0")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    for name in ("S-pid.png", "UH-pid.png"):
        assert (tmp_path / "run0" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "run0" / "runs" / "UH-pid-2" / "photo.png").exists()


def test_one_seed_of_s_with_the_model_in_the_loop(tmp_path):
    r = plume_eval("--scenario", "S", "--seeds", "1", "--duration", "20", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "| S | PID | 1 |" in r.stdout and "| S | PID (paper) | 5 | 1.6 ± 0.2 | 7.5 ± 2.1 | 1.4 ± 0.6 | 2.9 ± 0.7 | 95.1 ± 2.5 |" in r.stdout, r.stdout
    assert "observer column density at optical depth 1.0" in r.stdout
    res = json.loads((tmp_path / "results.json").read_text())
    (run,) = res["runs"]
    assert run["perception"] == "model" and run["controller"] == "pid"
    assert run["end"] in ({"done": "duration of 20.0 s reached"}, "source_reached"), run["end"]
    assert run["frames"] >= 590 and run["valid_segments"] >= 0.9 * run["frames"], (run["frames"], run["valid_segments"])
    s = run["observer"]["summary"]
    assert s["samples"] >= 95 and s["t_r_pct"] is not None and s["mean_dm_pct"] is not None, s
    assert [(c["method"], c["optical_depth"] and round(c["optical_depth"], 3)) for c in run["comparison"]] == [
        ("column", 0.4), ("column", 1.0), ("column", 2.0), ("photo", None)]
    photo = run["comparison"][3]
    assert 60 < photo["otsu_threshold_grey"] < 200 and photo["summary"]["samples"] >= 19, photo
    assert 30.0 < run["frame_to_setpoint_ms"][0] < 200.0, run["frame_to_setpoint_ms"]
    csv = (tmp_path / "runs.csv").read_text().splitlines()
    assert csv[0].startswith("scenario,controller,perception,seed,") and csv[1].startswith("S,pid,model,1,")
    assert "t_r_pct_tau0.4" in csv[0] and "t_r_pct_tau2.0" in csv[0] and "t_r_pct_photo" in csv[0]
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["runs"] == 1 and timing["cpu_s"]["inference_s"] > 0.0


def test_a_wind_file_of_ones_own_and_a_malformed_one(tmp_path):
    wind = tmp_path / "crosswind_step.yaml"
    wind.write_text("/**/plume_sim:\n  ros__parameters:\n    scenario: \"XSTEP\"\n    wind:\n      base_mps: [0.0, 4.0, 0.0]\n"
                    "      series:\n        t_s: [0.0, 5.0, 5.0, 60.0]\n        x_mps: [0.0, 0.0, 1.0, 1.0]\n")
    r = plume_eval("--scenario-file", str(wind), "--seeds", "1", "--perception", "ideal", "--duration", "10", "--out", str(tmp_path / "ok"))
    assert r.returncode == 0, r.stderr
    assert "| XSTEP | PID | 1 |" in r.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/plume_sim:\n  ros__parameters:\n    wind:\n      base_mps: [0.0, 4.5]\n      sine_y: [1.0, 0.1, 0.0]\n      sinus_x: [1.0]\n")
    r = plume_eval("--scenario-file", str(bad), "--out", str(tmp_path / "bad"))
    assert r.returncode == 2
    line = r.stderr.strip()
    assert "\n" not in line and str(bad) in line and "wind.sinus_x" in line, line
    r = subprocess.run([str(ROOT / "scripts" / "launch_sim.sh"), "--scenario-file", str(bad), "--duration", "5"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().startswith("launch_sim: ") and str(bad) in r.stderr and "wind.sinus_x" in r.stderr, r.stderr


def test_the_harness_agrees_with_the_process_graph(isolated_net, tmp_path):
    r = subprocess.run([str(ROOT / "scripts" / "eval_agreement.py"), "--scenario", "S", "--seeds", "1", "--duration", "60", "--out", str(tmp_path), "--check"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    print(r.stdout)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    (row,) = json.loads((tmp_path / "agreement.json").read_text())
    assert row["agree"] and row["scenario"] == "S", row


def test_mask_fidelity_compares_the_models_masks_with_the_ground_truth(tmp_path):
    r = plume_eval("--scenario", "UH", "--seeds", "1", "--duration", "6", "--mask-fidelity", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    f = json.loads((tmp_path / "mask_fidelity.json").read_text())
    assert f["mask_side"] == 320
    p = f["pooled"]
    assert p["frames"] >= 170 and p["truth_seen"] >= 0.9 * p["frames"], p
    assert 0.5 < p["iou_pooled"] <= 1.0 and 0.0 <= p["miss_rate"] < 0.2, p
    assert abs(p["boundary_px_mean"]) < 10 and p["boundary_px_sd"] >= 0, p
    assert "mask fidelity over" in r.stdout
    r = plume_eval("--mask-fidelity", "--perception", "ideal")
    assert r.returncode == 2 and "needs --perception model" in r.stderr, r.stderr


def test_one_seed_of_uh_with_each_controller(tmp_path):
    r = plume_eval("--scenario", "UH", "--seeds", "1", "--duration", "20", "--controller", "pid", "--controller", "drl",
                   "--controller", "auto", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    for row in ("| UH | PID | 1 |", "| UH | DRL | 1 |", "| UH | AUTO | 1 |", "| UH | DRL (paper) | 5 |"):
        assert row in r.stdout, r.stdout
    runs = json.loads((tmp_path / "results.json").read_text())["runs"]
    assert [x["controller"] for x in runs] == ["pid", "drl", "auto"]
    for x in runs:
        assert x["perception"] == "model" and x["observer"]["summary"]["t_r_pct"] is not None, x["controller"]
        assert x["unsteadiness"], f"{x['controller']}: auto's signal is recorded for every controller"
        assert x["lateral_motion"], f"{x['controller']}: and its lateral motion"
    assert runs[0]["switches"] == [] and runs[1]["switches"] == []
    # auto starts on the policy and, the plume swinging, keeps it: the policy's own run
    assert runs[2]["switches"] == [], runs[2]["switches"]
    assert runs[2]["trajectory"] == runs[1]["trajectory"] and runs[2]["trajectory"] != runs[0]["trajectory"]


def test_one_full_mission_seed_with_the_model(tmp_path):
    """--mission full, S, seed 1, the model in the loop (detect mode, the flow node's library on the
    rendered frames): the descent reaches TRACKING inside the plume and Table 1 scores from there."""
    r = plume_eval("--mission", "full", "--scenario", "S", "--seeds", "1", "--duration", "5", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "Full missions" in r.stdout and "| S | pid | 1 | 1/1 (100 %) | 1/1 (100 %) |" in r.stdout, r.stdout
    run = json.loads((tmp_path / "results.json").read_text())["runs"][0]
    m = run["mission"]
    assert m["reached_tracking"] and m["inside_at_tracking"] and m["flow_samples"] >= 10, m
    assert abs(m["upwind_rad"] - m["true_upwind_rad"]) < 0.2, m
    names = [t[2] for t in run["transitions"]]
    assert names[:6] == ["WAIT_FOR_GUIDED", "SEARCH", "FLOW_SURVEY", "ALIGN_UPWIND", "DESCEND", "TRACKING"], names
    assert run["observer"]["summary"]["samples"] >= 20, "scored from TRACKING on: 5 s at 5 Hz"
