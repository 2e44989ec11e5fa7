"""The identification problem of the criterion bench, solved by scipy.optimize.least_squares on
the same residuals, from the same start, over the same free unknowns; then the agreement with
armcal's solution and the timings.

    python identify_scipy.py PROBLEM.json OUT.json [--monte-carlo TRIALS]

PROBLEM.json is the Rust harness's `identify` (or `monte-carlo`) output: the nominal machine,
the artefacts, every row, and armcal's unknowns with their start value, identified value and
whether armcal held them (what its observability analysis decided; held unknowns stay at their
start here too). The residuals are those of `crates/armcal/src/identify/model.rs`, unweighted:

    nest    r = FK(q) - c                   (3 per row)
    sphere  r = |FK(q) - c| - (D + ball)/2  (1 per row)
    length  r = |c_a - c_b| - L             (1 per length)

with an analytic Jacobian (checked against central differences), so scipy is given the same
information armcal's solver has.
"""

from __future__ import annotations

import json
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ARCSEC_RAD = np.pi / (180.0 * 3600.0)


@dataclass
class State:
    theta_offset_rad: np.ndarray
    d_mm: np.ndarray
    b_mm: np.ndarray
    a_mm: np.ndarray
    alpha_rad: np.ndarray
    dalpha_rad: np.ndarray
    tip_mm: np.ndarray
    base_t_mm: np.ndarray
    base_r_rad: np.ndarray
    centres_mm: np.ndarray  # (targets, 3)
    ball_diameter_mm: float = 0.0

    def copy(self) -> "State":
        return State(*(np.array(getattr(self, f)) for f in
                       ["theta_offset_rad", "d_mm", "b_mm", "a_mm", "alpha_rad", "dalpha_rad", "tip_mm",
                        "base_t_mm", "base_r_rad", "centres_mm"]), ball_diameter_mm=self.ball_diameter_mm)


LINK_RE = re.compile(r"^(theta_offset|d|b|a|dalpha)_(\d+)_(mm|rad)$")
XYZ = {"x": 0, "y": 1, "z": 2}
LINK_FIELD = {"theta_offset": "theta_offset_rad", "d": "d_mm", "b": "b_mm", "a": "a_mm", "dalpha": "dalpha_rad"}


@dataclass
class Unknown:
    """Where one unknown lives in the state: (field, index) or (field, (target, axis))."""
    name: str
    field: str
    index: object


def parse_unknown(name: str, target_index: dict[str, int]) -> Unknown:
    if m := LINK_RE.match(name):
        return Unknown(name, LINK_FIELD[m.group(1)], int(m.group(2)) - 1)
    if m := re.match(r"^tip_([xyz])_mm$", name):
        return Unknown(name, "tip_mm", XYZ[m.group(1)])
    if m := re.match(r"^base_t([xyz])_mm$", name):
        return Unknown(name, "base_t_mm", XYZ[m.group(1)])
    if m := re.match(r"^base_r([xyz])_rad$", name):
        return Unknown(name, "base_r_rad", XYZ[m.group(1)])
    if m := re.match(r"^(nest|sphere)_(.+)_([xyz])_mm$", name):
        return Unknown(name, "centres_mm", (target_index[m.group(2)], XYZ[m.group(3)]))
    raise ValueError(f"unknown parameter name {name!r}")


def rot_zyx(r_rad: np.ndarray) -> np.ndarray:
    rx, ry, rz = r_rad
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    rotx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    roty = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rotz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rotz @ roty @ rotx, rotz, roty


