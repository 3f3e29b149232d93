//! Motion of rigid particles shared by the engines: the orientation update of velocity Verlet,
//! and the angular velocity of a body with anisotropic inertia from its angular momentum.
//!
//! Both engines call these, so that a scene of balls integrates the same way on either.

use crate::math::V3;

/// Advances a unit quaternion (w, x, y, z) by angular velocity ω over dt: q += ½ dt (0, ω) q.
#[inline]
pub fn integrate_orientation(q: &mut [f64; 4], w: &V3, dt: f64) {
    let h = 0.5 * dt;
    let [qw, qx, qy, qz] = *q;
    let d = [
        -w.x * qx - w.y * qy - w.z * qz,
        w.x * qw + w.y * qz - w.z * qy,
        w.y * qw + w.z * qx - w.x * qz,
        w.z * qw + w.x * qy - w.y * qx,
    ];
    let mut nq = [qw + h * d[0], qx + h * d[1], qy + h * d[2], qz + h * d[3]];
    let norm2 = nq.iter().map(|c| c * c).sum::<f64>();
    // The step leaves |q|² = 1 + ε with ε ~ (ω dt / 2)²; one Newton step for 1/√(1 + ε),
    // 1 - ε/2, errs by (3/8) ε², below 4e-13 for |ε| < 1e-6 (and each step corrects the last).
    // A square root and a division otherwise.
    let eps = norm2 - 1.0;
    let inv = if eps.abs() < 1e-6 {
        1.0 - 0.5 * eps
    } else if norm2 > 0.0 {
        1.0 / norm2.sqrt()
    } else {
        1.0
    };
    nq.iter_mut().for_each(|c| *c *= inv);
    *q = nq;
}

/// Principal inertia of a rigid body: the moments and the axes they belong to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Principal moments, kg m².
    pub moments_kg_m2: V3,
    /// Rotation from the principal frame to the body frame.
    pub axes: nalgebra::UnitQuaternion<f64>,
}

/// Angular velocity (world frame, rad/s) of a rigid body of angular momentum `l` (world
/// frame, kg m²/s) at orientation `q` (w, x, y, z): ω = R I⁻¹ Rᵀ L, with R the rotation from
/// the principal frame to the world.
///
/// Hulls carry L through the step: the half kick L += ½ dt T is then exact in the world frame
/// and needs no gyroscopic term, L is conserved to round-off without torque, and ω follows
/// the orientation. (Kicking ω with an explicit gyroscopic term instead is first order: the
/// closing half kick sees the half-step ω.)
#[inline]
pub fn angular_velocity(l: &V3, q: &[f64; 4], inertia: &Inertia) -> V3 {
    let body = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = body * inertia.axes;
    r.transform_vector(&r.inverse_transform_vector(l).component_div(&inertia.moments_kg_m2))
}

/// Angular momentum (world frame, kg m²/s) of a rigid body turning at `w` at orientation `q`.
#[inline]
pub fn angular_momentum(w: &V3, q: &[f64; 4], inertia: &Inertia) -> V3 {
    let body = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = body * inertia.axes;
    r.transform_vector(&r.inverse_transform_vector(w).component_mul(&inertia.moments_kg_m2))
}

/// Inverse inertia tensor (world frame, 1/(kg m²)) of a rigid body at orientation `q`: R I⁻¹ Rᵀ.
#[inline]
pub fn inverse_inertia(q: &[f64; 4], inertia: &Inertia) -> nalgebra::Matrix3<f64> {
    let body = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = (body * inertia.axes).to_rotation_matrix().into_inner();
    r * nalgebra::Matrix3::from_diagonal(&inertia.moments_kg_m2.map(|m| 1.0 / m)) * r.transpose()
}

