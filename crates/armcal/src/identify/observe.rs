//! What the data can see: choosing the unknowns to solve for, and naming in plain words the
//! ones that cannot be seen.
//!
//! The Jacobian's columns are scaled to unit length (so millimetres and radians compare) and
//! taken in a fixed order of preference: artefact centres and the instrument pose first (they
//! must be solved for whatever happens), then the links from joint 1 outwards, the probe, and
//! the base pose last. An unknown is kept when its column has a part, at least
//! [`IDENT_TOL`] of its length, that the columns kept before it cannot produce; otherwise
//! its effect on the data is a combination of theirs, it is **held at its nominal value**, and
//! the combination is reported: with `J_h = sum k_i J_i`, a change `dh` looks exactly like the
//! changes `k_i dh` of the kept unknowns, so the data see only `p_i + k_i h`.
//!
//! The work is done on a triangular factor `R` with `R^T R = J^T J`, whose columns have the
//! lengths and angles of the Jacobian's: the identification gives it the Cholesky factor of
//! the candidates' normal matrix ([`super::solve::r_from_normal`], accurate to about 1 % of the
//! new part at [`IDENT_TOL`]); the Householder factor ([`super::solve::r_factor`]) serves as
//! well.

use super::model::Unknown;
use super::{Artefacts, Observation};
use crate::conventions::{rad_to_deg, Real};
use crate::kinematics::{LinkParam, Param};
use nalgebra::{DMatrix, DVector};

/// An unknown whose scaled column is, to within this fraction of its length, a combination of
/// the columns kept before it is held. A column that moves the data by 1 (scaled) but of
/// which only 1e-6 is new would be determined a million times worse than the data: with
/// micrometre noise, to metres. Structural dependencies sit at round-off (1e-13 and below).
pub const IDENT_TOL: Real = 1e-6;

/// Coefficients below this (in scaled units) are not named in a combination: a partner that
/// takes up less than 10 % of the held unknown's effect is a second-order coupling (and
/// naming it would make the words flip with a start's round-off near the threshold).
pub const NAME_TOL: Real = 0.1;

/// Coefficients below this (scaled) are round-off and not kept at all.
const KEEP_TOL: Real = 1e-9;

/// Below this ratio `|J v| / sum |v_i| |J_i|`, the proportional growth of every length is
/// invisible to the data (no calibrated length, sphere or instrument fixes the scale).
const SCALE_TOL: Real = 1e-9;

/// One held unknown and what it combines with.
#[derive(Debug, Clone, PartialEq)]
pub struct Held {
    /// The held unknown.
    pub unknown: Unknown,
    /// The kept unknowns whose combination produces the same effect, with physical
    /// coefficients `k_i` (`J_h = sum k_i J_i`, unit of `i` per unit of `h`).
    pub partners: Vec<(Unknown, Real)>,
    /// The same coefficients in column-scaled units (what says how much each partner takes
    /// up; the words name those above 1 %).
    pub scaled: Vec<Real>,
}

impl Held {
    /// The partners that take up at least [`NAME_TOL`] of the held unknown's effect.
    pub fn named_partners(&self) -> Vec<(Unknown, Real)> {
        self.partners
            .iter()
            .zip(&self.scaled)
            .filter(|(_, s)| s.abs() > NAME_TOL)
            .map(|(p, _)| *p)
            .collect()
    }
}

/// The outcome of the choice.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// Indices (into the candidates) of the unknowns to solve for, in candidate order.
    pub free: Vec<usize>,
    /// The held unknowns.
    pub held: Vec<Held>,
    /// Whether the data see no overall scale.
    pub scale_unseen: bool,
    /// Singular values of the scaled candidate Jacobian, largest first.
    pub singular_values: Vec<Real>,
}

/// Choose the unknowns to solve for from the triangular factor `r` of the candidates'
/// Jacobian (columns in candidate order) and the current values of the candidates.
pub fn select(r: &DMatrix<Real>, candidates: &[Unknown], values: &[Real]) -> Selection {
    select_given(r, candidates, values, free_columns(r))
}

