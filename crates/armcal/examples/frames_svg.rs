//! Draw an arm, its frames and its six perpendicularity errors as an SVG figure.
//!
//! ```text
//! cargo run -p armcal --example frames_svg -- machines/romer-infinite-2.0.toml docs/frames.svg
//! cargo run -p armcal --example frames_svg -- MACHINE.toml OUT.svg [t1 t2 t3 t4 t5 t6]
//! ```
//!
//! The joint angles (degrees, default 0 70 0 -60 0 45) must lie inside the machine's ranges.
//! Every frame comes from [`Chain::frames`]; the figure is an orthographic 3/4 view, to scale.
//! X_k and Y_k are drawn after joint k has turned (`Frames::rot_theta`, primed: X_k', Y_k'),
//! the frame that moves with link k: Y_k' is the axis the error `dalpha_k` tilts Z_(k+1) away
//! from, about X_k' = X_(k+1). Axes of different frames that coincide in the nominal arm
//! (Z4 = Y3', X6' = X7, ...) are drawn once, with all their names. The dashed arrows show
//! Z_(k+1) turned by a positive `dalpha_k`, exaggerated to 15 deg. Labels are placed greedily
//! where they cover the fewest lines and other labels. See `docs/conventions.md`.
//! The SVG is written by hand: no dependencies beyond armcal's own.

use armcal::conventions::{deg_to_rad, Real};
use armcal::kinematics::{Chain, Frames};
use armcal::machine::Machine;
use armcal_io::machine_toml::read_machine;
use nalgebra::Vector3;
use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

type V3 = Vector3<Real>;
/// One line of a label: text, font size (px), font weight, colour.
type Line = (String, Real, &'static str, &'static str);

/// Joint angles of the figure when none are given, degrees.
const DEFAULT_POSTURE_DEG: [Real; 6] = [0.0, 70.0, 0.0, -60.0, 0.0, 45.0];
/// View: azimuth and elevation of the viewer, degrees (the viewer is on the -Y side for 0).
const VIEW_AZ_DEG: Real = -25.0;
const VIEW_EL_DEG: Real = 28.0;
/// Axis arrow lengths, mm.
const Z_LEN_MM: Real = 250.0;
const XY_LEN_MM: Real = 105.0;
/// Exaggerated tilt of the dashed "positive dalpha_k" arrows, degrees.
const GHOST_DEG: Real = 15.0;

const W: Real = 1400.0;
const H: Real = 1140.0;
/// The drawing area (the arm), px.
const AREA: Rect = Rect {
    x0: 20.0,
    y0: 78.0,
    x1: 1380.0,
    y1: 760.0,
};

const FONT: &str = "DejaVu Sans, Helvetica, Arial, sans-serif";
const C_LINK: &str = "#5b6370";
const C_Z: &str = "#1f5fbf";
const C_X: &str = "#c0392b";
const C_Y: &str = "#1e8449";
const C_ERR: &str = "#8e44ad";
const C_TEXT: &str = "#1b1f24";
const C_MUTED: &str = "#5d6d7e";
const JOINT_NAMES: [&str; 6] = [
    "base swivel",
    "shoulder hinge",
    "arm-1 swivel",
    "elbow hinge",
    "arm-2 swivel",
    "wrist hinge",
];
/// The paper's section that measures dalpha_k (k = 1..6).
const SECTIONS: [&str; 6] = ["3.6", "3.5", "3.4", "3.3", "3.2", "3.1"];
/// What the section does.
const METHODS: [&str; 6] = [
    "sweep joint 2, joint 1 at 0 / 180 deg; angle of the plane normals (= 2 |da1|)",
    "all joints 0, then joints 1 and 5 at 180 deg; Eq. 6",
    "sweep joint 4, joint 3 at 0 / 180 deg; angle of the plane normals (= 2 |da3|)",
    "(0, 90, 0, 0, 0, 0), then joints 3 and 5 at 180 deg; Eq. 5",
    "sweep joint 6, joint 5 at 0 / 180 deg; angle of the plane normals (= 2 |da5|)",
    "joints 5, 6 at 0, then joint 5 at 180 deg; Eq. 4",
];

#[derive(Debug, Clone, Copy, PartialEq)]
struct P2 {
    x: Real,
    y: Real,
}

