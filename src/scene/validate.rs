//! Field-by-field checks of a parsed scene. Every problem is collected, with its field path,
//! so that a user fixes a file in one pass.
//!
//! Comparisons are written `!(a < b)` on purpose: a NaN fails them and is reported.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::diagnostics::{suggest, Problem};
use super::schema::*;
use std::collections::{BTreeSet, HashSet};

/// Collects problems into a list while checks run.
#[derive(Default)]
pub struct Checker {
    /// Errors found so far.
    pub errors: Vec<Problem>,
    /// Warnings found so far.
    pub warnings: Vec<Problem>,
}

impl Checker {
    pub(crate) fn err(&mut self, p: Problem) {
        self.errors.push(p);
    }

    fn positive(&mut self, path: String, what: &str, v: f64, unit: &str) {
        if !(v.is_finite() && v > 0.0) {
            self.err(Problem::new(path, format!("{what} must be positive and finite, got {v} {unit}")));
        }
    }

    fn finite3(&mut self, path: String, v: &Vec3) {
        if v.iter().any(|c| !c.is_finite()) {
            self.err(Problem::new(path, format!("{v:?} has a non-finite component")));
        }
    }

    fn nonzero3(&mut self, path: String, v: &Vec3) {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            self.err(Problem::new(path, format!("normal {v:?} must be a non-zero finite vector")));
        }
    }

    fn known(&mut self, path: String, what: &str, name: &str, known: &BTreeSet<String>) -> bool {
        if known.contains(name) {
            return true;
        }
        let hint = suggest(name, known.iter().map(String::as_str));
        self.err(Problem::new(path, format!("no {what} \"{name}\"; {hint}")));
        false
    }
}

/// Checks materials: density, shear modulus and Poisson's ratio.
pub fn check_materials(c: &mut Checker, f: &SceneFile) {
    if f.materials.is_empty() {
        c.err(
            Problem::new("materials", "no materials defined")
                .help("add e.g. `\"coke\": (density: 1000.0, shear_modulus: 1.0e7, poisson: 0.25)`"),
        );
    }
    for (name, m) in &f.materials {
        let p = format!("materials.{name}");
        c.positive(format!("{p}.density"), "density", m.density, "kg/m3");
        c.positive(format!("{p}.shear_modulus"), "shear modulus", m.shear_modulus, "Pa");
        if !(m.poisson > -1.0 && m.poisson < 0.5) {
            c.err(
                Problem::new(format!("{p}.poisson"), format!("Poisson's ratio {} is outside (-1, 0.5)", m.poisson))
                    .help("granular solids are typically 0.2 to 0.35"),
            );
        }
    }
}

/// Checks interactions: names, ranges, duplicates.
pub fn check_interactions(c: &mut Checker, f: &SceneFile, mats: &BTreeSet<String>) {
    let mut seen = HashSet::new();
    for (i, it) in f.interactions.iter().enumerate() {
        let p = format!("interactions[{i}]");
        c.known(format!("{p}.a"), "material", &it.a, mats);
        c.known(format!("{p}.b"), "material", &it.b, mats);
        let key = ordered(&it.a, &it.b);
        if !seen.insert(key.clone()) {
            c.err(
                Problem::new(p.clone(), format!("pair ({}, {}) is given twice", key.0, key.1))
                    .help("keep one entry per unordered pair"),
            );
        }
        if !(it.restitution > 0.0 && it.restitution <= 1.0) {
            c.err(Problem::new(
                format!("{p}.restitution"),
                format!("restitution {} is outside (0, 1]", it.restitution),
            ));
        }
        if !(it.friction.is_finite() && it.friction >= 0.0) {
            c.err(Problem::new(format!("{p}.friction"), format!("friction {} must be >= 0", it.friction)));
        }
        if !(it.rolling_friction.is_finite() && it.rolling_friction >= 0.0) {
            c.err(Problem::new(
                format!("{p}.rolling_friction"),
                format!("rolling friction {} must be >= 0", it.rolling_friction),
            ));
        }
    }
}

