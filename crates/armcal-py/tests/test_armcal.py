"""Tests of the armcal Python package (run by .ci/run after `maturin build`).

The CLI is the reference: FK, calibration and identification through Python must give the
CLI's figures to the last bit, and errors the CLI's messages.
"""

import csv
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import armcal

REPO = Path(__file__).resolve().parents[3]
MACHINES = REPO / "machines"
NIST = REPO / "crates" / "armcal" / "tests" / "fixtures" / "nist"
MUKCA = REPO.parent / "shared" / "realdata" / "mukca"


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


def run(cli, *args, ok=True):
    p = subprocess.run([cli, *map(str, args)], capture_output=True, text=True, cwd=REPO)
    if ok:
        assert p.returncode == 0, p.stderr
    return p


def read_csv(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    return rows[0], rows[1:]


def write_poses(path, q_deg):
    dof = q_deg.shape[1]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"theta{k + 1}_deg" for k in range(dof)])
        for row in q_deg:
            w.writerow([repr(float(v)) for v in row])


def random_poses(m, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([l["min_deg"] for l in m.links])
    hi = np.array([l["max_deg"] for l in m.links])
    return lo + (hi - lo) * rng.random((n, m.dof))


# --- machines and FK ---------------------------------------------------------------------


def test_machine_properties_and_toml_round_trip(tmp_path):
    m = armcal.Machine.from_toml(MACHINES / "romer-infinite-2.0.toml")
    assert m.dof == 6 and len(m.links) == 6
    assert set(m.links[0]) == {
        "theta_offset_deg", "d_mm", "b_mm", "a_mm", "alpha_deg", "dalpha_deg",
        "min_deg", "max_deg",
    }
    assert len(m.tip_mm) == 3 and m.ball_diameter_mm >= 0
    assert set(m.base) == {"translation_mm", "rotation_deg"}
    out = tmp_path / "m.toml"
    m.to_toml(out)
    m2 = armcal.Machine.from_toml(out)
    assert m2.name == m.name and m2.links == m.links and m2.tip_mm == m.tip_mm
    q = random_poses(m, 50, 3)
    assert np.array_equal(m.fk(q), m2.fk(q))


@pytest.mark.parametrize(
    "machine,n",
    [("romer-infinite-2.0.toml", 37), ("arm7-2.5m.toml", 20_011)],  # serial, parallel
)
def test_fk_agrees_with_the_cli_to_the_bit(cli, tmp_path, machine, n):
    m = armcal.Machine.from_toml(MACHINES / machine)
    q = random_poses(m, n, 7)
    poses = tmp_path / "poses.csv"
    out = tmp_path / "fk.csv"
    write_poses(poses, q)
    run(cli, "fk", "--machine", MACHINES / machine, "--angles", poses, "--output", out)
    head, rows = read_csv(out)
    cols = [head.index(c) for c in ("x_mm", "y_mm", "z_mm")]
    want = np.array([[float(r[c]) for c in cols] for r in rows])
    got = m.fk(q)
    assert got.shape == (n, 3) and got.dtype == np.float64
    assert np.array_equal(got, want)  # bitwise: float64 equality, no tolerance
    assert np.array_equal(m.fk(q[5]), want[5])  # one pose
    assert np.array_equal(m.fk(q[:5].tolist()), want[:5])  # a list of lists


def test_fk_of_the_shipped_poses_agrees_with_the_cli(cli, tmp_path):
    mpath = MACHINES / "romer-infinite-2.0.toml"
    out = tmp_path / "fk.csv"
    run(cli, "fk", "--machine", mpath, "--angles", REPO / "examples/data/poses.csv",
        "--output", out)
    head, rows = read_csv(out)
    qi = [head.index(f"theta{k}_deg") for k in range(1, 7)]
    xi = [head.index(c) for c in ("x_mm", "y_mm", "z_mm")]
    q = np.array([[float(r[i]) for i in qi] for r in rows])
    want = np.array([[float(r[i]) for i in xi] for r in rows])
    assert np.array_equal(armcal.Machine.from_toml(mpath).fk(q), want)


def test_jacobian_matches_finite_differences():
    m = armcal.Machine.from_toml(MACHINES / "arm7-2.5m.toml")
    q = random_poses(m, 1, 11)[0] * 0.5
    j = m.jacobian(q)
    assert j.shape == (3, 7)
    h = 1e-6  # rad
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = math.degrees(h)
        fd = (m.fk(q + dq) - m.fk(q - dq)) / (2 * h)
        assert np.allclose(j[:, k], fd, atol=1e-4), k


# --- fits -----------------------------------------------------------------------------------


def read_ds(path):
    lines = Path(path).read_text().split("\n")
    n = int(lines[0])
    return np.array([[float(v) for v in l.split()] for l in lines[1 : n + 1]])


def read_fit(path):
    return [float(v) for v in Path(path).read_text().split()]


@pytest.mark.parametrize("name", ["sph11", "sph14", "sph16", "sph20"])
def test_sphere_fit_reproduces_nist(name):
    pts = read_ds(NIST / "Sphere" / f"{name}.ds")
    want = read_fit(NIST / "Sphere" / f"{name}.fit")
    f = armcal.fit_sphere(pts)
    size = np.ptp(pts, axis=0).max()
    assert np.max(np.abs(f.centre_mm - want[:3])) <= 1e-9 * size
    assert abs(f.diameter_mm - want[3]) <= 1e-9 * size
    assert f.n_points == len(pts) and f.residuals_mm.shape == (len(pts),)
    assert f.std_diameter_mm is None or f.std_diameter_mm >= 0
    assert "diameter_mm" in f.as_dict()


def test_circle_plane_line_fits_reproduce_nist():
    c = armcal.fit_circle(read_ds(NIST / "Circle3d" / "cir10.ds"))
    want = read_fit(NIST / "Circle3d" / "cir10.fit")
    assert np.max(np.abs(c.centre_mm - want[:3])) < 1e-8
    assert abs(abs(np.dot(c.normal, want[3:6])) - 1) < 1e-12
    assert abs(c.diameter_mm - want[6]) < 1e-8
    p = armcal.fit_plane(read_ds(NIST / "Plane" / "pla26.ds"))
    want = read_fit(NIST / "Plane" / "pla26.fit")
    assert abs(abs(np.dot(p.normal, want[3:6])) - 1) < 1e-12
    assert abs(np.dot(np.array(want[:3]) - p.point_mm, p.normal)) < 1e-8
    ln = armcal.fit_line(read_ds(NIST / "Line3d" / "lin8.ds"))
    want = read_fit(NIST / "Line3d" / "lin8.fit")
    assert abs(abs(np.dot(ln.direction, want[3:6])) - 1) < 1e-12
    # the tilts' uncertainty in degrees too, as every interface speaks degrees (issue 19)
    for f in (p, ln):
        assert np.allclose(f.std_tilt_deg, np.degrees(f.std_tilt_rad), rtol=1e-15, atol=0)


def test_plane_fit_json_keys_agree_with_the_cli(cli):
    cli_json = json.loads(run(cli, "fit", "plane", "--points", NIST / "Plane" / "pla26.ds",
                              "--json").stdout)
    p = armcal.fit_plane(read_ds(NIST / "Plane" / "pla26.ds"))
    assert cli_json["std_tilt_deg"] == list(p.std_tilt_deg)
    assert cli_json["std_tilt_rad"] == list(p.std_tilt_rad)


# --- errors ---------------------------------------------------------------------------------


def cli_error(p):
    assert p.returncode != 0
    first = p.stderr.splitlines()[0]
    assert first.startswith("armcal: error: ")
    return p.returncode, first[len("armcal: error: "):]


def test_a_bad_machine_file_raises_the_cli_message(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    text = (MACHINES / "romer-infinite-2.0.toml").read_text()
    bad.write_text(text.replace("d_mm", "dd_mm", 1))
    with pytest.raises(armcal.ArmcalError) as e:
        armcal.Machine.from_toml(bad)
    code, msg = cli_error(
        run(cli, "fk", "--machine", bad, "--angles", REPO / "examples/data/poses.csv", ok=False)
    )
    assert code == 2 and str(e.value) == msg
    assert isinstance(e.value, ValueError)
    with pytest.raises(armcal.ArmcalError, match="nope.toml"):
        armcal.Machine.from_toml(tmp_path / "nope.toml")


def test_bad_arrays_and_options_raise():
    m = armcal.Machine.from_toml(MACHINES / "romer-infinite-2.0.toml")
    with pytest.raises(armcal.ArmcalError, match=r"\(n, 6\)"):
        m.fk(np.zeros((4, 2, 6)))
    with pytest.raises(armcal.ArmcalError, match="too few points"):
        armcal.fit_sphere(np.zeros((2, 3)))
    with pytest.raises(armcal.ArmcalError, match="collinear|degenerate"):
        armcal.fit_plane(np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3.0]]))
    with pytest.raises(armcal.ArmcalError, match=r"\(n, 3\)"):
        armcal.fit_line(np.zeros((5, 2)))
    with pytest.raises(armcal.ArmcalError, match="monte_carlo"):
        armcal.identify(m, "x.csv", "y.toml", monte_carlo=5)
    with pytest.raises(armcal.ArmcalError, match="params"):
        armcal.identify(m, "x.csv", "y.toml", params="link9.a")
    assert issubclass(armcal.ArmcalComputationError, RuntimeError)