impl P2 {
    fn new(x: Real, y: Real) -> Self {
        P2 { x, y }
    }
    fn add(self, o: P2) -> P2 {
        P2::new(self.x + o.x, self.y + o.y)
    }
    fn sub(self, o: P2) -> P2 {
        P2::new(self.x - o.x, self.y - o.y)
    }
    fn mul(self, s: Real) -> P2 {
        P2::new(self.x * s, self.y * s)
    }
    fn norm(self) -> Real {
        self.x.hypot(self.y)
    }
    fn unit(self) -> P2 {
        let n = self.norm();
        if n < 1e-12 {
            P2::new(1.0, 0.0)
        } else {
            self.mul(1.0 / n)
        }
    }
    fn rot(self, deg: Real) -> P2 {
        let (s, c) = deg_to_rad(deg).sin_cos();
        P2::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    x0: Real,
    y0: Real,
    x1: Real,
    y1: Real,
}

impl Rect {
    fn around(c: P2, w: Real, h: Real) -> Rect {
        Rect {
            x0: c.x - w / 2.0,
            y0: c.y - h / 2.0,
            x1: c.x + w / 2.0,
            y1: c.y + h / 2.0,
        }
    }
    fn w(&self) -> Real {
        self.x1 - self.x0
    }
    fn h(&self) -> Real {
        self.y1 - self.y0
    }
    fn center(&self) -> P2 {
        P2::new((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)
    }
    fn overlap(&self, o: &Rect) -> Real {
        let w = self.x1.min(o.x1) - self.x0.max(o.x0);
        let h = self.y1.min(o.y1) - self.y0.max(o.y0);
        if w > 0.0 && h > 0.0 {
            w * h
        } else {
            0.0
        }
    }
    fn contains(&self, p: P2) -> bool {
        p.x >= self.x0 && p.x <= self.x1 && p.y >= self.y0 && p.y <= self.y1
    }
    fn inside(&self, o: &Rect) -> bool {
        self.x0 >= o.x0 && self.x1 <= o.x1 && self.y0 >= o.y0 && self.y1 <= o.y1
    }
    fn grow(&self, m: Real) -> Rect {
        Rect {
            x0: self.x0 - m,
            y0: self.y0 - m,
            x1: self.x1 + m,
            y1: self.y1 + m,
        }
    }
    /// The point of the border closest to `p` (for leader lines).
    fn nearest(&self, p: P2) -> P2 {
        P2::new(p.x.clamp(self.x0, self.x1), p.y.clamp(self.y0, self.y1))
    }
}

/// Orthographic projection: screen right `u`, screen up `v`, towards the viewer `c`.
struct View {
    u: V3,
    v: V3,
    scale: Real,
    ox: Real,
    oy: Real,
}

impl View {
    fn new(az_deg: Real, el_deg: Real) -> Self {
        let (sa, ca) = deg_to_rad(az_deg).sin_cos();
        let (se, ce) = deg_to_rad(el_deg).sin_cos();
        let c = V3::new(ce * sa, -ce * ca, se);
        let u = V3::new(ca, sa, 0.0);
        let v = c.cross(&u);
        View {
            u,
            v,
            scale: 1.0,
            ox: 0.0,
            oy: 0.0,
        }
    }
    /// Scale and shift so that `pts` fill `area` less `margin` px on every side.
    fn fit(&mut self, pts: &[V3], area: Rect, margin: Rect) {
        let (mut x0, mut x1, mut y0, mut y1) = (Real::MAX, Real::MIN, Real::MAX, Real::MIN);
        for p in pts {
            let (x, y) = (p.dot(&self.u), -p.dot(&self.v));
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let aw = area.w() - margin.x0 - margin.x1;
        let ah = area.h() - margin.y0 - margin.y1;
        self.scale = (aw / (x1 - x0)).min(ah / (y1 - y0));
        self.ox = area.x0 + margin.x0 + (aw - self.scale * (x1 - x0)) / 2.0 - self.scale * x0;
        self.oy = area.y0 + margin.y0 + (ah - self.scale * (y1 - y0)) / 2.0 - self.scale * y0;
    }
    fn pt(&self, p: &V3) -> P2 {
        P2::new(
            self.ox + self.scale * p.dot(&self.u),
            self.oy - self.scale * p.dot(&self.v),
        )
    }
}

/// Greedy label placement: each label goes where it covers the fewest lines and labels.
struct Placer {
    boxes: Vec<Rect>,
    segs: Vec<(P2, P2)>,
    bounds: Rect,
}

impl Placer {
    fn hits(&self, r: &Rect) -> Real {
        // lines are registered by their centre line; links are 11 px wide
        let r = r.grow(8.0);
        let mut n = 0.0;
        for (a, b) in &self.segs {
            let len = b.sub(*a).norm();
            let steps = (len / 3.0).ceil().max(1.0) as usize;
            let inside = (0..=steps)
                .filter(|i| r.contains(a.add(b.sub(*a).mul(*i as Real / steps as Real))))
                .count();
            n += inside as Real * 3.0;
        }
        n
    }
    fn cost(&self, r: &Rect) -> Real {
        let mut c = 0.0;
        if !r.inside(&self.bounds) {
            c += 1e6;
        }
        for b in &self.boxes {
            c += 2000.0 * b.grow(3.0).overlap(r) / (r.w() * r.h()).min(b.w() * b.h());
        }
        c + 20.0 * self.hits(r)
    }
    /// The middle of the widest angular gap between the lines that meet at `p`.
    fn free_direction(&self, p: P2) -> P2 {
        let mut angles: Vec<Real> = Vec::new();
        for (a, b) in &self.segs {
            for (u, v) in [(a, b), (b, a)] {
                if u.sub(p).norm() < 1.0 && v.sub(p).norm() > 1.0 {
                    let d = v.sub(p);
                    angles.push(d.y.atan2(d.x));
                }
            }
        }
        if angles.is_empty() {
            return P2::new(-1.0, 0.6);
        }
        angles.sort_by(Real::total_cmp);
        let mut best = (0.0, 0.0);
        for i in 0..angles.len() {
            let a = angles[i];
            let b = if i + 1 < angles.len() {
                angles[i + 1]
            } else {
                angles[0] + std::f64::consts::TAU
            };
            if b - a > best.0 {
                best = (b - a, 0.5 * (a + b));
            }
        }
        P2::new(best.1.cos(), best.1.sin())
    }
    /// Place a `w` x `h` box near `anchor`, preferably in direction `pref`, its nearest edge
    /// at one of `dists` px.
    fn place(&mut self, anchor: P2, pref: P2, w: Real, h: Real, dists: &[Real]) -> Rect {
        self.place_with(anchor, pref, w, h, dists, false)
    }
    /// Like [`Placer::place`]; with `leader`, the box is joined to `anchor` by a line, which
    /// should be short and cross nothing.
    fn place_with(
        &mut self,
        anchor: P2,
        pref: P2,
        w: Real,
        h: Real,
        dists: &[Real],
        leader: bool,
    ) -> Rect {
        let pref = pref.unit();
        let mut best = (Real::MAX, Rect::around(anchor, w, h));
        for (di, d) in dists.iter().enumerate() {
            for off in [
                0.0, 20.0, -20.0, 40.0, -40.0, 65.0, -65.0, 90.0, -90.0, 120.0, -120.0, 150.0,
                -150.0, 180.0,
            ] {
                let dir = pref.rot(off);
                let half = dir.x.abs() * w / 2.0 + dir.y.abs() * h / 2.0;
                let r = Rect::around(anchor.add(dir.mul(d + half)), w, h);
                let mut c = self.cost(&r) + 0.12 * Real::abs(off) + 6.0 * di as Real;
                if leader {
                    let end = r.grow(3.0).nearest(anchor);
                    c += 0.8 * end.sub(anchor).norm() + self.leader_cost(anchor, end);
                }
                if c < best.0 {
                    best = (c, r);
                }
            }
        }
        self.boxes.push(best.1);
        best.1
    }
    /// How badly a leader line from `a` to `b` crosses labels and lines.
    fn leader_cost(&self, a: P2, b: P2) -> Real {
        let len = b.sub(a).norm();
        let steps = (len / 3.0).ceil().max(1.0) as usize;
        let mut c = 0.0;
        for i in 1..steps {
            let p = a.add(b.sub(a).mul(i as Real / steps as Real));
            if self.boxes.iter().any(|r| r.grow(2.0).contains(p)) {
                c += 40.0;
            }
        }
        for (p, q) in &self.segs {
            if crosses(a, b, *p, *q) {
                c += 60.0;
            }
        }
        c
    }
}

/// Whether segments ab and pq cross (properly, away from their ends).
fn crosses(a: P2, b: P2, p: P2, q: P2) -> bool {
    let cross = |o: P2, u: P2, v: P2| (u.x - o.x) * (v.y - o.y) - (u.y - o.y) * (v.x - o.x);
    let d1 = cross(p, q, a);
    let d2 = cross(p, q, b);
    let d3 = cross(a, b, p);
    let d4 = cross(a, b, q);
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// The SVG document being written.
struct Svg {
    out: String,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Text with `_x` or `_{xyz}` written as subscripts (for the formulas of the legend).
fn rich(s: &str, size: Real) -> String {
    let shift = 0.28 * size;
    let mut out = String::new();
    let mut run = String::new();
    // whether the text after a subscript must go back up to the baseline
    let mut lowered = false;
    let flush = |out: &mut String, run: &mut String, lowered: &mut bool| {
        if run.is_empty() {
            return;
        }
        if *lowered {
            let _ = write!(out, "<tspan dy=\"{:.1}\">{}</tspan>", -shift, esc(run));
            *lowered = false;
        } else {
            out.push_str(&esc(run));
        }
        run.clear();
    };
    let mut chars = s.chars().peekable();
    while let Some(ch) = chars.next() {
        if ch != '_' {
            run.push(ch);
            continue;
        }
        let mut sub = String::new();
        if chars.peek() == Some(&'{') {
            chars.next();
            for c in chars.by_ref() {
                if c == '}' {
                    break;
                }
                sub.push(c);
            }
        } else if let Some(c) = chars.next() {
            sub.push(c);
        }
        flush(&mut out, &mut run, &mut lowered);
        // a subscript right after a subscript stays down
        let dy = if lowered { 0.0 } else { shift };
        let _ = write!(
            out,
            "<tspan dy=\"{dy:.1}\" font-size=\"{:.1}\">{}</tspan>",
            0.72 * size,
            esc(&sub)
        );
        lowered = true;
    }
    flush(&mut out, &mut run, &mut lowered);
    out
}

impl Svg {
    fn new() -> Self {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" \
             viewBox=\"0 0 {W} {H}\" font-family=\"{FONT}\">"
        );
        let _ = writeln!(
            out,
            "<rect x=\"0\" y=\"0\" width=\"{W}\" height=\"{H}\" fill=\"#ffffff\"/>"
        );
        Svg { out }
    }
    fn raw(&mut self, s: &str) {
        self.out.push_str(s);
        self.out.push('\n');
    }
    fn line(&mut self, a: P2, b: P2, stroke: &str, width: Real, extra: &str) {
        let _ = writeln!(
            self.out,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{stroke}\" \
             stroke-width=\"{width}\" stroke-linecap=\"round\" {extra}/>",
            a.x, a.y, b.x, b.y
        );
    }
    fn polyline(&mut self, pts: &[P2], stroke: &str, width: Real, extra: &str) {
        let p: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.1},{:.1}", p.x, p.y))
            .collect();
        let _ = writeln!(
            self.out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{stroke}\" stroke-width=\"{width}\" \
             stroke-linecap=\"round\" stroke-linejoin=\"round\" {extra}/>",
            p.join(" ")
        );
    }
    fn polygon(&mut self, pts: &[P2], fill: &str, stroke: &str, width: Real) {
        let p: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.1},{:.1}", p.x, p.y))
            .collect();
        let _ = writeln!(
            self.out,
            "<polygon points=\"{}\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"{width}\" \
             stroke-linejoin=\"round\"/>",
            p.join(" ")
        );
    }
    fn circle(&mut self, c: P2, r: Real, fill: &str, stroke: &str, width: Real) {
        let _ = writeln!(
            self.out,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{r:.1}\" fill=\"{fill}\" stroke=\"{stroke}\" \
             stroke-width=\"{width}\"/>",
            c.x, c.y
        );
    }
    /// An arrow from `a` to `b` with a head `head` px long.
    fn arrow(&mut self, a: P2, b: P2, color: &str, width: Real, head: Real, extra: &str) {
        let d = b.sub(a);
        let len = d.norm();
        if len < 1e-6 {
            return;
        }
        let t = d.mul(1.0 / len);
        let n = P2::new(-t.y, t.x);
        let head = head.min(0.6 * len);
        let base = b.sub(t.mul(head));
        self.line(a, base.add(t.mul(0.5)), color, width, extra);
        let hw = 0.42 * head;
        self.polygon(
            &[b, base.add(n.mul(hw)), base.sub(n.mul(hw))],
            color,
            color,
            0.8,
        );
    }
    /// Lines of text with the top-left corner of their box at `r`; a white halo keeps them
    /// readable over lines.
    fn text_box(&mut self, r: &Rect, lines: &[Line], anchor: &str) {
        let mut y = r.y0;
        for (s, size, weight, color) in lines {
            y += size * 1.0;
            let x = match anchor {
                "middle" => r.center().x,
                "end" => r.x1,
                _ => r.x0,
            };
            let _ = writeln!(
                self.out,
                "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{size}\" font-weight=\"{weight}\" \
                 fill=\"{color}\" text-anchor=\"{anchor}\" stroke=\"#ffffff\" stroke-width=\"3.5\" \
                 stroke-linejoin=\"round\" paint-order=\"stroke\">{}</text>",
                esc(s)
            );
            y += size * 0.25;
        }
    }
    fn text(&mut self, p: P2, s: &str, size: Real, weight: &str, color: &str, anchor: &str) {
        let _ = writeln!(
            self.out,
            "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{size}\" font-weight=\"{weight}\" \
             fill=\"{color}\" text-anchor=\"{anchor}\" xml:space=\"preserve\">{}</text>",
            p.x,
            p.y,
            rich(s, size)
        );
    }
    /// Like [`Svg::text`], without subscripts.
    fn plain(&mut self, p: P2, s: &str, size: Real, weight: &str, color: &str, anchor: &str) {
        let _ = writeln!(
            self.out,
            "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{size}\" font-weight=\"{weight}\" \
             fill=\"{color}\" text-anchor=\"{anchor}\">{}</text>",
            p.x,
            p.y,
            esc(s)
        );
    }
    fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// Approximate width of a line of text, px (DejaVu Sans averages about 0.5 em a character).
fn text_w(s: &str, size: Real, bold: bool) -> Real {
    s.chars().count() as Real * size * if bold { 0.6 } else { 0.55 }
}

/// The box size of some lines of text.
fn lines_size(lines: &[Line]) -> (Real, Real) {
    let w = lines
        .iter()
        .map(|(s, size, weight, _)| text_w(s, *size, *weight == "bold"))
        .fold(0.0, Real::max);
    let h = lines
        .iter()
        .map(|(_, size, _, _)| size * 1.25)
        .sum::<Real>();
    (w, h)
}

/// One axis arrow of the figure: possibly several frames' axes that coincide.
struct Axis {
    origin: V3,
    dir: V3,
    /// 'Z', 'X' or 'Y' of the first (most important) name.
    kind: char,
    names: Vec<String>,
    /// The joint whose axis this is (1..6), if it is a joint axis Z_k, k <= 6.
    joint: Option<usize>,
}

fn collect_axes(f: &Frames) -> Vec<Axis> {
    // Z first, so that a joint axis keeps its colour and length when a Y coincides with it
    let mut raw: Vec<(V3, V3, char, usize)> = Vec::new();
    for k in 0..7 {
        let r = if k < 6 { f.rot_theta[k] } else { f.rot[6] };
        raw.push((f.origin[k], r.column(2).into_owned(), 'Z', k + 1));
    }
    for k in 0..7 {
        let r = if k < 6 { f.rot_theta[k] } else { f.rot[6] };
        raw.push((f.origin[k], r.column(0).into_owned(), 'X', k + 1));
        raw.push((f.origin[k], r.column(1).into_owned(), 'Y', k + 1));
    }
    let mut axes: Vec<Axis> = Vec::new();
    for (o, d, kind, k) in raw {
        // X and Y of frames 1..6 are drawn turned by their joint: primed
        let name = if kind != 'Z' && k <= 6 {
            format!("{kind}{k}′")
        } else {
            format!("{kind}{k}")
        };
        if let Some(a) = axes
            .iter_mut()
            .find(|a| (a.origin - o).norm() < 1e-6 && a.dir.dot(&d) > 1.0 - 1e-9)
        {
            a.names.push(name);
        } else {
            axes.push(Axis {
                origin: o,
                dir: d,
                kind,
                names: vec![name],
                joint: (kind == 'Z' && k <= 6).then_some(k),
            });
        }
    }
    axes
}

fn axis_len(a: &Axis) -> Real {
    if a.kind == 'Z' {
        Z_LEN_MM
    } else {
        XY_LEN_MM
    }
}

/// Z_(k+1) turned about X_(k+1) by `deg` (a positive dalpha_k, exaggerated).
fn tilted(f: &Frames, k: usize, deg: Real) -> V3 {
    // frame k+1 as link k places it (before joint k+1 turns): X_(k+1) = X_k turned
    let r = f.rot[k + 1];
    let z = r.column(2).into_owned();
    let x = r.column(0).into_owned();
    let (s, c) = deg_to_rad(deg).sin_cos();
    z * c + x.cross(&z) * s
}

fn fmt_mm(v: Real) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn draw(m: &Machine, q_deg: &[Real; 6], machine_file: &str) -> String {
    let chain = Chain::new(m);
    let f = chain.frames(&q_deg.map(deg_to_rad));
    let axes = collect_axes(&f);

    // the polyline of every link: origin_k, + d Z, + b Y, + a X (the order of L_k)
    let mut link_pts: Vec<Vec<V3>> = Vec::new();
    let mut link_parts: Vec<(V3, V3, String)> = Vec::new();
    for (k, l) in m.links().iter().enumerate() {
        let r = f.rot_theta[k];
        let mut p = f.origin[k];
        let mut pts = vec![p];
        for (i, (v, name)) in [(l.d_mm, "d"), (l.b_mm, "b"), (l.a_mm, "a")]
            .iter()
            .enumerate()
        {
            if *v != 0.0 {
                let col = [2, 1, 0][i];
                let q = p + r.column(col) * *v;
                link_parts.push((p, q, format!("{name}{} = {} mm", k + 1, fmt_mm(*v))));
                p = q;
                pts.push(p);
            }
        }
        link_pts.push(pts);
    }
    let tip = f.tip;
    let t = m.probe().tip_mm;

    // base plate: a disc of radius 130 mm about Z1 at the base origin
    let r1 = f.rot[0];
    let plate: Vec<V3> = (0..48)
        .map(|i| {
            let a = i as Real / 48.0 * std::f64::consts::TAU;
            f.origin[0] + (r1.column(0) * a.cos() + r1.column(1) * a.sin()) * 130.0
        })
        .collect();

    // fit the view to everything that is drawn
    let mut view = View::new(VIEW_AZ_DEG, VIEW_EL_DEG);
    let mut pts: Vec<V3> = plate.clone();
    pts.push(tip);
    for a in &axes {
        pts.push(a.origin + a.dir * axis_len(a));
    }
    for k in 0..6 {
        pts.push(f.origin[k + 1] + tilted(&f, k, GHOST_DEG) * Z_LEN_MM);
    }
    for l in &link_pts {
        pts.extend(l.iter().copied());
    }
    view.fit(
        &pts,
        AREA,
        Rect {
            x0: 130.0,
            y0: 30.0,
            x1: 200.0,
            y1: 45.0,
        },
    );
    let px = |p: &V3| view.pt(p);

    let mut svg = Svg::new();
    let mut placer = Placer {
        boxes: Vec::new(),
        segs: Vec::new(),
        bounds: AREA,
    };

    // title
    svg.plain(
        P2::new(24.0, 38.0),
        &format!("armcal frames and perpendicularity errors: {}", m.name()),
        22.0,
        "bold",
        C_TEXT,
        "start",
    );
    svg.plain(
        P2::new(24.0, 62.0),
        &format!(
            "{machine_file} at θ = ({}) deg; orthographic 3/4 view, to scale; drawn by \
             crates/armcal/examples/frames_svg.rs from Chain::frames",
            q_deg.map(fmt_mm).join(", ")
        ),
        13.5,
        "normal",
        C_MUTED,
        "start",
    );
    placer.boxes.push(Rect {
        x0: 0.0,
        y0: 0.0,
        x1: W,
        y1: 70.0,
    });

    // base plate and links
    let plate_px: Vec<P2> = plate.iter().map(px).collect();
    svg.polygon(&plate_px, "#e8ebef", "#aab2bd", 1.5);
    for l in &link_pts {
        let p: Vec<P2> = l.iter().map(px).collect();
        svg.polyline(&p, C_LINK, 11.0, "opacity=\"0.85\"");
        for w in p.windows(2) {
            placer.segs.push((w[0], w[1]));
        }
    }
    // the probe stylus
    let wrist = px(&f.origin[6]);
    let tip_px = px(&tip);
    svg.line(wrist, tip_px, "#7f8c8d", 6.0, "");
    placer.segs.push((wrist, tip_px));

    // ghost arrows (positive dalpha_k, exaggerated) and arcs, under the real axes
    let mut arcs: Vec<(usize, P2, P2)> = Vec::new();
    for k in 0..6 {
        let o = f.origin[k + 1];
        let r = f.rot[k + 1];
        let z = r.column(2).into_owned();
        let g = tilted(&f, k, GHOST_DEG);
        svg.arrow(
            px(&o),
            px(&(o + g * Z_LEN_MM)),
            C_ERR,
            1.6,
            9.0,
            "stroke-dasharray=\"5 4\"",
        );
        placer.segs.push((px(&o), px(&(o + g * Z_LEN_MM))));
        let rad = 0.72 * Z_LEN_MM;
        let arc: Vec<P2> = (0..=12)
            .map(|i| {
                let a = deg_to_rad(GHOST_DEG * i as Real / 12.0);
                let x = r.column(0).into_owned();
                px(&(o + (z * a.cos() + x.cross(&z) * a.sin()) * rad))
            })
            .collect();
        svg.polyline(&arc, C_ERR, 2.2, "");
        arcs.push((k + 1, arc[6], px(&o)));
    }

    // axes: X and Y first, then the joint axes on top
    let mut order: Vec<&Axis> = axes.iter().filter(|a| a.kind != 'Z').collect();
    order.extend(axes.iter().filter(|a| a.kind == 'Z'));
    for a in &order {
        let (color, width, head) = match a.kind {
            'Z' => (C_Z, 3.0, 14.0),
            'X' => (C_X, 1.8, 9.0),
            _ => (C_Y, 1.8, 9.0),
        };
        let b = px(&(a.origin + a.dir * axis_len(a)));
        svg.arrow(px(&a.origin), b, color, width, head, "");
        placer.segs.push((px(&a.origin), b));
    }

    // joints: a disc at every distinct frame origin; the tip ball
    let mut origins: Vec<(V3, Vec<usize>)> = Vec::new();
    for k in 0..7 {
        if let Some(g) = origins
            .iter_mut()
            .find(|(o, _)| (o - f.origin[k]).norm() < 1e-6)
        {
            g.1.push(k + 1);
        } else {
            origins.push((f.origin[k], vec![k + 1]));
        }
    }
    for (o, _) in &origins {
        svg.circle(px(o), 7.0, "#ffffff", "#2c3e50", 2.5);
    }
    let ball_r = (0.5 * m.probe().ball_diameter_mm * view.scale).max(6.0);
    svg.circle(tip_px, ball_r, "#e67e22", "#a04000", 1.5);

    // block the joint discs and the ball for labels
    for (o, _) in &origins {
        placer.boxes.push(Rect::around(px(o), 24.0, 24.0));
    }
    placer
        .boxes
        .push(Rect::around(tip_px, 2.0 * ball_r + 4.0, 2.0 * ball_r + 4.0));

    let mut labels: Vec<(Rect, Vec<Line>, &str)> = Vec::new();
    let mut leaders: Vec<(P2, P2, &str)> = Vec::new();

    // frame-origin labels
    for (o, ks) in &origins {
        let s = if ks.len() == 1 {
            format!("frame {}", ks[0])
        } else {
            let v: Vec<String> = ks.iter().map(|k| k.to_string()).collect();
            format!("frames {}", v.join(", "))
        };
        let lines = vec![(s, 12.0, "bold", C_TEXT)];
        let (w, h) = lines_size(&lines);
        let pref = placer.free_direction(px(o));
        let r = placer.place(px(o), pref, w, h, &[8.0, 16.0, 28.0]);
        labels.push((r, lines, "start"));
    }

    // joint-axis labels, then X / Y labels
    for a in &order.iter().rev().copied().collect::<Vec<_>>() {
        let o = px(&a.origin);
        let b = px(&(a.origin + a.dir * axis_len(a)));
        let name = a.names.join(" = ");
        let mut lines: Vec<Line> = Vec::new();
        match a.kind {
            'Z' => {
                lines.push((name, 15.0, "bold", C_Z));
                if let Some(j) = a.joint {
                    lines.push((
                        format!("joint {j}: {}", JOINT_NAMES[j - 1]),
                        12.0,
                        "normal",
                        C_Z,
                    ));
                } else {
                    lines.push(("probe axis".into(), 12.0, "normal", C_Z));
                }
            }
            'X' => lines.push((name, 12.0, "normal", C_X)),
            _ => lines.push((name, 12.0, "normal", C_Y)),
        }
        let (w, h) = lines_size(&lines);
        let r = placer.place(b, b.sub(o), w, h, &[4.0, 12.0, 24.0, 40.0]);
        labels.push((r, lines, "start"));
    }

    // labels of the link parts (d, b, a) long enough to carry them; short ones come last
    let mut short_parts = Vec::new();
    for (p, q, s) in &link_parts {
        let (a, b) = (px(p), px(q));
        let mid = a.add(b).mul(0.5);
        // prefer the side above the link
        let n = P2::new(-(b.y - a.y), b.x - a.x);
        let n = if n.y > 0.0 { n.mul(-1.0) } else { n };
        let lines = vec![(s.clone(), 12.0, "normal", C_MUTED)];
        let (w, h) = lines_size(&lines);
        if b.sub(a).norm() > w {
            let r = placer.place(mid, n, w, h, &[8.0, 16.0, 30.0]);
            labels.push((r, lines, "start"));
        } else {
            short_parts.push((mid, n, lines));
        }
    }

    // error callouts, with leader lines to the arcs
    for (k, mid, _o) in &arcs {
        let minus = if m.links()[k - 1].alpha_rad > 0.0 {
            "−"
        } else {
            ""
        };
        let lines = vec![
            (
                format!("da{k} (Z{} vs {minus}Y{k}′)", k + 1),
                14.0,
                "bold",
                C_ERR,
            ),
            (
                format!(
                    "joints {k}-{}, about X{k}′ = X{}, §{}",
                    if *k < 6 {
                        (k + 1).to_string()
                    } else {
                        "probe".into()
                    },
                    k + 1,
                    SECTIONS[k - 1]
                ),
                11.5,
                "normal",
                C_ERR,
            ),
        ];
        let (w, h) = lines_size(&lines);
        let away = mid.sub(px(&f.origin[0])).unit().add(P2::new(0.0, -0.3));
        let r = placer.place_with(*mid, away, w, h, &[20.0, 35.0, 55.0, 80.0, 110.0], true);
        leaders.push((*mid, r.grow(3.0).nearest(*mid), C_ERR));
        placer.segs.push((*mid, r.grow(3.0).nearest(*mid)));
        labels.push((r, lines, "start"));
    }

    // the labels of short link parts (offsets), with leaders, now that the rest is placed
    for (mid, n, lines) in short_parts {
        let (w, h) = lines_size(&lines);
        let r = placer.place_with(mid, n, w, h, &[10.0, 22.0, 36.0, 54.0], true);
        let end = r.grow(3.0).nearest(mid);
        leaders.push((mid, end, C_MUTED));
        placer.segs.push((mid, end));
        labels.push((r, lines, "start"));
    }
    // the probe
    let lines = vec![
        ("probe-ball centre p".to_string(), 12.0, "bold", "#a04000"),
        (
            format!(
                "[{}, {}, {}] mm in frame 7",
                fmt_mm(t[0]),
                fmt_mm(t[1]),
                fmt_mm(t[2])
            ),
            12.0,
            "normal",
            "#a04000",
        ),
    ];
    let (w, h) = lines_size(&lines);
    let r = placer.place_with(
        tip_px,
        tip_px.sub(wrist),
        w,
        h,
        &[ball_r + 4.0, ball_r + 16.0, ball_r + 32.0, ball_r + 50.0],
        true,
    );
    let end = r.grow(3.0).nearest(tip_px);
    if end.sub(tip_px).norm() > ball_r + 8.0 {
        leaders.push((
            tip_px.add(end.sub(tip_px).unit().mul(ball_r)),
            end,
            "#a04000",
        ));
    }
    labels.push((r, lines, "start"));

    for (a, b, c) in &leaders {
        svg.line(*a, *b, c, 1.0, "");
        svg.circle(*a, 2.5, c, c, 0.5);
    }
    for (r, lines, anchor) in &labels {
        svg.text_box(r, lines, anchor);
    }

    // scale bar
    let target = 150.0 / view.scale;
    let bar_mm = [50.0, 100.0, 200.0, 250.0, 500.0, 1000.0]
        .into_iter()
        .min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs()))
        .unwrap_or(100.0);
    let bar_px = bar_mm * view.scale;
    let p0 = P2::new(AREA.x0 + 24.0, AREA.y1 - 16.0);
    let p1 = p0.add(P2::new(bar_px, 0.0));
    svg.line(p0, p1, C_TEXT, 3.0, "");
    for x in [p0, p1, p0.add(P2::new(bar_px / 2.0, 0.0))] {
        svg.line(
            x.add(P2::new(0.0, -6.0)),
            x.add(P2::new(0.0, 6.0)),
            C_TEXT,
            1.5,
            "",
        );
    }
    svg.plain(
        p0.add(P2::new(0.0, -14.0)),
        &format!(
            "{} mm (true length in planes facing the viewer)",
            fmt_mm(bar_mm)
        ),
        12.0,
        "normal",
        C_TEXT,
        "start",
    );

