//! The penetration depth's rounded contacts (the parent module): where more than one axis of the
//! two hulls lies near the least overlap, δ is their soft minimum and each axis's points push
//! along its own normal, so that the force turns smoothly where the least axis moves.
//!
//! An edge pair's axis exists only while the two edges' Gauss arcs cross, and it appears at a
//! face's overlap, where the crossing reaches an end of an arc. So its weight in the soft minimum
//! is tapered: τ rises smoothly from 0 at an arc's end to 1 a little way inside both arcs
//! ([`taper`]), and δ does not jump where the axis appears. τ depends on the hulls' relative
//! orientation alone, so its share of δ's gradient is a couple, equal and opposite on the two
//! hulls ([`super::Found::couple`]).

use super::{edge_point, twice, twin, vertex_key, Axis, Placed, World, WorldEdge};
use crate::material::manifold::{Along, Point};
use crate::math::V3;
use rapier3d_f64::glamx::DVec3;

/// An axis that may be near the least: a face of either hull or an edge pair, its overlap
/// (units), and for an edge pair its taper τ and τ's gradient with respect to a turn of the first
/// hull (1 and zero for a face).
#[derive(Debug, Clone, Copy)]
pub(super) struct Near {
    pub axis: Axis,
    pub o: f64,
    pub taper: f64,
    pub grad: DVec3,
}

impl Near {
    /// Face axis `axis` at overlap `o` (units).
    pub fn face(axis: Axis, o: f64) -> Near {
        Near { axis, o, taper: 1.0, grad: DVec3::ZERO }
    }

    /// The overlap the axis counts for in the soft minimum, o τ^{-1/Q} (units).
    pub fn effective(&self) -> f64 {
        if self.taper == 1.0 {
            self.o
        } else {
            self.o * self.taper.powf(-1.0 / ROUNDING_EXPONENT as f64)
        }
    }
}

/// The axes within this factor of the least overlap round the contact: their weights in the
/// soft minimum, (δ / o)^{Q+1}, fall below 1.6e-6 beyond it, so that an axis entering or leaving
/// there moves δ by less than 1e-7 of itself.
pub const ROUND_REACH: f64 = 1.5;

/// Exponent Q of the soft minimum δ = (Σ τ_x o_x^{-Q})^{-1/Q} over the axes near the least:
/// the same sharpness as the points' P-norm, so two axes blend over a few per cent of overlap.
pub const ROUNDING_EXPONENT: i32 = 32;

/// The sine of the angle inside both Gauss arcs over which an edge pair's taper rises from 0 to
/// 1: about 3°.
const TAPER_WIDTH: f64 = 0.05;

/// δ = (Σ_x τ_x o_x^{-Q})^{-1/Q} (Q = [`ROUNDING_EXPONENT`]) of the axes `near`, whose least
/// effective overlap is `least` (units), scaled by the least so that no power under- or
/// overflows.
pub(super) fn soft_minimum(near: &[Near], least: f64) -> f64 {
    let sum: f64 = near.iter().map(|f| f.taper * (least / f.o).powi(ROUNDING_EXPONENT)).sum();
    least * sum.powf(-1.0 / ROUNDING_EXPONENT as f64)
}

/// The taper τ of the axis of edges `ea` (first hull) and `eb` (second), whose arcs cross, and
/// its gradient with respect to a turn of the first hull.
///
/// With u and v the unit normals of the two arcs' great circles (a, b the first edge's arc's
/// ends, c, d the second's), the crossing lies inside both arcs by the four sines x = (c·u, d·u,
/// a·v, b·v), each zero where it reaches an end. τ = Π S(|x_i| / w), S the smootherstep (C², 1
/// from w on). A turn δθ of the first hull turns a, b and u: δ(c·u) = δθ·(u × c), δ(a·v) = δθ·(a
/// × v), and likewise for d and b.
pub(super) fn taper(ea: &WorldEdge, eb: &WorldEdge) -> (f64, DVec3) {
    let ([a, b], [c, d]) = (ea.ends, eb.ends);
    let (u, v) = (ea.arc.normalize(), eb.arc.normalize());
    let x = [c.dot(u), d.dot(u), a.dot(v), b.dot(v)];
    let turn = [u.cross(c), u.cross(d), a.cross(v), b.cross(v)];
    let step = x.map(|xi| smootherstep(xi.abs() / TAPER_WIDTH));
    let tau = step.iter().map(|s| s.0).product();
    let mut grad = DVec3::ZERO;
    for i in 0..4 {
        if step[i].1 != 0.0 {
            let others: f64 = (0..4).filter(|&j| j != i).map(|j| step[j].0).product();
            grad += turn[i] * (others * step[i].1 / TAPER_WIDTH * x[i].signum());
        }
    }
    (tau, grad)
}

