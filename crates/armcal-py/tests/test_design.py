"""`armcal.design` (issue 22): the CLI's `armcal design` is the reference. The curves of a
design are the CLI's to the bit (its `<stem>-design.json`); a proposed placement reads back
and designs to the same curve; the options the CLI refuses raise `ArmcalError`.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import armcal

REPO = Path(__file__).resolve().parents[3]
ROMER = REPO / "machines" / "romer-infinite-2.0.toml"
ROMER_ART = REPO / "examples" / "artefacts" / "romer-nests.toml"
ROMER_ART_TRUTH = REPO / "examples" / "artefacts" / "romer-nests-truth.toml"


@pytest.fixture(scope="session")
def cli():
    """The `armcal` binary: $ARMCAL_CLI, else built by cargo (release, as the demo does)."""
    exe = os.environ.get("ARMCAL_CLI")
    if exe:
        return exe
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "armcal-cli"], cwd=REPO, check=True
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return str(target / "release" / "armcal")


def test_design_agrees_with_the_cli_to_the_bit(cli, tmp_path):
    out = tmp_path / "proc.md"
    p = subprocess.run(
        [cli, "design", "--machine", ROMER, "--artefacts", ROMER_ART_TRUTH,
         "--postures", "20", "--candidates", "150", "--task", "length:500",
         "--seed", "3", "--output", out],
        capture_output=True, text=True, cwd=REPO,
    )
    assert p.returncode == 0, p.stderr
    want = json.loads((tmp_path / "proc-design.json").read_text())
    m = armcal.Machine.from_toml(ROMER)
    d = armcal.design(m, ROMER_ART_TRUTH, postures=20, candidates=150,
                      task=("length", 500.0), seed=3)
    assert np.array_equal(d["curve_mm"], np.array(want["curve_mm"]))
    assert np.array_equal(d["random_curve_mm"], np.array(want["random_curve_mm"]))
    assert d["postures_deg"].shape == (20, m.dof)
    assert len(d["targets"]) == 20
    assert set(d["targets"]) == {"hole_0", "hole_1", "hole_2", "hole_3", "sphere_25"}
    assert d["placement"] is None
    assert any("placement is not seen" in w for w in d["unseen"]), d["unseen"]
    # the designed postures are within the joint ranges
    lo = np.array([l["min_deg"] for l in m.links])
    hi = np.array([l["max_deg"] for l in m.links])
    assert np.all(d["postures_deg"] >= lo) and np.all(d["postures_deg"] <= hi)


def test_a_proposed_placement_reads_back_to_the_same_design(tmp_path):
    m = armcal.Machine.from_toml(ROMER)
    d = armcal.design(m, ROMER_ART, postures=12, candidates=100, layouts=2)
    pl = d["placement"]
    assert pl is not None and len(pl["layouts"]) == 2
    assert pl["layout"] in [l["name"] for l in pl["layouts"]]
    figures = [l["figure_mm"] for l in pl["layouts"] if l["figure_mm"] is not None]
    assert min(figures) == next(l["figure_mm"] for l in pl["layouts"] if l["name"] == pl["layout"])
    assert any("best of" in w for w in pl["why"])
    art = tmp_path / "placed.toml"
    art.write_text(pl["artefacts_toml"])
    again = armcal.design(m, art, postures=12, candidates=100)
    assert again["placement"] is None
    assert np.array_equal(again["curve_mm"], d["curve_mm"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"postures": 0}, "postures"),
        ({"postures": 5001}, "postures"),
        ({"postures": 1.5}, "postures"),
        ({"task": "area"}, "task"),
        ({"task": ("length", -1.0)}, "task"),
        ({"task": ("width", 5.0)}, "task"),
        ({"task": 7}, "task"),
        ({"candidates": 3}, "candidates"),
        ({"seed": -1}, "seed"),
        ({"instrument_noise_mm": 0.0}, "instrument_noise_mm"),
        ({"instrument_noise_mm": 11.0}, "instrument_noise_mm"),
        ({"layouts": 0}, "layouts"),
        ({"target_std_mm": -1.0}, "target_std_mm"),
        ({"postures": 10, "target_std_mm": 0.01}, "not both"),
    ],
)
def test_design_refuses_what_the_cli_refuses(kwargs, match):
    m = armcal.Machine.from_toml(ROMER)
    with pytest.raises(armcal.ArmcalError, match=match):
        armcal.design(m, ROMER_ART_TRUTH, **{"candidates": 50, **kwargs})


def test_design_names_a_missing_artefacts_file():
    m = armcal.Machine.from_toml(ROMER)
    with pytest.raises(armcal.ArmcalError, match="nope.toml"):
        armcal.design(m, "nope.toml")
