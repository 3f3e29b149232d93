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
//! The least of the axes' overlaps is continuous where the axis changes (the two axes tie
//! there), but its gradient is not: the force would turn there within one step. So the contact
//! is rounded: when more than one axis lies within [`ROUND_REACH`] of the least, δ is their soft
//! minimum (Σ τ_x o_x^{-Q})^{-1/Q}, and each axis's points push along its own normal with share
//! ∂δ/∂o_x times their share of o_x (`sat_rounded.rs`). An edge pair's axis appears where its
//! Gauss arcs begin to cross, at a face's overlap, so its weight τ rises from 0 there to 1 a few
//! degrees inside both arcs, and its turn adds a couple to the gradient. δ is then continuously
//! differentiable in the poses (but for the cut at the reach, which moves it by less than 1e-7
//! of itself) and the law is its gradient, so an elastic contact keeps its energy to the
//! explicit step's second order (`docs/polyhedral-law-energy.md`). One axis near the least at
//! its whole weight is the least overlap itself.
//!
//! Every axis that may be near the least is tried: a full search skips only axes whose overlap
//! is bounded below by more than the reach of one already found, from each hull's inradius and
//! its faces' and edges' offsets ([`Prepared`], once per class), so it gives the unpruned
//! search's contact bit for bit (`search`, in the tests). Between steps a pair keeps a [`Memory`]
//! (`sat_coherent.rs`): while touching, its candidate axes, all those that may be near the least
//! while the hulls move as little as they have; while apart, the axis that separated it and its
//! gap along it. Either gives the full search's contact bit for bit (unit tests). The pair needs
//! no parry manifold, and takes no window around parry's normal: while the pair table reuses a
//! manifold, its normal and depths may be stale (that doc).

use crate::material::manifold::{Along, Point};
use crate::math::V3;
use axes::{least_axes, Axes, Least};
pub use coherent::{depth_points, Memory};
use rapier3d_f64::glamx::DVec3;
use rapier3d_f64::parry::math::Pose;
use rapier3d_f64::parry::shape::{ConvexPolyhedron, PackedFeatureId};
pub use rounded::ROUND_REACH;
use rounded::{rounded_points, Near};

/// A hull in the world: its shape (detection units), what the search keeps of it, and pose.
pub struct Placed<'a> {
    /// The hull, in its own frame.
    pub hull: &'a ConvexPolyhedron,
    /// [`Prepared::new`] of `hull`.
    pub prep: &'a Prepared,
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

/// What the search needs of a hull that its pose does not change (its own frame, units): a
/// class's, made once.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// Face planes' offsets from the hull's origin (its centroid, inside it).
    body_offset: Vec<f64>,
    /// The least of them: the radius of the ball about the origin inside the hull.
    inradius: f64,
    /// The radius of the ball about the origin that holds the hull.
    radius: f64,
    /// Each edge's cap: a cap of the unit sphere that holds its Gauss arc.
    caps: Vec<Cap>,
}

/// An edge's cap of the unit sphere: its centre, the cosine and sine of its half angle; and the
/// least offset of the edge's two faces, below the hull's support along any normal on the arc.
#[derive(Debug, Clone, Copy)]
struct Cap {
    centre: DVec3,
    cos: f64,
    sin: f64,
    offset: f64,
}

