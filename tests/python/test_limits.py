"""The safety envelope of the shipped parameter files (docs/architecture.md, "The safety envelope"):
each layer that clamps a velocity command keeps within the next layer out — controller (per body
axis) within the supervisor (ENU norm, vertical), the supervisor within the bridge's last line —
and the outermost values are DESIGN §3's (2.5 m/s horizontal, 4 m/s vertical, 0.3 rad/s yaw rate,
0.7 m above home). A value changed in one file and not the others fails here."""
import math

import yaml

from conftest import ROOT

P = ROOT / "params"


def ros_params(file: str, node: str) -> dict:
    doc = yaml.safe_load((P / file).read_text())
    return doc[f"/**/{node}"]["ros__parameters"]


def test_each_layer_keeps_within_the_next_one_out():
    ctl = ros_params("plume_controller.yaml", "plume_controller")["limits"]
    sup = ros_params("mission_supervisor.yaml", "mission_supervisor")
    brg = ros_params("mavlink_bridge.yaml", "mavlink_bridge")["safety"]
    # The controller's forward and lateral limits each fit the supervisor's horizontal norm (their
    # combination can exceed it: the supervisor cuts the norm, keeping the direction).
    assert max(ctl["forward_mps"], ctl["lateral_mps"]) <= sup["max_horizontal_mps"], (ctl, sup)
    assert ctl["vertical_mps"] <= sup["max_vertical_mps"], (ctl, sup)
    # The supervisor's climb below the floor is within its own vertical limit.
    assert sup["climb_mps"] <= sup["max_vertical_mps"], sup
    assert sup["max_horizontal_mps"] <= brg["max_horizontal_mps"], (sup, brg)
    assert sup["max_vertical_mps"] <= brg["max_vertical_mps"], (sup, brg)


def test_the_outer_layers_hold_the_authors_limits():
    sup = ros_params("mission_supervisor.yaml", "mission_supervisor")
    brg = ros_params("mavlink_bridge.yaml", "mavlink_bridge")["safety"]
    assert (brg["max_horizontal_mps"], brg["max_vertical_mps"], brg["max_yaw_rate_radps"]) == (2.5, 4.0, 0.3), brg
    assert sup["min_height_m"] == 0.7, sup
    # The bridge's watchdog zeroes a stale stream well inside ArduCopter's GUID_TIMEOUT (3 s).
    assert 0 < brg["timeout_s"] < 3.0 and math.isfinite(brg["timeout_s"]), brg