/// An unordered pair of names, smaller first.
pub fn ordered(a: &str, b: &str) -> (String, String) {
    if a <= b {
        (a.to_string(), b.to_string())
    } else {
        (b.to_string(), a.to_string())
    }
}

/// Checks classes: names, materials, diameters, count / mass-fraction rules.
pub fn check_classes(c: &mut Checker, f: &SceneFile, mats: &BTreeSet<String>) {
    if f.classes.is_empty() {
        c.err(Problem::new("classes", "no size classes defined"));
    }
    let mut names = HashSet::new();
    let used_by_particles: HashSet<&str> = f.particles.iter().map(|p| p.class.as_str()).collect();
    let (mut n_count, mut n_frac) = (0, 0);
    let mut sum = 0.0;
    for (i, cl) in f.classes.iter().enumerate() {
        let p = format!("classes[{i}]");
        if !names.insert(cl.name.as_str()) {
            c.err(Problem::new(format!("{p}.name"), format!("class name \"{}\" is used twice", cl.name)));
        }
        c.known(format!("{p}.material"), "material", &cl.material, mats);
        c.positive(format!("{p}.diameter"), "diameter", cl.diameter, "m");
        match (cl.count, cl.mass_fraction) {
            (Some(_), Some(_)) => {
                c.err(Problem::new(p.clone(), "gives both count and mass_fraction").help("keep exactly one of them"))
            }
            (Some(_), None) => n_count += 1,
            (None, Some(x)) => {
                n_frac += 1;
                sum += x;
                if !(x > 0.0 && x <= 1.0) {
                    c.err(Problem::new(format!("{p}.mass_fraction"), format!("mass fraction {x} is outside (0, 1]")));
                }
            }
            (None, None) if !used_by_particles.contains(cl.name.as_str()) => c.err(
                Problem::new(p.clone(), format!("class \"{}\" gives neither count nor mass_fraction", cl.name))
                    .help("give one, or use the class in `particles`"),
            ),
            (None, None) => {}
        }
    }
    if n_count > 0 && n_frac > 0 {
        c.err(
            Problem::new("classes", "some classes give count and others mass_fraction")
                .help("all classes give count, or all give mass_fraction"),
        );
    }
    if n_frac > 0 {
        if (sum - 1.0).abs() > 1e-6 {
            c.err(
                Problem::new("classes", format!("mass fractions sum to {sum}, not 1 (tolerance 1e-6)"))
                    .help("adjust the fractions so they add up to 1"),
            );
        }
        match f.total_mass {
            None => c.err(
                Problem::new("total_mass", "classes give mass fractions but total_mass is missing")
                    .help("add `total_mass: <kg>,`"),
            ),
            Some(m) => c.positive("total_mass".into(), "total mass", m, "kg"),
        }
    }
}

/// Checks that every material pair the scene can produce has an interaction.
pub fn check_pairs_present(c: &mut Checker, f: &SceneFile) {
    let have: HashSet<(String, String)> = f.interactions.iter().map(|i| ordered(&i.a, &i.b)).collect();
    let class_mats: BTreeSet<&str> = f.classes.iter().map(|c| c.material.as_str()).collect();
    let mut needed: Vec<((String, String), String)> = vec![];
    for a in &class_mats {
        for b in &class_mats {
            if a <= b {
                needed.push((ordered(a, b), "particle-particle".into()));
            }
        }
        for w in &f.walls {
            needed.push((ordered(a, w.material()), format!("particle-wall (wall \"{}\")", w.name())));
        }
    }
    let mut reported = HashSet::new();
    for (key, why) in needed {
        if !have.contains(&key)
            && f.materials.contains_key(&key.0)
            && f.materials.contains_key(&key.1)
            && reported.insert(key.clone())
        {
            c.err(
                Problem::new("interactions", format!("no interaction for the {why} pair ({}, {})", key.0, key.1)).help(format!(
                    "add `(a: \"{}\", b: \"{}\", restitution: 0.5, friction: 0.5, rolling_friction: 0.1)` with your values",
                    key.0, key.1
                )),
            );
        }
    }
}

