//! Outputs of a run: `summary.json`, CSV curves and the time series. Every file is written
//! whole to a temporary name and renamed into place, so no reader ever sees a partial file.

mod pictures;
pub mod plot;
pub mod summary;
pub mod vtk;

pub use pictures::write_pictures;
use std::io::Write;
use std::path::{Path, PathBuf};
use summary::Sample;
use summary::Summary;

/// Why an output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file or folder could not be written. Fix: check the path, permissions and free space.
    #[error("{path}: cannot write: {reason}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
}

/// A file or folder that could not be read or written, with the operating system's error as
/// the source.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct PathIoError {
    /// The file or folder.
    pub path: PathBuf,
    /// The cause.
    #[source]
    pub source: std::io::Error,
}

/// For `map_err(io_at(path))?`: an I/O error on `path`, which `?` turns into any error that
/// holds a [`PathIoError`].
pub fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> PathIoError + '_ {
    move |source| PathIoError { path: path.to_path_buf(), source }
}

/// Writes `bytes` to `path` atomically (temporary file, flush, sync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_streamed(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically as [`write_atomic`] does, with `fill` streaming the content through
/// a buffer: for files (ParaView frames) too large to build in memory first.
pub fn write_streamed(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    let err = |e: std::io::Error| OutputError::Write { path: path.to_path_buf(), reason: e.to_string() };
    let tmp = path.with_extension(format!("{}.tmp", path.extension().and_then(|e| e.to_str()).unwrap_or("")));
    write_via(&tmp, path, |f| {
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        fill(&mut w)?;
        w.flush()
    })
    .map_err(err)
}

/// Writes through `fill` into `tmp`, syncs and renames it to `path`; on any failure (a full
/// disk, say) removes `tmp`, so no partial file is left under either name.
pub fn write_via(
    tmp: &Path,
    path: &Path,
    fill: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let result = (|| {
        let mut f = std::fs::File::create(tmp)?;
        fill(&mut f)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    result
}

/// Creates the output folder, or says why it cannot.
pub fn prepare_dir(dir: &Path) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|e| OutputError::Write { path: dir.to_path_buf(), reason: e.to_string() })?;
    let probe = dir.join(".write-test");
    write_atomic(&probe, b"ok")?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Writes the time series as CSV.
pub fn write_timeseries(path: &Path, samples: &[Sample]) -> Result<(), OutputError> {
    let mut ts =
        String::from("time,stage,particles,in_bin_mass,discharged_mass,kinetic_energy,max_overlap_ratio,contacts\n");
    for r in samples {
        ts.push_str(&format!(
            "{:.6e},{},{},{:.6e},{:.6e},{:.6e},{:.4e},{}\n",
            r.time_s,
            r.stage,
            r.particles,
            r.in_bin_mass_kg,
            r.discharged_mass_kg,
            r.kinetic_energy_j,
            r.max_overlap_ratio,
            r.contacts
        ));
    }
    write_atomic(path, ts.as_bytes())
}

/// Writes summary.json, timeseries.csv, and radial/discharge CSVs when measured.
pub fn write_run(dir: &Path, s: &Summary, samples: &[Sample]) -> Result<(), OutputError> {
    let json = serde_json::to_vec_pretty(s)
        .map_err(|e| OutputError::Write { path: dir.join("summary.json"), reason: e.to_string() })?;
    write_atomic(&dir.join("summary.json"), &json)?;
    write_timeseries(&dir.join("timeseries.csv"), samples)?;
    for (name, radial) in [("radial.csv", &s.radial), ("radial_after_settle.csv", &s.radial_after_settle)] {
        if let Some(r) = radial {
            let mut t = format!("r_outer_m,mass_kg,surface_height_m,{}\n", r.classes.join(","));
            for b in 0..r.r_outer.len() {
                let fr: Vec<String> = r.mass_fraction[b].iter().map(|x| format!("{x:.6}")).collect();
                t.push_str(&format!(
                    "{:.6e},{:.6e},{:.6e},{}\n",
                    r.r_outer[b],
                    r.mass_kg[b],
                    r.surface_height_m[b],
                    fr.join(",")
                ));
            }
            write_atomic(&dir.join(name), t.as_bytes())?;
        }
    }
    if let Some(d) = &s.discharge {
        let mut t = format!("discharged_fraction,time_s,{}\n", d.classes.join(","));
        for k in 0..d.discharged_fraction.len() {
            let fr: Vec<String> = d.mass_fraction[k].iter().map(|x| format!("{x:.6}")).collect();
            t.push_str(&format!("{:.6},{:.6e},{}\n", d.discharged_fraction[k], d.time_s[k], fr.join(",")));
        }
        write_atomic(&dir.join("discharge.csv"), t.as_bytes())?;
    }
    Ok(())
}
