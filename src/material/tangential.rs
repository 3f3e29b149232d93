//! Tangential contact: Mindlin no-slip spring on the accumulated tangential displacement,
//! viscous damping, and a Coulomb cap.
//!
//! S_t = 8 G* √(R* δ) (Mindlin 1949, no-slip), F_t = -S_t ξ - γ_t v_t with
//! γ_t = -2 √(5/6) β √(S_t m*), capped at |F_t| ≤ μ F_n. On slip the spring is reset so that
//! S_t |ξ| = μ F_n (the LIGGGHTS / EDEM convention). ξ is kept per contact and rotated into the
//! current tangent plane each step with its length preserved.

/// Mindlin tangential stiffness S_t = 8 G* √(R* δ), N/m.
pub fn tangential_stiffness_n_per_m(g_star_pa: f64, r_star_m: f64, overlap_m: f64) -> f64 {
    8.0 * g_star_pa * (r_star_m * overlap_m).sqrt()
}

/// Projects a stored displacement onto the plane normal to `n`, keeping its length, m.
///
/// Between two steps the normal turns by a tiny angle, so the length lost by the projection
/// is a tiny fraction ε = d²/|p|²; the rescale √(1+ε) is then taken as 1 + ε/2 (error below
/// ε²/8, under 1e-12 for ε < 1e-6), and exactly otherwise.
#[inline]
pub fn rotate_into_plane(xi: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    let d = xi[0] * n[0] + xi[1] * n[1] + xi[2] * n[2];
    let p = [xi[0] - d * n[0], xi[1] - d * n[1], xi[2] - d * n[2]];
    let new2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    let lost = d * d;
    if new2 > 0.0 && lost > 0.0 {
        let eps = lost / new2;
        let s = if eps < 1e-6 { 1.0 + 0.5 * eps } else { (1.0 + eps).sqrt() };
        [p[0] * s, p[1] * s, p[2] * s]
    } else {
        p
    }
}

/// One tangential update. `xi` is the stored displacement (already in the tangent plane and
/// advanced by v_t dt), `vt` the tangential relative velocity of the contact point (m/s).
/// Returns the force on body i and updates `xi` on slip.
#[inline]
pub fn mindlin_force(xi: &mut [f64; 3], vt: [f64; 3], st: f64, gamma_t: f64, cap_n: f64) -> [f64; 3] {
    let mut f = [-st * xi[0] - gamma_t * vt[0], -st * xi[1] - gamma_t * vt[1], -st * xi[2] - gamma_t * vt[2]];
    let f2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
    if f2 > cap_n * cap_n {
        let fm = f2.sqrt();
        let s = cap_n / fm;
        f = [f[0] * s, f[1] * s, f[2] * s];
        // Reset the spring to the cap along the force direction: S_t ξ = -F_t.
        if st > 0.0 {
            *xi = [-f[0] / st, -f[1] / st, -f[2] / st];
        }
    }
    f
}