/// Checks walls: names, materials and geometry.
pub fn check_walls(c: &mut Checker, f: &SceneFile, mats: &BTreeSet<String>) {
    let mut names = HashSet::new();
    for (i, w) in f.walls.iter().enumerate() {
        let p = format!("walls[{i}]");
        if !names.insert(w.name()) {
            c.err(Problem::new(format!("{p}.name"), format!("wall name \"{}\" is used twice", w.name())));
        }
        c.known(format!("{p}.material"), "material", w.material(), mats);
        match w {
            WallSpec::Plane { point, normal, .. } => {
                c.finite3(format!("{p}.point"), point);
                c.nonzero3(format!("{p}.normal"), normal);
            }
            WallSpec::Box { min, max, .. } => {
                c.finite3(format!("{p}.min"), min);
                c.finite3(format!("{p}.max"), max);
                if (0..3).any(|k| min[k] >= max[k]) {
                    c.err(Problem::new(
                        format!("{p}.max"),
                        format!("max {max:?} must exceed min {min:?} on every axis"),
                    ));
                }
            }
            WallSpec::Cylinder { radius, z_min, z_max, .. } => {
                c.positive(format!("{p}.radius"), "radius", *radius, "m");
                if !(z_min < z_max) {
                    c.err(Problem::new(format!("{p}.z_max"), format!("z_max {z_max} must exceed z_min {z_min}")));
                }
            }
            WallSpec::Cone { z_bottom, r_bottom, z_top, r_top, .. } => {
                if !(z_bottom < z_top) {
                    c.err(Problem::new(format!("{p}.z_top"), format!("z_top {z_top} must exceed z_bottom {z_bottom}")));
                }
                if !(*r_bottom >= 0.0 && *r_top >= 0.0 && r_bottom + r_top > 0.0) {
                    c.err(Problem::new(
                        format!("{p}.r_bottom"),
                        format!("rim radii {r_bottom}, {r_top} must be >= 0 and not both 0"),
                    ));
                }
            }
            WallSpec::Disk { center, normal, radius, hole_radius, .. } => {
                c.finite3(format!("{p}.center"), center);
                c.nonzero3(format!("{p}.normal"), normal);
                c.positive(format!("{p}.radius"), "radius", *radius, "m");
                if let Some(h) = hole_radius {
                    if !(*h >= 0.0 && h < radius) {
                        c.err(Problem::new(
                            format!("{p}.hole_radius"),
                            format!("hole radius {h} must be in [0, radius = {radius})"),
                        ));
                    }
                }
            }
            WallSpec::PwHopper { .. } => {}
            WallSpec::Mesh { scale, offset, .. } => {
                c.positive(format!("{p}.scale"), "scale", *scale, "m per file unit");
                if offset.iter().any(|x| !x.is_finite()) {
                    c.err(Problem::new(format!("{p}.offset"), format!("offset {offset:?} is not finite")));
                }
            }
        }
    }
}

