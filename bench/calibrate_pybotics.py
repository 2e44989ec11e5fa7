"""pybotics' calibration on the problem it fits: tool positions measured in the arm's frame by
a reference instrument (no nests, spheres or lengths), against armcal's identification of the
same rows.

    python calibrate_pybotics.py PROBLEM.json OUT.json

PROBLEM.json is the harness's `identify-points` output (the bench's 7-axis arm, its truth with
errors in every parameter, instrument points with 5 um and 2 arcsec noise). pybotics fits its
own model: the nominal arm in modified DH (`model.to_mdh`, every MDH parameter free), the tool
position and the world frame, with `pybotics.optimization.optimize_accuracy` through
`scipy.optimize.least_squares` (MINPACK `lm`, finite differences), as pybotics' own example
does. The two tools parameterise the arm differently, so the comparison is of the fit (RMS of
the point distances) and of the time, not of parameter values.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

import model


def arm_from_json(doc: dict) -> model.Arm:
    links = [model.Link(theta_offset_rad=l["theta_offset_rad"], d_mm=l["d_mm"], b_mm=l["b_mm"], a_mm=l["a_mm"],
                        beta_rad=l["alpha_rad"] + l["dalpha_rad"]) for l in doc["links"]]
    return model.Arm(name="bench-7", links=links, tip_mm=np.array(doc["tip_mm"]),
                     base_translation_mm=np.array(doc["base_translation_mm"]),
                     base_rotation_rad=np.array(doc["base_rotation_rad"]))


def main() -> None:
    from pybotics.optimization import OptimizationHandler, compute_absolute_errors, optimize_accuracy
    from pybotics.robot import Robot

    doc = json.loads(Path(sys.argv[1]).read_text())
    q_rad = np.array(doc["data"]["joints_rad"], dtype=float)
    positions_mm = np.array(doc["data"]["point_mm"], dtype=float)
    world, mdh, tool_mm = model.to_mdh(arm_from_json(doc["nominal"]))
    robot = Robot.from_parameters(mdh)
    robot.world_frame = world
    robot.tool.position = tool_mm
    handler = OptimizationHandler(
        robot=robot,
        kinematic_chain_mask=[True] * robot.kinematic_chain.num_parameters,
        tool_mask=[True, True, True, False, False, False],
        world_mask=[True] * 6,
    )
    x0 = handler.generate_optimization_vector()
    start_rms = float(np.sqrt(np.mean(compute_absolute_errors(qs=q_rad, positions=positions_mm, robot=robot) ** 2)))
    # one run (it takes a minute); its CPU time too, which a shared machine does not inflate
    # (one thread: numpy's BLAS is held to one by bench/run.sh)
    t0, c0 = time.perf_counter(), time.process_time()
    result = least_squares(fun=optimize_accuracy, x0=x0, args=(handler, q_rad, positions_mm), method="lm")
    seconds, cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
    handler.apply_optimization_vector(result.x)
    errors = compute_absolute_errors(qs=q_rad, positions=positions_mm, robot=handler.robot)
    rms = float(np.sqrt(np.mean(errors ** 2)))
    # armcal's residual RMS is over components; per point distance it is sqrt(3) times that
    armcal_rms = doc["armcal"]["residual_rms_mm"] * math.sqrt(3.0)
    out = {"rows": len(q_rad), "unknowns": len(x0), "s": seconds, "cpu_s": cpu_seconds, "nfev": int(result.nfev), "status": int(result.status),
           "start_rms_mm": start_rms, "rms_mm": rms, "armcal_rms_mm": armcal_rms,
           "armcal_one_thread_s": doc["timing"]["one_thread_s"]}
    print(f"pybotics calibration, {len(q_rad)} points, {len(x0)} unknowns: {seconds:.2f} s ({cpu_seconds:.2f} s CPU), {result.nfev} evaluations, "
          f"RMS point distance {start_rms:.3f} -> {rms:.4f} mm (armcal: {armcal_rms:.4f} mm in "
          f"{doc['timing']['one_thread_s'] * 1e3:.1f} ms)")
    Path(sys.argv[2]).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
