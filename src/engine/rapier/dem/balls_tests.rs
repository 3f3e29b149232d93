//! Tests of the lists of pairs with a ball and of their lane kernel (the parent module).

use super::*;
use crate::engine::motion::Inertia;
use crate::engine::sphere::batch::Balls;
use crate::engine::ParticleId;
use crate::material::contact::{Law, PairConst};
use crate::scene::schema::RollingModel;
use rapier3d_f64::prelude::SharedShape;

fn class(radius_m: f64, ball: bool) -> DClass {
    DClass {
        shape: SharedShape::ball(1.0),
        faces: vec![],
        solid: None,
        sat: None,
        reach: 1.0,
        ball,
        material: 0,
        radius_m,
        mass_kg: 1.0,
        inertia: Inertia { moments_kg_m2: V3::repeat(1.0), axes: nalgebra::UnitQuaternion::identity() },
        ball_inertia_kg_m2: 1.0,
    }
}

/// Pair constants of coke-like grains for each pair of the three classes of the tests.
fn pair_consts(rolling: RollingModel) -> Vec<PairConst> {
    let law = Law { e_star: 2.7e6, g_star: 1.1e6, damp: 0.54, mu: 0.5, mu_r: 0.2, rolling, g_twist: 0.0 };
    let r = [1.0e-3, 2.5e-3, 2.0e-3];
    let m = r.map(|r: f64| 1000.0 * 4.19 * r.powi(3));
    (0..9).map(|k| PairConst::new(&law, r[k / 3], m[k / 3], r[k % 3], m[k % 3])).collect()
}

/// The lane kernel's view of the test's particles, with their classes' radii (m) and kinds
/// (`tables`), at a step of 1e-4 s.
fn view<'a>(p: &'a Parts, tables: &'a ([f64; 3], [bool; 3]), consts: &'a [PairConst]) -> BallsView<'a> {
    let balls = Balls { x: &p.x, v: &p.v, w: &p.w, class: &p.class, radius_m: &tables.0, consts, n_class: 3 };
    BallsView { balls, ball: &tables.1, dt: 1.0e-4 }
}

/// Touching pairs with a ball (slot pairs, owner first) by testing every pair.
fn touching_brute(p: &Parts, classes: &[DClass]) -> Vec<(usize, usize)> {
    touching_where(p, classes, |a, b| a || b)
}

/// Touching pairs (slot pairs, owner first) whose classes' ball flags pass `kinds`.
fn touching_where(p: &Parts, classes: &[DClass], kinds: fn(bool, bool) -> bool) -> Vec<(usize, usize)> {
    let mut out = vec![];
    for i in 0..p.id.len() {
        for j in 0..p.id.len() {
            let (ci, cj) = (&classes[p.class[i] as usize], &classes[p.class[j] as usize]);
            let owns = ci.radius_m > cj.radius_m || (ci.radius_m == cj.radius_m && p.id[i].0 < p.id[j].0);
            let rs = ci.radius_m + cj.radius_m;
            if i != j && kinds(ci.ball, cj.ball) && owns && (p.x[j] - p.x[i]).norm_squared() < rs * rs {
                out.push((i, j));
            }
        }
    }
    out.sort_unstable();
    out
}

