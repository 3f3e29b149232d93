//! A hull pair's contact by its penetration depth (`hull_overlap: Depth`): the least overlap over
//! the pair's separating axes, from the current poses alone, with the points whose forces make
//! the polyhedral law's elastic force the gradient of U(δ).
//!
//! The separating axes of two convex polyhedra are the face normals of their Minkowski
//! difference: each face normal of either hull, and the common normal of each pair of edges
//! whose Gauss arcs cross (the edges that support the two hulls along that normal). Along each
//! axis the overlap and its points are:
//! - a face f of one hull: the depths s_k = d_f - n·b_k of the other hull's vertices below the
//!   face's plane, each a point at that vertex along the face normal; the law takes their
//!   P-norm ([`crate::material::manifold::NORM_EXPONENT`]). A depth changes with the poses as a
//!   force along n at b_k does work (the plane's turn and shift add up to moving the force to
//!   b_k), so the law's point forces are the P-norm's gradient;
//! - a pair of edges: their lines' distance along the common normal, at the lines' closest
//!   points, whose separation lies along n, so that the normal's turn does no work. It is given
//!   as two points at the same place, as the edge lying flat on a face counts in that face's
//!   norm: there the two axes meet, and a lone point would make δ drop by 2^{-1/P}.
//!
//! δ is the least of the axes' overlaps, so it is continuous where the axis changes (the two
//! axes tie there); the force turns there within one step, an error of the explicit step that
//! falls with it (`docs/polyhedral-law-energy.md`). Every axis is tried at every step: a window
//! around parry's normal was tried and is not safe while the pair table reuses a manifold, whose
//! normal and depths may then be stale (that doc).

use crate::material::manifold::Point;
use crate::math::V3;
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::parry::math::Pose;
use rapier3d_f64::parry::shape::{ConvexPolyhedron, PackedFeatureId};

/// A hull in the world: its shape (detection units) and pose.
pub struct Placed<'a> {
    /// The hull, in its own frame.
    pub hull: &'a ConvexPolyhedron,
    /// Its world pose.
    pub pose: Pose,
}

/// Below this sine of their angle two edges are parallel and make no axis (their Minkowski
/// face is degenerate; the faces beside them give the axis).
const PARALLEL_SIN: f64 = 1.0e-6;

/// The axis of least overlap.
#[derive(Clone, Copy, Debug)]
enum Axis {
    /// Face `k` of the first hull (`first`) or of the second.
    Face { first: bool, k: usize },
    /// Edge `a` of the first hull and edge `b` of the second, normal `n` from first to second.
    Edges { a: usize, b: usize, n: DVec3 },
}

/// A placed hull's vertices, face normals and edges in the world: buffers a thread keeps from
/// pair to pair.
#[derive(Debug, Default)]
pub struct World {
    v: Vec<DVec3>,
    n: Vec<DVec3>,
    edges: Vec<WorldEdge>,
}

/// An edge in the world: its index, direction, first vertex, the two ends of its Gauss arc
/// (its faces' normals, negated for the second hull) and their cross product, end 2 × end 1.
#[derive(Debug, Clone, Copy)]
struct WorldEdge {
    k: usize,
    dir: DVec3,
    at: DVec3,
    ends: [DVec3; 2],
    arc: DVec3,
}

impl World {
    /// Sets this to `h` in the world; the arcs' ends are kept as `sign` times the faces'
    /// normals.
    fn set(&mut self, h: &Placed, sign: f64) {
        let r = h.pose.rotation;
        self.v.clear();
        self.v.extend(h.hull.points().iter().map(|p| h.pose * *p));
        self.n.clear();
        self.n.extend(h.hull.faces().iter().map(|f| r * f.normal));
        self.edges.clear();
        for (k, e) in h.hull.edges().iter().enumerate() {
            let ends = [sign * self.n[e.faces[0] as usize], sign * self.n[e.faces[1] as usize]];
            let arc = ends[1].cross(ends[0]);
            self.edges.push(WorldEdge { k, dir: r * e.dir, at: self.v[e.vertices[0] as usize], ends, arc });
        }
    }

    /// Plane offset of face `k` (normal `n`, world).
    fn offset(&self, h: &Placed, k: usize, n: DVec3) -> f64 {
        let f = &h.hull.faces()[k];
        n.dot(self.v[h.hull.vertices_adj_to_face()[f.first_vertex_or_edge as usize] as usize])
    }
}

/// P-norm of the positive depths of `v` below the plane n·x = d (the law's δ of that axis), or
/// `None` if none is below.
fn face_overlap(n: DVec3, d: f64, v: &[DVec3]) -> Option<f64> {
    let depths = v.iter().map(|p| d - n.dot(*p)).filter(|s| *s > 0.0);
    depths.clone().next()?;
    Some(crate::material::manifold::p_norm(depths))
}