/// S(t) = t³ (10 - 15 t + 6 t²) on [0, 1], 1 beyond, and its derivative.
fn smootherstep(t: f64) -> (f64, f64) {
    if t >= 1.0 {
        (1.0, 0.0)
    } else {
        (t * t * t * (10.0 - 15.0 * t + 6.0 * t * t), 30.0 * t * t * (1.0 - t) * (1.0 - t))
    }
}

/// The points of a rounded contact of overlap `delta` (units) over the axes `near`, into `out`
/// (metres) with their own normals and shares in `along`; returns the mean normal (from the
/// first hull to the second) and the couple ∂δ/∂θ of the first hull's turn, m.
///
/// Face f's points are the other hull's vertices below its plane, at depths s_k, and δ's
/// gradient holds ∂δ/∂o_f = (δ / o_f)^{Q+1} times each point's P-norm share (s_k / o_f)^{P-1},
/// along the face's normal. A vertex below several of the faces is one point: its force is the
/// sum of its faces' (so its spring is one), and its normal and share are that sum's direction
/// and length. The point sits at the vertex, where each face's force does the work of the change
/// of its depth. An edge pair's two points (as the hard axis has them) carry ∂δ/∂o_e = τ (δ /
/// o_e)^{Q+1} times their share of o_e along its normal, and its taper adds ∂δ/∂τ ∇τ =
/// -(δ / Q) (δ / o_e)^Q ∇τ to the couple.
pub(super) fn rounded_points(
    (h1, h2): (&Placed, &Placed),
    (w1, w2): (&World, &World),
    near: &[Near],
    delta: f64,
    unit: f64,
    (out, along): (&mut Vec<Point>, &mut Vec<Along>),
) -> (V3, V3) {
    let p = crate::material::manifold::NORM_EXPONENT;
    let mut couple = DVec3::ZERO;
    let mut add = |point: Point, push: DVec3, overlap_m: f64| {
        let push = V3::new(push.x, push.y, push.z);
        if let Some(k) = out.iter().position(|q| q.features == point.features) {
            along[k].n += push;
            out[k].overlap_m = out[k].overlap_m.max(overlap_m);
        } else {
            out.push(point);
            along.push(Along { n: push, share: 0.0 });
        }
    };
    for f in near {
        let ratio = delta / f.o;
        let weight = f.taper * ratio.powi(ROUNDING_EXPONENT + 1);
        match f.axis {
            Axis::Face { first, k } => {
                let (ha, wa, wb) = if first { (h1, w1, w2) } else { (h2, w2, w1) };
                let n = wa.n[k];
                let d = wa.offset(ha, k, n);
                let toward = if first { n } else { -n };
                for (j, v) in wb.v.iter().enumerate() {
                    let s = d - n.dot(*v);
                    if s > 0.0 {
                        let at = *v * unit;
                        let features = vertex_key(j, first);
                        let point = Point { at: V3::new(at.x, at.y, at.z), overlap_m: s * unit, features };
                        add(point, toward * (weight * (s / f.o).powi(p - 1)), s * unit);
                    }
                }
            }
            Axis::Edges { a, b, n } => {
                let point = edge_point(h1, h2, (w1, w2), (a, b), n, unit);
                let push = n * (weight * twice().powi(1 - p));
                for twin in twin(point) {
                    add(twin, push, point.overlap_m);
                }
                couple -= f.grad * (delta / ROUNDING_EXPONENT as f64 * ratio.powi(ROUNDING_EXPONENT));
            }
        }
    }
    let mut mean = V3::zeros();
    for a in along.iter_mut() {
        mean += a.n;
        a.share = a.n.norm();
        // A share that underflowed pushes along the sum of the others, with no force.
        if a.share > 0.0 {
            a.n /= a.share;
        }
    }
    let mean = mean.normalize();
    for a in along.iter_mut().filter(|a| a.share == 0.0) {
        a.n = mean;
    }
    (mean, V3::new(couple.x, couple.y, couple.z) * unit)
}
