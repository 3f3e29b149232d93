//! The model's one vector type and its conversions. Inside the library every 3-vector is
//! [`V3`] (nalgebra's f64 3-vector); files and the engine boundary carry plain `[f64; 3]`
//! (SI), converted with [`v3`] and [`arr`]; Rapier's own vector type appears only inside the
//! rapier engine, where it calls Rapier.

/// f64 3-vector, SI units of whatever it holds.
pub type V3 = nalgebra::Vector3<f64>;

/// A `[f64; 3]` of a file or a `Frame` as a [`V3`].
#[inline]
pub fn v3(a: [f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

/// A [`V3`] as the `[f64; 3]` of a file or a `Frame`.
#[inline]
pub fn arr(v: &V3) -> [f64; 3] {
    [v.x, v.y, v.z]
}