/// [`select`] where the free candidates are known already (`free`, from [`free_columns`] of
/// the same `r`): the held ones, their combinations, the singular values and the scale.
pub fn select_given(
    r: &DMatrix<Real>,
    candidates: &[Unknown],
    values: &[Real],
    free: Vec<usize>,
) -> Selection {
    let n = candidates.len();
    if n == 0 || r.nrows() == 0 {
        return Selection {
            free: Vec::new(),
            held: Vec::new(),
            scale_unseen: false,
            singular_values: Vec::new(),
        };
    }
    let (norms, scaled) = scaled_columns(r);
    let singular_values = super::solve::singular_values(&square(&scaled));
    let held_idx: Vec<usize> = (0..n).filter(|j| !free.contains(j)).collect();
    // each held column as a combination of the kept ones (least squares)
    // by Householder QR of the kept columns: they are independent (each has a part of at
    // least IDENT_TOL that the others cannot produce), so no singular value needs cutting
    let kept = DMatrix::from_fn(scaled.nrows(), free.len(), |i, c| scaled[(i, free[c])]);
    let ls = (!free.is_empty()).then(|| {
        let qr = kept.qr();
        (qr.q(), qr.r())
    });
    let held = held_idx
        .iter()
        .map(|&h| {
            let mut partners = Vec::new();
            let mut scaled_coef = Vec::new();
            if let (Some((q, rk)), true) = (&ls, norms[h] > 0.0) {
                if let Some(alpha) = rk.solve_upper_triangular(&q.tr_mul(&scaled.column(h))) {
                    for (c, &i) in free.iter().enumerate() {
                        if alpha[c].abs() > KEEP_TOL {
                            partners.push((candidates[i], alpha[c] * norms[h] / norms[i]));
                            scaled_coef.push(alpha[c]);
                        }
                    }
                }
            }
            Held {
                unknown: candidates[h],
                partners,
                scaled: scaled_coef,
            }
        })
        .collect();
    // the overall scale: every length in proportion
    let v: Vec<Real> = candidates
        .iter()
        .zip(values)
        .map(|(u, x)| if u.is_angle() { 0.0 } else { *x })
        .collect();
    let rv = r * DVector::from_vec(v.clone());
    let bound: Real = v.iter().zip(&norms).map(|(a, b)| a.abs() * b).sum();
    let scale_unseen = bound > 0.0 && rv.norm() <= SCALE_TOL * bound;
    Selection {
        free,
        held,
        scale_unseen,
        singular_values,
    }
}

/// The free candidates alone, as [`select`] chooses them from `r` (without the singular
/// values, the held unknowns' combinations or the scale): enough to see whether a choice
/// stands.
pub fn free_columns(r: &DMatrix<Real>) -> Vec<usize> {
    if r.ncols() == 0 || r.nrows() == 0 {
        return Vec::new();
    }
    let (norms, scaled) = scaled_columns(r);
    kept_columns(&norms, &scaled)
}

/// The columns' lengths and the columns scaled to unit length (a zero column stays zero).
fn scaled_columns(r: &DMatrix<Real>) -> (Vec<Real>, DMatrix<Real>) {
    let n = r.ncols();
    let norms: Vec<Real> = (0..n).map(|j| r.column(j).norm()).collect();
    let scaled = DMatrix::from_fn(r.nrows(), n, |i, j| {
        if norms[j] > 0.0 {
            r[(i, j)] / norms[j]
        } else {
            0.0
        }
    });
    (norms, scaled)
}

/// Ordered Gram-Schmidt with re-orthogonalisation over the scaled columns: the kept ones
/// (at least [`IDENT_TOL`] of the column is new), in order.
fn kept_columns(norms: &[Real], scaled: &DMatrix<Real>) -> Vec<usize> {
    let rows = scaled.nrows();
    // an upper-triangular (or trapezoidal) factor: column j, and every basis vector made
    // from the columns before it, lie in the first j + 1 rows, so the work stays there
    let triangular = (0..scaled.ncols()).all(|j| (j + 1..rows).all(|i| scaled[(i, j)] == 0.0));
    let norm = |v: &[Real]| v.iter().map(|x| x * x).sum::<Real>().sqrt();
    let mut basis: Vec<Vec<Real>> = Vec::new();
    let mut free = Vec::new();
    for (j, col_norm) in norms.iter().enumerate() {
        if *col_norm == 0.0 {
            continue;
        }
        let len = if triangular { (j + 1).min(rows) } else { rows };
        let mut v: Vec<Real> = scaled.column(j).iter().take(len).copied().collect();
        // a second pass only where the first took away more than half of the (unit) column:
        // otherwise the first is as orthogonal as a second would make it (Kahan and Parlett's
        // "twice is enough")
        for pass in 0..2 {
            if pass == 1 && norm(&v) >= 0.5 {
                break;
            }
            for b in &basis {
                // over the basis vector's rows (the others are zero in it)
                let c: Real = b.iter().zip(&v).map(|(x, y)| x * y).sum();
                for (vi, bi) in v.iter_mut().zip(b) {
                    *vi -= c * bi;
                }
            }
        }
        let res = norm(&v);
        if res > IDENT_TOL {
            basis.push(v.iter().map(|x| x / res).collect());
            free.push(j);
        }
    }
    free
}

