//! The pour stream: particles enter through a horizontal disk-shaped inlet at a mass rate and
//! a downward speed.
//!
//! Insertion is by extrusion along the stream, as LIGGGHTS's `fix insert/stream` does: events
//! one every Δt_ins, each into the slab of the inlet's cylinder, extruded upstream from the
//! inlet face, that the previous batch has left since (height 1.5 d_max: speed·Δt + ½ g Δt² =
//! 1.5 d_max). The inlet radius bounds the particle centres (default; they may reach past it by
//! their radius, LIGGGHTS's `all_in no`) or whole particles. Each
//! event tops the inserted mass up to `mass_rate · (t + Δt_ins)`. Classes are drawn from the
//! counts still to insert, weighted by those counts, so the stream carries the feed's mass
//! fractions on average and the exact counts in total. Each event places its batch largest
//! first. A particle that finds no free place is deferred to the next event, never placed
//! overlapping.

use super::{random_orientation, touches_walls, Occupancy, ATTEMPTS};
use crate::engine::{Frame, NewParticle};
use crate::geometry::Wall;
use crate::math::V3;
use rand::Rng;
use rand_pcg::Pcg64;

/// State of one pour stream (saved in checkpoints).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Pour {
    center: V3,
    radius_m: f64,
    /// The radius bounds centres (else whole particles).
    centres: bool,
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
    /// Classes (indices into `remaining`) drawn but not yet placed, already taken off its counts.
    pending: Vec<usize>,
}

