//! Property tests of the scene loader: random valid scenes validate; every random mutation of
//! one (a value out of range, a name that does not resolve, a missing pair, a cut-off file)
//! is refused with a message that names the file, and the loader never panics.

use hopper_dem::scene;
use proptest::prelude::*;
use std::path::Path;

/// The parameters of a random valid scene.
#[derive(Debug, Clone)]
struct Params {
    density: f64,
    shear_modulus: f64,
    poisson: f64,
    restitution: f64,
    friction: f64,
    rolling_friction: f64,
    diameters_m: Vec<f64>,
    counts: Vec<u32>,
    dt_fraction: f64,
    run_s: f64,
    seed: u64,
}

fn params() -> impl Strategy<Value = Params> {
    (
        (500.0..8000.0f64, 1e6..1e10f64, 0.0..0.45f64),
        (0.05..=1.0f64, 0.0..1.5f64, 0.0..0.5f64),
        prop::collection::vec((1e-3..2e-2f64, 1u32..50), 1..4),
        (0.01..0.35f64, 1e-3..0.1f64, any::<u64>()),
    )
        .prop_map(|((density, g, nu), (e, mu, mu_r), classes, (dt, t, seed))| Params {
            density,
            shear_modulus: g,
            poisson: nu,
            restitution: e,
            friction: mu,
            rolling_friction: mu_r,
            diameters_m: classes.iter().map(|c| c.0).collect(),
            counts: classes.iter().map(|c| c.1).collect(),
            dt_fraction: dt,
            run_s: t,
            seed,
        })
}

/// RON text of the scene.
fn text(p: &Params) -> String {
    let classes: Vec<String> = p
        .diameters_m
        .iter()
        .zip(&p.counts)
        .enumerate()
        .map(|(i, (d, n))| format!(r#"(name: "c{i}", material: "grain", diameter: {d:e}, count: {n})"#))
        .collect();
    format!(
        r#"Scene(
    name: "random",
    seed: {seed},
    dt: RayleighFraction({dt}),
    materials: {{
        "grain": (density: {rho}, shear_modulus: {g:e}, poisson: {nu}),
        "steel": (density: 7800.0, shear_modulus: 7.0e10, poisson: 0.3),
    }},
    interactions: [
        (a: "grain", b: "grain", restitution: {e}, friction: {mu}, rolling_friction: {mu_r}),
        (a: "grain", b: "steel", restitution: {e}, friction: {mu}, rolling_friction: {mu_r}),
    ],
    classes: [ {classes} ],
    walls: [ Box(name: "box", material: "steel", min: (0.0, 0.0, 0.0), max: (0.2, 0.2, 0.4), open_top: true) ],
    stages: [
        Fill(source: Packed(region: Box(min: (0.0, 0.0, 0.0), max: (0.2, 0.2, 0.2)))),
        Run(time: {t}),
    ],
)
"#,
        seed = p.seed,
        dt = p.dt_fraction,
        rho = p.density,
        g = p.shear_modulus,
        nu = p.poisson,
        e = p.restitution,
        mu = p.friction,
        mu_r = p.rolling_friction,
        classes = classes.join(", "),
        t = p.run_s,
    )
}

/// One way to break a valid scene: what to replace, and with what.
fn mutation(p: &Params, kind: usize, cut: f64) -> String {
    let t = text(p);
    let d0 = format!("diameter: {:e}", p.diameters_m[0]);
    let sub = |from: &str, to: &str| {
        assert!(t.contains(from), "mutation {kind}: {from:?} not in the scene");
        t.replacen(from, to, 1)
    };
    match kind {
        0 => sub(&d0, &format!("diameter: {:e}", -p.diameters_m[0])),
        1 => sub(&format!("density: {}", p.density), "density: 0.0"),
        2 => sub(&format!("poisson: {}", p.poisson), "poisson: 0.5"),
        3 => sub(&format!("restitution: {}", p.restitution), &format!("restitution: {}", 1.0 + p.restitution)),
        4 => sub(&format!("friction: {}, rolling", p.friction), &format!("friction: {}, rolling", -0.1 - p.friction)),
        5 => sub(r#"material: "grain", diameter"#, r#"material: "gravel", diameter"#),
        6 => sub(r#"        (a: "grain", b: "steel""#, r#"        // (a: "grain", b: "steel""#),
        7 => sub(&format!("RayleighFraction({})", p.dt_fraction), "RayleighFraction(1.5)"),
        8 => sub(&format!("Run(time: {})", p.run_s), &format!("Run(time: {})", -p.run_s)),
        9 => sub(r#"name: "random","#, r#"name: "random", colour: "red","#),
        10 => sub("shear_modulus: 7.0e10", "shear_modulus: -7.0e10"),
        11 => sub(&format!("seed: {}", p.seed), "seed: -1"),
        _ => {
            // Cut the file short anywhere before its closing parenthesis.
            let end = t.rfind(')').expect("a closing parenthesis");
            let at = ((cut * end as f64) as usize).min(end.saturating_sub(1));
            let at = (0..=at).rev().find(|&i| t.is_char_boundary(i)).unwrap_or(0);
            t[..at].to_string()
        }
    }
}

/// What the message of each mutation must name: the field, the bad name, or (for a cut-off
/// file) the line and column.
const EXPECT: [&str; 13] = [
    "diameter",
    "density",
    "poisson",
    "restitution",
    "friction",
    "gravel",
    "steel",
    "dt: Rayleigh fraction 1.5",
    "time",
    "colour",
    "shear_modulus",
    "random-scene.ron:3:",
    "random-scene.ron:",
];

fn load(text: &str) -> std::thread::Result<Result<(), String>> {
    let path = Path::new("random-scene.ron");
    std::panic::catch_unwind(|| scene::load_str(path, text).map(|_| ()).map_err(|e| e.to_string()))
}

proptest! {
    // No regression files in the source tree: a failure prints its minimal input instead.
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_valid_scenes_validate(p in params()) {
        let t = text(&p);
        match load(&t) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => prop_assert!(false, "valid scene refused: {e}\n{t}"),
            Err(_) => prop_assert!(false, "the loader panicked on\n{t}"),
        }
    }

    #[test]
    fn random_mutations_are_refused_with_a_message(p in params(), kind in 0usize..13, cut in 0.0..1.0f64) {
        let t = mutation(&p, kind, cut);
        match load(&t) {
            Ok(Err(e)) => {
                prop_assert!(e.contains("random-scene.ron"), "mutation {kind}: message does not name the file: {e}");
                let want = EXPECT[kind.min(EXPECT.len() - 1)];
                prop_assert!(e.contains(want), "mutation {kind}: message lacks {want:?}: {e}");
            }
            Ok(Ok(())) => prop_assert!(false, "mutation {kind} was accepted:\n{t}"),
            Err(_) => prop_assert!(false, "mutation {kind}: the loader panicked on\n{t}"),
        }
    }
}