/// Turns a rigid body of angular momentum `l` (world frame, constant over the drift) by one
/// step `dt`, and returns its angular velocity at the new orientation. The turn uses ω at the
/// orientation half a step on (explicit midpoint), so that it is second order in ω dt like the
/// translation; a body with isotropic inertia turns exactly as [`integrate_orientation`].
#[inline]
pub fn drift_rotation(q: &mut [f64; 4], l: &V3, inertia: &Inertia, dt: f64) -> V3 {
    let mut half = *q;
    integrate_orientation(&mut half, &angular_velocity(l, q, inertia), 0.5 * dt);
    integrate_orientation(q, &angular_velocity(l, &half, inertia), dt);
    angular_velocity(l, q, inertia)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere spinning at a constant ω about a fixed axis turns by |ω| t: the quaternion
    /// must stay (cos ½|ω|t, sin ½|ω|t n). Each step turns it by 2 atan(½ ω dt) instead of
    /// ω dt (the increment is first order, then renormalised), so after N steps the angle is
    /// short by N (ω dt)³ / 12 (measured: 8.3e-6 rad for ω dt = 1e-3): the tolerance is that
    /// plus 10%. The norm must stay 1 to 1e-12, through the Newton renormalisation
    /// (ω dt = 1e-4, 1e-3) and the exact one (4e-3).
    #[test]
    fn orientation_follows_a_constant_spin() {
        for (spin, dt) in [(10.0, 1e-5), (100.0, 1e-5), (400.0, 1e-5)] {
            let axis = V3::new(1.0, -2.0, 0.5).normalize();
            let w = axis * spin;
            let mut q = [1.0, 0.0, 0.0, 0.0];
            let steps = 100_000;
            for _ in 0..steps {
                integrate_orientation(&mut q, &w, dt);
            }
            let half = 0.5 * spin * dt * steps as f64;
            let want = [half.cos(), axis.x * half.sin(), axis.y * half.sin(), axis.z * half.sin()];
            let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-12, "|q| = {norm} (ω dt = {})", spin * dt);
            // Same rotation: q and -q are one orientation.
            let dot: f64 = q.iter().zip(&want).map(|(a, b)| a * b).sum();
            let angle = 2.0 * dot.abs().min(1.0).acos();
            // Plus 5e-8: the resolution of acos next to 1 (√(2 · 1.1e-16) ≈ 1.5e-8).
            let tol = 1.1 * steps as f64 * (spin * dt).powi(3) / 12.0 + 5e-8;
            assert!(angle < tol, "off by {angle:.2e} rad (tolerance {tol:.1e}), ω dt = {}", spin * dt);
        }
    }

    /// A torque-free asymmetric body turning near its unstable (intermediate) axis: angular
    /// momentum is kept to round-off, and the rotational energy to the scheme's error, second
    /// order in ω dt (here |ω| dt = 2e-4 over 20,000 steps, about 4 radians: measured drift
    /// 8e-10, tolerance 1e-7).
    #[test]
    fn a_free_asymmetric_body_keeps_energy_and_momentum() {
        let inertia = Inertia {
            moments_kg_m2: V3::new(1.0, 2.0, 3.0),
            axes: nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1),
        };
        let dt = 1e-5;
        let mut q = [1.0, 0.0, 0.0, 0.0];
        let mut w = V3::new(3.0, 20.0, 1.0);
        let measure = |q: &[f64; 4], w: &V3| {
            let body = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
            let r = body * inertia.axes;
            let wb = r.inverse_transform_vector(w);
            let lb = inertia.moments_kg_m2.component_mul(&wb);
            (0.5 * wb.dot(&lb), r.transform_vector(&lb))
        };
        let (e0, l0) = measure(&q, &w);
        let l = angular_momentum(&w, &q, &inertia);
        for _ in 0..20_000 {
            w = drift_rotation(&mut q, &l, &inertia, dt);
        }
        let (e1, l1) = measure(&q, &w);
        assert!(((e1 - e0) / e0).abs() < 1e-7, "energy {e0} -> {e1}: {:.2e}", (e1 - e0) / e0);
        assert!((l1 - l0).norm() < 1e-12 * l0.norm(), "momentum {l0} -> {l1}");
    }
}