impl Prepared {
    /// The search's data of `hull`.
    pub fn new(hull: &ConvexPolyhedron) -> Self {
        let (points, adj, faces) = (hull.points(), hull.vertices_adj_to_face(), hull.faces());
        let body_offset: Vec<f64> =
            faces.iter().map(|f| f.normal.dot(points[adj[f.first_vertex_or_edge as usize] as usize])).collect();
        let inradius = body_offset.iter().copied().fold(f64::INFINITY, f64::min);
        let radius = points.iter().map(|p| p.length()).fold(0.0, f64::max);
        let caps = hull
            .edges()
            .iter()
            .map(|e| {
                let (f0, f1) = (e.faces[0] as usize, e.faces[1] as usize);
                let (a, b) = (faces[f0].normal, faces[f1].normal);
                // Along a normal on the arc the edge supports the hull, and n·x over the arc
                // is least at an end, where it is that face's offset.
                let offset = body_offset[f0].min(body_offset[f1]);
                let mid = a + b;
                // Two faces of a solid are never opposite; if they were, the cap is the sphere.
                if mid.length() < 1e-9 {
                    return Cap { centre: a, cos: -1.0, sin: 0.0, offset };
                }
                let centre = mid.normalize();
                let (cos, sin) =
                    (centre.dot(a).min(centre.dot(b)), centre.cross(a).length().max(centre.cross(b).length()));
                Cap { centre, cos, sin, offset }
            })
            .collect();
        Prepared { body_offset, inradius, radius, caps }
    }
}

/// A placed hull's vertices, face normals and edges in the world: buffers a thread keeps from
/// pair to pair.
#[derive(Debug, Default)]
pub struct World {
    v: Vec<DVec3>,
    n: Vec<DVec3>,
    /// The edges that may give the least axis (all of them when nothing is pruned).
    edges: Vec<WorldEdge>,
    /// The search's axes near the least (kept by the first hull's world).
    near: Vec<Near>,
    /// The kept edges' caps' centres in the other hull's frame (the second hull's world, while
    /// its candidates are made).
    centres: Vec<DVec3>,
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
    /// Sets this to `h`'s vertices and face normals in the world.
    fn place(&mut self, h: &Placed) {
        let r = h.pose.rotation;
        self.place_vertices(h);
        self.n.clear();
        self.n.extend(h.hull.faces().iter().map(|f| r * f.normal));
    }

    /// Sets this hull's vertices to `h`'s in the world.
    fn place_vertices(&mut self, h: &Placed) {
        self.v.clear();
        self.v.extend(h.hull.points().iter().map(|p| h.pose * *p));
    }

    /// Sets this to `h`'s vertices in the world and the normals of its faces `read`: the others
    /// are NaN, which the candidates never read (whose lists these are).
    fn place_reading(&mut self, h: &Placed, read: impl Iterator<Item = usize>) {
        let r = h.pose.rotation;
        self.place_vertices(h);
        self.n.clear();
        self.n.resize(h.hull.faces().len(), DVec3::NAN);
        for k in read {
            self.n[k] = r * h.hull.faces()[k].normal;
        }
    }

    /// Keeps those of `h`'s edges whose Gauss arc (its faces' normals times `sign`) may hold an
    /// axis n with (edge's offset + `base`) ≤ n·`c` (`c` world; `prune` false keeps every
    /// edge): an edge pair's axis lies on both edges' arcs. An edge is dropped when its cap lies
    /// outside that cone about c (the cap's centre is farther from c than the two half angles
    /// together).
    fn keep_edges(&mut self, h: &Placed, sign: f64, c: DVec3, base: f64, prune: bool) {
        let r = h.pose.rotation;
        let dist = c.length();
        let prune = prune && dist > 0.0;
        // The cone's axis in the hull's frame, on the side of its own normals.
        let t = r.inverse() * (sign * c / dist);
        self.edges.clear();
        for (k, cap) in h.prep.caps.iter().enumerate() {
            if prune {
                let cos_min = (cap.offset + base) / dist - 1e-9;
                let sin_min = (1.0 - cos_min * cos_min).max(0.0).sqrt();
                // cos(cap's half angle + cone's), unless they add up to π or more.
                if cos_min > -cap.cos && t.dot(cap.centre) < cap.cos * cos_min - cap.sin * sin_min - 1e-12 {
                    continue;
                }
            }
            self.edges.push(WorldEdge::of(h, k, sign, |f| self.n[f], |v| self.v[v]));
        }
    }