# --- calibration and identification ---------------------------------------------------------


def test_calibrate_agrees_with_the_cli(cli, tmp_path):
    mpath = MACHINES / "romer-infinite-2.0.toml"
    data = tmp_path / "cal.csv"
    run(cli, "simulate", "--machine", mpath, "--truth", REPO / "examples/truth/romer-paper-errors.toml",
        "--seed", 1, "--encoder-noise-arcsec", 2, "--instrument-noise-mm", 0.005,
        "--instrument-pose=1500,200,-100,5,-10,120", "--output", data)
    out = tmp_path / "model.json"
    run(cli, "calibrate", "--machine", mpath, "--data", data, "--method", "model", "--output", out)
    want = json.loads(out.read_text())
    m = armcal.Machine.from_toml(mpath)
    r = armcal.calibrate(m, data, method="model")
    assert list(r.delta_alpha_rad) == want["delta_alpha_rad"]
    assert list(r.delta_alpha_std_rad) == want["delta_alpha_std_rad"]
    assert r.residual_rms_mm == want["residual_rms_mm"] and r.n_points == want["n_points"]
    assert [l["dalpha_deg"] for l in r.machine.links] == pytest.approx(r.delta_alpha_deg)
    p = armcal.calibrate(m, data, method="paper")
    assert p.delta_alpha_std_rad is None and len(p.warnings) >= 1
    with pytest.raises(armcal.ArmcalError, match="method"):
        armcal.calibrate(m, data, method="magic")