/// Checks wall groups (before they expand into primitives).
pub fn check_wall_groups(c: &mut Checker, f: &SceneFile) {
    let mats: BTreeSet<String> = f.materials.keys().cloned().collect();
    for (i, w) in f.walls.iter().enumerate() {
        let WallSpec::PwHopper {
            gate_material,
            diameter,
            cylinder_height,
            cone_half_angle_deg,
            outlet_diameter,
            z_outlet,
            ..
        } = w
        else {
            continue;
        };
        let p = format!("walls[{i}]");
        c.known(format!("{p}.gate_material"), "material", gate_material, &mats);
        c.positive(format!("{p}.diameter"), "diameter", *diameter, "m");
        c.positive(format!("{p}.cylinder_height"), "cylinder height", *cylinder_height, "m");
        c.positive(format!("{p}.outlet_diameter"), "outlet diameter", *outlet_diameter, "m");
        if !(outlet_diameter < diameter) {
            c.err(Problem::new(
                format!("{p}.outlet_diameter"),
                format!("outlet {outlet_diameter} m must be narrower than the cylinder, {diameter} m"),
            ));
        }
        if !(*cone_half_angle_deg > 0.0 && *cone_half_angle_deg < 89.0) {
            c.err(
                Problem::new(
                    format!("{p}.cone_half_angle_deg"),
                    format!("half-angle {cone_half_angle_deg} deg is outside (0, 89)"),
                )
                .help("PW top hoppers are 30 to 60 deg from the vertical"),
            );
        }
        if !z_outlet.is_finite() {
            c.err(Problem::new(format!("{p}.z_outlet"), "must be finite"));
        }
    }
}

/// Checks placed particles.
pub fn check_particles(c: &mut Checker, f: &SceneFile) {
    let classes: BTreeSet<String> = f.classes.iter().map(|c| c.name.clone()).collect();
    for (i, p) in f.particles.iter().enumerate() {
        let path = format!("particles[{i}]");
        c.known(format!("{path}.class"), "class", &p.class, &classes);
        c.finite3(format!("{path}.position"), &p.position);
        c.finite3(format!("{path}.velocity"), &p.velocity);
        c.finite3(format!("{path}.angular_velocity"), &p.angular_velocity);
    }
}

/// Checks stages and their references to walls.
pub fn check_stages(c: &mut Checker, f: &SceneFile) {
    if f.stages.is_empty() {
        c.err(Problem::new("stages", "no stages").help("add e.g. `Run(time: 0.01)`"));
    }
    let walls: BTreeSet<String> = f.walls.iter().map(|w| w.name().to_string()).collect();
    let fills = f.classes.iter().any(|c| c.count.is_some() || c.mass_fraction.is_some());
    for (i, s) in f.stages.iter().enumerate() {
        let p = format!("stages[{i}]");
        match s {
            StageSpec::Fill { source, max_time } => {
                if !fills {
                    c.err(Problem::new(p.clone(), "Fill has nothing to insert: no class gives count or mass_fraction"));
                }
                if let Some(t) = max_time {
                    c.positive(format!("{p}.max_time"), "max_time", *t, "s");
                }
                match source {
                    FillSource::Pour { center, radius, mass_rate, speed, .. } => {
                        c.finite3(format!("{p}.source.center"), center);
                        c.positive(format!("{p}.source.radius"), "inlet radius", *radius, "m");
                        c.positive(format!("{p}.source.mass_rate"), "mass rate", *mass_rate, "kg/s");
                        if !(speed.is_finite() && *speed >= 0.0) {
                            c.err(Problem::new(format!("{p}.source.speed"), format!("speed {speed} must be >= 0")));
                        }
                    }
                    FillSource::Packed { region } => check_region(c, &format!("{p}.source.region"), region),
                }
            }
            StageSpec::Settle { until, max_time } => {
                let SettleUntil::KineticEnergyPerMassBelow(k) = until;
                c.positive(format!("{p}.until"), "kinetic energy threshold", *k, "J/kg");
                c.positive(format!("{p}.max_time"), "max_time", *max_time, "s");
                let after_packed =
                    i == 0 || matches!(f.stages[i - 1], StageSpec::Fill { source: FillSource::Packed { .. }, .. });
                if after_packed {
                    c.warnings.push(Problem::new(
                        format!("{p}.until"),
                        format!(
                            "the particles start this settle at rest, so its kinetic energy is below {k:e} J/kg at time zero; \
                             the settle ends only once the energy has fallen below the limit from one check to the next, \
                             i.e. after the charge has fallen, landed and come to rest again"
                        ),
                    ));
                }
            }
            StageSpec::Discharge { open, until, max_time, .. } => {
                for (k, name) in open.iter().enumerate() {
                    c.known(format!("{p}.open[{k}]"), "wall", name, &walls);
                }
                if let DischargeUntil::DischargedFraction(x) = until {
                    if !(*x > 0.0 && *x <= 1.0) {
                        c.err(Problem::new(format!("{p}.until"), format!("discharged fraction {x} is outside (0, 1]")));
                    }
                }
                c.positive(format!("{p}.max_time"), "max_time", *max_time, "s");
            }
            StageSpec::Run { time } => c.positive(format!("{p}.time"), "time", *time, "s"),
        }
    }
}

