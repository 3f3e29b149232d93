//! `shapes gen` and `shapes info`: make a coke-like polyhedron, print a shape's figures.

use super::report;
use clap::Subcommand;
use miette::IntoDiagnostic;
use std::path::PathBuf;
use std::process::ExitCode;

/// `hopper-dem shapes` subcommands.
#[derive(Debug, Subcommand)]
pub enum ShapesCmd {
    /// Generate a coke-like convex polyhedron (unit equivalent-volume diameter) as RON.
    Gen {
        /// Shape name.
        #[arg(long)]
        name: String,
        /// Seed of the random stream.
        #[arg(long)]
        seed: u64,
        /// Hull vertices (4 to 200; coke-like shapes use 12 to 40).
        #[arg(long)]
        vertices: usize,
        /// Axis ratios 1:I/L:S/L of the point cloud, e.g. 1:0.7:0.5.
        #[arg(long, default_value = "1:0.8:0.6")]
        aspect: String,
        /// Largest inward pull of a point (0 to 0.6).
        #[arg(long, default_value_t = 0.3)]
        roughness: f64,
        /// Write here instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print volume, equivalent diameter, sphericity, aspect ratios and principal moments.
    Info {
        /// Shape file (RON).
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Also write a picture of the shape (SVG) here.
        #[arg(long)]
        svg: Option<PathBuf>,
    },
}

/// `shapes ...`.
pub fn cmd(what: ShapesCmd) -> miette::Result<ExitCode> {
    use hopper_dem::shape::gen;
    match what {
        ShapesCmd::Gen { name, seed, vertices, aspect, roughness, out } => {
            let parts: Vec<f64> = aspect
                .split(':')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| miette::miette!("--aspect {aspect:?}: {e}; write three ratios such as 1:0.7:0.5"))?;
            let [a, b, c] = parts[..] else {
                return Err(miette::miette!("--aspect {aspect:?}: give three ratios such as 1:0.7:0.5"));
            };
            let f = gen::generate(&gen::GenParams { name, seed, vertices, aspect: [a, b, c], roughness })
                .map_err(|e| miette::miette!("shapes gen: {e}"))?;
            let text = gen::to_ron(&f);
            match out {
                Some(p) => hopper_dem::output::write_atomic(&p, text.as_bytes()).into_diagnostic()?,
                None => print!("{text}"),
            }
            Ok(ExitCode::SUCCESS)
        }
        ShapesCmd::Info { file, json, svg } => {
            let h = hopper_dem::shape::load_hull(&file).map_err(|e| miette::miette!("{e}"))?;
            if let Some(p) = svg {
                hopper_dem::output::write_atomic(&p, gen::svg(&h, 240).as_bytes()).into_diagnostic()?;
            }
            let i = gen::info(&h);
            if json {
                println!("{}", serde_json::to_string_pretty(&i).into_diagnostic()?);
            } else {
                report::print_shape(&i);
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
