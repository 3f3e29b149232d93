//! Checkpoints: the whole state of a run (engine, stage cursor, measurements so far, random
//! stream) in a versioned, checksummed file, written atomically, the last two kept.
//!
//! File layout: the 8 bytes `HDEMCKPT`, the format version (u32, little-endian), the payload
//! length (u64) and its CRC-32 (u32), then the payload: the checkpoint's fields (postcard),
//! then the engine's snapshot to the end. The snapshot is streamed into the file by
//! [`crate::engine::Engine::write_snapshot`], so writing a checkpoint holds no copy of the
//! engine's state. A file whose magic, version, length or checksum does not match is refused,
//! never loaded in part.

use super::stages::{self, Cursor};
use super::{RunError, Runner, Sample};
use crate::engine::StepStats;
use crate::measure::{DischargeRecord, Radial};
use crate::output::summary::StageRecord;
use crate::output::vtk::VtkState;
use crate::output::OutputError;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// What the energy guard compares with: the extremes since the last particle or wall change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnergyRef {
    /// Lowest kinetic + potential energy, J.
    pub lowest_j: f64,
    /// Largest kinetic energy (what contacts could have stored and give back), J.
    pub highest_kinetic_j: f64,
}

/// Version of the checkpoint format; bump it whenever a saved type or the meaning of a saved
/// value changes (11: the DEM rapier engine saves its hull-wall pairs' manifolds, no Rapier
/// world).
pub const FORMAT_VERSION: u32 = 11;
/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"HDEMCKPT";
/// Checkpoints kept in a run's folder (older ones are deleted after a new one is in place).
pub const KEEP: usize = 2;
/// Folder of a run's checkpoints, under the run's output folder.
pub const SUBDIR: &str = "checkpoints";
const HEADER: usize = 8 + 4 + 8 + 4;

/// What a run has done so far: the runner holds it as it is ([`Runner`]'s `st`), a checkpoint
/// serialises a reference to it and a resume puts it back whole.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunnerState {
    /// The random stream of insertion.
    pub(crate) rng: Pcg64,
    /// Index of the stage running.
    pub(crate) stage: usize,
    /// Records of the finished stages.
    pub(crate) records: Vec<StageRecord>,
    /// The time series so far.
    pub(crate) samples: Vec<Sample>,
    /// Particles out through the capture plane.
    pub(crate) discharged: Vec<DischargeRecord>,
    /// Particles that left the walls' reach.
    pub(crate) escaped: Vec<DischargeRecord>,
    /// Particles inserted.
    pub(crate) inserted: usize,
    /// Mass inserted, kg.
    pub(crate) inserted_kg: f64,
    /// Placements refused for want of room.
    pub(crate) rejected: usize,
    /// Largest overlap over the smaller diameter seen.
    pub(crate) max_overlap_ratio: f64,
    /// Particle-steps taken.
    pub(crate) particle_steps: f64,
    /// Simulated time of the next sample, s.
    pub(crate) next_sample_s: f64,
    /// Simulated time of the next scheduled checkpoint, s.
    pub(crate) next_checkpoint_s: f64,
    /// The energy guard's reference since the last input (None: set at the next check).
    pub(crate) energy_ref: Option<EnergyRef>,
    /// Radial profile after the (last) fill.
    pub(crate) radial_after_fill: Option<Radial>,
    /// Radial profile after the last settle.
    pub(crate) radial_after_settle: Option<Radial>,
    /// Bulk density after the last settle.
    pub(crate) bulk_density: Option<crate::measure::BulkDensity>,
    /// The engine's figures of the last step.
    pub(crate) last_stats: StepStats,
    /// Simulated time at the running stage's start, s.
    pub(crate) stage_t0_s: f64,
}

impl RunnerState {
    /// A run that has not started, with its random stream.
    pub(crate) fn new(rng: Pcg64) -> RunnerState {
        RunnerState {
            rng,
            stage: 0,
            records: vec![],
            samples: vec![],
            discharged: vec![],
            escaped: vec![],
            inserted: 0,
            inserted_kg: 0.0,
            rejected: 0,
            max_overlap_ratio: 0.0,
            particle_steps: 0.0,
            next_sample_s: 0.0,
            next_checkpoint_s: 0.0,
            energy_ref: None,
            radial_after_fill: None,
            radial_after_settle: None,
            bulk_density: None,
            last_stats: Default::default(),
            stage_t0_s: 0.0,
        }
    }
}