class Problem:
    def __init__(self, doc: dict):
        nominal = doc["nominal"]
        links = nominal["links"]
        self.targets = doc["targets"]
        target_index = {t["name"]: i for i, t in enumerate(self.targets)}
        self.lengths = doc["lengths"]
        data = doc["data"]
        self.q_rad = np.array(data["joints_rad"], dtype=float)
        kind = np.array(data["kind"])
        target = np.array(data["target"])
        if np.any(kind == "point"):
            raise ValueError("point rows are not part of this reference model")
        self.nest_rows = np.flatnonzero(kind == "nest")
        self.sphere_rows = np.flatnonzero(kind == "sphere")
        self.nest_target = target[self.nest_rows]
        self.sphere_target = target[self.sphere_rows]
        self.unknowns = [parse_unknown(p["name"], target_index) for p in doc["armcal"]["params"]]
        params = doc["armcal"]["params"]
        centres = np.zeros((len(self.targets), 3))
        self.start = State(
            theta_offset_rad=np.array([l["theta_offset_rad"] for l in links]),
            d_mm=np.array([l["d_mm"] for l in links]),
            b_mm=np.array([l["b_mm"] for l in links]),
            a_mm=np.array([l["a_mm"] for l in links]),
            alpha_rad=np.array([l["alpha_rad"] for l in links]),
            dalpha_rad=np.array([l["dalpha_rad"] for l in links]),
            tip_mm=np.array(nominal["tip_mm"], dtype=float),
            base_t_mm=np.array(nominal["base_translation_mm"], dtype=float),
            base_r_rad=np.array(nominal["base_rotation_rad"], dtype=float),
            centres_mm=centres,
            ball_diameter_mm=nominal["ball_diameter_mm"],
        )
        # every unknown starts where armcal started it (machine: nominal; centres: its start)
        for u, p in zip(self.unknowns, params):
            self._set(self.start, u, p["start"])
        self.free = [u for u, p in zip(self.unknowns, params) if not p["held"]]
        self.armcal_value = np.array([p["value"] for p in params if not p["held"]])
        self.armcal_std = np.array([p["std"] if p["std"] is not None else np.nan for p in params if not p["held"]])
        self.radius_mm = np.array([0.5 * (t.get("diameter_mm", 0.0) + self.start.ball_diameter_mm)
                                   for t in self.targets])
        self.n_res = 3 * len(self.nest_rows) + len(self.sphere_rows) + len(self.lengths)

    @staticmethod
    def _set(state: State, u: Unknown, value: float) -> None:
        if u.field == "centres_mm":
            t, a = u.index
            state.centres_mm[t, a] = value
        else:
            getattr(state, u.field)[u.index] = value

    def x0(self) -> np.ndarray:
        return np.array([self._get(self.start, u) for u in self.free])

    @staticmethod
    def _get(state: State, u: Unknown) -> float:
        if u.field == "centres_mm":
            t, a = u.index
            return float(state.centres_mm[t, a])
        return float(getattr(state, u.field)[u.index])

    def state(self, x: np.ndarray) -> State:
        s = self.start.copy()
        for u, v in zip(self.free, x):
            self._set(s, u, v)
        return s

    def frames(self, s: State, q_rad: np.ndarray):
        """Per row: the tip, and per link the turned axes and origins (see jacobian.rs)."""
        m = len(q_rad)
        rb, rz, ry = rot_zyx(s.base_r_rad)
        x = np.broadcast_to(rb[:, 0], (m, 3))
        y = np.broadcast_to(rb[:, 1], (m, 3))
        z = np.broadcast_to(rb[:, 2], (m, 3))
        o = np.broadcast_to(s.base_t_mm, (m, 3))
        turned = []
        for k in range(q_rad.shape[1]):
            angle = q_rad[:, k] + s.theta_offset_rad[k]
            c, sn = np.cos(angle)[:, None], np.sin(angle)[:, None]
            xt = x * c + y * sn
            yt = y * c - x * sn
            o_next = o + xt * s.a_mm[k] + yt * s.b_mm[k] + z * s.d_mm[k]
            beta = s.alpha_rad[k] + s.dalpha_rad[k]
            cb, sb = np.cos(beta), np.sin(beta)
            turned.append((xt, yt, z, o, o_next))
            x, y, z, o = xt, yt * cb + z * sb, z * cb - yt * sb, o_next
        tip = o + x * s.tip_mm[0] + y * s.tip_mm[1] + z * s.tip_mm[2]
        return tip, turned, (x, y, z), (rb, rz, ry)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        s = self.state(x)
        tip, _, _, _ = self.frames(s, self.q_rad)
        nest = tip[self.nest_rows] - s.centres_mm[self.nest_target]
        d = tip[self.sphere_rows] - s.centres_mm[self.sphere_target]
        sphere = np.linalg.norm(d, axis=1) - self.radius_mm[self.sphere_target]
        lengths = [np.linalg.norm(s.centres_mm[a] - s.centres_mm[b]) - l["length_mm"]
                   for l, (a, b) in ((l, l["between"]) for l in self.lengths)]
        return np.concatenate([nest.ravel(), sphere, np.array(lengths)])

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        s = self.state(x)
        tip, turned, probe_axes, (rb, rz, ry) = self.frames(s, self.q_rad)
        nn, ns = len(self.nest_rows), len(self.sphere_rows)
        jac = np.zeros((self.n_res, len(self.free)))
        d = tip[self.sphere_rows] - s.centres_mm[self.sphere_target]
        u_sph = d / np.linalg.norm(d, axis=1)[:, None]
        for j, u in enumerate(self.free):
            if u.field == "centres_mm":
                t, a = u.index
                col = np.zeros((nn, 3))
                col[self.nest_target == t, a] = -1.0
                jac[: 3 * nn, j] = col.ravel()
                jac[3 * nn: 3 * nn + ns, j] = np.where(self.sphere_target == t, -u_sph[:, a], 0.0)
                for li, l in enumerate(self.lengths):
                    ca, cb = s.centres_mm[l["between"][0]], s.centres_mm[l["between"][1]]
                    ul = (ca - cb) / np.linalg.norm(ca - cb)
                    sign = (t == l["between"][0]) - (t == l["between"][1])
                    jac[3 * nn + ns + li, j] = sign * ul[a]
                continue
            k = u.index
            if u.field in ("theta_offset_rad", "d_mm", "b_mm", "a_mm", "dalpha_rad"):
                xt, yt, z, o, o_next = turned[k]
                dp = {"theta_offset_rad": lambda: np.cross(z, tip - o), "d_mm": lambda: z,
                      "b_mm": lambda: yt, "a_mm": lambda: xt,
                      "dalpha_rad": lambda: np.cross(xt, tip - o_next)}[u.field]()
            elif u.field == "tip_mm":
                dp = probe_axes[k]
            elif u.field == "base_t_mm":
                dp = np.zeros_like(tip)
                dp[:, k] = 1.0
            else:  # base_r_rad: R = Rz Ry Rx
                axis = [rz @ ry @ np.array([1.0, 0, 0]), rz @ np.array([0, 1.0, 0]), np.array([0, 0, 1.0])][k]
                dp = np.cross(axis, tip - s.base_t_mm)
            dp = np.broadcast_to(dp, tip.shape)
            jac[: 3 * nn, j] = dp[self.nest_rows].ravel()
            jac[3 * nn: 3 * nn + ns, j] = np.einsum("ij,ij->i", u_sph, dp[self.sphere_rows])
        return jac


