"""Write the benchmark's poses once, for every implementation to read.

For each machine: `N` poses drawn uniformly within the joint ranges (numpy's default generator,
seed 1), rad, as raw little-endian float64, `dof` angles per pose (`out/poses_<key>.f64`).
"""

import sys
from pathlib import Path

import numpy as np

from model import load_machine


def main() -> None:
    out_dir, n_poses = Path(sys.argv[1]), int(sys.argv[2])
    for key, machine_path in zip(sys.argv[3::2], sys.argv[4::2]):
        arm = load_machine(Path(machine_path))
        rng = np.random.default_rng(1)
        lo = np.array([l.min_rad for l in arm.links])
        hi = np.array([l.max_rad for l in arm.links])
        q_rad = rng.uniform(lo, hi, size=(n_poses, arm.dof))
        q_rad.astype("<f8").tofile(out_dir / f"poses_{key}.f64")
        print(f"poses: {n_poses} of {arm.dof} axes for {key} ({machine_path})")


if __name__ == "__main__":
    main()
