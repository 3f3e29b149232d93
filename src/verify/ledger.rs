//! Energy bookkeeping contact by contact on the rapier engine's DEM law: every manifold's work
//! in every half kick against the change of its elastic energy, so that a run's energy error
//! is split among the contacts that made it.
//!
//! Why the split is exact: under velocity Verlet a body's kinetic energy changes only in the
//! two half kicks of a step, and each is linear in the forces of one evaluation. A kick
//! ΔP = F dt/2 changes P²/2m by ΔP·(v_before + v_after)/2, and a kick ΔL = τ dt/2 changes
//! ½ L·I⁻¹L by ΔL·(ω_before + ω_after)/2 at the orientation it is applied at. So each contact's
//! share of the kick is known, and its energy error over a step (from one frame to the next) is
//! its work in the step's second half kick and the next step's first, less what its elastic
//! energy U gained. What the contacts do not book (the orientation drift at fixed L, pairs the
//! ledger does not record: balls with balls or walls, gravity) is left as `unbooked`.

use crate::engine::rapier::dem::ledger::{ContactRecord, Partner};
use crate::engine::rapier::dem::DemEngine;
use crate::engine::{Engine, Frame};
use crate::math::V3;
use std::collections::{BTreeMap, HashMap};

/// A normal that turned by more than this within a step (1e-3 rad) marks a change.
const TURN_COS: f64 = 0.999_999_500_000_041_7;

/// A run's energy change split by contact, each part a fraction of the start's kinetic energy.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Split {
    /// Kinetic energy at the start, J.
    pub start_j: f64,
    /// Change of kinetic plus elastic energy from the start to the end.
    pub total: f64,
    /// Hull (or ball) pairs, at steps where a manifold's point features or its normal changed.
    pub pair_change: f64,
    /// Pairs, at the other steps (and the step a contact ends).
    pub pair_smooth: f64,
    /// Bodies on wall pieces, at steps with a change.
    pub wall_change: f64,
    /// Bodies on wall pieces, at the other steps.
    pub wall_smooth: f64,
    /// What no recorded contact did.
    pub unbooked: f64,
}

/// A contact's state at its last evaluation: its elastic energy (J), its work in the next
/// step's first half kick (J), its features and normal.
#[derive(Debug, Clone, Copy)]
struct Last {
    u: f64,
    w_next: f64,
    features: u64,
    normal: V3,
}

/// Steps `e` (which must start with no contact, the ledger on or not) by `dt` for `steps` and
/// splits its energy change by contact.
pub fn split(e: &mut DemEngine, dt: f64, steps: u64) -> Split {
    e.keep_ledger(true);
    let mut f = Frame::default();
    e.frame(&mut f);
    let mut out = Split { start_j: f.kinetic_energy_j(), ..Split::default() };
    let (mut ke, mut u, mut w_next) = (out.start_j, 0.0, 0.0);
    // Ordered, so that the sums are the same from run to run.
    let mut last: BTreeMap<(u64, Partner), Last> = BTreeMap::new();
    for _ in 0..steps {
        e.step(dt).unwrap_or_else(|err| panic!("{err}"));
        e.frame(&mut f);
        let records = e.take_ledger();
        let kicks = Kicks::new(&f, &records);
        let (mut w_now, mut w_after, mut u_now) = (0.0, 0.0, 0.0);
        let mut seen = BTreeMap::new();
        for r in &records {
            let (w2, w1) = kicks.work(r, dt);
            let key = (r.i, r.j);
            let before = last.get(&key).copied();
            let (u0, w0) = before.map_or((0.0, 0.0), |b| (b.u, b.w_next));
            let changed = before.is_some_and(|b| b.features != r.features || b.normal.dot(&r.normal) < TURN_COS);
            *out.part(r.j, changed) += w0 + w2 + r.out.elastic_j - u0;
            seen.insert(key, Last { u: r.out.elastic_j, w_next: w1, features: r.features, normal: r.normal });
            (w_now, w_after, u_now) = (w_now + w2, w_after + w1, u_now + r.out.elastic_j);
        }
        // A contact that ended did its last work in this step's first half kick.
        for (key, b) in std::mem::take(&mut last).into_iter().filter(|(k, _)| !seen.contains_key(k)) {
            *out.part(key.1, false) += b.w_next - b.u;
        }
        last = seen;
        let ke_now = f.kinetic_energy_j();
        out.unbooked += ke_now - ke - (w_next + w_now);
        (ke, u, w_next) = (ke_now, u_now, w_after);
    }
    out.total = ke + u - out.start_j;
    for x in [
        &mut out.total,
        &mut out.pair_change,
        &mut out.pair_smooth,
        &mut out.wall_change,
        &mut out.wall_smooth,
        &mut out.unbooked,
    ] {
        *x /= out.start_j;
    }
    out
}