@pytest.fixture(scope="session")
def arm7_data(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("arm7")
    data = d / "arm7.csv"
    run(cli, "simulate-artefacts", "--truth", REPO / "examples/truth/arm7-errors.toml",
        "--artefacts", REPO / "examples/artefacts/arm7-nests-truth.toml", "--postures", 12,
        "--seed", 1, "--encoder-noise-arcsec", 2, "--probing-noise-mm", 0.005, "--output", data)
    return data


def test_identify_agrees_with_the_cli_from_a_path_and_from_a_dict(cli, arm7_data, tmp_path):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    out = tmp_path / "id.json"
    run(cli, "identify", "--machine", mpath, "--data", arm7_data, "--artefacts", art,
        "--output", out)
    want = {p["name"]: p for p in json.loads(out.read_text())["params"]}
    m = armcal.Machine.from_toml(mpath)
    r = armcal.identify(m, arm7_data, art)
    assert r.residual_rms_mm < 0.05 and r.condition_number > 1
    assert r.machine.name.endswith("(identified)")
    for p in r.params:
        assert p["value"] == want[p["name"]]["value"], p["name"]
    # the same rows as a dict of columns (what a DataFrame gives) give the same result
    head, rows = read_csv(arm7_data)
    cols = {h: [r[i] for r in rows] for i, h in enumerate(head)}
    for h in head:
        if h.endswith("_deg") or h.endswith("_mm"):
            cols[h] = np.array([float(v) if v else np.nan for v in cols[h]])
    r2 = armcal.identify(m, cols, art)
    assert [p["value"] for p in r2.params] == [p["value"] for p in r.params]
    assert json.loads(r.to_json())["params"][0]["name"] == r.params[0]["name"]
    # a bad cell is named as in a file: `<data>`, its line, its column
    cols["theta3_deg"][4] = np.inf
    with pytest.raises(armcal.ArmcalError, match=r"<data>, line 6, column theta3_deg"):
        armcal.identify(m, cols, art)
    try:
        import pandas as pd
    except ImportError:
        return
    r3 = armcal.identify(m, pd.read_csv(arm7_data, comment="#"), art)
    assert [p["value"] for p in r3.params] == [p["value"] for p in r.params]


def test_identify_prior_scale_and_robust_as_the_cli(cli, arm7_data, tmp_path):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    out = tmp_path / "id.json"
    run(cli, "identify", "--machine", mpath, "--data", arm7_data, "--artefacts", art,
        "--prior-scale", 2, "--robust", "--output", out)
    doc = json.loads(out.read_text())
    want = {p["name"]: p for p in doc["params"]}
    m = armcal.Machine.from_toml(mpath)
    r = armcal.identify(m, arm7_data, art, prior_scale=2.0, robust=True)
    for p in r.params:
        assert p["value"] == want[p["name"]]["value"], p["name"]
    assert doc["noise_estimate"]["prior_scale"] == 2.0
    # the CLI's rule for the scale: refused the same way
    with pytest.raises(armcal.ArmcalError, match="prior scale"):
        armcal.identify(m, arm7_data, art, prior_scale=-1.0)


def test_identify_honours_the_machine_files_prior_as_the_cli(cli, arm7_data, tmp_path):
    # a machine file with a [prior] that differs from the defaults (tight lengths, one
    # parameter loose): Python and the CLI read the same table, so every value agrees to the
    # bit, and the prior does change the result (else the test would show nothing)
    mpath = tmp_path / "arm7-prior.toml"
    mpath.write_text((MACHINES / "arm7-2.5m.toml").read_text()
                     + "\n[prior]\nlink_length_mm = 0.01\ntip_mm = 0.02\n"
                     + "[prior.params]\nb_4 = 50.0\n")
    art = REPO / "examples/artefacts/arm7-nests.toml"
    out = tmp_path / "id.json"
    run(cli, "identify", "--machine", mpath, "--data", arm7_data, "--artefacts", art,
        "--output", out)
    want = {p["name"]: p["value"] for p in json.loads(out.read_text())["params"]}
    r = armcal.identify(armcal.Machine.from_toml(mpath), arm7_data, art)
    for p in r.params:
        assert p["value"] == want[p["name"]], p["name"]
    plain = armcal.identify(armcal.Machine.from_toml(MACHINES / "arm7-2.5m.toml"),
                            arm7_data, art)
    assert any(a["value"] != b["value"] for a, b in zip(r.params, plain.params))


def test_realdata_mukca_panda_identified_from_front_predicts_right(tmp_path):
    if not (MUKCA / "urdf" / "panda.urdf").is_file():
        pytest.skip(f"real data absent: {MUKCA} (the MUKCa Franka Panda recordings, "
                    "outside this repository; see the README's 'Real data')")
    nominal = armcal.Machine.from_urdf(MUKCA / "urdf/panda.urdf", "panda_link0", "ball_link")
    assert nominal.dof == 7

    def holes(pos):
        return [
            np.degrees(np.loadtxt(MUKCA / f"data/panda_7/{pos}/hole_{k}.csv", delimiter=","))
            for k in (0, 1)
        ]

    front, right = holes("front"), holes("right")
    data = {
        "kind": [], "target": [], **{f"theta{j + 1}_deg": [] for j in range(7)},
    }
    for k, q in enumerate(front):
        data["kind"] += ["nest"] * len(q)
        data["target"] += [f"hole_{k}"] * len(q)
        for j in range(7):
            data[f"theta{j + 1}_deg"] += list(q[:, j])
    art = tmp_path / "mukca-artefacts.toml"
    art.write_text(
        '[[nest]]\nname = "hole_0"\n\n[[nest]]\nname = "hole_1"\n\n'
        '[[length]]\nbetween = ["hole_0", "hole_1"]\nlength_mm = 50.0\nstd_mm = 0.05\n'
    )
    r = armcal.identify(nominal, data, art)

    def judge(m, hs):
        means, spread = [], []
        for q in hs:
            p = m.fk(q)
            mean = p.mean(axis=0)
            spread.append(math.sqrt(((p - mean) ** 2).sum(axis=1).mean()))
            means.append(mean)
        return spread, np.linalg.norm(means[0] - means[1]) - 50.0

    s, e = judge(r.machine, right)
    s0, e0 = judge(nominal, right)
    print(f"right: spread {s[0]:.3f} / {s[1]:.3f} mm, distance error {e:+.3f} mm "
          f"(nominal {s0[0]:.2f} / {s0[1]:.2f}, {e0:+.2f})")
    for k in range(2):
        assert s[k] < 0.45, f"hole_{k} spread {s[k]} mm at right"
        assert s[k] < s0[k] / 10
    assert abs(e) < 0.15

    # B89.4.22's single-point articulation at `right`, each socket a location, through
    # standards_test: the README's figures (crates/armcal/tests/realdata.rs prints them)
    log = {"test": [], "position": [], "articulation": [], "target": [],
           **{f"theta{j + 1}_deg": [] for j in range(7)}}
    for k, q in enumerate(right):
        log["test"] += ["spat"] * len(q)
        log["position"] += [k + 1] * len(q)
        log["articulation"] += [1] * len(q)
        log["target"] += [f"hole_{k}"] * len(q)
        for j in range(7):
            log[f"theta{j + 1}_deg"] += list(q[:, j])
    spat = {}
    for name, m in [("nominal", nominal), ("identified", r.machine)]:
        f = armcal.standards_test(m, log, art, "b89.4.22")
        spat[name] = [p["max_mm"] for p in f["per_position"]["spat"]]
        assert f["spat_max_mm"] == max(spat[name])
    print("SPAT max at right, hole_0 / hole_1:", spat)
    # README (3 decimals, half a unit of the last): nominal 8.69 / 9.81, armcal 0.587 / 0.521
    README_HALF_UNIT_MM = 0.0005
    assert np.allclose(spat["identified"], [0.587, 0.521], atol=README_HALF_UNIT_MM)
    assert np.allclose(spat["nominal"], [8.69, 9.81], atol=10 * README_HALF_UNIT_MM)


# --- artefacts as a dict ----------------------------------------------------------------------

# examples/artefacts/arm7-nests.toml as the dict of its tables (the same structure)
ARM7_NESTS = {
    "nest": [{"name": f"hole_{k}"} for k in range(4)],
    "sphere": [{"name": "sphere_25", "diameter_mm": 25.0}],
    "length": [
        {"between": ["hole_0", "hole_1"], "length_mm": 600.0, "std_mm": 0.001},
        {"between": ["hole_2", "hole_3"], "length_mm": 500.0, "std_mm": 0.001},
    ],
}


def without_paths(doc):
    """An identification JSON without the names of its input files."""
    doc = json.loads(doc)
    doc.pop("inputs", None)
    return doc


def test_identify_from_an_artefacts_dict_is_bit_identical_to_the_file(arm7_data):
    m = armcal.Machine.from_toml(MACHINES / "arm7-2.5m.toml")
    art = REPO / "examples/artefacts/arm7-nests.toml"
    r_file = armcal.identify(m, arm7_data, art)
    r_dict = armcal.identify(m, arm7_data, ARM7_NESTS)
    for a, b in zip(r_file.params, r_dict.params):
        assert a == b  # name, value, std, held: float equality, no tolerance
    assert r_file.residual_rms_mm == r_dict.residual_rms_mm
    assert np.array_equal(r_file.singular_values, r_dict.singular_values)
    for k, c in r_file.target_centres_mm.items():
        assert np.array_equal(c, r_dict.target_centres_mm[k])
    assert r_file.machine.toml().split("\n", 3)[3] == r_dict.machine.toml().split("\n", 3)[3]
    # numpy values and tuples are taken too
    d2 = dict(ARM7_NESTS, length=[dict(l, length_mm=np.float64(l["length_mm"]),
                                       between=tuple(l["between"]))
                                  for l in ARM7_NESTS["length"]])
    r_np = armcal.identify(m, arm7_data, d2)
    assert [p["value"] for p in r_np.params] == [p["value"] for p in r_file.params]
    # the text the dict is read as reads back to the same artefacts
    text = armcal.artefacts_toml(ARM7_NESTS)
    assert "[[nest]]" in text and "[[length]]" in text


# --- Monte Carlo --------------------------------------------------------------------------------

# Trials of the Monte Carlo test: a standard deviation from N trials is estimated to
# 1/sqrt(2 (N - 1)) = 3.5 % (one sigma of the sample standard deviation of a normal variable);
# 400 trials of this 12-posture identification take about 0.4 s on 2 cores.
MC_TRIALS = 400
# Each free parameter's Monte Carlo std must be within 4 sampling sigmas (14 %) of its
# covariance std. Both describe the same noise model at the same solution (the trials
# re-simulate the data there), so they differ only by sampling and by the model's
# nonlinearity, which at 2 arcsec / 5 um of noise is far smaller. 4 sigmas: the chance that
# one of the 40 free parameters leaves the band by sampling alone is about 0.3 %; the seed is
# fixed, so the test is deterministic. Measured (seed 7): ratios 0.91 to 1.075.
MC_REL_TOL = 4 / math.sqrt(2 * (MC_TRIALS - 1))
# The median ratio: sampling averages down over the parameters (1.25 x 3.5 % / sqrt(40) =
# 0.7 % if they were independent; correlated ones average less), so 5 % catches a
# systematic scale error of the covariance (e.g. a missing whitening factor) that 14 % per
# parameter would let through. Measured (seed 7): 1.004.
MC_MEDIAN_TOL = 0.05


def test_identify_monte_carlo_agrees_with_the_covariance(arm7_data):
    m = armcal.Machine.from_toml(MACHINES / "arm7-2.5m.toml")
    art = REPO / "examples/artefacts/arm7-nests.toml"
    noise = dict(instrument_noise_mm=0.005, encoder_noise_arcsec=2.0)  # what simulated the data
    r = armcal.identify(m, arm7_data, art, monte_carlo=MC_TRIALS, seed=7, **noise)
    free = [p for p in r.params if not p["held"]]
    assert len(free) > 10
    ratios = []
    for p in free:
        mc = p["monte_carlo"]
        assert mc is not None and mc["lo95"] <= mc["hi95"], p["name"]
        ratio = mc["std"] / p["std"]
        assert abs(ratio - 1) < MC_REL_TOL, (p["name"], p["std"], mc["std"])
        ratios.append(ratio)
    assert abs(np.median(ratios) - 1) < MC_MEDIAN_TOL, np.median(ratios)
    # reproducible: the same seed gives the same trials, to the bit
    again = armcal.identify(m, arm7_data, art, monte_carlo=MC_TRIALS, seed=7, **noise)
    assert [p["monte_carlo"] for p in again.params] == [p["monte_carlo"] for p in r.params]
    other = armcal.identify(m, arm7_data, art, monte_carlo=MC_TRIALS, seed=8, **noise)
    assert [p["monte_carlo"] for p in other.params] != [p["monte_carlo"] for p in r.params]
    # the covariance std does not depend on Monte Carlo
    plain = armcal.identify(m, arm7_data, art, **noise)
    assert [p["std"] for p in plain.params] == [p["std"] for p in r.params]


# --- verify (the paper's standard sphere) -------------------------------------------------------


@pytest.fixture(scope="session")
def romer_sphere(cli, tmp_path_factory):
    """A simulated sphere log (12 points, 2 arcsec) and a model calibration of the virtual arm."""
    d = tmp_path_factory.mktemp("romer")
    mpath = MACHINES / "romer-infinite-2.0.toml"
    truth = REPO / "examples/truth/romer-paper-errors.toml"
    points = d / "sphere.csv"
    run(cli, "simulate-sphere", "--truth", truth, "--points", 12, "--encoder-noise-arcsec", 2,
        "--seed", 3, "--output", points)
    data = d / "cal.csv"
    run(cli, "simulate", "--machine", mpath, "--truth", truth, "--seed", 1,
        "--encoder-noise-arcsec", 2, "--instrument-noise-mm", 0.005,
        "--instrument-pose=1500,200,-100,5,-10,120", "--output", data)
    cal = d / "model.json"
    run(cli, "calibrate", "--machine", mpath, "--data", data, "--method", "model",
        "--output", cal)
    return mpath, points, data, cal


def test_verify_agrees_with_the_cli_to_the_bit(cli, romer_sphere):
    mpath, points, data, cal = romer_sphere
    want = json.loads(run(cli, "verify", "--machine", mpath, "--points", points,
                          "--calibration", cal, "--json").stdout)
    m = armcal.Machine.from_toml(mpath)
    got = armcal.verify(m, points, calibration=cal)
    assert got == want  # every key, every float to the bit
    assert got["corrected"]["form_mm"] is not None and got["n_points"] == 12
    # the same angles as an array and as a dict of columns, the calibration as an object
    head, rows = read_csv(points)
    qi = [head.index(f"theta{k}_deg") for k in range(1, 7)]
    q = np.array([[float(r[i]) for i in qi] for r in rows])
    assert armcal.verify(m, q, calibration=cal) == want
    cols = {f"theta{k}_deg": q[:, k - 1] for k in range(1, 7)}
    assert armcal.verify(m, cols, calibration=armcal.calibrate(m, data)) == want
    # without a calibration: the CLI's nominal only, another diameter
    want0 = json.loads(run(cli, "verify", "--machine", mpath, "--points", points,
                           "--diameter", 20, "--json").stdout)
    got0 = armcal.verify(m, q, diameter_mm=20)
    assert got0 == want0 and got0["corrected"] is None
    # a calibration made for another machine is refused unless forced
    other = armcal.Machine.from_toml(REPO / "examples/truth/romer-paper-errors.toml")
    with pytest.raises(armcal.ArmcalError, match="made for machine"):
        armcal.verify(other, q, calibration=cal)
    armcal.verify(other, q, calibration=cal, force=True)


# --- the standards' tests -----------------------------------------------------------------------

SPEC = {"p_size_mm": 0.02, "p_form_mm": 0.03, "l_dia_mm": 0.03, "e_uni_mm": 0.05,
        "spat_max_mm": 0.03, "spat_2sigma_mm": 0.04, "effective_diameter_mm": 0.02,
        "volumetric_max_mm": 0.05, "volumetric_2sigma_mm": 0.05}
FIGURES = {
    "iso10360-12": {"p_size_mm", "p_form_mm", "l_dia_mm", "e_uni_mm"},
    "b89.4.22": {"spat_max_mm", "spat_2sigma_mm", "effective_diameter_mm",
                 "volumetric_max_mm", "volumetric_2sigma_mm"},
}


def log_columns(path):
    """A test log as a dict of columns, the way pandas would hand it over (numbers as
    numbers)."""
    head, rows = read_csv(path)
    cols = {h: [r[i] for r in rows] for i, h in enumerate(head)}
    for h in head:
        if h.endswith("_deg"):
            cols[h] = np.array([float(v) for v in cols[h]])
        elif h in ("position", "articulation"):
            cols[h] = np.array([int(v) for v in cols[h]])
    return cols


@pytest.mark.parametrize("suite", ["iso10360-12", "b89.4.22"])
def test_standards_tests_agree_with_the_cli_to_the_bit(cli, tmp_path, suite):
    art = REPO / "examples/artefacts/arm7-nests.toml"
    log = tmp_path / "log.csv"
    run(cli, "simulate-test", suite, "--truth", REPO / "examples/truth/arm7-errors.toml",
        "--artefacts", art, "--seed", 2, "--encoder-noise-arcsec", 1,
        "--probing-noise-mm", 0.002, "--output", log)
    spec = tmp_path / "spec.toml"
    spec.write_text("".join(f"{k} = {v}\n" for k, v in SPEC.items()))
    out = tmp_path / "figures.json"
    mpath = MACHINES / "arm7-2.5m.toml"
    # exit 0: every limited figure passes, 3: one fails, 4: one is not decidable (the
    # nominal model of an arm with errors fails some): the figures are written in each case
    p = run(cli, "test", suite, "--machine", mpath, "--log", log, "--artefacts", art,
            "--spec", spec, "--json", out, ok=False)
    assert p.returncode in (0, 3, 4), p.stderr
    want = json.loads(out.read_text())
    m = armcal.Machine.from_toml(mpath)
    got = armcal.standards_test(m, log, art, suite, spec=spec)
    assert got == want  # every key and figure, per position too, to the bit
    assert FIGURES[suite] <= set(got) and set(got["per_position"])
    assert all(k in got["spec"] for k in FIGURES[suite])
    # the log as columns, the artefacts and the spec as dicts: the same figures
    got2 = armcal.standards_test(m, log_columns(log), ARM7_NESTS, suite, spec=SPEC)
    assert got2 == want
    # without a spec there is no `spec` key, the figures are the same
    got3 = armcal.standards_test(m, log, art, suite)
    assert "spec" not in got3 and all(got3[k] == want[k] for k in FIGURES[suite])
    try:
        import pandas as pd
    except ImportError:
        return
    df = pd.read_csv(log, comment="#")
    assert armcal.standards_test(m, df, art, suite, spec=SPEC) == want


# --- errors: the CLI's message for the same fault ---------------------------------------------


def cli_message(p):
    """The CLI's error as the Python exception carries it: the `armcal: error:` line and its
    `caused by:` lines joined by `: `."""
    assert p.returncode != 0, p.stdout
    lines = p.stderr.splitlines()
    assert lines[0].startswith("armcal: error: "), p.stderr
    parts = [lines[0][len("armcal: error: "):]]
    parts += [l.strip()[len("caused by: "):] for l in lines[1:] if l.strip().startswith("caused by: ")]
    return p.returncode, ": ".join(parts)


def write_columns(path, cols):
    """A dict of columns as the CSV file it stands for (header line 1, no comments)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(cols))
        n = len(next(iter(cols.values())))
        for i in range(n):
            row = []
            for c in cols.values():
                v = c[i]
                if isinstance(v, (float, np.floating)):
                    v = "" if np.isnan(v) else repr(float(v))
                row.append(str(v))
            w.writerow(row)


def same_fault(cli, tmp_path, py_call, cli_args, fname, name, exc=armcal.ArmcalError):
    """The Python call raises `exc` with the CLI's message for the file `fname` standing for
    the Python value called `name` (`<data>`, `<points>`, ...)."""
    with pytest.raises(exc) as e:
        py_call()
    code, msg = cli_message(run(cli, *cli_args, ok=False))
    assert code == (2 if exc is armcal.ArmcalError else 1)
    assert str(e.value) == msg.replace(str(fname), name)
    return str(e.value)


def arm7_columns(arm7_data):
    head, rows = read_csv(arm7_data)
    cols = {h: [r[i] for r in rows] for i, h in enumerate(head)}
    for h in head:
        if h.endswith("_deg") or h.endswith("_mm"):
            cols[h] = np.array([float(v) if v else np.nan for v in cols[h]])
    return cols


def test_error_wrong_column_name(cli, tmp_path, arm7_data):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    m = armcal.Machine.from_toml(mpath)
    cols = arm7_columns(arm7_data)
    cols["theta3_dgr"] = cols.pop("theta3_deg")
    f = tmp_path / "data.csv"
    write_columns(f, cols)
    msg = same_fault(cli, tmp_path, lambda: armcal.identify(m, cols, art),
                     ["identify", "--machine", mpath, "--data", f, "--artefacts", art,
                      "--output", tmp_path / "o.json"], f, "<data>")
    assert "theta3_deg" in msg
    # a test log's column
    log = {"test": ["spat"], "position": [1], "articulation": [1], "targat": ["hole_0"],
           **{f"theta{k}_deg": [10.0] for k in range(1, 8)}}
    f = tmp_path / "log.csv"
    write_columns(f, log)
    same_fault(cli, tmp_path, lambda: armcal.standards_test(m, log, art, "b89.4.22"),
               ["test", "b89.4.22", "--machine", mpath, "--log", f, "--artefacts", art], f,
               "<log>")
    # an artefacts dict's key: the CLI's message for the TOML text the dict is read as
    bad = dict(ARM7_NESTS, sphere=[{"name": "sphere_25", "diameter": 25.0}])
    f = tmp_path / "art.toml"
    f.write_text(armcal.artefacts_toml(bad))
    msg = same_fault(cli, tmp_path, lambda: armcal.identify(m, arm7_data, bad),
                     ["identify", "--machine", mpath, "--data", arm7_data, "--artefacts", f,
                      "--output", tmp_path / "o.json"], f,
                     "<artefacts>")
    assert "diameter" in msg


def test_error_nan(cli, tmp_path, arm7_data, romer_sphere):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    m = armcal.Machine.from_toml(mpath)
    cols = arm7_columns(arm7_data)
    cols["theta2_deg"][3] = np.nan
    f = tmp_path / "data.csv"
    write_columns(f, cols)
    msg = same_fault(cli, tmp_path, lambda: armcal.identify(m, cols, art),
                     ["identify", "--machine", mpath, "--data", f, "--artefacts", art,
                      "--output", tmp_path / "o.json"], f, "<data>")
    assert "line 5" in msg and "theta2_deg" in msg
    # an array of joint angles for verify
    rpath, points, _, _ = romer_sphere
    r = armcal.Machine.from_toml(rpath)
    q = np.full((5, 6), 10.0)
    q[2, 4] = np.nan
    f = tmp_path / "points.csv"
    write_columns(f, {f"theta{k}_deg": q[:, k - 1] for k in range(1, 7)})
    msg = same_fault(cli, tmp_path, lambda: armcal.verify(r, q),
                     ["verify", "--machine", rpath, "--points", f], f, "<points>")
    assert "<points>, line 4, column theta5_deg" in msg


def test_error_wrong_shape(cli, tmp_path, romer_sphere):
    rpath, points, _, _ = romer_sphere
    r = armcal.Machine.from_toml(rpath)
    q = np.full((5, 7), 10.0)  # a 7-axis log for a 6-axis machine
    f = tmp_path / "points.csv"
    write_columns(f, {f"theta{k}_deg": q[:, k - 1] for k in range(1, 8)})
    msg = same_fault(cli, tmp_path, lambda: armcal.verify(r, q),
                     ["verify", "--machine", rpath, "--points", f], f, "<points>")
    assert "joint 7" in msg and "6 joints" in msg
    # fk: the message of `armcal fk` for a pose file with these columns
    f7 = tmp_path / "poses.csv"
    write_columns(f7, {f"theta{k}_deg": q[:, k - 1] for k in range(1, 8)})
    same_fault(cli, tmp_path, lambda: r.fk(q), ["fk", "--machine", rpath, "--angles", f7],
               f7, "<q_deg>")
    same_fault(cli, tmp_path, lambda: r.fk(q[0]), ["fk", "--machine", rpath, "--angles", f7],
               f7, "<q_deg>")
    f5 = tmp_path / "poses5.csv"
    write_columns(f5, {f"theta{k}_deg": q[:, k - 1] for k in range(1, 6)})
    msg = same_fault(cli, tmp_path, lambda: r.fk(q[:, :5]),
                     ["fk", "--machine", rpath, "--angles", f5], f5, "<q_deg>")
    assert "missing column `theta6_deg`" in msg
    for bad in (np.zeros(6), np.zeros((2, 3, 6))):
        with pytest.raises(armcal.ArmcalError, match=r"\(n, dof\) array"):
            armcal.verify(r, bad)
    # an out-of-range angle: the file's message too
    q = np.full((5, 6), 10.0)
    q[1, 1] = 1000.0
    write_columns(f, {f"theta{k}_deg": q[:, k - 1] for k in range(1, 7)})
    same_fault(cli, tmp_path, lambda: armcal.verify(r, q),
               ["verify", "--machine", rpath, "--points", f], f, "<points>")
    # a dict of columns of unequal lengths
    with pytest.raises(armcal.ArmcalError, match="column `theta2_deg` has 2 values"):
        armcal.verify(r, {"theta1_deg": [1, 2, 3], "theta2_deg": [1, 2]})


def test_error_bad_standards_inputs(cli, tmp_path):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    m = armcal.Machine.from_toml(mpath)
    # a log of the other suite's tests only: the CLI's message
    log = {"test": ["spat"] * 3, "position": [1] * 3, "articulation": [1, 2, 3],
           "target": ["hole_0"] * 3, **{f"theta{k}_deg": [10.0, 11.0, 12.0] for k in range(1, 8)}}
    f = tmp_path / "log.csv"
    write_columns(f, log)
    same_fault(cli, tmp_path, lambda: armcal.standards_test(m, log, art, "iso10360-12"),
               ["test", "iso10360-12", "--machine", mpath, "--log", f, "--artefacts", art], f,
               "<log>")
    # a bad spec key, an unknown suite
    with pytest.raises(armcal.ArmcalError, match="unknown figure `p_forn_mm`"):
        armcal.standards_test(m, log, art, "b89.4.22", spec={"p_forn_mm": 0.02})
    with pytest.raises(armcal.ArmcalError, match="suite must be one of"):
        armcal.standards_test(m, log, art, "iso10360-2")
    with pytest.raises(armcal.ArmcalError, match="None is not a TOML value"):
        armcal.artefacts_toml({"nest": [{"name": "a", "position_mm": [1, None, 2]}]})


# --- the CLI's rules and units, side by side (issue 19, class 7) -----------------------------


def after_place(msg):
    """A message without its file (`poses.csv, line 2, ...` -> `line 2, ...`)."""
    return msg.split(", ", 1)[1]


def test_seed_and_monte_carlo_follow_the_cli_rule(cli, arm7_data, tmp_path):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    m = armcal.Machine.from_toml(mpath)
    out = tmp_path / "id.json"
    for flag, kw in [("--seed", "seed"), ("--monte-carlo", "monte_carlo")]:
        for value in [-1, 2**64, 1.5]:
            p = run(cli, "identify", "--machine", mpath, "--data", arm7_data, "--artefacts", art,
                    "--instrument-noise-mm", 0.005, "--encoder-noise-arcsec", 2,
                    f"{flag}={value}", "--output", out, ok=False)
            assert p.returncode == 2, (flag, value, p.stderr)
            with pytest.raises(armcal.ArmcalError, match=kw) as e:
                armcal.identify(m, arm7_data, art, instrument_noise_mm=0.005,
                                encoder_noise_arcsec=2, **{kw: value})
            assert "whole number" in str(e.value)
            assert not isinstance(e.value, OverflowError)
    assert not out.exists()


def test_noise_beyond_the_cli_limits_is_refused_with_its_message(cli, arm7_data, tmp_path):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    m = armcal.Machine.from_toml(mpath)
    out = tmp_path / "id.json"
    for flag, kw, value, said in [
        ("--instrument-noise-mm", "instrument_noise_mm", 11, "11 mm is beyond the limit of 10 mm"),
        ("--encoder-noise-arcsec", "encoder_noise_arcsec", 4000,
         "4000 arcsec is beyond the limit of 3600 arcsec"),
        ("--instrument-noise-mm", "instrument_noise_mm", -1, "is not a finite number >= 0"),
    ]:
        p = run(cli, "identify", "--machine", mpath, "--data", arm7_data, "--artefacts", art,
                f"{flag}={value}", "--output", out, ok=False)
        assert p.returncode == 2 and said in p.stderr, p.stderr
        with pytest.raises(armcal.ArmcalError, match=said):
            armcal.identify(m, arm7_data, art, **{kw: value})
    romer = armcal.Machine.from_toml(MACHINES / "romer-infinite-2.0.toml")
    with pytest.raises(armcal.ArmcalError, match="11 mm is beyond the limit of 10 mm"):
        armcal.calibrate(romer, tmp_path / "none.csv", instrument_noise_mm=11)
    assert not out.exists()


def test_fk_refuses_the_angles_the_cli_refuses(cli, tmp_path):
    mpath = MACHINES / "romer-infinite-2.0.toml"
    m = armcal.Machine.from_toml(mpath)
    q = np.zeros((3, 6))
    q[1, 1] = 500.0
    poses = tmp_path / "poses.csv"
    write_poses(poses, q)
    out = tmp_path / "fk.csv"
    code, msg = cli_error(run(cli, "fk", "--machine", mpath, "--angles", poses, "--output", out,
                              ok=False))
    assert code == 2 and msg.startswith(f"{poses}, line 3, column theta2_deg: "), msg
    with pytest.raises(armcal.ArmcalError) as e:
        m.fk(q)
    assert str(e.value).startswith("<q_deg>, line 3, column theta2_deg: ")
    assert after_place(str(e.value)) == after_place(msg)
    assert not out.exists()
    # inside one turn, outside the declared range: accepted by both
    q[1, 1] = 300.0
    assert m.fk(q).shape == (3, 3)


def test_fit_sphere_on_huge_points_says_what_is_wrong_as_the_cli(cli, tmp_path):
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(20, 3)) * 1e200
    f = tmp_path / "pts.csv"
    with open(f, "w", newline="") as h:
        w = csv.writer(h)
        w.writerow(["x_mm", "y_mm", "z_mm"])
        w.writerows(pts.tolist())
    code, msg = cli_error(run(cli, "fit", "sphere", "--points", f, ok=False))
    assert code == 2 and "line 2, column x_mm" in msg and "beyond the limit" in msg, msg
    with pytest.raises(armcal.ArmcalError) as e:
        armcal.fit_sphere(pts)
    assert "collinear" not in str(e.value)
    assert after_place(str(e.value)) == after_place(msg)
    pts[0, 0] = np.inf
    with pytest.raises(armcal.ArmcalError, match="not a finite number"):
        armcal.fit_sphere(pts)


def test_identify_gives_angles_in_degrees_as_the_cli(cli, arm7_data, tmp_path):
    mpath = MACHINES / "arm7-2.5m.toml"
    art = REPO / "examples/artefacts/arm7-nests.toml"
    out = tmp_path / "id.json"
    run(cli, "identify", "--machine", mpath, "--data", arm7_data, "--artefacts", art,
        "--output", out)
    want = {p["name"]: p for p in json.loads(out.read_text())["params"]}
    r = armcal.identify(armcal.Machine.from_toml(mpath), arm7_data, art)
    angles = [p for p in r.params if p["unit"] == "rad"]
    assert any(p["name"] == "dalpha_1_rad" for p in angles)
    for p in r.params:
        assert p == want[p["name"]], p["name"]
        if p["unit"] == "rad":
            assert p["value_deg"] == pytest.approx(math.degrees(p["value"]), rel=1e-15)
        else:
            assert p["value_deg"] is None


def test_standards_test_counts_the_spheres_calibration_as_the_cli_does(cli, tmp_path):
    """Issue 21: the spheres' `diameter_std_mm` and the spec's stated noise enter each
    figure's uncertainty in Python exactly as in `armcal test` (side by side, to the bit)."""
    art_text = (REPO / "examples/artefacts/arm7-nests.toml").read_text().replace(
        'diameter_mm = 25.0', 'diameter_mm = 25.0\ndiameter_std_mm = 0.0008')
    assert "diameter_std_mm" in art_text
    art = tmp_path / "art.toml"
    art.write_text(art_text)
    log = tmp_path / "iso.csv"
    run(cli, "simulate-test", "iso10360-12", "--truth", REPO / "examples/truth/arm7-errors.toml",
        "--artefacts", art, "--seed", 3, "--encoder-noise-arcsec", 1,
        "--probing-noise-mm", 0.002, "--output", log)
    spec = tmp_path / "spec.toml"
    spec.write_text("p_size_mm = 0.02\n[uncertainty]\nprobing_mm = 0.002\nencoder_arcsec = 1\n")
    out = tmp_path / "figures.json"
    truth = REPO / "examples/truth/arm7-errors.toml"
    p = run(cli, "test", "iso10360-12", "--machine", truth, "--log", log, "--artefacts", art,
            "--spec", spec, "--json", out, ok=False)
    assert p.returncode in (0, 4), p.stderr
    want = json.loads(out.read_text())
    m = armcal.Machine.from_toml(truth)
    got = armcal.standards_test(m, log, art, "iso10360-12", spec=spec)
    assert got == want  # the uncertainties and their bases too, to the bit
    basis = got["uncertainty"]["p_size_mm"]["basis"]
    assert "the sphere's calibration 0.80 um" in basis, basis
    assert "as the spec states it" in got["noise_basis"], got["noise_basis"]
    # without the calibration uncertainty the sphere's figure has a smaller u: it is counted
    plain = armcal.standards_test(m, log, REPO / "examples/artefacts/arm7-nests.toml",
                                  "iso10360-12", spec=spec)
    assert plain["uncertainty"]["p_size_mm"]["u_mm"] < got["uncertainty"]["p_size_mm"]["u_mm"]
    assert "not given" in plain["uncertainty"]["p_size_mm"]["basis"]
