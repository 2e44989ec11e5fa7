"""Forward kinematics of the Python peers and of armcal's Python package on the benchmark's
poses: each model checked against armcal's coordinates first, then timed the fastest way it
offers.

    python fk_peers.py KEY MACHINE.toml POSES.f64 HARNESS_FK.json OUT.json

HARNESS_FK.json is the Rust harness's output for the same poses (its `check_xyz_mm` are the
first 16 poses' coordinates from `Chain::fk_batch`). A peer whose check fails beyond
CHECK_TOL_MM is reported and not timed.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import model

CHECK_TOL_MM = 1e-9
MIN_TIME_S = 0.2
# per-pose loops in Python: sizes for the plot (the slow peers stop earlier; per-pose cost is
# what is compared, and it does not depend on the count for a loop)
LOOP_SIZES = {"pinocchio": [100, 1_000, 10_000, 30_000], "rtb": [100, 1_000, 10_000, 30_000],
              "pybotics": [100, 1_000, 5_000]}
ARMCAL_SIZES = [100, 1_000, 10_000, 100_000, 1_000_000]


def best_of(fn, min_reps: int = 1) -> tuple[float, int]:
    """Best wall time of fn() over repetitions adding up to MIN_TIME_S (at least min_reps)."""
    best, total, reps = float("inf"), 0.0, 0
    while reps < min_reps or total < MIN_TIME_S:
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best, total, reps = min(best, dt), total + dt, reps + 1
    return best, reps


def check(name: str, xyz_mm: np.ndarray, reference_mm: np.ndarray, checks: dict) -> bool:
    err = float(np.abs(np.asarray(xyz_mm) - reference_mm).max())
    ok = err <= CHECK_TOL_MM
    checks[name] = {"max_error_mm": err, "poses": len(reference_mm), "ok": ok}
    print(f"  check {name:28s} max |peer - armcal| = {err:.2e} mm over {len(reference_mm)} poses"
          f" {'OK' if ok else 'FAILED (not timed)'}")
    return ok


def time_loop(fk_one, q_rad: np.ndarray, sizes: list[int]) -> list[dict]:
    rows = []
    for n in sizes:
        qs = q_rad[:n]

        def run():
            for q in qs:
                fk_one(q)

        t, reps = best_of(run)
        rows.append({"poses": n, "s": t, "reps": reps})
    return rows


def main() -> None:
    key, machine_path, poses_path, harness_path, out_path = sys.argv[1:6]
    arm = model.load_machine(Path(machine_path))
    q_rad = np.fromfile(poses_path, dtype="<f8").reshape(-1, arm.dof)
    harness = json.loads(Path(harness_path).read_text())
    ref16 = np.array(harness["check_xyz_mm"])
    n_ref = len(ref16)
    out: dict = {"key": key, "machine": machine_path, "dof": arm.dof, "checks": {}, "peers": {}}
    checks = out["checks"]
    print(f"FK peers on {key} ({machine_path}, {arm.dof} axes)")

    # armcal's Python package: the reference for the wider checks, and a timed call itself
    import armcal

    machine = armcal.Machine.from_toml(machine_path)
    q_deg = np.degrees(q_rad)  # the package's interface is degrees (converted before timing)
    ref_1000 = machine.fk(q_deg[:1000])
    if check("armcal Python Machine.fk", ref_1000[:n_ref], ref16, checks):
        batch = []
        for n in ARMCAL_SIZES:
            qd = np.ascontiguousarray(q_deg[:n])
            t, reps = best_of(lambda: machine.fk(qd), min_reps=3)
            batch.append({"poses": n, "s": t, "reps": reps})
        single = time_loop(machine.fk, q_deg, [100, 1_000, 10_000])
        out["peers"]["armcal_py"] = {"label": "armcal Python `Machine.fk` (n, dof) array",
                                     "batch": batch, "one_pose_per_call": single}

    # Pinocchio (Python bindings): forwardKinematics, then the tip point through the last
    # joint's placement; the frame variant is timed too
    import pinocchio as pin

    pmodel, last, tip_mm = model.pinocchio_model(arm)
    pdata = pmodel.createData()

    def pin_one(q):
        pin.forwardKinematics(pmodel, pdata, q)
        return pdata.oMi[last].act(tip_mm)

    fid = pmodel.addFrame(pin.Frame("tip", last, pin.SE3(np.eye(3), tip_mm), pin.FrameType.OP_FRAME))
    pdata2 = pmodel.createData()

    def pin_frame_one(q):
        pin.framesForwardKinematics(pmodel, pdata2, q)
        return pdata2.oMf[fid].translation.copy()  # the data own the vector: copy it out

    variants = {}
    for name, fn in [("forwardKinematics + oMi.act", pin_one),
                     ("framesForwardKinematics + oMf", pin_frame_one)]:
        xyz = np.array([fn(q) for q in q_rad[:1000]])
        if check(f"Pinocchio Python {name}", xyz[:n_ref], ref16, checks) and \
                check(f"Pinocchio Python {name} (1000)", xyz, ref_1000, checks):
            variants[name] = time_loop(fn, q_rad, LOOP_SIZES["pinocchio"])
    if variants:
        out["peers"]["pinocchio_py"] = {"label": f"Pinocchio {pin.__version__} Python", "variants": variants}

    # roboticstoolbox-python: ETS.eval (C, one 4x4) per pose, and ETS.fkine on the whole array
    import roboticstoolbox as rtb

    ets = model.rtb_ets(arm)
    variants = {}
    xyz = np.array([ets.eval(q)[:3, 3] for q in q_rad[:1000]])
    if check("rtb ETS.eval", xyz[:n_ref], ref16, checks) and check("rtb ETS.eval (1000)", xyz, ref_1000, checks):
        variants["ETS.eval per pose"] = time_loop(ets.eval, q_rad, LOOP_SIZES["rtb"])
    xyz = np.array([t.t for t in ets.fkine(q_rad[:1000])])
    if check("rtb ETS.fkine (m, n) array", xyz[:n_ref], ref16, checks) and \
            check("rtb ETS.fkine (1000)", xyz, ref_1000, checks):
        rows = []
        for n in LOOP_SIZES["rtb"]:
            qs = q_rad[:n]
            t, reps = best_of(lambda: ets.fkine(qs))
            rows.append({"poses": n, "s": t, "reps": reps})
        variants["ETS.fkine on the (m, n) array"] = rows
    if variants:
        out["peers"]["rtb"] = {"label": f"roboticstoolbox-python {rtb.__version__}", "variants": variants}

    # pybotics: its modified-DH model of the same arm, Robot.fk per pose (no batch call)
    from pybotics.robot import Robot
    import importlib.metadata as md

    world, mdh, tool_mm = model.to_mdh(arm)
    robot = Robot.from_parameters(mdh)
    robot.world_frame = world
    robot.tool.position = tool_mm
    xyz = np.array([robot.fk(q)[:3, 3] for q in q_rad[:1000]])
    if check("pybotics Robot.fk", xyz[:n_ref], ref16, checks) and \
            check("pybotics Robot.fk (1000)", xyz, ref_1000, checks):
        out["peers"]["pybotics"] = {"label": f"pybotics {md.version('pybotics')}",
                                    "variants": {"Robot.fk per pose": time_loop(robot.fk, q_rad, LOOP_SIZES["pybotics"])}}
    Path(out_path).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