    /// Sets the edges to those of `h` numbered `ks`, their arcs' ends `sign` times their faces'
    /// normals.
    fn edges_of(&mut self, h: &Placed, sign: f64, ks: impl Iterator<Item = usize>) {
        self.edges.clear();
        for k in ks {
            self.edges.push(WorldEdge::of(h, k, sign, |f| self.n[f], |v| self.v[v]));
        }
    }

    /// Plane offset of face `k` (normal `n`, world).
    fn offset(&self, h: &Placed, k: usize, n: DVec3) -> f64 {
        plane_offset(h, k, n, |v| self.v[v])
    }
}

impl WorldEdge {
    /// Edge `k` of `h` in the world, its arc's ends `sign` times its faces' normals, from the
    /// world normal of face f, `normal(f)`, and the world position of vertex v, `vertex(v)`.
    fn of(h: &Placed, k: usize, sign: f64, normal: impl Fn(usize) -> DVec3, vertex: impl Fn(usize) -> DVec3) -> Self {
        let e = &h.hull.edges()[k];
        let ends = [sign * normal(e.faces[0] as usize), sign * normal(e.faces[1] as usize)];
        WorldEdge {
            k,
            dir: h.pose.rotation * e.dir,
            at: vertex(e.vertices[0] as usize),
            ends,
            arc: ends[1].cross(ends[0]),
        }
    }
}

/// Plane offset of face `k` of `h` (normal `n`, world), from the world position of vertex v,
/// `vertex(v)`.
fn plane_offset(h: &Placed, k: usize, n: DVec3, vertex: impl Fn(usize) -> DVec3) -> f64 {
    let f = &h.hull.faces()[k];
    n.dot(vertex(h.hull.vertices_adj_to_face()[f.first_vertex_or_edge as usize] as usize))
}

/// What a face axis's overlap is.
enum FaceOverlap {
    /// No vertex of the other hull lies below the face's plane: the axis separates the hulls.
    Separates,
    /// The deepest vertex lies deeper than the bound: the axis cannot be the least.
    Beyond,
    /// The P-norm of the positive depths of the other hull's vertices (the law's δ of the axis).
    At(f64),
}

/// The overlap along the plane n·x = d of the vertices `v` below it, with `bound` (units) as in
/// [`FaceOverlap::Beyond`].
fn face_overlap(n: DVec3, d: f64, v: &[DVec3], bound: f64) -> FaceOverlap {
    let deepest = deepest(n, d, v);
    if deepest <= 0.0 {
        FaceOverlap::Separates
    } else if deepest > bound {
        // The P-norm is at least the deepest depth, in floating point as well (its sum holds
        // the deepest's term, exactly 1).
        FaceOverlap::Beyond
    } else {
        let depths = v.iter().map(|p| d - n.dot(*p)).filter(|s| *s > 0.0);
        FaceOverlap::At(crate::material::manifold::p_norm_of_deepest(deepest, depths))
    }
}

/// The largest depth d - n·p of the vertices `v` below the plane n·x = d (units): zero or less
/// where none lies below it, minus their least distance above it.
fn deepest(n: DVec3, d: f64, v: &[DVec3]) -> f64 {
    v.iter().map(|p| d - n.dot(*p)).fold(f64::NEG_INFINITY, f64::max)
}

/// Whether the Gauss arcs a-b and c-d cross (`bxa` = b × a, `dxc` = d × c): Gregorius' test of
/// a Minkowski face.
fn arcs_cross(a: DVec3, b: DVec3, bxa: DVec3, c: DVec3, d: DVec3, dxc: DVec3) -> bool {
    let (cba, dba) = (c.dot(bxa), d.dot(bxa));
    let (adc, bdc) = (a.dot(dxc), b.dot(dxc));
    cba * dba < 0.0 && adc * bdc < 0.0 && cba * bdc > 0.0
}

