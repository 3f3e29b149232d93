//! Units policy: everything inside hopper-dem is SI (m, kg, s, Pa, N, J) in f64, and every
//! dimensional name carries its unit (`radius_m`, `dt_s`). Scene files are SI too; nothing
//! converts units anywhere else.

/// Standard gravity, m/s².
pub const GRAVITY_M_PER_S2: f64 = 9.81;