impl Split {
    /// The part a contact with `partner` books into.
    fn part(&mut self, partner: Partner, changed: bool) -> &mut f64 {
        match (partner, changed) {
            (Partner::Particle(_), true) => &mut self.pair_change,
            (Partner::Particle(_), false) => &mut self.pair_smooth,
            (Partner::Wall(_), true) => &mut self.wall_change,
            (Partner::Wall(_), false) => &mut self.wall_smooth,
        }
    }
}

/// The end-of-step velocities of the bodies in a step's records, and the total force and torque
/// on each (what the next step's first half kick applies).
struct Kicks<'a> {
    f: &'a Frame,
    index: HashMap<u64, usize>,
    total: HashMap<u64, (V3, V3)>,
}

impl<'a> Kicks<'a> {
    fn new(f: &'a Frame, records: &[ContactRecord]) -> Kicks<'a> {
        let index = f.id.iter().enumerate().map(|(k, id)| (id.0, k)).collect();
        let mut total: HashMap<u64, (V3, V3)> = HashMap::new();
        for r in records {
            let a = total.entry(r.i).or_insert((V3::zeros(), V3::zeros()));
            (a.0, a.1) = (a.0 + r.out.f, a.1 + r.out.ti);
            if let Partner::Particle(j) = r.j {
                let b = total.entry(j).or_insert((V3::zeros(), V3::zeros()));
                (b.0, b.1) = (b.0 - r.out.f, b.1 + r.out.tj);
            }
        }
        Kicks { f, index, total }
    }

    /// Record `r`'s work (J) in this step's second half kick and in the next step's first.
    fn work(&self, r: &ContactRecord, dt: f64) -> (f64, f64) {
        let mut w = self.body(r.i, &r.mi, r.out.f, r.out.ti, dt);
        if let Partner::Particle(j) = r.j {
            let wj = self.body(j, &r.mj, -r.out.f, r.out.tj, dt);
            w = (w.0 + wj.0, w.1 + wj.1);
        }
        w
    }

    /// The work of force `force` and torque `torque` on body `id` (motion `m` at the
    /// evaluation, mid-step velocities) in the two half kicks that use them.
    fn body(&self, id: u64, m: &crate::material::manifold::Motion, force: V3, torque: V3, dt: f64) -> (f64, f64) {
        let k = self.index[&id];
        let (v_end, w_end) = (V3::from(self.f.velocity_m_per_s[k]), V3::from(self.f.angular_velocity_rad_per_s[k]));
        let (f_all, t_all) = self.total[&id];
        let (v_next, w_next) = (v_end + f_all * (0.5 * dt * m.inv_mass), w_end + m.inv_inertia * t_all * (0.5 * dt));
        let half = 0.25 * dt;
        let second = half * (force.dot(&(m.v + v_end)) + torque.dot(&(m.w + w_end)));
        let first = half * (force.dot(&(v_end + v_next)) + torque.dot(&(w_end + w_next)));
        (second, first)
    }
}