/// Whether the Gauss arcs a-b and c-d cross (`bxa` = b × a, `dxc` = d × c): Gregorius' test of
/// a Minkowski face.
fn arcs_cross(a: DVec3, b: DVec3, bxa: DVec3, c: DVec3, d: DVec3, dxc: DVec3) -> bool {
    let (cba, dba) = (c.dot(bxa), d.dot(bxa));
    let (adc, bdc) = (a.dot(dxc), b.dot(dxc));
    cba * dba < 0.0 && adc * bdc < 0.0 && cba * bdc > 0.0
}

/// The points of hulls `h1`, `h2` along their axis of least overlap, into `out` in metres
/// (`unit`: metres per detection unit), through the buffers `world`; returns that axis (unit,
/// world, from 1 to 2), or `None` when an axis separates the hulls.
pub fn depth_points(
    (h1, h2): (&Placed, &Placed),
    unit: f64,
    (w1, w2): (&mut World, &mut World),
    out: &mut Vec<Point>,
) -> Option<V3> {
    out.clear();
    w1.set(h1, 1.0);
    w2.set(h2, -1.0);
    let (w1, w2) = (&*w1, &*w2);
    let mut best: (f64, Option<Axis>) = (f64::INFINITY, None);
    for (first, (ha, wa), wb) in [(true, (h1, &w1), &w2), (false, (h2, &w2), &w1)] {
        for (k, &n) in wa.n.iter().enumerate() {
            let o = face_overlap(n, wa.offset(ha, k, n), &wb.v)?;
            if o < best.0 {
                best = (o, Some(Axis::Face { first, k }));
            }
        }
    }
    let c1 = h1.pose.translation;
    // Two points at an edge axis's distance: their P-norm, as the face axes count an edge.
    let twice = 2f64.powf(1.0 / crate::material::manifold::NORM_EXPONENT as f64);
    for ea in &w1.edges {
        let (a, da, pa, [na1, na2]) = (ea.k, ea.dir, ea.at, ea.ends);
        for eb in &w2.edges {
            let (b, db, pb, [c, d]) = (eb.k, eb.dir, eb.at, eb.ends);
            if !arcs_cross(na1, na2, ea.arc, c, d, eb.arc) {
                continue;
            }
            let cr = da.cross(db);
            let len = cr.length();
            if len < PARALLEL_SIN * da.length() * db.length() {
                continue;
            }
            let mut n = cr / len;
            if n.dot(pa - c1) < 0.0 {
                n = -n;
            }
            let o = n.dot(pa - pb) * twice;
            if o <= 0.0 {
                return None;
            }
            if o < best.0 {
                best = (o, Some(Axis::Edges { a, b, n }));
            }
        }
    }
    let n = match best.1? {
        Axis::Face { first, k } => face_points(if first { (h1, w1, w2) } else { (h2, w2, w1) }, k, first, unit, out),
        Axis::Edges { a, b, n } => {
            edge_points(h1, h2, (w1, w2), (a, b), n, unit, out);
            n
        }
    };
    Some(V3::new(n.x, n.y, n.z))
}

/// The points of face `k` of `ha` (its world `wa`) on the other hull's vertices `wb`; `first`:
/// `ha` is the pair's first hull. Returns the normal from the first hull to the second.
fn face_points(
    (ha, wa, wb): (&Placed, &World, &World),
    k: usize,
    first: bool,
    unit: f64,
    out: &mut Vec<Point>,
) -> DVec3 {
    let n = wa.n[k];
    let d = wa.offset(ha, k, n);
    let face = PackedFeatureId::face(k as u32).0 as u64;
    for (j, p) in wb.v.iter().enumerate() {
        let s = d - n.dot(*p);
        if s > 0.0 {
            let vert = PackedFeatureId::vertex(j as u32).0 as u64;
            let features = if first { face << 32 | vert } else { vert << 32 | face };
            let at = (*p + n * (0.5 * s)) * unit;
            out.push(Point { at: V3::new(at.x, at.y, at.z), overlap_m: s * unit, features });
        }
    }
    if first {
        n
    } else {
        -n
    }
}