def jacobian_check(p: Problem, x: np.ndarray) -> float:
    """Largest difference between the analytic Jacobian and central differences, relative to
    the largest entry of its column."""
    jac = p.jacobian(x)
    worst = 0.0
    for j, u in enumerate(p.free):
        h = 1e-7 if u.name.endswith("_rad") else 1e-4
        e = np.zeros_like(x)
        e[j] = h
        fd = (p.residuals(x + e) - p.residuals(x - e)) / (2 * h)
        scale = max(np.abs(jac[:, j]).max(), 1e-300)
        worst = max(worst, float(np.abs(fd - jac[:, j]).max() / scale))
    return worst


# the scipy calls timed: MINPACK's LM and the trust-region reflective method with the analytic
# Jacobian, and LM with scipy's default forward differences (what `least_squares(fun, x0)`
# gives a user who writes no Jacobian)
METHODS = {
    "lm": dict(method="lm", analytic=True),
    "trf": dict(method="trf", analytic=True),
    "lm_2point": dict(method="lm", analytic=False),
}


def solve(p: Problem, x0: np.ndarray, name: str):
    spec = METHODS[name]
    jac = p.jacobian if spec["analytic"] else "2-point"
    return least_squares(p.residuals, x0, jac=jac, method=spec["method"])


def timed(fn, min_reps: int, min_time_s: float):
    best, total, reps, out = float("inf"), 0.0, 0, None
    while reps < min_reps or total < min_time_s:
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best, total, reps = min(best, dt), total + dt, reps + 1
    return out, best, reps