/// One checkpoint: the scene as run, the runner and the engine. Written with the runner's
/// state borrowed (`Cow::Borrowed`), read back owned.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint<'a> {
    /// Where the scene was read from (anchors its relative paths, such as shape files).
    pub scene_path: PathBuf,
    /// The scene as run, RON (a compare variant is a changed copy of a file).
    pub scene_ron: String,
    /// Engine name ("sphere" or "rapier").
    pub engine: String,
    /// Simulated time, s.
    pub time_s: f64,
    /// Engine steps taken.
    pub steps: u64,
    /// What the run has done so far.
    pub runner: Cow<'a, RunnerState>,
    /// Where the running stage stands.
    pub cursor: Option<Cursor>,
    /// Walls removed so far (a discharge's gate), by scene index.
    pub removed_walls: Vec<bool>,
    /// Wall time of the run up to the checkpoint, s.
    pub wall_time_s: f64,
    /// The ParaView writer's state, when the run writes frames.
    pub vtk: Option<Cow<'a, VtkState>>,
    /// The engine's [`crate::engine::Engine::snapshot`]: in the file, the bytes after the other
    /// fields (empty when writing: [`write`] streams the engine's).
    #[serde(skip)]
    pub engine_state: Vec<u8>,
}

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The folder holds no checkpoint. Fix: run with `output.checkpoint_every` or `--checkpoint-every`.
    #[error("{0}: no checkpoint here (a run writes them into <out>/checkpoints when `output: (checkpoint_every: S)` or `run --checkpoint-every S` is set, and when it is interrupted)")]
    None(PathBuf),
    /// The file is unusable; `older` is the next checkpoint that reads fine, if any.
    #[error("{path}: {why}{}", older_hint(.older))]
    Refused {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        why: Defect,
        /// The older good checkpoint, and its simulated time.
        older: Option<(PathBuf, f64)>,
    },
}

/// What is wrong with a file that is not one whole checkpoint of this format version.
#[derive(Debug, thiserror::Error)]
pub enum Defect {
    /// The file cannot be read.
    #[error("cannot read: {0}")]
    Unreadable(#[source] std::io::Error),
    /// The file does not start with [`MAGIC`].
    #[error("not a hopper-dem checkpoint (no HDEMCKPT header)")]
    NotACheckpoint,
    /// Another [`FORMAT_VERSION`] wrote it.
    #[error("checkpoint format version {found}, this hopper-dem reads version {FORMAT_VERSION} (resume it with the hopper-dem that wrote it)")]
    Version {
        /// The version in the file.
        found: u32,
    },
    /// Fewer (or more) payload bytes than the header gives.
    #[error("truncated: {have} payload bytes of {want}")]
    Truncated {
        /// Bytes after the header.
        have: u64,
        /// Bytes the header gives.
        want: u64,
    },
    /// The payload's CRC-32 is not the header's.
    #[error("corrupt: checksum mismatch")]
    Checksum,
    /// The checksum holds but the fields do not decode (a writer of the same version with
    /// another layout).
    #[error("corrupt: {0}")]
    Fields(#[source] postcard::Error),
}

fn older_hint(older: &Option<(PathBuf, f64)>) -> String {
    match older {
        Some((p, t)) => format!(
            ". The older checkpoint {} (t = {t:.4} s) is good: resume from it with `hopper-dem resume <DIR> --checkpoint {}`",
            p.display(),
            p.display()
        ),
        None => ". No older good checkpoint is left; the run must start again".to_string(),
    }
}

/// Serialises a checkpoint with its header and its `engine_state` into one buffer (what
/// [`write`] streams into a file).
pub fn encode(c: &Checkpoint) -> std::io::Result<Vec<u8>> {
    let mut out = std::io::Cursor::new(vec![]);
    encode_into(&mut out, c, &mut |w| w.write_all(&c.engine_state))?;
    Ok(out.into_inner())
}

/// Counts and checksums what passes through it.
struct Summed<W: Write> {
    inner: W,
    crc: crc32fast::Hasher,
    len: u64,
}

impl<W: Write> Write for Summed<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.crc.update(&buf[..n]);
        self.len += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Writes the header, `c`'s fields and then what `state` writes (the engine's snapshot) into
/// `f`, and fills in the header's length and checksum.
fn encode_into<F: Write + Seek>(
    f: &mut F,
    c: &Checkpoint,
    state: &mut dyn FnMut(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut head = Vec::with_capacity(HEADER);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    head.extend_from_slice(&[0; 12]);
    f.write_all(&head)?;
    let (len, crc) = {
        let mut w = Summed { inner: std::io::BufWriter::new(&mut *f), crc: crc32fast::Hasher::new(), len: 0 };
        postcard::to_io(c, &mut w).map_err(std::io::Error::other)?;
        state(&mut w)?;
        w.flush()?;
        (w.len, w.crc.finalize())
    };
    f.seek(SeekFrom::Start(12))?;
    f.write_all(&len.to_le_bytes())?;
    f.write_all(&crc.to_le_bytes())?;
    f.seek(SeekFrom::End(0))?;
    Ok(())
}

/// Reads a checkpoint back; says what is wrong with a file that is not one whole checkpoint of
/// this format version.
pub fn decode(bytes: &[u8]) -> Result<Checkpoint<'static>, Defect> {
    let (mut c, head) = decode_head(bytes)?;
    c.engine_state = bytes[head..].to_vec();
    Ok(c)
}

/// [`decode`] of a buffer it may keep: the engine's state is the buffer's tail, not a copy.
fn decode_owned(mut bytes: Vec<u8>) -> Result<Checkpoint<'static>, Defect> {
    let (mut c, head) = decode_head(&bytes)?;
    bytes.drain(..head);
    c.engine_state = bytes;
    Ok(c)
}

