"""The arm of an armcal machine file in the peers' own models, for the benchmark only.

armcal's link k is RotZ(theta_k + theta0_k) TransZ(d_k) TransY(b_k) TransX(a_k)
RotX(alpha_k + dalpha_k), after the base pose Trans(t) RotZ(rz) RotY(ry) RotX(rx) and before the
probe tip offset (docs/conventions.md). Lengths are mm and angles rad everywhere here.

* Pinocchio: a chain of revolute-Z joints whose placements are the constant parts of the links
  (`joint_placements`), the tip a point of the last joint's frame;
* roboticstoolbox-python: the same product as an elementary transform sequence (`rtb_ets`);
* pybotics: modified DH (RotX(alpha) TransX(a) RotZ(theta + q) TransZ(d)). The extra Y offset
  does not fit MDH link by link, so the frames are moved along and about each joint axis until
  each X axis is the common normal to the next axis (`to_mdh`): the same FK, exactly, with
  the same number of links.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def rot_x(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def se3(rotation: np.ndarray, translation_mm) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation_mm
    return t


@dataclass
class Link:
    theta_offset_rad: float
    d_mm: float
    b_mm: float
    a_mm: float
    beta_rad: float  # alpha + dalpha
    min_rad: float = -math.pi
    max_rad: float = math.pi


@dataclass
class Arm:
    name: str
    links: list[Link]
    tip_mm: np.ndarray
    base_translation_mm: np.ndarray
    base_rotation_rad: np.ndarray  # rx, ry, rz; R = RotZ(rz) RotY(ry) RotX(rx)

    @property
    def dof(self) -> int:
        return len(self.links)

    def base_matrix(self) -> np.ndarray:
        rx, ry, rz = self.base_rotation_rad
        return se3(rot_z(rz) @ rot_y(ry) @ rot_x(rx), self.base_translation_mm)


def load_machine(path: Path) -> Arm:
    """An armcal machine file (the keys of docs/conventions.md)."""
    doc = tomllib.loads(Path(path).read_text())
    base = doc.get("base", {})
    links = [
        Link(
            theta_offset_rad=math.radians(l.get("theta_offset_deg", 0.0)),
            d_mm=float(l.get("d_mm", 0.0)),
            b_mm=float(l.get("b_mm", 0.0)),
            a_mm=float(l.get("a_mm", 0.0)),
            beta_rad=math.radians(l.get("alpha_deg", 0.0)) + math.radians(l.get("dalpha_deg", 0.0)),
            min_rad=math.radians(l.get("min_deg", -180.0)),
            max_rad=math.radians(l.get("max_deg", 180.0)),
        )
        for l in doc["link"]
    ]
    return Arm(
        name=doc.get("name", Path(path).stem),
        links=links,
        tip_mm=np.array(doc["probe"]["tip_mm"], dtype=float),
        base_translation_mm=np.array(base.get("translation_mm", [0.0, 0.0, 0.0]), dtype=float),
        base_rotation_rad=np.radians(np.array(base.get("rotation_deg", [0.0, 0.0, 0.0]), dtype=float)),
    )


def link_constant(link: Link) -> np.ndarray:
    """TransZ(d) TransY(b) TransX(a) RotX(beta) of one link."""
    return se3(rot_x(link.beta_rad), [link.a_mm, link.b_mm, link.d_mm])


def joint_placements(arm: Arm) -> tuple[list[np.ndarray], np.ndarray]:
    """Placement of each revolute-Z joint in the frame of the previous one (after its turn;
    the first in the reference frame) and the tip point in the last joint's frame."""
    placements = []
    previous = arm.base_matrix()
    for link in arm.links:
        placements.append(previous @ se3(rot_z(link.theta_offset_rad), [0.0, 0.0, 0.0]))
        previous = link_constant(link)
    tip_mm = (previous @ np.append(arm.tip_mm, 1.0))[:3]
    return placements, tip_mm


def reference_fk_mm(arm: Arm, q_rad: np.ndarray) -> np.ndarray:
    """The literal product of 4x4 matrices, pose by pose (slow; for checks only)."""
    out = np.empty((len(q_rad), 3))
    placements, tip_mm = joint_placements(arm)
    for i, q in enumerate(q_rad):
        t = np.eye(4)
        for placement, qk in zip(placements, q):
            t = t @ placement @ se3(rot_z(qk), [0.0, 0.0, 0.0])
        out[i] = (t @ np.append(tip_mm, 1.0))[:3]
    return out


# ---------------------------------------------------------------------------------- pybotics


