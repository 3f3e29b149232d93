//! The pour stream: particles enter through a horizontal disk-shaped inlet at a mass rate and
//! a downward speed.
//!
//! Insertion happens in events, one every Δt_ins, into the slab of the inlet's cylinder that
//! the previous batch has left since (height 1.5 d_max: speed·Δt + ½ g Δt² = 1.5 d_max). Each
//! event tops the inserted mass up to `mass_rate · (t + Δt_ins)`. Classes are drawn from the
//! counts still to insert, weighted by those counts, so the stream carries the feed's mass
//! fractions on average and the exact counts in total. A particle that finds no free place is
//! deferred to the next event, never placed overlapping.

use super::{random_orientation, touches_walls, Occupancy, ATTEMPTS};
use crate::engine::{Frame, NewParticle};
use crate::geometry::{Wall, V3};
use rand::Rng;
use rand_pcg::Pcg64;

/// Highest solid fraction a random insertion slab can take; validation keeps the stream below.
pub const MAX_SLAB_SOLID_FRACTION: f64 = 0.3;

/// State of one pour stream (saved in checkpoints).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Pour {
    center: V3,
    radius_m: f64,
    mass_rate_kg_per_s: f64,
    speed_m_per_s: f64,
    /// Interval between insertion events, s.
    pub interval_s: f64,
    slab_m: f64,
    /// Particles still to insert per class: (class, bounding radius m, mass kg, count).
    remaining: Vec<(u16, f64, f64, u64)>,
    /// Bounding over equivalent radius per class id (1 for spheres), for the particles already in.
    pub bound_factor: Vec<f64>,
    inserted_mass_kg: f64,
    /// Insertion events held so far.
    pub events: u64,
    /// Particle placements deferred to a later event for lack of room.
    pub deferred: u64,
    pending: Option<usize>,
}

impl Pour {
    /// A stream for the given classes (class id, radius m, mass kg, count).
    pub fn new(
        center: [f64; 3],
        radius_m: f64,
        mass_rate: f64,
        speed: f64,
        gravity_m_per_s2: f64,
        classes: Vec<(u16, f64, f64, u64)>,
    ) -> Pour {
        let d_max = 2.0 * classes.iter().map(|c| c.1).fold(0.0, f64::max);
        let slab = 1.5 * d_max;
        // speed t + g t^2 / 2 = slab
        let g = gravity_m_per_s2.max(1e-9);
        let interval = (-speed + (speed * speed + 2.0 * g * slab).sqrt()) / g;
        Pour {
            center: V3::new(center[0], center[1], center[2]),
            radius_m,
            mass_rate_kg_per_s: mass_rate,
            speed_m_per_s: speed,
            interval_s: interval,
            slab_m: slab,
            remaining: classes,
            bound_factor: vec![],
            inserted_mass_kg: 0.0,
            events: 0,
            deferred: 0,
            pending: None,
        }
    }

    /// Particles still to insert.
    pub fn remaining(&self) -> u64 {
        self.remaining.iter().map(|c| c.3).sum()
    }

    /// Mass inserted so far, kg.
    pub fn inserted_mass_kg(&self) -> f64 {
        self.inserted_mass_kg
    }

    fn draw(&mut self, rng: &mut Pcg64) -> Option<usize> {
        if let Some(k) = self.pending.take() {
            return Some(k);
        }
        let total = self.remaining();
        if total == 0 {
            return None;
        }
        let mut pick = rng.random_range(0..total);
        for (k, c) in self.remaining.iter().enumerate() {
            if pick < c.3 {
                return Some(k);
            }
            pick -= c.3;
        }
        None
    }

    /// One insertion event at `elapsed_s` since the stage began, given the current particles
    /// and walls. Returns the particles to insert now.
    pub fn event(&mut self, elapsed_s: f64, frame: &Frame, walls: &[Wall], rng: &mut Pcg64) -> Vec<NewParticle> {
        self.events += 1;
        let d_max = self.slab_m / 1.5;
        let (z_top, z_bot) = (self.center.z, self.center.z - self.slab_m);
        let mut occ = Occupancy::new(d_max);
        for ((x, r), c) in frame.position_m.iter().zip(&frame.radius_m).zip(&frame.class) {
            if x[2] > z_bot - d_max && x[2] < z_top + d_max {
                occ.add(V3::new(x[0], x[1], x[2]), r * self.bound_factor.get(*c as usize).copied().unwrap_or(1.0));
            }
        }
        let target = self.mass_rate_kg_per_s * (elapsed_s + self.interval_s);
        let mut out = vec![];
        while self.inserted_mass_kg < target {
            let Some(k) = self.draw(rng) else { break };
            let (class, r, m, _) = self.remaining[k];
            let Some(x) = self.place(r, &occ, walls, rng) else {
                self.pending = Some(k);
                self.deferred += 1;
                break;
            };
            occ.add(x, r);
            self.remaining[k].3 -= 1;
            self.inserted_mass_kg += m;
            out.push(NewParticle {
                class,
                position_m: [x.x, x.y, x.z],
                velocity_m_per_s: [0.0, 0.0, -self.speed_m_per_s],
                angular_velocity_rad_per_s: [0.0; 3],
                orientation: random_orientation(rng),
            });
        }
        out
    }

    fn place(&self, r: f64, occ: &Occupancy, walls: &[Wall], rng: &mut Pcg64) -> Option<V3> {
        let rr = self.radius_m - r;
        if rr <= 0.0 {
            return None;
        }
        for _ in 0..ATTEMPTS {
            let rho = rr * rng.random::<f64>().sqrt();
            let phi = rng.random_range(0.0..std::f64::consts::TAU);
            let z = rng.random_range(self.center.z - self.slab_m + r..self.center.z - r);
            let x = V3::new(self.center.x + rho * phi.cos(), self.center.y + rho * phi.sin(), z);
            if !occ.overlaps(&x, r, 0.01 * r) && !touches_walls(walls, &x, r) {
                return Some(x);
            }
        }
        None
    }
}
