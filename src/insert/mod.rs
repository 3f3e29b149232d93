//! Insertion of particles: random sequential addition into a region (`Packed` fills) and the
//! pour stream (`pour`). Every insertion is seeded from the run's one generator, never overlaps
//! particles already present or a wall, and reports what it placed and rejected.

pub mod pour;

use crate::engine::NewParticle;
use crate::geometry::Wall;
use crate::math::V3;
use crate::scene::schema::Region;
use rand::Rng;
use rand_pcg::Pcg64;
use std::collections::HashMap;

/// Candidate positions tried per particle before it is rejected.
pub const ATTEMPTS: usize = 2000;

/// A hash grid of occupied spheres, for overlap tests during insertion.
#[derive(Debug, Default)]
pub struct Occupancy {
    cell_m: f64,
    cells: HashMap<(i64, i64, i64), Vec<(V3, f64)>>,
}

impl Occupancy {
    /// An empty grid whose cells fit the largest diameter, m.
    pub fn new(max_diameter_m: f64) -> Occupancy {
        Occupancy { cell_m: max_diameter_m.max(1e-9), cells: HashMap::new() }
    }

    fn key(&self, x: &V3) -> (i64, i64, i64) {
        ((x.x / self.cell_m).floor() as i64, (x.y / self.cell_m).floor() as i64, (x.z / self.cell_m).floor() as i64)
    }

    /// Adds a sphere.
    pub fn add(&mut self, x: V3, r: f64) {
        let k = self.key(&x);
        self.cells.entry(k).or_default().push((x, r));
    }

    /// Whether a sphere at `x` of radius `r` (at most half the cell) overlaps any stored one,
    /// with a clearance `gap_m`.
    pub fn overlaps(&self, x: &V3, r: f64, gap_m: f64) -> bool {
        let (a, b, c) = self.key(x);
        for i in a - 1..=a + 1 {
            for j in b - 1..=b + 1 {
                for k in c - 1..=c + 1 {
                    if let Some(v) = self.cells.get(&(i, j, k)) {
                        if v.iter().any(|(y, s)| (y - x).norm_squared() < (r + s + gap_m).powi(2)) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }
}

/// Whether a sphere touches any of the walls.
pub fn touches_walls(walls: &[Wall], x: &V3, r: f64) -> bool {
    let mut tmp = Vec::new();
    walls.iter().any(|w| {
        tmp.clear();
        w.contacts(x, r, &mut tmp);
        !tmp.is_empty()
    })
}

/// A uniformly random unit quaternion (Shoemake 1992).
pub fn random_orientation(rng: &mut Pcg64) -> [f64; 4] {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    [a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin(), b * (tau * u3).cos()]
}

/// A random point of a region at least `margin` inside its boundary, if the region is wide
/// enough.
fn sample_region(region: &Region, margin: f64, rng: &mut Pcg64) -> Option<V3> {
    match region {
        Region::Box { min, max } => {
            let mut p = V3::zeros();
            for k in 0..3 {
                let (lo, hi) = (min[k] + margin, max[k] - margin);
                if lo >= hi {
                    return None;
                }
                p[k] = rng.random_range(lo..hi);
            }
            Some(p)
        }
        Region::Cylinder { radius, z_min, z_max } => {
            let (rr, lo, hi) = (radius - margin, z_min + margin, z_max - margin);
            if rr <= 0.0 || lo >= hi {
                return None;
            }
            let rho = rr * rng.random::<f64>().sqrt();
            let phi = rng.random_range(0.0..std::f64::consts::TAU);
            Some(V3::new(rho * phi.cos(), rho * phi.sin(), rng.random_range(lo..hi)))
        }
    }
}

/// Places particles of the given classes (radius per class) at random in a region, largest
/// first, without overlap (clearance 1% of the smaller radius) with each other, with
/// `occupied`, or with `walls`. Returns the particles and the number rejected.
pub fn packed(
    region: &Region,
    classes: &[(u16, f64, u64)],
    occupied: &mut Occupancy,
    walls: &[Wall],
    rng: &mut Pcg64,
) -> (Vec<NewParticle>, usize) {
    let mut order: Vec<(u16, f64, u64)> = classes.to_vec();
    order.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut out = vec![];
    let mut rejected = 0;
    for (class, r, count) in order {
        for _ in 0..count {
            let mut placed = false;
            for _ in 0..ATTEMPTS {
                let Some(x) = sample_region(region, r * 1.01, rng) else {
                    break;
                };
                if occupied.overlaps(&x, r, 0.01 * r) || touches_walls(walls, &x, r * 1.01) {
                    continue;
                }
                occupied.add(x, r);
                out.push(NewParticle {
                    class,
                    position_m: [x.x, x.y, x.z],
                    velocity_m_per_s: [0.0; 3],
                    angular_velocity_rad_per_s: [0.0; 3],
                    orientation: random_orientation(rng),
                });
                placed = true;
                break;
            }
            if !placed {
                rejected += 1;
            }
        }
    }
    (out, rejected)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn packed_fill_never_overlaps_and_stays_inside() {
        let region = Region::Box { min: [0.0; 3], max: [0.05, 0.05, 0.05] };
        let mut occ = Occupancy::new(0.01);
        let mut rng = Pcg64::seed_from_u64(3);
        let (ps, rej) = packed(&region, &[(0, 0.001, 300), (1, 0.005, 10)], &mut occ, &[], &mut rng);
        assert_eq!((ps.len(), rej), (310, 0));
        for (a, p) in ps.iter().enumerate() {
            let ra = if p.class == 0 { 0.001 } else { 0.005 };
            assert!(p.position_m.iter().all(|c| *c >= ra && *c <= 0.05 - ra));
            for q in &ps[a + 1..] {
                let rb = if q.class == 0 { 0.001 } else { 0.005 };
                let d: f64 = (0..3).map(|k| (p.position_m[k] - q.position_m[k]).powi(2)).sum::<f64>().sqrt();
                assert!(d >= ra + rb, "overlap");
            }
        }
    }
}