/// The checked fields before the engine's state, and where that state starts in `bytes`.
fn decode_head(bytes: &[u8]) -> Result<(Checkpoint<'static>, usize), Defect> {
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err(Defect::NotACheckpoint);
    }
    let found = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if found != FORMAT_VERSION {
        return Err(Defect::Version { found });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(bytes[20..24].try_into().expect("4 bytes"));
    let payload = &bytes[HEADER..];
    if (payload.len() as u64) != len {
        return Err(Defect::Truncated { have: payload.len() as u64, want: len });
    }
    if crc32fast::hash(payload) != crc {
        return Err(Defect::Checksum);
    }
    let (c, rest) = postcard::take_from_bytes::<Checkpoint<'static>>(payload).map_err(Defect::Fields)?;
    Ok((c, bytes.len() - rest.len()))
}

/// The checkpoint files of a run folder, newest first.
pub fn list(run_dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(run_dir.join(SUBDIR)) else { return vec![] };
    let mut v: Vec<PathBuf> =
        rd.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "ckpt")).collect();
    // Names carry the zero-padded step, so name order is step order.
    v.sort();
    v.reverse();
    v
}

/// Reads one checkpoint file.
pub fn load(path: &Path) -> Result<Checkpoint<'static>, Defect> {
    let bytes = std::fs::read(path).map_err(Defect::Unreadable)?;
    decode_owned(bytes)
}

/// Reads the newest checkpoint of a run folder; if it is unusable, says so and names the
/// newest older one that reads fine.
pub fn load_latest(run_dir: &Path) -> Result<(Checkpoint<'static>, PathBuf), CheckpointError> {
    let files = list(run_dir);
    let Some(newest) = files.first() else { return Err(CheckpointError::None(run_dir.to_path_buf())) };
    match load(newest) {
        Ok(c) => Ok((c, newest.clone())),
        Err(why) => {
            let older = files[1..].iter().find_map(|p| load(p).ok().map(|c| (p.clone(), c.time_s)));
            Err(CheckpointError::Refused { path: newest.clone(), why, older })
        }
    }
}