/// Pad a tall-or-square factor to square for the SVD helper.
fn square(m: &DMatrix<Real>) -> DMatrix<Real> {
    let n = m.ncols();
    if m.nrows() == n {
        return m.clone();
    }
    let mut s = DMatrix::zeros(n.max(m.nrows()), n);
    s.rows_mut(0, m.nrows()).copy_from(m);
    s
}

fn is_artefact(u: &Unknown) -> bool {
    matches!(
        u,
        Unknown::TargetCentre { .. }
            | Unknown::InstrumentTranslation(_)
            | Unknown::InstrumentRotation(_)
    )
}

fn is_base(u: &Unknown) -> bool {
    matches!(
        u,
        Unknown::Machine(Param::BaseTranslation(_) | Param::BaseRotation(_))
    )
}

/// The short name of an unknown for sentences: `b_2`, `theta_offset_1`, `tip_z`, `base_rx`.
fn short(u: &Unknown, a: &Artefacts) -> String {
    let n = u.name(a);
    n.strip_suffix("_mm")
        .or_else(|| n.strip_suffix("_rad"))
        .unwrap_or(&n)
        .to_string()
}

fn coef_text(k: Real) -> String {
    // what would print as 1.0000 is said as 1 (the words do not change with round-off)
    if (k.abs() - 1.0).abs() < 5e-5 {
        String::new()
    } else {
        format!("{:.4} ", k.abs())
    }
}

/// What the artefact partners of a held unknown are, in words.
fn absorbers(partners: &[(Unknown, Real)], a: &Artefacts) -> String {
    let mut nests: Vec<&str> = Vec::new();
    let mut instrument = false;
    for (u, _) in partners {
        match u {
            Unknown::TargetCentre { target, .. } => {
                let name = a.targets[*target].name.as_str();
                if !nests.contains(&name) {
                    nests.push(name);
                }
            }
            Unknown::InstrumentTranslation(_) | Unknown::InstrumentRotation(_) => instrument = true,
            _ => {}
        }
    }
    let mut parts = Vec::new();
    if !nests.is_empty() {
        parts.push(format!(
            "the unknown centre{} of {}",
            if nests.len() == 1 { "" } else { "s" },
            nests.join(", ")
        ));
    }
    if instrument {
        parts.push("the unknown instrument pose".into());
    }
    parts.join(" and ")
}

