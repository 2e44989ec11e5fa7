"""`Machine.export_urdf` and an independent consumer of the exported URDF (issue 20).

The real Franka Panda of shared/realdata/mukca is imported, identified from its `front`
recordings (`armcal identify`), written back into its own URDF by the Python package, and the
exported file is read by yourdfpy (a URDF library of the robotics ecosystem, pure Python on
numpy): its forward kinematics from panda_link0 to ball_link must equal `armcal fk` of the
identified machine to 1e-9 mm on every recorded posture. Skipped, with a message, when the
shared data are absent.
"""

import csv
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import armcal

REPO = Path(__file__).resolve().parents[3]
MUKCA = REPO.parent / "shared" / "realdata" / "mukca"
BASE, TIP = "panda_link0", "ball_link"
# the bound; both sides evaluate the same full-precision numbers in double precision
TOL_MM = 1e-9


@pytest.fixture(scope="module")
def cli():
    exe = os.environ.get("ARMCAL_CLI")
    if exe:
        return exe
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "armcal-cli"], cwd=REPO, check=True
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return str(target / "release" / "armcal")


def run(cli, *args):
    p = subprocess.run([cli, *map(str, args)], capture_output=True, text=True, cwd=REPO)
    assert p.returncode == 0, p.stderr
    return p.stdout


def postures_rad():
    """Every recorded posture of panda_7 (both positions, both sockets), rad."""
    rows = []
    for pos in ("front", "right"):
        for hole in ("hole_0", "hole_1"):
            rows.append(
                np.loadtxt(MUKCA / "data" / "panda_7" / pos / f"{hole}.csv", delimiter=",")
            )
    return np.vstack(rows)


@pytest.fixture(scope="module")
def identified(cli, tmp_path_factory):
    if not (MUKCA / "urdf" / "panda.urdf").is_file():
        pytest.skip(f"{MUKCA} is absent: the Panda export is not tested")
    d = tmp_path_factory.mktemp("export")
    nominal = d / "panda.toml"
    run(cli, "import", "urdf", MUKCA / "urdf" / "panda.urdf", "--base", BASE, "--tip", TIP,
        "--output", nominal)
    art = d / "sockets.toml"
    art.write_text(
        '[[nest]]\nname = "hole_0"\n[[nest]]\nname = "hole_1"\n[[length]]\n'
        'between = ["hole_0", "hole_1"]\nlength_mm = 50.0\nstd_mm = 0.05\n'
    )
    ident = d / "front.toml"
    front = MUKCA / "data" / "panda_7" / "front"
    run(cli, "identify", "--machine", nominal, "--artefacts", art,
        "--joint-log", f"hole_0={front / 'hole_0.csv'}",
        "--joint-log", f"hole_1={front / 'hole_1.csv'}",
        "--output", d / "front.json", "--write-machine", ident)
    return d, ident


def test_export_urdf_round_trip(identified):
    d, ident = identified
    m = armcal.Machine.from_toml(ident)
    out = d / "panda_calibrated.urdf"
    changes = m.export_urdf(MUKCA / "urdf" / "panda.urdf", BASE, TIP, out)
    assert [c["joint"] for c in changes][-1] == "ball_joint"
    assert all(c["role"].startswith("link") for c in changes[:-1])
    back = armcal.Machine.from_urdf(out, BASE, TIP)
    q_deg = np.degrees(postures_rad())
    worst = float(np.max(np.linalg.norm(back.fk(q_deg) - m.fk(q_deg), axis=1)))
    print(f"export_urdf round trip: {len(q_deg)} postures, worst {worst:.3e} mm")
    assert worst < TOL_MM
    # a machine of another chain is refused with the CLI's message
    romer = armcal.Machine.from_toml(REPO / "machines" / "romer-infinite-2.0.toml")
    with pytest.raises(armcal.ArmcalError, match="not imported from this chain"):
        romer.export_urdf(MUKCA / "urdf" / "panda.urdf", BASE, TIP, d / "x.urdf")
    assert not (d / "x.urdf").exists()
    # the output may not be the original
    copy = d / "original.urdf"
    copy.write_bytes((MUKCA / "urdf" / "panda.urdf").read_bytes())
    with pytest.raises(armcal.ArmcalError):
        m.export_urdf(copy, BASE, TIP, copy)
    assert copy.read_bytes() == (MUKCA / "urdf" / "panda.urdf").read_bytes()


def test_yourdfpy_reads_the_export_with_armcal_fk(identified, cli):
    yourdfpy = pytest.importorskip("yourdfpy")
    d, ident = identified
    out = d / "panda_cli.urdf"
    run(cli, "export", "urdf", "--machine", ident, "--urdf", MUKCA / "urdf" / "panda.urdf",
        "--base", BASE, "--tip", TIP, "--output", out)
    q = postures_rad()
    # armcal fk of the identified machine, on the recorded postures (degrees in the file)
    poses = d / "postures.csv"
    with poses.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"theta{k}_deg" for k in range(1, 8)])
        for row in q:
            w.writerow([repr(math.degrees(v)) for v in row])
    fk_csv = d / "fk.csv"
    run(cli, "fk", "--machine", ident, "--angles", poses, "--output", fk_csv)
    with fk_csv.open() as f:
        ref = np.array([[float(r["x_mm"]), float(r["y_mm"]), float(r["z_mm"])]
                        for r in csv.DictReader(f)])
    # the same postures through yourdfpy (meshes are not shipped: not loaded)
    u = yourdfpy.URDF.load(str(out), load_meshes=False, build_collision_scene_graph=False,
                           load_collision_meshes=False)
    names = [f"panda_joint{k}" for k in range(1, 8)]
    got = []
    for row in q:
        # the angles as armcal fk read them (degrees text -> radians), to the bit
        u.update_cfg(dict(zip(names, np.radians(np.degrees(row)))))
        got.append(u.get_transform(frame_to=TIP, frame_from=BASE)[:3, 3] * 1000.0)
    worst = float(np.max(np.linalg.norm(np.array(got) - ref, axis=1)))
    print(f"yourdfpy {getattr(yourdfpy, '__version__', '?')} on the exported Panda: "
          f"{len(q)} recorded postures, worst difference from armcal fk {worst:.3e} mm")
    assert worst < TOL_MM
    # and the nominal URDF is not the identified machine (the test can fail)
    n = yourdfpy.URDF.load(str(MUKCA / "urdf" / "panda.urdf"), load_meshes=False,
                           build_collision_scene_graph=False, load_collision_meshes=False)
    n.update_cfg(dict(zip(names, q[0])))
    assert np.linalg.norm(n.get_transform(frame_to=TIP, frame_from=BASE)[:3, 3] * 1000.0
                          - ref[0]) > 0.1