/// The two points of edges `a` of `h1` and `b` of `h2` along their normal `n`.
fn edge_points(
    h1: &Placed,
    h2: &Placed,
    (w1, w2): (&World, &World),
    (a, b): (usize, usize),
    n: DVec3,
    unit: f64,
    out: &mut Vec<Point>,
) {
    let (ea, eb) = (&h1.hull.edges()[a], &h2.hull.edges()[b]);
    let (pa, qa) = (w1.v[ea.vertices[0] as usize], w1.v[ea.vertices[1] as usize]);
    let (pb, qb) = (w2.v[eb.vertices[0] as usize], w2.v[eb.vertices[1] as usize]);
    let (at_a, at_b) = line_closest(pa, qa - pa, pb, qb - pb);
    let overlap_m = n.dot(at_a - at_b) * unit;
    let at = 0.5 * (at_a + at_b) * unit;
    let features = (PackedFeatureId::edge(a as u32).0 as u64) << 32 | PackedFeatureId::edge(b as u32).0 as u64;
    // The second point's spring is keyed apart, as if the first edge were a face: a face axis
    // gives a face and a vertex, never a face and an edge.
    for key in [features, features ^ 1 << 62] {
        out.push(Point { at: V3::new(at.x, at.y, at.z), overlap_m, features: key });
    }
}

