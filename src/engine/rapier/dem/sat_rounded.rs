//! The penetration depth's rounded edges (the parent module): where more than one face of the two
//! hulls lies near the least overlap, δ is their soft minimum and each face's points push along
//! its own normal, so that the force turns smoothly where the least axis moves between faces.

use super::{vertex_key, Placed, World};
use crate::material::manifold::{Along, Point};
use crate::math::V3;

/// A face axis that may be near the least: its hull (`first`), face and overlap (units).
#[derive(Debug, Clone, Copy)]
pub(super) struct Near {
    pub first: bool,
    pub k: usize,
    pub o: f64,
}

/// The faces within this factor of the least face overlap round the edges between them: their
/// weights in the soft minimum, (δ / o_f)^{Q+1}, fall below 1.6e-6 beyond it, so that a face
/// entering or leaving there moves δ by less than 1e-7 of itself.
pub const ROUND_REACH: f64 = 1.5;

/// Exponent Q of the soft minimum δ = (Σ_f o_f^{-Q})^{-1/Q} over the faces that round an edge:
/// the same sharpness as the points' P-norm, so two faces blend over a few per cent of overlap.
pub const ROUNDING_EXPONENT: i32 = 32;

/// δ = (Σ_f o_f^{-Q})^{-1/Q} (Q = [`ROUNDING_EXPONENT`]) of the faces `near`, whose least is
/// `least` (units), scaled by the least so that no power under- or overflows.
pub(super) fn soft_minimum(near: &[Near], least: f64) -> f64 {
    let sum: f64 = near.iter().map(|f| (least / f.o).powi(ROUNDING_EXPONENT)).sum();
    least * sum.powf(-1.0 / ROUNDING_EXPONENT as f64)
}

/// The points of a rounded edge of overlap `delta` (units) over the faces `near`, into `out`
/// (metres) with their own normals and shares in `along`; returns the mean normal (from the
/// first hull to the second).
///
/// Face f's points are the other hull's vertices below its plane, at depths s_k, and δ's
/// gradient is the sum over faces of ∂δ/∂o_f = (δ / o_f)^{Q+1} times each point's P-norm share
/// (s_k / o_f)^{P-1}, along the face's normal. A vertex below several of the faces is one point:
/// its force is the sum of its faces' (so its spring is one), and its normal and share are that
/// sum's direction and length. The point sits at the vertex, where each face's force does the
/// work of the change of its depth.
pub(super) fn rounded_points(
    (h1, h2): (&Placed, &Placed),
    (w1, w2): (&World, &World),
    near: &[Near],
    delta: f64,
    unit: f64,
    (out, along): (&mut Vec<Point>, &mut Vec<Along>),
) -> V3 {
    let p = crate::material::manifold::NORM_EXPONENT;
    for f in near {
        let weight = (delta / f.o).powi(ROUNDING_EXPONENT + 1);
        let (ha, wa, wb) = if f.first { (h1, w1, w2) } else { (h2, w2, w1) };
        let n = wa.n[f.k];
        let d = wa.offset(ha, f.k, n);
        let toward = if f.first { n } else { -n };
        for (j, v) in wb.v.iter().enumerate() {
            let s = d - n.dot(*v);
            if s <= 0.0 {
                continue;
            }
            let push = toward * (weight * (s / f.o).powi(p - 1));
            let features = vertex_key(j, f.first);
            if let Some(k) = out.iter().position(|q| q.features == features) {
                along[k].n += V3::new(push.x, push.y, push.z);
                out[k].overlap_m = out[k].overlap_m.max(s * unit);
            } else {
                let at = *v * unit;
                out.push(Point { at: V3::new(at.x, at.y, at.z), overlap_m: s * unit, features });
                along.push(Along { n: V3::new(push.x, push.y, push.z), share: 0.0 });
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
    mean
}
