"""Identify a real Franka Panda from Python, notebook style (run cell by cell, or whole).

Data: MUKCa's recordings in `<repo>/../shared/realdata/mukca` (read its README): a ball on
the flange seated in two sockets 50 mm apart, about 30 postures per socket, at two placements
of the tool. The arm is identified from `front` and judged at `right`, which it has not seen.
Needs the `armcal` wheel (README, Python) and numpy; matplotlib is optional (the plots).

    python examples/python/identify_panda.py
"""

# %% the nominal arm from its URDF
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

import armcal

repo = Path(__file__).resolve().parents[2]
mukca = repo.parent / "shared" / "realdata" / "mukca"
if not (mukca / "urdf" / "panda.urdf").is_file():
    sys.exit(f"{mukca} is absent: nothing to identify")
nominal = armcal.Machine.from_urdf(mukca / "urdf/panda.urdf", "panda_link0", "ball_link")
print(nominal, "links:", *nominal.links[:2], "...", sep="\n  ")

# %% the recordings: headerless joint angles in radians, one file per socket
def holes(pos):
    return [
        np.degrees(np.loadtxt(mukca / f"data/panda_7/{pos}/hole_{k}.csv", delimiter=","))
        for k in (0, 1)
    ]

front, right = holes("front"), holes("right")
print({f"front hole_{k}": len(q) for k, q in enumerate(front)})

# %% identification data as a dict of columns (a pandas DataFrame works the same)
data = {"kind": [], "target": [], **{f"theta{j + 1}_deg": [] for j in range(7)}}
for k, q in enumerate(front):
    data["kind"] += ["nest"] * len(q)
    data["target"] += [f"hole_{k}"] * len(q)
    for j in range(7):
        data[f"theta{j + 1}_deg"] += list(q[:, j])

# two sockets of unknown position, 50 mm apart (the printed tool's nominal, u = 0.05 mm): the
# artefacts file's tables as a dict (a path to the TOML works the same)
artefacts = {
    "nest": [{"name": "hole_0"}, {"name": "hole_1"}],
    "length": [{"between": ["hole_0", "hole_1"], "length_mm": 50.0, "std_mm": 0.05}],
}

# %% identify
r = armcal.identify(nominal, data, artefacts)
print(r)
print("not seen by these data:", *r.unidentifiable, sep="\n  ")
changed = sorted((p for p in r.params if not p["held"]),
                 key=lambda p: -abs(p["value"] - p["nominal"]))
for p in changed[:8]:
    print(f"  {p['name']:>24} {p['nominal']:+.5f} -> {p['value']:+.5f} (std {p['std']:.1e})")

# %% judge at `right`: the spread of the predicted ball centre per socket
def spread(m, hs):
    out = []
    for q in hs:
        p = m.fk(q)
        out.append(np.linalg.norm(p - p.mean(axis=0), axis=1))
    return out

for name, m in [("nominal", nominal), ("identified", r.machine)]:
    d = spread(m, right)
    rms = [math.sqrt((x ** 2).mean()) for x in d]
    print(f"{name:>10} at right: spread {rms[0]:.3f} / {rms[1]:.3f} mm")

# %% B89.4.22's single-point articulation at `right`: each socket a location (armcal test)
log = {"test": [], "position": [], "articulation": [], "target": [],
       **{f"theta{j + 1}_deg": [] for j in range(7)}}
for k, q in enumerate(right):
    log["test"] += ["spat"] * len(q)
    log["position"] += [k + 1] * len(q)
    log["articulation"] += [1] * len(q)
    log["target"] += [f"hole_{k}"] * len(q)
    for j in range(7):
        log[f"theta{j + 1}_deg"] += list(q[:, j])
for name, m in [("nominal", nominal), ("identified", r.machine)]:
    f = armcal.standards_test(m, log, artefacts, "b89.4.22", spec={"spat_max_mm": 1.0})
    per = " / ".join(f"{p['max_mm']:.3f}" for p in f["per_position"]["spat"])
    verdict = "pass" if f["spec"]["spat_max_mm"]["pass"] else "FAIL"
    print(f"{name:>10} SPAT max at right: {per} mm (limit 1 mm: {verdict})")

# %% plots (optional)
try:
    import matplotlib.pyplot as plt
except ImportError:
    # optional: everything above has run; only the plots are skipped (exit status 0)
    print("matplotlib is not installed: the plots are skipped")
    sys.exit(0)
fig, ax = plt.subplots(1, 2, figsize=(10, 4))
for k, (d0, d1) in enumerate(zip(spread(nominal, right), spread(r.machine, right))):
    ax[k].plot(d0, "o", label="nominal URDF")
    ax[k].plot(d1, "o", label="identified from front")
    ax[k].set(title=f"right, hole_{k}", xlabel="posture", ylabel="distance from mean (mm)",
              yscale="log")
    ax[k].legend()
fig.tight_layout()
out = Path(tempfile.gettempdir()) / "armcal-panda-residuals.png"
fig.savefig(out, dpi=120)
print("plot ->", out)