impl Pour {
    /// A stream for the given classes (class id, radius m, mass kg, count); `centres`: the
    /// inlet radius bounds the particle centres, else whole particles.
    pub fn new(
        center: [f64; 3],
        radius_m: f64,
        centres: bool,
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
            centres,
            mass_rate_kg_per_s: mass_rate,
            speed_m_per_s: speed,
            interval_s: interval,
            slab_m: slab,
            remaining: classes,
            bound_factor: vec![],
            inserted_mass_kg: 0.0,
            events: 0,
            deferred: 0,
            pending: vec![],
        }
    }

    /// Particles still to insert (deferred ones included).
    pub fn remaining(&self) -> u64 {
        self.remaining.iter().map(|c| c.3).sum::<u64>() + self.pending.len() as u64
    }

    /// Mass inserted so far, kg.
    pub fn inserted_mass_kg(&self) -> f64 {
        self.inserted_mass_kg
    }

    /// Draws a class weighted by the counts still to insert and takes it off them.
    fn draw(&mut self, rng: &mut Pcg64) -> Option<usize> {
        let total: u64 = self.remaining.iter().map(|c| c.3).sum();
        if total == 0 {
            return None;
        }
        let mut pick = rng.random_range(0..total);
        for (k, c) in self.remaining.iter_mut().enumerate() {
            if pick < c.3 {
                c.3 -= 1;
                return Some(k);
            }
            pick -= c.3;
        }
        None
    }

    /// One insertion event at `elapsed_s` since the stage began, given the current particles
    /// and walls. Returns the particles to insert now. The event first draws the classes that
    /// top the stream up to the feed (after those deferred before), then places them largest
    /// first, which packs a polydisperse slab far denser than placing them in drawn order.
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
        let mut batch = std::mem::take(&mut self.pending);
        let mut mass = self.inserted_mass_kg + batch.iter().map(|&k| self.remaining[k].2).sum::<f64>();
        while mass < target {
            let Some(k) = self.draw(rng) else { break };
            mass += self.remaining[k].2;
            batch.push(k);
        }
        // Largest first; ties keep the drawn order.
        batch.sort_by(|&a, &b| self.remaining[b].1.total_cmp(&self.remaining[a].1));
        let mut out = vec![];
        for k in batch {
            let (class, r, m, _) = self.remaining[k];
            let Some(x) = self.place(r, &occ, walls, rng) else {
                self.pending.push(k);
                self.deferred += 1;
                continue;
            };
            occ.add(x, r);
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
        // Centres: anywhere in the slab's cylinder; whole particles: a radius in from its sides.
        let inset = if self.centres { 0.0 } else { r };
        let rr = self.radius_m - inset;
        if rr <= 0.0 {
            return None;
        }
        for _ in 0..ATTEMPTS {
            let rho = rr * rng.random::<f64>().sqrt();
            let phi = rng.random_range(0.0..std::f64::consts::TAU);
            let z = rng.random_range(self.center.z - self.slab_m + inset..self.center.z - inset);
            let x = V3::new(self.center.x + rho * phi.cos(), self.center.y + rho * phi.sin(), z);
            if !occ.overlaps(&x, r, 0.01 * r) && !touches_walls(walls, &x, r) {
                return Some(x);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Coke of 3 / 9 / 14.16 mm (density 1000 kg/m³) in the reduced hopper's mass fractions
    /// (0.377 / 0.371 / 0.252), 0.15 kg: (class, radius m, mass kg, count).
    fn coke() -> Vec<(u16, f64, f64, u64)> {
        let m = |d: f64| 1000.0 * std::f64::consts::PI / 6.0 * d.powi(3);
        vec![(0, 1.5e-3, m(3e-3), 4000), (1, 4.5e-3, m(9e-3), 146), (2, 7.08e-3, m(14.16e-3), 25)]
    }

    /// Pours the stream with every particle falling freely from its insertion (no collisions):
    /// the previous batches are where a stream in free flight leaves them. Returns the pour and
    /// the inserted particles (class, insertion time s, centre m).
    fn free_stream(pour: &mut Pour, g: f64) -> Vec<(u16, f64, V3)> {
        let mut rng = Pcg64::seed_from_u64(5);
        let radius = |c: u16| coke()[c as usize].1;
        let mut placed: Vec<(u16, f64, V3)> = vec![];
        let mut t = 0.0;
        while pour.remaining() > 0 && t < 5.0 {
            let mut frame = Frame::default();
            for (c, t0, x) in &placed {
                let s = t - t0;
                let z = x.z - pour.speed_m_per_s * s - 0.5 * g * s * s;
                frame.id.push(crate::engine::ParticleId(frame.id.len() as u64));
                frame.class.push(*c);
                frame.position_m.push([x.x, x.y, z]);
                frame.radius_m.push(radius(*c));
            }
            let before = pour.inserted_mass_kg();
            for p in pour.event(t, &frame, &[], &mut rng) {
                placed.push((p.class, t, V3::new(p.position_m[0], p.position_m[1], p.position_m[2])));
            }
            // Each event tops the stream up to the feed: mass_rate (t + interval), to one particle.
            if pour.remaining() > 0 {
                let target = pour.mass_rate_kg_per_s * (t + pour.interval_s);
                assert!(
                    pour.inserted_mass_kg() >= target - coke()[2].2,
                    "t {t}: {} of {target}",
                    pour.inserted_mass_kg()
                );
            }
            assert!(pour.inserted_mass_kg() >= before);
            t += pour.interval_s;
        }
        placed
    }

    #[test]
    fn a_stream_at_an_inlet_solid_fraction_of_0_48_is_inserted_whole_on_time_in_the_feed_mix() {
        // LIGGGHTS's insert/stream case: 0.3 kg/s through a disk of 0.02 m radius at 0.5 m/s:
        // Q / (rho v pi R^2) = 0.3 / (1000 0.5 pi 0.02^2) = 0.477.
        let (rate, radius, speed, g) = (0.3, 0.02, 0.5, 9.81);
        assert!((rate / (1000.0 * speed * std::f64::consts::PI * radius * radius) - 0.477).abs() < 1e-3);
        let mut pour = Pour::new([0.0, 0.0, 1.0], radius, true, rate, speed, g, coke());
        let placed = free_stream(&mut pour, g);
        assert_eq!(pour.remaining(), 0);
        assert_eq!(pour.deferred, 0, "no placement waited for room");
        let total: f64 = coke().iter().map(|c| c.2 * c.3 as f64).sum();
        // On time: the last event is within one interval of total / rate.
        let last = placed.iter().map(|p| p.1).fold(0.0, f64::max);
        assert!(
            (last - total / rate).abs() <= pour.interval_s,
            "last event at {last} s, feed ends at {} s",
            total / rate
        );
        // The inserted mass per class is the feed's, in the first and the second half of the
        // stream alike (within 4 sd of the multinomial draw of each half).
        for half in [0.0, 0.5] {
            let in_half: Vec<&(u16, f64, V3)> =
                placed.iter().filter(|p| p.1 >= half * last && (p.1 < (half + 0.5) * last || half > 0.0)).collect();
            let mass = |c: u16| in_half.iter().filter(|p| p.0 == c).count() as f64 * coke()[c as usize].2;
            let m: f64 = (0..3).map(mass).sum();
            for (c, feed) in [(0, 0.377), (1, 0.371), (2, 0.252)] {
                let n = in_half.iter().filter(|p| p.0 == c).count() as f64;
                let sd = feed * (1.0 / n.max(1.0)).sqrt();
                assert!((mass(c) / m - feed).abs() < 4.0 * sd + 0.01, "class {c} in half {half}: {}", mass(c) / m);
            }
        }
        // The radius bounds the centres: none beyond it, and coarse particles reach past it.
        let rho = |x: &V3| (x.x * x.x + x.y * x.y).sqrt();
        assert!(placed.iter().all(|p| rho(&p.2) <= radius + 1e-12));
        assert!(placed.iter().any(|p| p.0 == 2 && rho(&p.2) + 7.08e-3 > radius));
    }

    #[test]
    fn whole_particles_stay_inside_the_inlet() {
        let mut pour = Pour::new([0.0, 0.0, 1.0], 0.03, false, 0.05, 0.5, 9.81, coke());
        let placed = free_stream(&mut pour, 9.81);
        let rho = |x: &V3| (x.x * x.x + x.y * x.y).sqrt();
        assert!(placed.iter().all(|p| rho(&p.2) + coke()[p.0 as usize].1 <= 0.03 + 1e-12));
        assert_eq!(pour.remaining(), 0);
    }
}