/// The closest points of the lines p + s u and q + t v (not parallel).
fn line_closest(p: DVec3, u: DVec3, q: DVec3, v: DVec3) -> (DVec3, DVec3) {
    let r = p - q;
    let (a, b, c, d, e) = (u.dot(u), u.dot(v), v.dot(v), u.dot(r), v.dot(r));
    let den = a * c - b * b;
    let s = (b * e - c * d) / den;
    let t = (a * e - b * d) / den;
    (p + u * s, q + v * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::contact::{Law, PairConst};
    use crate::material::manifold::{self, History, Motion};
    use crate::scene::schema::RollingModel;
    use rand::{Rng, SeedableRng};
    use rapier3d_f64::parry::math::Rotation;
    use std::f64::consts::PI;

    /// Metres per unit in these tests: the hulls are about one unit (metre) across.
    const UNIT: f64 = 1.0;

    fn random_unit(rng: &mut rand_pcg::Pcg64) -> DVec3 {
        loop {
            let v = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            if (0.1..1.0).contains(&v.length()) {
                return v.normalize();
            }
        }
    }

    /// The full search: every axis.
    fn full(h1: &Placed, h2: &Placed, out: &mut Vec<Point>) -> Option<V3> {
        depth_points((h1, h2), UNIT, (&mut World::default(), &mut World::default()), out)
    }

    /// Random poses of two coke-a hulls overlapping by about `overlap` (units) along a random
    /// direction, the second `apart` along it at first contact less the overlap.
    fn touching_poses(hull: &ConvexPolyhedron, rng: &mut rand_pcg::Pcg64, overlap: f64) -> (Pose, Pose) {
        let p1 =
            Pose::from_parts(DVec3::ZERO, Rotation::from_scaled_axis(random_unit(rng) * rng.random_range(0.0..PI)));
        let r2 = Rotation::from_scaled_axis(random_unit(rng) * rng.random_range(0.0..PI));
        let dir = random_unit(rng);
        let mut out = vec![];
        let at = |d: f64| Pose::from_parts(dir * d, r2);
        // First contact by bisection between overlapping (0.2) and apart (2.0).
        let (mut lo, mut hi) = (0.2, 2.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let h2 = Placed { hull, pose: at(mid) };
            if full(&Placed { hull, pose: p1 }, &h2, &mut out).is_some() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (p1, at(lo - overlap))
    }

    /// The law on these points is the gradient of U = 2/5 k_n δ^{5/2}: force and torques on
    /// both hulls against central differences of U (steps 1e-7 units and rad; their error, of
    /// order step² U''', is below 1e-7 of the force), for face and edge axes, over 200 random
    /// overlapping poses whose axis is the same at every displaced pose.
    #[test]
    fn the_law_on_the_depths_points_is_the_gradient_of_its_energy() {
        let hull = crate::shape::convex::shipped_hull("coke-a");
        let law = Law {
            e_star: 1.0e7,
            g_star: 4.0e6,
            damp: 0.0,
            mu: 0.0,
            mu_r: 0.0,
            rolling: RollingModel::None,
            g_twist: 0.0,
        };
        let pc = PairConst::new(&law, 0.5, 400.0, 0.5, 400.0);
        let still = |x: DVec3| Motion {
            x: V3::new(x.x, x.y, x.z),
            v: V3::zeros(),
            w: V3::zeros(),
            radius_m: 0.5,
            inv_mass: 1.0 / 400.0,
            inv_inertia: nalgebra::Matrix3::identity() / 40.0,
        };
        // Energy and force of the pair at poses (p1, p2), with the features of its points.
        let law_at = |p1: Pose, p2: Pose| {
            let mut pts = vec![];
            let n = full(&Placed { hull: &hull, pose: p1 }, &Placed { hull: &hull, pose: p2 }, &mut pts)?;
            let m = manifold::evaluate(
                &pc,
                n,
                &pts,
                &still(p1.translation),
                &still(p2.translation),
                &mut History::default(),
                1e-9,
            );
            Some((m, pts.iter().map(|p| p.features).collect::<Vec<_>>()))
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(8);
        let (h, checked) = (1e-7, &mut 0);
        for _ in 0..200 {
            let (p1, p2) = touching_poses(&hull, &mut rng, 0.02);
            let (m, features) = law_at(p1, p2).expect("they overlap");
            let moved = |d: DVec3, turn: DVec3, second: bool| {
                let shift =
                    |p: Pose| Pose::from_parts(p.translation + d, Rotation::from_scaled_axis(turn) * p.rotation);
                if second {
                    law_at(p1, shift(p2))
                } else {
                    law_at(shift(p1), p2)
                }
            };
            let mut grads = vec![];
            let mut same = true;
            for second in [false, true] {
                for (k, e) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
                    for (turn, sign) in [(false, 1.0), (true, 1.0)] {
                        let (d, t) = if turn { (DVec3::ZERO, e * h) } else { (e * h, DVec3::ZERO) };
                        let (Some(up), Some(down)) = (moved(d * sign, t, second), moved(-d, -t, second)) else {
                            same = false;
                            continue;
                        };
                        same &= up.1 == features && down.1 == features;
                        grads.push((second, turn, k, -(up.0.elastic_j - down.0.elastic_j) / (2.0 * h)));
                    }
                }
            }
            if !same {
                continue;
            }
            *checked += 1;
            let scale = m.normal_n;
            for (second, turn, k, g) in grads {
                let got = match (second, turn) {
                    (false, false) => m.f[k],
                    (true, false) => -m.f[k],
                    (false, true) => m.ti[k],
                    (true, true) => m.tj[k],
                };
                assert!((got - g).abs() < 1e-6 * scale, "body {} turn {turn} axis {k}: {got} vs {g}", second as u8 + 1);
            }
        }
        assert!(*checked > 150, "{checked} of 200 poses checked");
    }

    /// Which axis `pts` are on: an edge pair's key, or the face's half of a face axis's keys.
    fn axis_id(pts: &[Point]) -> u64 {
        let k = pts[0].features;
        if pts.len() == 2 && pts[0].at == pts[1].at {
            return k;
        }
        let face = |half: u64| half >> 30 == 0b11;
        if face(k >> 32) {
            k >> 32 << 32
        } else {
            k & 0xffff_ffff
        }
    }

    /// Where the least axis changes, δ does not jump: the second hull turns by 2 rad in steps of
    /// 1e-4 rad at a fixed overlap, through changes of axis; at the steps where the axis changes,
    /// δ changes no more than at the others (a lone point for an edge pair would drop it by
    /// 2^{-1/P}, 2.2%, 100 times the steps' change).
    #[test]
    fn the_depth_does_not_jump_where_its_axis_changes() {
        let hull = crate::shape::convex::shipped_hull("coke-a");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let (mut changes, mut worst_change, mut worst_other) = (0, 0.0f64, 0.0f64);
        for _ in 0..5 {
            let (p1, p2) = touching_poses(&hull, &mut rng, 0.02);
            let axis = random_unit(&mut rng);
            let mut last: Option<(f64, u64)> = None;
            for step in 0..20_000 {
                let turn = Rotation::from_scaled_axis(axis * (1e-4 * step as f64));
                let p2 = Pose::from_parts(p2.translation, turn * p2.rotation);
                let mut pts = vec![];
                if full(&Placed { hull: &hull, pose: p1 }, &Placed { hull: &hull, pose: p2 }, &mut pts).is_none() {
                    last = None;
                    continue;
                }
                let p = crate::material::manifold::NORM_EXPONENT;
                let d = pts.iter().map(|q| q.overlap_m.powi(p)).sum::<f64>().powf(1.0 / p as f64);
                let id = axis_id(&pts);
                if let Some((d0, id0)) = last {
                    if id != id0 {
                        changes += 1;
                        worst_change = worst_change.max((d - d0).abs());
                    } else {
                        worst_other = worst_other.max((d - d0).abs());
                    }
                }
                last = Some((d, id));
            }
        }
        assert!(changes > 20, "{changes} changes of axis");
        eprintln!("{changes} changes: at a change {worst_change:.3e}, else {worst_other:.3e}");
        assert!(worst_change <= 2.0 * worst_other, "at a change {worst_change:.3e}, else {worst_other:.3e}");
    }
}