def agreement(p: Problem, x: np.ndarray) -> dict:
    diff = x - p.armcal_value
    is_angle = np.array([u.name.endswith("_rad") for u in p.free])
    with np.errstate(invalid="ignore", divide="ignore"):
        in_std = np.abs(diff) / p.armcal_std
    return {
        "max_abs_diff_mm": float(np.abs(diff[~is_angle]).max()) if (~is_angle).any() else 0.0,
        "max_abs_diff_rad": float(np.abs(diff[is_angle]).max()) if is_angle.any() else 0.0,
        "max_diff_over_std": float(np.nanmax(in_std)),
        "worst": p.free[int(np.nanargmax(in_std))].name,
    }


def main() -> None:
    problem_path, out_path = sys.argv[1], sys.argv[2]
    trials = int(sys.argv[4]) if len(sys.argv) > 4 and sys.argv[3] == "--monte-carlo" else 0
    doc = json.loads(Path(problem_path).read_text())
    p = Problem(doc)
    x0 = p.x0()
    rows = doc["rows"]
    out: dict = {"rows": rows, "free": len(p.free), "residuals": p.n_res}
    # the model is armcal's: at armcal's solution the residual RMS must be armcal's
    r_armcal = p.residuals(p.armcal_value)
    out["rms_at_armcal_solution_mm"] = float(np.sqrt(np.mean(r_armcal ** 2)))
    out["armcal_rms_mm"] = doc["armcal"]["residual_rms_mm"]
    if rows <= 3000:
        out["jacobian_check_rel"] = jacobian_check(p, x0)
    print(f"identification, {rows} rows, {len(p.free)} free unknowns, {p.n_res} residuals: "
          f"RMS at armcal's solution {out['rms_at_armcal_solution_mm']:.6e} mm (armcal says "
          f"{out['armcal_rms_mm']:.6e})" + (f", Jacobian vs differences {out['jacobian_check_rel']:.1e}"
                                             if "jacobian_check_rel" in out else ""))
    # `--methods lm,trf`: only these (the BLAS-threads check times lm alone)
    only = None
    if "--methods" in sys.argv:
        only = sys.argv[sys.argv.index("--methods") + 1].split(",")
    out["blas_threads"] = os.environ.get("OPENBLAS_NUM_THREADS")
    if not trials:
        # trf costs ten times lm here: timed up to 3,000 rows only
        for method in [m for m in METHODS if (m != "trf" or rows <= 3000) and (only is None or m in only)]:
            sol, t, reps = timed(lambda: solve(p, x0, method), 1 if rows > 3000 else 2, 1.0 if rows <= 3000 else 0.0)
            rms = float(np.sqrt(np.mean(sol.fun ** 2)))
            agree = agreement(p, sol.x)
            out[method] = {"s": t, "reps": reps, "nfev": int(sol.nfev),
                           "njev": int(sol.njev) if sol.njev is not None else None,
                           "status": int(sol.status), "rms_mm": rms, "agreement": agree}
            print(f"  scipy {method:9s}: {t:8.3f} s (best of {reps}), nfev {sol.nfev}, RMS {rms:.6e} mm; "
                  f"vs armcal: max |dx| {agree['max_abs_diff_mm']:.1e} mm, {agree['max_abs_diff_rad']:.1e} rad, "
                  f"{agree['max_diff_over_std']:.1e} std ({agree['worst']})")
    else:
        # a Monte Carlo trial: the rows' joint angles with fresh encoder noise, solved again
        # from the solution (armcal's trial: re-simulated rows, a weighted solve from there)
        rng = np.random.default_rng(2)
        q_clean = p.q_rad.copy()
        x_hat = p.armcal_value

        def trial():
            p.q_rad = q_clean + rng.normal(0.0, doc["noise"]["encoder_arcsec"] * ARCSEC_RAD, q_clean.shape)
            return least_squares(p.residuals, x_hat, jac=p.jacobian, method="lm")

        t0 = time.perf_counter()
        for _ in range(trials):
            trial()
        dt = time.perf_counter() - t0
        p.q_rad = q_clean
        out["monte_carlo"] = {"trials_timed": trials, "s": dt, "per_trial_s": dt / trials}
        print(f"  scipy lm Monte Carlo: {trials} trials in {dt:.2f} s, {dt / trials * 1e3:.1f} ms per trial")
    Path(out_path).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