/// Writes a checkpoint into `run_dir/checkpoints` atomically, with the engine's state written
/// by `state` (streamed, not copied), and deletes all but the newest [`KEEP`]. Returns its path.
pub fn write(
    run_dir: &Path,
    c: &Checkpoint,
    state: &mut dyn FnMut(&mut dyn Write) -> std::io::Result<()>,
) -> Result<PathBuf, OutputError> {
    let dir = run_dir.join(SUBDIR);
    let fail = |p: &Path, e: String| OutputError::Write { path: p.to_path_buf(), reason: e };
    std::fs::create_dir_all(&dir).map_err(|e| fail(&dir, e.to_string()))?;
    let path = dir.join(format!("step-{:014}.ckpt", c.steps));
    crate::output::write_via(&path.with_extension("ckpt.tmp"), &path, |f| encode_into(f, c, state))
        .map_err(|e| fail(&path, e.to_string()))?;
    // The rename is durable only once the folder is synced.
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    for old in list(run_dir).into_iter().skip(KEEP) {
        let _ = std::fs::remove_file(old);
    }
    Ok(path)
}

impl Runner<'_> {
    /// Puts a checkpoint's runner state back (the engine's is restored by the caller).
    pub(crate) fn restore_state(&mut self, c: Checkpoint<'static>) {
        self.st = c.runner.into_owned();
        self.cursor = c.cursor;
        for (w, gone) in self.walls.iter_mut().zip(&c.removed_walls) {
            if *gone {
                *w = None;
            }
        }
        self.wall_time_before_s = c.wall_time_s;
        if let (Some(w), Some(v)) = (self.vtk.as_mut(), c.vtk) {
            w.restore(v.into_owned());
        }
    }

    pub(crate) fn write_checkpoint(&mut self, c: &stages::Cursor) -> Result<(), RunError> {
        let Some(dir) = self.opts.run_dir.clone() else { return Ok(()) };
        let scene_ron = ron::ser::to_string_pretty(&self.scene.file, ron::ser::PrettyConfig::default())
            .map_err(|e| crate::output::OutputError::Write { path: dir.join(SUBDIR), reason: format!("scene: {e}") })?;
        let ckpt = Checkpoint {
            // Absolute, so that `resume` from another folder still finds shape and mesh files.
            scene_path: std::fs::canonicalize(&self.scene.path).unwrap_or_else(|_| self.scene.path.clone()),
            scene_ron,
            engine: self.engine.name().to_string(),
            time_s: self.engine.time_s(),
            steps: self.engine.steps(),
            runner: Cow::Borrowed(&self.st),
            cursor: Some(c.clone()),
            removed_walls: self.walls.iter().map(Option::is_none).collect(),
            wall_time_s: self.wall_time_s(),
            vtk: self.vtk.as_ref().map(|w| Cow::Borrowed(w.state())),
            engine_state: vec![],
        };
        let engine = &*self.engine;
        let mut state = |w: &mut dyn Write| engine.write_snapshot(w).map_err(std::io::Error::other);
        self.last_checkpoint = Some(write(&dir, &ckpt, &mut state)?);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn sample(state: Vec<u8>) -> Checkpoint<'static> {
        Checkpoint {
            scene_path: PathBuf::from("scene.ron"),
            scene_ron: "Scene()".into(),
            engine: "sphere".into(),
            time_s: 0.25,
            steps: 1234,
            runner: Cow::Owned(RunnerState::new(Pcg64::seed_from_u64(7))),
            cursor: None,
            removed_walls: vec![false, true],
            wall_time_s: 3.5,
            vtk: None,
            engine_state: state,
        }
    }

    #[test]
    fn a_streamed_checkpoint_is_the_encoded_one_and_reads_back_whole() {
        let state: Vec<u8> = (0..100_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let c = sample(state.clone());
        let dir = std::env::temp_dir().join(format!("hopper-dem-ckpt-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut stream = |w: &mut dyn Write| w.write_all(&state);
        let path = write(&dir, &sample(vec![]), &mut stream).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, encode(&c).unwrap());
        let back = load(&path).unwrap();
        assert_eq!((back.engine_state, back.steps, back.removed_walls), (state, 1234, vec![false, true]));
        // One flipped bit of the engine's state is caught by the checksum.
        let mut bad = bytes.clone();
        let last = bad.len() - 1;
        bad[last] ^= 1;
        assert!(matches!(decode(&bad), Err(Defect::Checksum)));
        let _ = std::fs::remove_dir_all(dir);
    }
}