/// Balls of two sizes and hulls (here spheres of their class's radius: the lists list a
/// hull by its bounding sphere) jiggle and drift through a box for 400 steps, with
/// particles removed and added and the springs saved and restored on the way: at every step
/// the lists give exactly the touching pairs with a ball that testing every pair gives, the
/// pairs of two hulls set aside at the last build hold every touching pair of hulls, and each
/// touching pair's springs have seen every step of its contact.
#[test]
fn the_lists_hold_every_touching_pair_at_every_step() {
    let classes = [class(1.0e-3, true), class(2.5e-3, true), class(2.0e-3, false)];
    let tables = ([1.0e-3, 2.5e-3, 2.0e-3], [true, true, false]);
    let mut rng = rand_pcg::Pcg64::new(7, 0xa02bdbf7bb3c0a7);
    use rand::Rng;
    let mut p = Parts::default();
    let mut next_id = 0;
    let add = |p: &mut Parts, rng: &mut rand_pcg::Pcg64, next_id: &mut u64| {
        p.id.push(ParticleId(*next_id));
        *next_id += 1;
        p.class.push(rng.random_range(0..3u16));
        p.x.push(V3::new(rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()) * 0.02);
        p.v.push(V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 0.4);
    };
    for _ in 0..300 {
        add(&mut p, &mut rng, &mut next_id);
    }
    let mut pairs = BallPairs::new(1.0e-3);
    let (mut touching_seen, mut longest, mut hulls_seen) = (0, 0.0f64, 0);
    let mut hull_pairs = std::collections::HashSet::new();
    let mut streak: HashMap<PairKey, f64> = HashMap::new();
    let epsd = pair_consts(RollingModel::Epsd);
    for step in 0..400 {
        for k in 0..p.id.len() {
            let jiggle = V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            let v = p.v[k];
            p.x[k] += v * 1.0e-4 + jiggle * 2.0e-5;
        }
        if step % 97 == 50 {
            let keep: Vec<bool> = (0..p.id.len()).map(|k| k % 7 != 3).collect();
            let mut it = keep.iter();
            p.id.retain(|_| *it.next().unwrap());
            for v in [&mut p.x, &mut p.v] {
                let mut it = keep.iter();
                v.retain(|_| *it.next().unwrap());
            }
            let mut it = keep.iter();
            p.class.retain(|_| *it.next().unwrap());
            for _ in 0..20 {
                add(&mut p, &mut rng, &mut next_id);
            }
            pairs.invalidate();
        }
        if pairs.refresh(&p, &classes) {
            hull_pairs = pairs.take_hull_pairs().into_iter().map(|(i, j)| (i as usize, j as usize)).collect();
        }
        for ij in touching_where(&p, &classes, |a, b| !a && !b) {
            assert!(hull_pairs.contains(&ij), "step {step}: touching hulls {ij:?} not set aside");
            hulls_seen += 1;
        }
        let rs = |a: usize, b: usize| classes[p.class[a] as usize].radius_m + classes[p.class[b] as usize].radius_m;
        let with_ball = |a: usize, b: usize| classes[p.class[a] as usize].ball || classes[p.class[b] as usize].ball;
        // Each touching pair's spring counts the steps it has touched without a break.
        // Under EPSD no pair goes to the lane kernel: every pair with a ball is `eval`'s.
        let on = view(&p, &tables, &epsd);
        pairs.evaluate(&on, |i, j, s| {
            (with_ball(i, j) && (p.x[j] - p.x[i]).norm_squared() < rs(i, j).powi(2)).then(|| {
                s.xi[0] += 1.0;
                s.theta[2] -= 1.0;
                (NO_FORCE, 0.0)
            })
        });
        let mut found: Vec<(usize, usize)> = pairs.hits().map(|h| (h.i, h.j)).collect();
        assert!(found.windows(2).all(|w| w[0] < w[1]), "step {step}: hits not in (owner, partner) order");
        found.sort_unstable();
        let expected = touching_brute(&p, &classes);
        assert_eq!(found, expected, "step {step}");
        touching_seen += expected.len();
        let key = |(i, j): (usize, usize)| (p.id[i].0, p.id[j].0);
        streak = expected.iter().map(|&ij| (key(ij), streak.get(&key(ij)).unwrap_or(&0.0) + 1.0)).collect();
        let held: HashMap<PairKey, History> = pairs.histories().collect();
        assert_eq!(held.len(), streak.len(), "step {step}");
        for (k, n) in &streak {
            let h = held.get(k).unwrap_or_else(|| panic!("step {step}: no springs for {k:?}"));
            assert_eq!((h.xi[0][0], h.theta[2]), (*n, -*n), "step {step}, pair {k:?}");
            longest = longest.max(*n);
        }
        // A checkpoint and restore now and then: the springs come back by ids.
        if step % 61 == 30 {
            let saved: Vec<(PairKey, History)> = pairs.histories().collect();
            pairs.restore(saved.into_iter());
            pairs.invalidate();
        }
    }
    // The test means something only if pairs touched and the lists were rebuilt on the way.
    // Rebuilt by motion too, not only after the removals (4 of them).
    assert!(touching_seen > 1000 && pairs.builds > 8, "{touching_seen} touching, {} builds", pairs.builds);
    assert!(hulls_seen > 100, "{hulls_seen} touching pairs of hulls");
    // And springs were carried through rebuilds, removals and restores.
    assert!(longest > 100.0, "longest contact {longest} steps");
}