/// A touching pair's contact on the depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    /// Unit normal from the first hull to the second (world): the least axis's, or on a rounded
    /// contact the mean of the points' own normals weighted by their shares.
    pub n: V3,
    /// On a rounded contact (more than one axis within [`ROUND_REACH`] of the least, or one edge
    /// pair's at less than its whole weight), its overlap, m, with each point's own normal and
    /// share in the search's `along`; otherwise none, and the law takes the points' P-norm along
    /// `n`.
    pub rounded: Option<f64>,
    /// On a rounded contact, ∂δ/∂θ of a turn θ of the first hull that moves no point (the
    /// edge pairs' tapers' share), m; zero otherwise. The second hull's is its negative.
    pub couple: V3,
}

/// The overlap (units, the law's δ of two equal points) and normal along the common normal of
/// edge `ea` of the first hull (origin `c1`) and `eb` of the second, or `None` where their arcs
/// do not cross or the edges are parallel; `twice` is [`twice`].
fn edge_overlap(ea: &WorldEdge, eb: &WorldEdge, c1: DVec3, twice: f64) -> Option<(f64, DVec3)> {
    let (da, pa, [na1, na2], db, pb, [c, d]) = (ea.dir, ea.at, ea.ends, eb.dir, eb.at, eb.ends);
    if !arcs_cross(na1, na2, ea.arc, c, d, eb.arc) {
        return None;
    }
    let cr = da.cross(db);
    let len = cr.length();
    if len < PARALLEL_SIN * da.length() * db.length() {
        return None;
    }
    let mut n = cr / len;
    if n.dot(pa - c1) < 0.0 {
        n = -n;
    }
    Some((n.dot(pa - pb) * twice, n))
}

/// The P-norm of two points at an edge axis's distance, per unit distance: the face axes count
/// an edge lying on a face as its two vertices. 2^{1/P}, P = 32, as `powf` gives it (unit test).
fn twice() -> f64 {
    1.021_897_148_654_116_6
}

/// [`depth_points`], trying only the axes that may be the least (`prune`) or every axis; also
/// the least axis, or the one that separates the hulls.
///
/// The pruning is exact: it skips an axis only where a lower bound of its overlap exceeds the
/// reach ([`ROUND_REACH`] times) of one already found, and never a separating axis, so that both
/// searches give the same points and the same verdict (unit test). Each hull contains the ball of
/// its inradius ρ about its origin, so along a unit axis n from the first hull to the second
/// (origins c apart) the overlap is at least ρ_1 + ρ_2 - n·c, and along a face normal of the
/// first hull at least d_f + ρ_2 - n·c.
#[cfg(test)]
fn search(
    pair: (&Placed, &Placed),
    unit: f64,
    world: (&mut World, &mut World),
    points: (&mut Vec<Point>, &mut Vec<Along>),
    prune: bool,
) -> (Option<Found>, Option<Axis>) {
    let s = search_axes(pair, unit, world, points, if prune { Axes::Pruned } else { Axes::Every });
    (s.found, s.axis)
}

/// What a search gave: the contact, the least axis or the one that separates the hulls, and the
/// least effective overlap (units) where they touch.
struct Searched {
    found: Option<Found>,
    axis: Option<Axis>,
    least: Option<f64>,
}

