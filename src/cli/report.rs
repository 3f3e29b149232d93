//! What `hopper-dem run` prints at the end: the figures a user looks at first.

use hopper_dem::output::summary::Summary;
use std::path::Path;

/// Prints the run's headline figures and where the files are.
pub fn print_run(s: &Summary, dir: &Path) {
    println!("scene {} on engine {}: {} particles, {} steps of {:.3e} s, {:.4} s simulated in {:.1} s ({:.3e} particle-steps/s)",
        s.scene, s.engine, s.n_particles, s.steps, s.dt, s.simulated_time, s.wall_time, s.particle_steps_per_second);
    for st in &s.stages {
        println!(
            "  {:<9} {:>8.4} -> {:>8.4} s  {}{}",
            st.kind,
            st.start_time,
            st.end_time,
            if st.completed { "" } else { "[limit] " },
            st.ended_by
        );
    }
    let mb = &s.mass_balance;
    println!("  mass: inserted {:.5} kg ({}) = in bin {:.5} kg ({}) + discharged {:.5} kg ({}) + escaped {:.5} kg ({}); {} not inserted",
        mb.inserted_kg, mb.inserted, mb.in_bin_kg, mb.in_bin, mb.discharged_kg, mb.discharged, mb.escaped_kg, mb.escaped, mb.rejected);
    if let Some(r) = &s.radial {
        println!("  radial mass fractions after filling (equal-area annuli, centre -> wall):");
        println!("    {:>10} {}", "r_outer m", r.classes.iter().map(|c| format!("{c:>9}")).collect::<String>());
        for (b, row) in r.mass_fraction.iter().enumerate() {
            println!("    {:>10.4} {}", r.r_outer[b], row.iter().map(|x| format!("{x:>9.3}")).collect::<String>());
        }
    }
    if let Some(d) = &s.discharge {
        println!("  discharge curve (class mass fraction against discharged fraction):");
        println!("    {:>10} {}", "fraction", d.classes.iter().map(|c| format!("{c:>9}")).collect::<String>());
        for (k, row) in d.mass_fraction.iter().enumerate() {
            println!(
                "    {:>10.3} {}",
                d.discharged_fraction[k],
                row.iter().map(|x| format!("{x:>9.3}")).collect::<String>()
            );
        }
    }
    if let Some(i) = s.segregation_index {
        println!("  segregation index (RMS fines deviation over the discharge): {i:.4}");
    }
    if let Some(f) = &s.discharge_rate {
        println!("  discharge rate {:.4} kg/s, cv {:.3}, longest stall {:.4} s", f.mean, f.cv, f.longest_stall_s);
    }
    if let Some(b) = &s.bulk_density {
        println!(
            "  bulk density after settling {:.1} kg/m3, solid fraction {:.3} ({} particles in a column of radius {:.4} m, z {:.4} to {:.4} m)",
            b.kg_per_m3, b.solid_fraction, b.particles, b.column_radius_m, b.z_min_m, b.z_max_m
        );
    }
    println!("  max overlap {:.4} d; outputs in {}", s.stability.max_overlap_ratio, dir.display());
}

/// Prints a shape's figures.
pub fn print_shape(i: &hopper_dem::shape::gen::ShapeInfo) {
    println!("shape {}: {} vertices, {} triangles", i.name, i.vertices, i.triangles);
    println!("  volume                 {:.6} (file units^3; pi/6 = 0.523599 when normalised)", i.volume);
    println!("  equivalent diameter    {:.6}", i.equivalent_diameter);
    println!("  surface area           {:.6}", i.surface_area);
    println!("  sphericity             {:.4}", i.sphericity);
    println!("  extents L, I, S        {:.4}, {:.4}, {:.4}", i.extents[0], i.extents[1], i.extents[2]);
    println!("  elongation I/L         {:.4}", i.elongation);
    println!("  flatness S/I           {:.4}", i.flatness);
    let m = i.inertia_over_m_d2;
    println!("  principal I / (m d^2)  {:.5}, {:.5}, {:.5} (sphere: 0.1)", m[0], m[1], m[2]);
    println!("  circumradius / d       {:.4}", i.circumradius_over_d);
    println!("  lever factor           {:.3} (max m/m_eff of a vertex contact; a ball: 1)", i.lever_factor);
}