    legend(&mut svg, m);
    svg.finish()
}

/// The bottom panel: formulas, units, the error table, the colour key, the sign of dalpha_k.
fn legend(svg: &mut Svg, m: &Machine) {
    let top = AREA.y1 + 8.0;
    svg.raw(&format!(
        "<rect x=\"14\" y=\"{top}\" width=\"{}\" height=\"{}\" rx=\"8\" fill=\"#f7f8fa\" \
         stroke=\"#d5dae1\"/>",
        W - 28.0,
        H - top - 14.0
    ));
    let x = 34.0;
    let mut y = top + 30.0;
    svg.plain(
        P2::new(x, y),
        "Conventions (crates/armcal/src/conventions.rs, docs/conventions.md)",
        15.0,
        "bold",
        C_TEXT,
        "start",
    );
    // the legend's formula lines: (gap above, text, font size)
    let legend = [
        (27.0, "L_k = RotZ(θ_k + θ0_k) · TransZ(d_k) · TransY(b_k) · TransX(a_k) · RotX(α_k + Δα_k)    (frame k → frame k+1)", 15.0),
        (25.0, "P = T_{base} · L_1 · L_2 · … · L_6 · [p; 1]    (the paper's Eq. 1, 3, 7; p = probe-ball centre in frame 7)", 15.0),
        (23.0, "Joint k turns about Z_k through the origin of frame k.   T_{base}: R = RotZ(rz) · RotY(ry) · RotX(rx), then the translation.", 13.0),
        (20.0, "Units: mm; angles in rad inside the library, deg in machine files, CSV files and the CLI, arcsec in reports.   Δα_k = dalpha_k = da_k.", 13.0),
    ];
    for (gap, text, size) in legend {
        y += gap;
        svg.text(P2::new(x, y), text, size, "normal", C_TEXT, "start");
    }

    // the error table
    y += 30.0;
    let cols = [x, x + 58.0, x + 126.0, x + 222.0, x + 312.0];
    let head = [
        "error",
        "joints",
        "tilt",
        "about",
        "measured by (paper section; armcal's plan)",
    ];
    for (c, h) in cols.iter().zip(head) {
        svg.plain(P2::new(*c, y), h, 12.5, "bold", C_TEXT, "start");
    }
    svg.line(
        P2::new(x, y + 5.0),
        P2::new(x + 800.0, y + 5.0),
        "#c3cad3",
        1.0,
        "",
    );
    for k in 1..=6 {
        y += 19.0;
        let twist = m.links()[k - 1].alpha_rad.to_degrees();
        let from = if (twist + 90.0).abs() < 1e-9 {
            format!("Z{} vs Y{k}′", k + 1)
        } else if (twist - 90.0).abs() < 1e-9 {
            format!("Z{} vs −Y{k}′", k + 1)
        } else {
            format!("Z{} (α{k} = {}°)", k + 1, fmt_mm(twist))
        };
        let cells = [
            format!("da{k}"),
            if k < 6 {
                format!("{k} - {}", k + 1)
            } else {
                "6 - probe".into()
            },
            from,
            format!("X{} = X{k}′", k + 1),
            format!("§{}: {}", SECTIONS[k - 1], METHODS[k - 1]),
        ];
        for (i, (c, s)) in cols.iter().zip(cells).enumerate() {
            let color = if i == 0 { C_ERR } else { C_TEXT };
            let weight = if i == 0 { "bold" } else { "normal" };
            svg.plain(P2::new(*c, y), &s, 12.5, weight, color, "start");
        }
    }

    // colour key, two rows
    let rows: [&[(&str, &str, &str)]; 2] = [
        &[
            (C_Z, "solid", "Z_k: axis of joint k (Z_7: the probe axis)"),
            (C_X, "solid", "X_k′"),
            (
                C_Y,
                "solid",
                "Y_k′      (′: frame k turned by joint k, as it moves with link k)",
            ),
        ],
        &[
            (
                C_ERR,
                "dash",
                "Z_{k+1} turned by a positive Δα_k (drawn as 15°)",
            ),
            (
                C_LINK,
                "link",
                "link k: d_k along Z_k, b_k along Y_k′, a_k along X_k′",
            ),
        ],
    ];
    y += 30.0;
    for row in rows {
        let mut kx = x;
        for (c, style, s) in row {
            let a = P2::new(kx, y - 4.0);
            let b = P2::new(kx + 30.0, y - 4.0);
            match *style {
                "dash" => svg.arrow(a, b, c, 1.6, 8.0, "stroke-dasharray=\"5 4\""),
                "link" => svg.line(a, b, c, 8.0, ""),
                _ => svg.arrow(a, b, c, 2.2, 9.0, ""),
            }
            svg.text(P2::new(kx + 38.0, y), s, 12.5, "normal", C_TEXT, "start");
            kx += 70.0 + text_w(s, 12.5, false) * 0.85;
        }
        y += 22.0;
    }

    sign_inset(svg, top);
}

/// The sign of dalpha_k in the YZ plane of frame k (after joint k turns), alpha_k = -90 deg.
fn sign_inset(svg: &mut Svg, top: Real) {
    let bx = 1004.0;
    svg.raw(&format!(
        "<rect x=\"{bx}\" y=\"{}\" width=\"{}\" height=\"{}\" rx=\"6\" fill=\"#ffffff\" \
         stroke=\"#d5dae1\"/>",
        top + 12.0,
        W - 28.0 - bx,
        H - top - 40.0
    ));
    let x0 = bx + 18.0;
    svg.text(
        P2::new(x0, top + 38.0),
        "The sign of Δα_k (nominal α_k = −90°)",
        13.5,
        "bold",
        C_TEXT,
        "start",
    );
    let o = P2::new(x0 + 118.0, top + 196.0);
    let len = 190.0;
    // Z_k up, Y_k' right, X_(k+1) = X_k' out of the page
    svg.arrow(o, o.add(P2::new(0.0, -0.72 * len)), C_Z, 2.5, 12.0, "");
    svg.text(
        o.add(P2::new(10.0, -0.72 * len + 6.0)),
        "Z_k (axis of joint k)",
        12.5,
        "normal",
        C_Z,
        "start",
    );
    svg.arrow(o, o.add(P2::new(len, 0.0)), C_Y, 2.0, 11.0, "");
    svg.text(
        o.add(P2::new(len, 20.0)),
        "Y_k′ = nominal Z_{k+1}",
        12.5,
        "normal",
        C_Y,
        "end",
    );
    let a = deg_to_rad(GHOST_DEG + 7.0);
    let g = o.add(P2::new(len * a.cos(), -len * a.sin()));
    svg.arrow(o, g, C_ERR, 2.2, 11.0, "");
    svg.text(
        g.add(P2::new(-20.0, -10.0)),
        "Z_{k+1}",
        13.0,
        "bold",
        C_ERR,
        "start",
    );
    let arc: Vec<P2> = (0..=10)
        .map(|i| {
            let t = a * i as Real / 10.0;
            o.add(P2::new(0.62 * len * t.cos(), -0.62 * len * t.sin()))
        })
        .collect();
    svg.polyline(&arc, C_ERR, 2.0, "");
    svg.text(
        o.add(P2::new(0.62 * len + 6.0, -9.0)),
        "+Δα_k",
        12.5,
        "bold",
        C_ERR,
        "start",
    );
    svg.circle(o, 7.0, "#ffffff", C_X, 1.8);
    svg.circle(o, 2.2, C_X, C_X, 1.0);
    svg.text(
        o.add(P2::new(-14.0, 4.0)),
        "X_{k+1} = X_k′",
        12.5,
        "normal",
        C_X,
        "end",
    );
    svg.text(
        o.add(P2::new(-14.0, 20.0)),
        "(out of the page)",
        11.0,
        "normal",
        C_X,
        "end",
    );
    let lines = [
        "In frame k turned by joint k (axes X_k′, Y_k′, Z_k):",
        "Z_{k+1} = RotX(Δα_k) Y_k′ = (0, cos Δα_k, sin Δα_k).",
        "A positive Δα_k turns Z_{k+1} from Y_k′ towards Z_k",
        "(right-hand rule about X_{k+1}). With α_k = +90°",
        "(demo arm, links 3 and 5) Z_{k+1} = −(0, cos, sin).",
    ];
    let mut yy = top + 258.0;
    for s in lines {
        svg.text(P2::new(x0, yy), s, 12.0, "normal", C_TEXT, "start");
        yy += 17.0;
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 2 && args.len() != 8 {
        eprintln!("usage: frames_svg MACHINE.toml OUT.svg [theta1 .. theta6 (deg)]");
        return ExitCode::from(2);
    }
    let m = match read_machine(Path::new(&args[0])) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let mut q = DEFAULT_POSTURE_DEG;
    if args.len() == 8 {
        for (i, s) in args[2..].iter().enumerate() {
            match s.parse::<Real>() {
                Ok(v) if v.is_finite() => q[i] = v,
                _ => {
                    eprintln!("theta{} = {s:?} is not a number of degrees", i + 1);
                    return ExitCode::from(2);
                }
            }
        }
    }
    if let Err((j, a, lo, hi)) = m.check_range(&q.map(deg_to_rad)) {
        eprintln!("joint {j} at {a} deg is outside its range [{lo}, {hi}] deg");
        return ExitCode::FAILURE;
    }
    let svg = draw(&m, &q, &args[0]);
    if let Err(e) = std::fs::write(&args[1], svg) {
        eprintln!("{}: {e}", args[1]);
        return ExitCode::FAILURE;
    }
    eprintln!("wrote {}", args[1]);
    ExitCode::SUCCESS
}