fn check_region(c: &mut Checker, p: &str, r: &Region) {
    match r {
        Region::Cylinder { radius, z_min, z_max } => {
            c.positive(format!("{p}.radius"), "radius", *radius, "m");
            if !(z_min < z_max) {
                c.err(Problem::new(format!("{p}.z_max"), format!("z_max {z_max} must exceed z_min {z_min}")));
            }
        }
        Region::Box { min, max } => {
            if (0..3).any(|k| !(min[k] < max[k])) {
                c.err(Problem::new(format!("{p}.max"), format!("max {max:?} must exceed min {min:?} on every axis")));
            }
        }
    }
}

/// Checks the top-level scalars: gravity, dt form, measure, output, skin.
pub fn check_globals(c: &mut Checker, f: &SceneFile) {
    if f.name.trim().is_empty() {
        c.err(Problem::new("name", "scene name is empty"));
    }
    c.finite3("gravity".into(), &f.gravity);
    match f.dt {
        TimeStep::Fixed(dt) => c.positive("dt".into(), "time step", dt, "s"),
        TimeStep::RayleighFraction(x) => {
            if !(x > 0.0 && x <= 1.0) {
                c.err(
                    Problem::new("dt", format!("Rayleigh fraction {x} is outside (0, 1]")).help("0.1 to 0.3 is usual"),
                );
            }
        }
    }
    if f.measure.radial_bins == 0 {
        c.err(Problem::new("measure.radial_bins", "needs at least 1 bin"));
    }
    if f.measure.discharge_samples == 0 {
        c.err(Problem::new("measure.discharge_samples", "needs at least 1 sample"));
    }
    c.positive("measure.stall_threshold".to_string(), "stall threshold", f.measure.stall_threshold, "s");
    c.positive("measure.rate_window".to_string(), "rate window", f.measure.rate_window, "s");
    if let Some(e) = f.output.every {
        c.positive("output.every".into(), "output interval", e, "s");
    }
    if let Some(e) = f.output.frame_every {
        c.positive("output.frame_every".into(), "frame interval", e, "s");
    }
    if let Some(e) = f.output.checkpoint_every {
        c.positive("output.checkpoint_every".into(), "checkpoint interval", e, "s");
    }
    if let Some(s) = f.neighbor_skin {
        c.positive("neighbor_skin".into(), "neighbour skin", s, "m");
    }
    if let Some(g) = f.hull_reuse_gap {
        if !(g.is_finite() && (0.0..=super::MAX_HULL_REUSE_GAP).contains(&g)) {
            c.err(
                Problem::new(
                    "hull_reuse_gap",
                    format!(
                        "the gap error of manifold reuse must lie in 0 ..= {:e} of the smallest diameter, got {g}",
                        super::MAX_HULL_REUSE_GAP
                    ),
                )
                .help(format!(
                    "give a fraction such as 1e-5 (0 reuses only pairs that did not move), or remove the field for the default {:e}",
                    super::DEFAULT_HULL_REUSE_GAP
                )),
            );
        }
    }
}