/// The search of [`depth_points`] over the axes `axes`: the contact, its least axis (or the one that
/// separates the hulls) and its least overlap.
fn search_axes(
    (h1, h2): (&Placed, &Placed),
    unit: f64,
    (w1, w2): (&mut World, &mut World),
    (out, along): (&mut Vec<Point>, &mut Vec<Along>),
    axes: Axes,
) -> Searched {
    out.clear();
    along.clear();
    if let Axes::Near(c) = axes {
        w1.place_reading(h1, c.normals(true));
        w2.place_reading(h2, c.normals(false));
    } else {
        w1.place(h1);
        w2.place(h2);
    }
    let mut near = std::mem::take(&mut w1.near);
    let least = least_axes((h1, h2), (&mut *w1, &mut *w2), axes, &mut near);
    let (w1r, w2r) = (&*w1, &*w2);
    let result = match least {
        Err(axis) => Searched { found: None, axis, least: None },
        Ok(Least { axis, least, rounded: Some(delta) }) => {
            let (n, couple) = rounded_points((h1, h2), (w1r, w2r), &near, delta, unit, (out, along));
            let found = Found { n, rounded: Some(delta * unit), couple };
            Searched { found: Some(found), axis: Some(axis), least: Some(least) }
        }
        Ok(Least { axis, least, rounded: None }) => {
            let n = match axis {
                Axis::Face { first, k } => {
                    face_points(if first { (h1, w1r, w2r) } else { (h2, w2r, w1r) }, k, first, unit, out)
                }
                Axis::Edges { a, b, n } => {
                    out.extend(twin(edge_point(h1, h2, (w1r, w2r), (a, b), n, unit)));
                    n
                }
            };
            let found = Found { n: V3::new(n.x, n.y, n.z), rounded: None, couple: V3::zeros() };
            Searched { found: Some(found), axis: Some(axis), least: Some(least) }
        }
    };
    w1.near = near;
    result
}

/// The key of the other hull's vertex `j` below a face of the first hull (`first`) or of the
/// second: [`ANY_FACE`] on the face's side.
fn vertex_key(j: usize, first: bool) -> u64 {
    let vert = PackedFeatureId::vertex(j as u32).0 as u64;
    if first {
        ANY_FACE << 32 | vert
    } else {
        vert << 32 | ANY_FACE
    }
}

/// The face half of a face axis's point keys: any face of the hull. A point's tangential spring
/// belongs to the other hull's vertex, the material point that slides, whichever face of this
/// hull it is measured against, so it keeps its spring where the least axis moves from one face
/// of a hull to another (in a bed at rest, thousands of times a second where a vertex lies near
/// an edge; `docs/polyhedral-law-energy.md`). It is parry's packed id of the face with the
/// largest code (`PackedFeatureId::face(0x3fff_ffff)`), which no hull has, so it meets no key of
/// an edge pair.
const ANY_FACE: u64 = 0xffff_ffff;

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
    for (j, p) in wb.v.iter().enumerate() {
        let s = d - n.dot(*p);
        if s > 0.0 {
            let features = vertex_key(j, first);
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

/// An edge pair's two points at `p`: the second's spring is keyed apart, as if the first edge
/// were a face (a face axis gives a face and a vertex, never a face and an edge).
fn twin(p: Point) -> [Point; 2] {
    [p, Point { features: p.features ^ 1 << 62, ..p }]
}

/// The point of edges `a` of `h1` and `b` of `h2` along their normal `n`: midway between the
/// lines' closest points, their distance, keyed by the two edges.
fn edge_point(
    h1: &Placed,
    h2: &Placed,
    (w1, w2): (&World, &World),
    (a, b): (usize, usize),
    n: DVec3,
    unit: f64,
) -> Point {
    let (ea, eb) = (&h1.hull.edges()[a], &h2.hull.edges()[b]);
    let (pa, qa) = (w1.v[ea.vertices[0] as usize], w1.v[ea.vertices[1] as usize]);
    let (pb, qb) = (w2.v[eb.vertices[0] as usize], w2.v[eb.vertices[1] as usize]);
    let (at_a, at_b) = line_closest(pa, qa - pa, pb, qb - pb);
    let overlap_m = n.dot(at_a - at_b) * unit;
    let at = 0.5 * (at_a + at_b) * unit;
    let features = (PackedFeatureId::edge(a as u32).0 as u64) << 32 | PackedFeatureId::edge(b as u32).0 as u64;
    Point { at: V3::new(at.x, at.y, at.z), overlap_m, features }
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

#[path = "sat_rounded.rs"]
mod rounded;

#[path = "sat_coherent.rs"]
mod coherent;

#[path = "sat_axes.rs"]
mod axes;

#[cfg(test)]
#[path = "sat_tests.rs"]
mod tests;