/// The held unknowns and the scale in plain words, for a person. `data` gives each joint's
/// range of motion, to say when a joint barely moved.
pub fn describe(sel: &Selection, a: &Artefacts, data: &[Observation]) -> Vec<String> {
    let mut out = Vec::new();
    if sel.scale_unseen {
        out.push(
            "The overall scale is not seen: every length (links, probe, nest positions) can \
             grow in proportion without changing these data. Add a calibrated length \
             ([[length]] in the artefacts file), a sphere of known diameter, or \
             reference-instrument points."
                .to_string(),
        );
    }
    let motion = joint_motion_deg(data);
    // the base pose and other unknowns that only move the whole point set
    let mut rigid: Vec<String> = Vec::new();
    let mut rigid_by = String::new();
    let mut base_held = false;
    for h in &sel.held {
        let named = h.named_partners();
        let machine_partners: Vec<&(Unknown, Real)> =
            named.iter().filter(|(u, _)| !is_artefact(u)).collect();
        let name = short(&h.unknown, a);
        if named.is_empty() {
            let mut s = format!("{name} has no effect on these data (held at nominal)");
            if let Unknown::Machine(Param::Link(k, _)) = h.unknown {
                if let Some(m) = motion.get(k).filter(|m| **m < 1.0) {
                    s.push_str(&format!(
                        "; joint {} moves only {m:.2} deg in the data",
                        k + 1
                    ));
                }
            }
            out.push(s + ".");
            continue;
        }
        if machine_partners.is_empty()
            || (is_base(&h.unknown) && machine_partners.iter().all(|(u, _)| is_base(u)))
        {
            if is_base(&h.unknown) {
                base_held = true;
            } else {
                rigid.push(name);
            }
            if rigid_by.is_empty() {
                rigid_by = absorbers(&named, a);
            }
            continue;
        }
        let link_hint = match h.unknown {
            Unknown::Machine(Param::Link(k, _)) => motion
                .get(k)
                .filter(|m| **m < 1.0)
                .map(|m| format!(" (joint {} moves only {m:.2} deg in the data)", k + 1))
                .unwrap_or_default(),
            _ => String::new(),
        };
        if machine_partners.len() == 1 {
            let (p, k) = machine_partners[0];
            let sign = if *k >= 0.0 { "+" } else { "-" };
            let mut s = format!(
                "only {} {sign} {}{name} is seen ({name} held at nominal){link_hint}",
                short(p, a),
                coef_text(*k)
            );
            if is_twist_pair(&h.unknown, p) {
                s.push_str(": two parallel offsets along the same line");
            }
            out.push(s + ".");
        } else {
            let list: Vec<String> = machine_partners
                .iter()
                .map(|(p, k)| format!("{} ({k:+.4})", short(p, a)))
                .collect();
            let mut s = format!(
                "{name} cannot be told apart from a combination of {}: it is held at nominal \
                 and they absorb its effect{link_hint}",
                list.join(", ")
            );
            if sel.scale_unseen && named.len() > 4 {
                s.push_str(" (this is the overall scale, see above)");
            }
            out.push(s + ".");
        }
    }
    if !rigid.is_empty() {
        out.push(format!(
            "{} {} not seen: {} move every probed point together, which {} absorb{} (held at \
             nominal).",
            rigid.join(", "),
            if rigid.len() == 1 { "is" } else { "are" },
            if rigid.len() == 1 {
                "it would"
            } else {
                "they would"
            },
            if rigid_by.is_empty() {
                "the other unknowns".to_string()
            } else {
                rigid_by.clone()
            },
            if rigid_by.contains(" and ") || rigid_by.contains("centres") {
                ""
            } else {
                "s"
            }
        ));
    }
    if base_held {
        out.push(format!(
            "The arm's base pose is not seen (all or part of it): the data carry no absolute \
             frame, since {} {}; the base pose is kept as in the machine file.",
            if rigid_by.is_empty() {
                "nothing fixes it".to_string()
            } else {
                rigid_by
            },
            "can take up any placement"
        ));
    }
    out
}

/// Whether a held unknown and its one partner are `b_k` and `d_(k+1)` (or the reverse).
fn is_twist_pair(h: &Unknown, p: &Unknown) -> bool {
    match (h, p) {
        (
            Unknown::Machine(Param::Link(i, LinkParam::D)),
            Unknown::Machine(Param::Link(j, LinkParam::B)),
        )
        | (
            Unknown::Machine(Param::Link(j, LinkParam::B)),
            Unknown::Machine(Param::Link(i, LinkParam::D)),
        ) => *i == *j + 1,
        _ => false,
    }
}

/// Range of motion (max - min) of each joint over the data, deg.
pub fn joint_motion_deg(data: &[Observation]) -> Vec<Real> {
    let n = data.first().map_or(0, |o| o.joints_rad.len());
    (0..n)
        .map(|k| {
            let (lo, hi) = data
                .iter()
                .fold((Real::INFINITY, Real::NEG_INFINITY), |(lo, hi), o| {
                    let v = o.joints_rad.get(k).copied().unwrap_or(0.0);
                    (lo.min(v), hi.max(v))
                });
            rad_to_deg(hi - lo)
        })
        .collect()
}
