"""The perception dataset's renderer (`cargo run -p plume_sim --example smoke_dataset`): what each
frame's view kind and label threshold are, from the frames.jsonl it writes."""

import json
import subprocess

import pytest

from conftest import example_binary

IN_SMOKE_VISIBILITY_M = 30.0


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke_dataset")
    # Seed 1 is the training split's: its first 48 frames hold inside placements that end in
    # clear air (frames 20, 21, 37, 40).
    subprocess.run([example_binary("smoke_dataset"), str(out), "48", "1"], check=True, capture_output=True, timeout=120)
    lines = (out / "frames.jsonl").read_text().splitlines()
    assert len(lines) == 48
    assert sorted(p.name for p in (out / "images").iterdir())[:2] == ["000000.png", "000001.png"]
    return [json.loads(line) for line in lines]


def test_inside_and_approach_are_where_the_camera_is(frames):
    kinds = {f["view"] for f in frames}
    assert {"inside", "approach", "top_down"} <= kinds
    for f in frames:
        assert f["view"] in ("top_down", "inside", "approach", "away")
        if f["placed"] in ("inside", "approach"):
            in_smoke = f["visibility_m"] < IN_SMOKE_VISIBILITY_M
            assert f["view"] == ("inside" if in_smoke else "approach"), f
        else:
            assert f["view"] == f["placed"], f
    moved = [f["name"] for f in frames if f["placed"] != f["view"]]
    assert moved, "no placement was renamed: the frames no longer test the rule"


def test_label_is_optical_depth_4_from_inside_and_1_from_outside(frames):
    for f in frames:
        optical_depth = f["threshold_kgpm2"] * f["look"]["extinction_m2pkg"]
        assert optical_depth == pytest.approx(4.0 if f["view"] == "inside" else 1.0, rel=1e-9), f
