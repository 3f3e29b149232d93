//! Tests of the penetration depth's search and points (the parent module).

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

/// A random rotation: about a random axis by up to π.
pub(super) fn random_rotation(rng: &mut rand_pcg::Pcg64) -> Rotation {
    Rotation::from_scaled_axis(random_unit(rng) * rng.random_range(0.0..PI))
}

/// The full search: every axis.
fn full(h1: &Placed, h2: &Placed, out: &mut Vec<Point>) -> Option<Found> {
    full_along(h1, h2, out, &mut vec![])
}

/// [`full`] with the rounded edge's normals and shares.
fn full_along(h1: &Placed, h2: &Placed, out: &mut Vec<Point>, along: &mut Vec<Along>) -> Option<Found> {
    search((h1, h2), UNIT, (&mut World::default(), &mut World::default()), (out, along), false).0
}

/// Random poses of two coke-a hulls overlapping by about `overlap` (units) along a random
/// direction, the second `apart` along it at first contact less the overlap.
fn touching_poses(hull: &ConvexPolyhedron, rng: &mut rand_pcg::Pcg64, overlap: f64) -> (Pose, Pose) {
    touching_pair((hull, hull), rng, overlap)
}

/// [`touching_poses`] for hulls `h1` and `h2`.
fn touching_pair(
    (h1, h2): (&ConvexPolyhedron, &ConvexPolyhedron),
    rng: &mut rand_pcg::Pcg64,
    overlap: f64,
) -> (Pose, Pose) {
    let p1 = Pose::from_parts(DVec3::ZERO, random_rotation(rng));
    let r2 = random_rotation(rng);
    let dir = random_unit(rng);
    let mut out = vec![];
    let (q1, q2) = (Prepared::new(h1), Prepared::new(h2));
    let at = |d: f64| Pose::from_parts(dir * d, r2);
    // First contact by bisection between overlapping (0.2) and apart (2.0).
    let (mut lo, mut hi) = (0.2, 2.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if full(&Placed { hull: h1, prep: &q1, pose: p1 }, &Placed { hull: h2, prep: &q2, pose: at(mid) }, &mut out)
            .is_some()
        {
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
    let prep = Prepared::new(&hull);
    let law =
        Law { e_star: 1.0e7, g_star: 4.0e6, damp: 0.0, mu: 0.0, mu_r: 0.0, rolling: RollingModel::None, g_twist: 0.0 };
    let pc = PairConst::new(&law, 0.5, 400.0, 0.5, 400.0);
    let still = |x: DVec3| Motion {
        x: V3::new(x.x, x.y, x.z),
        v: V3::zeros(),
        w: V3::zeros(),
        radius_m: 0.5,
        inv_mass: 1.0 / 400.0,
        inv_inertia: nalgebra::Matrix3::identity() / 40.0,
    };
    // Energy and force of the pair at poses (p1, p2), with the features of its points and the
    // faces near the least (a face entering the rounded edge's reach moves δ by 1e-7 of itself,
    // which the differences would see).
    let law_at = |p1: Pose, p2: Pose| {
        let (mut pts, mut along, mut w1) = (vec![], vec![], World::default());
        let pair = (&Placed { hull: &hull, prep: &prep, pose: p1 }, &Placed { hull: &hull, prep: &prep, pose: p2 });
        let found = search(pair, UNIT, (&mut w1, &mut World::default()), (&mut pts, &mut along), false).0?;
        let (mi, mj) = (still(p1.translation), still(p2.translation));
        let mut h = History::default();
        let m = match found.rounded {
            Some(d) => {
                manifold::evaluate_along(&pc, (d, found.n, found.couple), (&pts, &along), (&mi, &mj), &mut h, 1e-9)
            }
            None => manifold::evaluate(&pc, found.n, &pts, &mi, &mj, &mut h, 1e-9),
        };
        let mut key: Vec<u64> = pts.iter().map(|p| p.features).collect();
        let mut kind = 0;
        if found.rounded.is_some() {
            key.extend(w1.near.iter().map(near_id));
            kind = if w1.near.iter().any(|f| f.taper < 1.0) { 2 } else { 1 };
        }
        Some((m, key, kind))
    };
    let mut rng = rand_pcg::Pcg64::seed_from_u64(8);
    let (h, checked, rounded, tapered) = (1e-7, &mut 0, &mut 0, &mut 0);
    for _ in 0..200 {
        let (p1, p2) = touching_poses(&hull, &mut rng, 0.02);
        let (m, features, on_edge) = law_at(p1, p2).expect("they overlap");
        let moved = |d: DVec3, turn: DVec3, second: bool| {
            let shift = |p: Pose| Pose::from_parts(p.translation + d, Rotation::from_scaled_axis(turn) * p.rotation);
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
        *rounded += (on_edge > 0) as usize;
        *tapered += (on_edge == 2) as usize;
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
    eprintln!("{checked} of 200 poses checked, {rounded} rounded, {tapered} with a tapered edge pair");
    assert!(*checked > 150, "{checked} of 200 poses checked");
    assert!(*rounded > 20, "{rounded} of the poses checked on a rounded edge");
}

/// The coke-a hull and one 0.4 times its size, each with its search data.
fn coke_a_two_sizes() -> ((ConvexPolyhedron, Prepared), (ConvexPolyhedron, Prepared)) {
    let hull = crate::shape::convex::shipped_hull("coke-a");
    let small = ConvexPolyhedron::from_convex_hull(&hull.points().iter().map(|p| *p * 0.4).collect::<Vec<_>>())
        .expect("a scaled hull");
    let (prep, small_prep) = (Prepared::new(&hull), Prepared::new(&small));
    ((hull, prep), (small, small_prep))
}

/// The pruned search (the engine's) gives the full search's verdict, normal and points, bit
/// for bit, over 3,000 random pairs of two coke-a hulls of different sizes: overlapping from
/// 1e-6 to 0.2 units, and apart by up to 0.02 (within each other's bounding spheres), where
/// the verdict must be that they do not touch; with the hint another pair left and with its
/// own; and it tries a fraction of the edges.
#[test]
fn the_pruned_search_gives_the_full_searchs_contact() {
    let ((hull, prep), (small, small_prep)) = coke_a_two_sizes();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(21);
    let (mut w1, mut w2) = (World::default(), World::default());
    let (mut touching, mut apart, mut memory) = (0, 0, Memory::default());
    let (mut kept, mut hinted, mut rounded) = (0, 0, 0);
    for k in 0..3000 {
        let h2 = if k % 2 == 0 { &hull } else { &small };
        let overlap = if k % 3 == 0 { -rng.random_range(0.0..0.02) } else { 10f64.powf(rng.random_range(-6.0..-0.7)) };
        let (p1, p2) = touching_pair((&hull, h2), &mut rng, overlap);
        let (a, b) = (
            Placed { hull: &hull, prep: &prep, pose: p1 },
            Placed { hull: h2, prep: if k % 2 == 0 { &prep } else { &small_prep }, pose: p2 },
        );
        let (mut got, mut want, mut got_along, mut want_along) = (vec![], vec![], vec![], vec![]);
        let m = full_along(&a, &b, &mut want, &mut want_along);
        rounded += m.is_some_and(|f| f.rounded.is_some()) as usize;
        // The engine's search, with the hint another pair left (and no candidates), then with
        // its own.
        for pass in 0..2 {
            memory.kept = None;
            let n = depth_points((&a, &b), UNIT, (&mut w1, &mut w2), (&mut got, &mut got_along), &mut memory);
            assert_eq!(n, m, "pair {k}, pass {pass}: normal");
            assert_eq!((&got, &got_along), (&want, &want_along), "pair {k}, pass {pass}: points");
            hinted += (memory.hint != coherent::Hint(0)) as usize;
        }
        let n = search((&a, &b), UNIT, (&mut w1, &mut w2), (&mut got, &mut got_along), true).0;
        assert_eq!((n, &got, &got_along), (m, &want, &want_along), "pair {k}: without a hint");
        if n.is_some() {
            kept += w1.edges.len() + w2.edges.len();
        }
        if n.is_some() {
            touching += 1;
        } else {
            apart += 1;
        }
    }
    assert!(touching > 1500 && apart > 500, "{touching} touching, {apart} apart");
    assert!(rounded > 100, "{rounded} rounded edges of {touching}");
    assert_eq!(hinted, 6000, "every search leaves a hint");
    // And it prunes: of the 54 edges of each hull, 11 to 12 are kept on average (measured).
    let per_hull = kept as f64 / (2 * touching) as f64;
    assert!(per_hull < 0.3 * hull.edges().len() as f64, "{per_hull} edges kept of {}", hull.edges().len());
}

/// A pair's candidates give the full search's contact bit for bit: 300 random pairs of two
/// coke-a hulls of different sizes, each walked 60 steps of a random relative motion (a shift of
/// up to 4e-3 units and a turn of up to 4e-3 rad a step, and a drift along the line of centres
/// that takes some pairs apart and presses others), searched at every step with the pair's
/// memory; most steps of a touching pair take the candidates, and some remake them; most steps
/// of a pair apart are told so by its gap.
#[test]
fn the_candidates_give_the_full_searchs_contact() {
    let ((hull, prep), (small, small_prep)) = coke_a_two_sizes();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let (mut w1, mut w2) = (World::default(), World::default());
    let (mut touching, mut apart, mut kept, mut remade, mut skipped) = (0, 0, 0, 0, 0);
    for k in 0..300 {
        let (h2, prep2) = if k % 2 == 0 { (&hull, &prep) } else { (&small, &small_prep) };
        let overlap = 10f64.powf(rng.random_range(-4.0..-1.5));
        let (mut p1, mut p2) = touching_pair((&hull, h2), &mut rng, overlap);
        let drift = (p2.translation - p1.translation).normalize() * rng.random_range(-1.5e-3..1.0e-3);
        let mut memory = Memory::default();
        for step in 0..60 {
            let (a, b) = (Placed { hull: &hull, prep: &prep, pose: p1 }, Placed { hull: h2, prep: prep2, pose: p2 });
            let (mut got, mut want, mut got_along, mut want_along) = (vec![], vec![], vec![], vec![]);
            let m = full_along(&a, &b, &mut want, &mut want_along);
            let before = memory.near().map(|c| c.reach);
            let usable = memory.touching && memory.near().and_then(|c| c.limit((&a, &b))).is_some();
            let skips = memory.apart_by_gap((&a, &b));
            let n = depth_points((&a, &b), UNIT, (&mut w1, &mut w2), (&mut got, &mut got_along), &mut memory);
            assert_eq!(n, m, "pair {k}, step {step}: normal");
            assert_eq!((&got, &got_along), (&want, &want_along), "pair {k}, step {step}: points");
            if n.is_some() {
                touching += 1;
                kept += usable as usize;
                remade += (memory.near().map(|c| c.reach) != before) as usize;
            } else {
                apart += 1;
                skipped += skips as usize;
            }
            let d = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let turn = random_unit(&mut rng) * rng.random_range(0.0..4e-3);
            p2 = Pose::from_parts(p2.translation + d * 2.3e-3 + drift, Rotation::from_scaled_axis(turn) * p2.rotation);
            p1 = Pose::from_parts(p1.translation, Rotation::from_scaled_axis(-turn * 0.5) * p1.rotation);
        }
    }
    assert!(touching > 5000 && apart > 1000, "{touching} touching steps, {apart} apart");
    assert!(kept > touching / 2, "{kept} of {touching} touching steps took the candidates");
    // Each pair makes its first at its first step: 300 of them.
    assert!(remade > 600, "{remade} steps made or remade them");
    assert!(skipped > apart / 2, "{skipped} of {apart} steps apart were told so by the gap alone");
}

/// The edge axis's P-norm factor is 2^{1/P} to the bit.
#[test]
fn twice_is_two_to_the_reciprocal_norm_exponent() {
    assert_eq!(twice(), 2f64.powf(1.0 / crate::material::manifold::NORM_EXPONENT as f64));
}

/// An axis near the least, told apart from the others: [`axis_id`] packed in one number.
fn near_id(f: &rounded::Near) -> u64 {
    let (kind, k) = axis_id(f.axis);
    (kind as u64) << 40 | k as u64
}

/// Which axis the search chose: (0, face) or (1, face) for a face of the first or second
/// hull, (2, edge pair) for two edges.
fn axis_id(axis: Axis) -> (u8, usize) {
    match axis {
        Axis::Face { first, k } => (u8::from(!first), k),
        Axis::Edges { a, b, .. } => (2, a << 16 | b),
    }
}

/// Where the least axis changes, δ does not jump: the second hull turns by 2 rad in steps of
/// 1e-4 rad at a fixed overlap, through changes of axis; at the steps where the axis changes,
/// δ changes no more than at the others (a lone point for an edge pair would drop it by
/// 2^{-1/P}, 2.2%, 100 times the steps' change). Where it moves from one face of a hull to
/// another, a vertex below both keeps its key, and so its tangential spring.
#[test]
fn the_depth_does_not_jump_where_its_axis_changes() {
    let hull = crate::shape::convex::shipped_hull("coke-a");
    let prep = Prepared::new(&hull);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    let (mut changes, mut worst_change, mut worst_other) = (0, 0.0f64, 0.0f64);
    let mut kept = 0;
    for _ in 0..5 {
        let (p1, p2) = touching_poses(&hull, &mut rng, 0.02);
        let turn_axis = random_unit(&mut rng);
        let mut last: Option<(f64, (u8, usize), Vec<u64>)> = None;
        for step in 0..20_000 {
            let turn = Rotation::from_scaled_axis(turn_axis * (1e-4 * step as f64));
            let p2 = Pose::from_parts(p2.translation, turn * p2.rotation);
            let (mut pts, mut along) = (vec![], vec![]);
            let pair = (&Placed { hull: &hull, prep: &prep, pose: p1 }, &Placed { hull: &hull, prep: &prep, pose: p2 });
            let worlds = (&mut World::default(), &mut World::default());
            let (Some(found), Some(chosen)) = search(pair, UNIT, worlds, (&mut pts, &mut along), false) else {
                last = None;
                continue;
            };
            let p = crate::material::manifold::NORM_EXPONENT;
            let d = found
                .rounded
                .unwrap_or_else(|| pts.iter().map(|q| q.overlap_m.powi(p)).sum::<f64>().powf(1.0 / p as f64));
            let id = axis_id(chosen);
            let keys: Vec<u64> = pts.iter().map(|q| q.features).collect();
            if let Some((d0, id0, keys0)) = &last {
                if id != *id0 {
                    changes += 1;
                    worst_change = worst_change.max((d - d0).abs());
                } else {
                    worst_other = worst_other.max((d - d0).abs());
                }
                if id.0 == id0.0 && id.0 < 2 && id.1 != id0.1 {
                    // Two faces of one hull: the other hull's vertex is a key's low half on the
                    // first hull's faces, its high half on the second's (a rounded edge holds
                    // points below both hulls' faces).
                    let vertex = |k: u64| match id.0 {
                        0 => (k >> 32 == ANY_FACE).then_some(k & 0xffff_ffff),
                        _ => (k & 0xffff_ffff == ANY_FACE).then_some(k >> 32),
                    };
                    for k in keys.iter().filter(|&&k| vertex(k).is_some()) {
                        if let Some(k0) = keys0.iter().find(|&&k0| vertex(k0) == vertex(*k)) {
                            assert_eq!(k, k0, "a vertex below faces {} and {} changed its key", id0.1, id.1);
                            kept += 1;
                        }
                    }
                }
            }
            last = Some((d, id, keys));
        }
    }
    assert!(changes > 20, "{changes} changes of axis");
    assert!(kept > 0, "no change between two faces of one hull with a vertex below both");
    eprintln!("{changes} changes, {kept} vertices kept: at a change {worst_change:.3e}, else {worst_other:.3e}");
    assert!(worst_change <= 2.0 * worst_other, "at a change {worst_change:.3e}, else {worst_other:.3e}");
}
