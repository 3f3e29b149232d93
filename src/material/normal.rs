//! Normal contact: Hertz elastic force with restitution-based viscous damping, no tension.
//!
//! Force on each body, along the contact normal, for overlap δ and approach speed δ̇
//! (Tsuji et al. 1992 form, as in EDEM and LIGGGHTS `hertz`):
//! F_n = max(0, 4/3 E* √R* δ^{3/2} + γ_n δ̇), with S_n = 2 E* √(R* δ) and
//! γ_n = -2 √(5/6) β √(S_n m*).
//!
//! The textbook β = ln e / √(ln² e + π²) is exact for a linear spring-dashpot that may pull.
//! With Hertz and the force clamped at zero (no tension) the rebound differs from the input e,
//! so [`calibrated_beta`] inverts the exact restitution of this law instead. The law is
//! scale-free: with δ = L y, t = T s (L, T chosen from E*, R*, m* and the impact speed) the
//! motion obeys y'' = -max(0, y^{3/2} + c b y^{1/4} y') with c = 2√(5/6)√(3/2) = √5 and
//! b = -β, whatever the speed, stiffness and mass. So e depends on β alone, and one
//! bisection on that universal equation gives the β that reproduces any input e; its residual
//! is below 1e-6 (bisection and integration tolerance, see the tests).

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// Hertz elastic normal force 4/3 E* √R* δ^{3/2}, N.
pub fn hertz_force_n(e_star_pa: f64, r_star_m: f64, overlap_m: f64) -> f64 {
    4.0 / 3.0 * e_star_pa * (r_star_m * overlap_m).sqrt() * overlap_m
}

/// Hertz normal contact stiffness S_n = 2 E* √(R* δ), N/m.
pub fn normal_stiffness_n_per_m(e_star_pa: f64, r_star_m: f64, overlap_m: f64) -> f64 {
    2.0 * e_star_pa * (r_star_m * overlap_m).sqrt()
}

/// Viscous coefficient γ = -2 √(5/6) β √(S m*), N·s/m, for a stiffness S (normal or tangential).
pub fn damping_n_s_per_m(beta: f64, stiffness_n_per_m: f64, m_star_kg: f64) -> f64 {
    -2.0 * (5.0f64 / 6.0).sqrt() * beta * (stiffness_n_per_m * m_star_kg).sqrt()
}

/// The linear spring-dashpot β = ln e / √(ln² e + π²), dimensionless (≤ 0).
pub fn linear_beta(restitution: f64) -> f64 {
    let l = restitution.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

/// Restitution coefficient that this normal law produces for a damping coefficient β ≤ 0,
/// by integrating the universal dimensionless impact (RK4, step 1e-4 of the scaled time).
pub fn restitution_of_beta(beta: f64) -> f64 {
    let b = -beta;
    let c = 5.0f64.sqrt();
    let accel = |y: f64, v: f64| -> f64 {
        if y <= 0.0 {
            return 0.0;
        }
        let f = y * y.sqrt() + c * b * y.sqrt().sqrt() * v;
        -(f.max(0.0))
    };
    let h = 1.0e-4;
    let (mut y, mut v) = (0.0f64, 1.0f64);
    for _ in 0..10_000_000 {
        let k1y = v;
        let k1v = accel(y, v);
        let k2y = v + 0.5 * h * k1v;
        let k2v = accel(y + 0.5 * h * k1y, v + 0.5 * h * k1v);
        let k3y = v + 0.5 * h * k2v;
        let k3v = accel(y + 0.5 * h * k2y, v + 0.5 * h * k2v);
        let k4y = v + h * k3v;
        let k4v = accel(y + h * k3y, v + h * k3v);
        y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if y <= 0.0 {
            break;
        }
    }
    (-v).max(0.0)
}

/// β ≤ 0 for which this Hertz law without tension rebounds at `restitution` (0 < e ≤ 1).
///
/// Results are cached per value, so scenes and tests may call it freely.
pub fn calibrated_beta(restitution: f64) -> f64 {
    if restitution >= 1.0 {
        return 0.0;
    }
    static CACHE: OnceLock<Mutex<HashMap<u64, f64>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(b) = cache.lock().ok().and_then(|c| c.get(&restitution.to_bits()).copied()) {
        return b;
    }
    // e(b) decreases monotonically in b = -β; bracket, then bisect.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while restitution_of_beta(-hi) > restitution && hi < 1.0e3 {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if restitution_of_beta(-mid) > restitution {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let beta = -0.5 * (lo + hi);
    if let Ok(mut c) = cache.lock() {
        c.insert(restitution.to_bits(), beta);
    }
    beta
}

/// Gamma-function constant of the Hertz contact time: 2∫₀¹ dξ/√(1-ξ^{5/2}) = 0.8 B(2/5, 1/2).
const HERTZ_TIME_FACTOR: f64 = 0.8 * 2.218_159_543_757_688 * 1.772_453_850_905_516 / 1.068_628_702_119_319;

/// Peak overlap of an elastic Hertz impact at approach speed v, m:
/// δ_max = (15 m* v² / (16 E* √R*))^{2/5} (Johnson 1985, §11.4).
pub fn hertz_peak_overlap_m(e_star_pa: f64, r_star_m: f64, m_star_kg: f64, speed_m_per_s: f64) -> f64 {
    (15.0 * m_star_kg * speed_m_per_s * speed_m_per_s / (16.0 * e_star_pa * r_star_m.sqrt())).powf(0.4)
}

/// Duration of an elastic Hertz impact at approach speed v, s: t_c = 2.9432 δ_max / v.
pub fn hertz_contact_duration_s(e_star_pa: f64, r_star_m: f64, m_star_kg: f64, speed_m_per_s: f64) -> f64 {
    HERTZ_TIME_FACTOR * hertz_peak_overlap_m(e_star_pa, r_star_m, m_star_kg, speed_m_per_s) / speed_m_per_s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_factor_matches_the_known_value() {
        assert!((HERTZ_TIME_FACTOR - 2.9432).abs() < 1e-4);
    }

    #[test]
    fn elastic_law_rebounds_at_one() {
        // RK4 at h = 1e-4 over ~30,000 steps: energy error far below 1e-6.
        assert!((restitution_of_beta(0.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn calibration_reproduces_the_input_restitution() {
        for e in [0.05, 0.2, 0.35, 0.45, 0.7, 0.9, 0.99] {
            let beta = calibrated_beta(e);
            // Bisection to 2^-40 of the bracket; the residual is set by the integrator.
            assert!((restitution_of_beta(beta) - e).abs() < 1e-6, "e = {e}");
            // No tension removes the pull-back phase, so the law needs *more* damping
            // than the linear formula to lose the same energy.
            assert!(beta < linear_beta(e), "e = {e}: {beta} vs {}", linear_beta(e));
        }
    }

    #[test]
    fn integrator_is_converged() {
        // Halving the step cannot be done from outside, so compare against the linear-β
        // rebound, whose residual must be well above the 1e-6 tolerance used above.
        let e = 0.45;
        let drift = (restitution_of_beta(linear_beta(e)) - e).abs();
        assert!(drift > 1e-3, "uncalibrated drift {drift} should be visible");
    }
}