def _common_normal(next_placement: np.ndarray) -> tuple[float, float]:
    """(gamma, e): the turn about and shift along this joint's Z that put its X axis on the
    common normal to the next joint's axis (given by its placement in this frame)."""
    c = next_placement[:3, 3]
    u = next_placement[:3, 2]
    n = np.cross([0.0, 0.0, 1.0], u)
    if np.linalg.norm(n) > 1e-12:
        n = n / np.linalg.norm(n)
        b = u[2]  # z . u
        # closest point t z on this axis to the line c + s u
        t = (b * np.dot(u, -c) - np.dot([0.0, 0.0, 1.0], -c)) / (1.0 - b * b)
        return math.atan2(n[1], n[0]), float(t)
    # parallel axes: any height; the normal points at the next axis
    radial = np.array([c[0], c[1], 0.0])
    if np.linalg.norm(radial) > 1e-12:
        return math.atan2(radial[1], radial[0]), 0.0
    return 0.0, 0.0


def _shift(gamma_rad: float, e_mm: float) -> np.ndarray:
    return se3(rot_z(gamma_rad), [0.0, 0.0, e_mm])


def to_mdh(arm: Arm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(world frame 4x4, MDH rows [alpha, a, theta, d], tool position): pybotics' model of the
    arm with the same forward kinematics. Raises if a link does not come out as MDH."""
    placements, tip_mm = joint_placements(arm)
    n = arm.dof
    shifts = [_common_normal(placements[k + 1]) if k + 1 < n else (0.0, 0.0) for k in range(n)]
    world = placements[0]
    rows = []
    for k in range(n):
        gamma_k, e_k = shifts[k]
        if k == 0:
            alpha, a, theta0, d0 = 0.0, 0.0, 0.0, 0.0
        else:
            gamma_p, e_p = shifts[k - 1]
            m = np.linalg.inv(_shift(gamma_p, e_p)) @ placements[k]
            alpha = math.atan2(-m[1, 2], m[2, 2])
            a = m[0, 3]
            rest = np.linalg.inv(se3(rot_x(alpha), [a, 0.0, 0.0])) @ m
            theta0 = math.atan2(rest[1, 0], rest[0, 0])
            d0 = rest[2, 3]
            rebuilt = se3(rot_x(alpha), [a, 0.0, 0.0]) @ se3(rot_z(theta0), [0.0, 0.0, d0])
            if np.abs(rebuilt - m).max() > 1e-9:
                raise ValueError(f"link {k + 1} is not MDH after the shift: {np.abs(rebuilt - m).max()}")
        rows.append([alpha, a, theta0 + gamma_k, d0 + e_k])
    # the tip in the last (unshifted) frame
    return world, np.array(rows), tip_mm


# ------------------------------------------------------------------- roboticstoolbox-python


def rtb_ets(arm: Arm):
    """The arm as an elementary transform sequence; zero elements left out."""
    from roboticstoolbox import ET, ETS

    rx, ry, rz = arm.base_rotation_rad
    tx, ty, tz = arm.base_translation_mm
    elements = [ET.tx(tx), ET.ty(ty), ET.tz(tz), ET.Rz(rz), ET.Ry(ry), ET.Rx(rx)]
    for link in arm.links:
        elements += [ET.Rz(link.theta_offset_rad), ET.Rz()]
        elements += [ET.tz(link.d_mm), ET.ty(link.b_mm), ET.tx(link.a_mm), ET.Rx(link.beta_rad)]
    elements += [ET.tx(arm.tip_mm[0]), ET.ty(arm.tip_mm[1]), ET.tz(arm.tip_mm[2])]
    kept = [e for e in elements if e.isjoint or e.eta != 0.0]
    return ETS(kept)


# ---------------------------------------------------------------------------------- Pinocchio


def pinocchio_model(arm: Arm):
    """(model, last joint id, tip point in its frame)."""
    import pinocchio as pin

    model = pin.Model()
    placements, tip_mm = joint_placements(arm)
    parent = 0
    for k, placement in enumerate(placements):
        parent = model.addJoint(
            parent, pin.JointModelRZ(), pin.SE3(placement[:3, :3].copy(), placement[:3, 3].copy()), f"joint{k + 1}"
        )
    return model, parent, tip_mm


def write_pinocchio_text(arm: Arm, path: Path) -> None:
    """The joint placements for the C++ harness: `dof`, then per joint R (row-major) and p,
    then the tip point, one number per token, full precision."""
    placements, tip_mm = joint_placements(arm)
    words = [str(arm.dof)]
    for placement in placements:
        words += [repr(float(v)) for v in placement[:3, :3].ravel()]
        words += [repr(float(v)) for v in placement[:3, 3]]
    words += [repr(float(v)) for v in tip_mm]
    Path(path).write_text(" ".join(words) + "\n")