/// Balls of two sizes and hulls drift and spin through a box under CDT for 120 steps: the
/// pairs of two balls go to the lane kernel, and each of their hits (force, torques,
/// overlap ratio) and new springs is bit for bit the scalar kernel's,
/// [`DemEngine::ball_pair`]'s operations, on the springs the pair held before the step;
/// pairs with a hull go to `eval`, in their place in (owner, partner) order.
#[test]
fn pairs_of_balls_in_the_lanes_are_the_scalar_kernel_bit_for_bit() {
    use rand::{Rng, SeedableRng};
    let classes = [class(1.0e-3, true), class(2.5e-3, true), class(2.0e-3, false)];
    let tables = ([1.0e-3, 2.5e-3, 2.0e-3], [true, true, false]);
    let consts = pair_consts(RollingModel::Cdt);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let mut p = Parts::default();
    let mut v = |s: f64| V3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * s;
    for k in 0..400u64 {
        p.id.push(ParticleId(k));
        p.class.push((k % 3) as u16);
        p.x.push(v(0.03));
        p.v.push(v(0.2));
        p.w.push(v(100.0));
    }
    let mut pairs = BallPairs::new(1.0e-3);
    let (mut lane_hits, mut hull_hits, mut carried) = (0, 0, 0);
    for step in 0..120 {
        for k in 0..p.id.len() {
            let dx = p.v[k] * 1.0e-4;
            p.x[k] += dx;
        }
        pairs.refresh(&p, &classes);
        let before: HashMap<PairKey, History> = pairs.histories().collect();
        let on = view(&p, &tables, &consts);
        let marker = ContactOut { f: V3::new(1.0, 2.0, 3.0), ..NO_FORCE };
        let rs = |a: usize, b: usize| classes[p.class[a] as usize].radius_m + classes[p.class[b] as usize].radius_m;
        let with_ball = |a: usize, b: usize| classes[p.class[a] as usize].ball || classes[p.class[b] as usize].ball;
        let touch = |i: usize, j: usize| with_ball(i, j) && (p.x[j] - p.x[i]).norm_squared() < rs(i, j).powi(2);
        pairs.evaluate(&on, |i, j, _| touch(i, j).then_some((marker, 0.5)));
        let hits: Vec<BallHit> = pairs.hits().copied().collect();
        let found: Vec<(usize, usize)> = hits.iter().map(|h| (h.i, h.j)).collect();
        assert!(found.windows(2).all(|w| w[0] < w[1]), "step {step}: hits not in (owner, partner) order");
        assert_eq!(found, touching_brute(&p, &classes), "step {step}");
        let after: HashMap<PairKey, History> = pairs.histories().collect();
        for h in &hits {
            let key = (p.id[h.i].0, p.id[h.j].0);
            if !(classes[p.class[h.i] as usize].ball && classes[p.class[h.j] as usize].ball) {
                assert_eq!((h.c.f, h.ratio), (marker.f, 0.5), "step {step}: a pair with a hull is eval's");
                hull_hits += 1;
                continue;
            }
            let (ri, rj) = (classes[p.class[h.i] as usize].radius_m, classes[p.class[h.j] as usize].radius_m);
            let d = p.x[h.j] - p.x[h.i];
            let dist = d.norm_squared().sqrt();
            let overlap = ri + rj - dist;
            let (mut xi, mut theta) = (before.get(&key).map_or([0.0; 3], |h| h.xi[0]), [0.0; 3]);
            carried += (xi != [0.0; 3]) as usize;
            let (bi, bj) = (Kin { v: p.v[h.i], w: p.w[h.i], lever: ri }, Kin { v: p.v[h.j], w: p.w[h.j], lever: rj });
            let pc = &consts[p.class[h.i] as usize * 3 + p.class[h.j] as usize];
            let c =
                evaluate(pc, d * (1.0 / dist), overlap, &bi, &bj, Springs { xi: &mut xi, theta: &mut theta }, 1.0e-4);
            assert_eq!((h.c.f, h.c.ti, h.c.tj), (c.f, c.ti, c.tj), "step {step}, pair {key:?}");
            assert_eq!(h.ratio.to_bits(), (overlap / (2.0 * ri.min(rj))).to_bits());
            assert_eq!(after[&key].xi[0], xi, "step {step}, pair {key:?}");
            lane_hits += 1;
        }
    }
    // Many contacts of each kind, and lasting ones (their springs carried between steps).
    assert!(lane_hits > 2000 && hull_hits > 1000, "{lane_hits} lane hits, {hull_hits} with a hull");
    assert!(carried > lane_hits / 2, "{carried} of {lane_hits} with a spring from the step before");
}
