//! ParaView frames: VTK XML unstructured grids (`.vtu`) and `.pvd` collections in `DIR/vtk/`.
//!
//! Per frame k:
//! - `particles_k.vtu`: one vertex cell per particle at its centre, with point data `id`,
//!   `class`, `diameter` (equivalent-volume, m), `velocity` (m/s), `angular_velocity` (rad/s) and
//!   `orientation` (quaternion w, x, y, z): ready for a sphere glyph scaled by `diameter`.
//! - `hulls_k.vtu` (scenes with hull classes): every hull particle as its real polyhedron, the
//!   hull's triangles moved to the particle's pose, with cell data `id` and `class`.
//! - `walls_k.vtu`, written at the first frame and again whenever a wall is removed: the present
//!   walls as triangle surfaces, with cell data `wall` (index in the scene).
//!
//! `particles.pvd`, `hulls.pvd` and `walls.pvd` list the frames with their simulated times; they
//! are rewritten atomically after every frame, so an interrupted run leaves a series ParaView
//! opens. Arrays are binary (base64 of little-endian raw values with a UInt64 byte count).

use super::{write_atomic, write_streamed, OutputError};
use crate::engine::Frame;
use crate::geometry::Wall;
use crate::math::V3;
use crate::scene::{ClassShape, Scene};
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A hull's vertices (centred, scaled to its class diameter, m) and triangles.
type HullMesh = (Vec<V3>, Vec<[u32; 3]>);

/// Writes frames at a fixed interval of simulated time.
pub struct VtkWriter {
    dir: PathBuf,
    every_s: f64,
    /// Hull vertices (centred, scaled to the class diameter) and triangles per class; None for spheres.
    hulls: Vec<Option<HullMesh>>,
    /// What has been written: all of the writer a checkpoint saves.
    done: VtkState,
}

/// What a [`VtkWriter`] has written so far (saved in checkpoints, so a resumed run goes on
/// numbering frames and keeps the whole series in its `.pvd` files).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct VtkState {
    /// Simulated time of the next frame, s.
    next_s: f64,
    /// Particle frames written: simulated time, s, and file name.
    particles: Vec<(f64, String)>,
    /// Hull frames written: simulated time, s, and file name.
    hull_frames: Vec<(f64, String)>,
    /// Wall frames written: simulated time, s, and file name.
    wall_frames: Vec<(f64, String)>,
    /// Which walls were present in the last wall frame.
    last_walls: Option<Vec<bool>>,
    /// Frames written.
    count: usize,
}

impl VtkWriter {
    /// The frames written so far, as a checkpoint saves them.
    pub fn state(&self) -> &VtkState {
        &self.done
    }

    /// Goes on from a saved [`VtkState`].
    pub fn restore(&mut self, s: VtkState) {
        self.done = s;
    }

    /// A writer into `dir` (created), one frame every `every_s` of simulated time.
    pub fn new(dir: &Path, scene: &Scene, every_s: f64) -> Result<VtkWriter, OutputError> {
        super::prepare_dir(dir)?;
        let hulls = scene
            .classes
            .iter()
            .map(|c| match &c.shape {
                ClassShape::Sphere => None,
                ClassShape::Hull(h) => {
                    let k = c.diameter_m / h.equivalent_diameter();
                    let com = h.centroid();
                    let v = h.vertices.iter().map(|p| (p - com) * k);
                    Some((v.collect(), h.triangles.clone()))
                }
            })
            .collect();
        Ok(VtkWriter { dir: dir.to_path_buf(), every_s, hulls, done: VtkState::default() })
    }

    /// Whether a frame is due at simulated time `t_s`.
    pub fn due(&self, t_s: f64) -> bool {
        t_s + 1e-12 >= self.done.next_s
    }

    /// Simulated time of the last frame written, s.
    pub fn last_time_s(&self) -> Option<f64> {
        self.done.particles.last().map(|p| p.0)
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.done.count
    }

    /// Writes one frame of `frame`; `walls` are the scene's walls, None where removed.
    pub fn write(&mut self, frame: &Frame, walls: &[Option<Wall>], span_m: f64) -> Result<(), OutputError> {
        let k = self.done.count;
        let t = frame.time_s;
        let name = format!("particles_{k:05}.vtu");
        write_streamed(&self.dir.join(&name), |w| particles_vtu(frame, w))?;
        self.done.particles.push((t, name));
        write_atomic(&self.dir.join("particles.pvd"), pvd(&self.done.particles).as_bytes())?;
        if self.hulls.iter().any(Option::is_some) {
            let name = format!("hulls_{k:05}.vtu");
            write_streamed(&self.dir.join(&name), |w| self.hulls_vtu(frame, w))?;
            self.done.hull_frames.push((t, name));
            write_atomic(&self.dir.join("hulls.pvd"), pvd(&self.done.hull_frames).as_bytes())?;
        }
        let present: Vec<bool> = walls.iter().map(Option::is_some).collect();
        if self.done.last_walls.as_ref() != Some(&present) {
            let name = format!("walls_{k:05}.vtu");
            write_streamed(&self.dir.join(&name), |w| walls_vtu(walls, span_m, w))?;
            self.done.wall_frames.push((t, name));
            write_atomic(&self.dir.join("walls.pvd"), pvd(&self.done.wall_frames).as_bytes())?;
            self.done.last_walls = Some(present);
        }
        self.done.count += 1;
        while self.done.next_s <= t + 1e-12 {
            self.done.next_s += self.every_s;
        }
        Ok(())
    }

    /// Writes every hull particle of `f` as its polyhedron.
    fn hulls_vtu<W: Write>(&self, f: &Frame, w: &mut W) -> io::Result<()> {
        let (mut pts, mut tris, mut ids, mut classes) = (vec![], vec![], vec![], vec![]);
        for i in 0..f.len() {
            let Some((verts, faces)) = self.hulls.get(f.class[i] as usize).and_then(|h| h.as_ref()) else { continue };
            let q = f.orientation[i];
            let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
            let x = V3::new(f.position_m[i][0], f.position_m[i][1], f.position_m[i][2]);
            let base = pts.len() as u32;
            pts.extend(verts.iter().map(|v| x + rot * v));
            for t in faces {
                tris.push([base + t[0], base + t[1], base + t[2]]);
                ids.push(f.id[i].0 as f64);
                classes.push(f.class[i] as f64);
            }
        }
        let cell_data = [("id", 1, ids), ("class", 1, classes)];
        triangles_vtu(w, &pts, &tris, &cell_data)
    }
}

/// Writes one binary array: the UInt64 byte count, then the values as little-endian bytes,
/// base64-encoded as one stream straight into `w` (a frame is never held in memory whole).
fn binary<W: Write>(w: &mut W, n_bytes: usize, bytes: impl Iterator<Item = [u8; 8]>, width: usize) -> io::Result<()> {
    let mut enc = base64::write::EncoderWriter::new(w, &base64::engine::general_purpose::STANDARD);
    enc.write_all(&(n_bytes as u64).to_le_bytes())?;
    let mut buf = Vec::with_capacity(4096);
    let mut written = 0;
    for b in bytes {
        written += width;
        buf.extend_from_slice(&b[..width]);
        if buf.len() >= 4096 - 8 {
            enc.write_all(&buf)?;
            buf.clear();
        }
    }
    debug_assert_eq!(written, n_bytes, "the header must give the array's byte count");
    enc.write_all(&buf)?;
    enc.finish()?;
    Ok(())
}

/// Writes a `Float64` data array of `n` values with `comps` components each.
fn f64_array<W: Write>(w: &mut W, name: &str, comps: usize, n: usize, v: impl Iterator<Item = f64>) -> io::Result<()> {
    write!(w, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"binary\">")?;
    binary(w, 8 * n, v.map(f64::to_le_bytes), 8)?;
    w.write_all(b"</DataArray>\n")
}

/// Writes the `Cells` block of `n_cells` cells of one VTK type, with connectivity `conn` (of
/// `n_conn` point indices) and cell `offsets`.
fn cells<W: Write>(
    w: &mut W,
    n_cells: usize,
    (n_conn, conn): (usize, impl Iterator<Item = i64>),
    offsets: impl Iterator<Item = i64>,
    vtk_type: u8,
) -> io::Result<()> {
    w.write_all(b"<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"binary\">")?;
    binary(w, 8 * n_conn, conn.map(i64::to_le_bytes), 8)?;
    w.write_all(b"</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"binary\">")?;
    binary(w, 8 * n_cells, offsets.map(i64::to_le_bytes), 8)?;
    w.write_all(b"</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"binary\">")?;
    binary(w, n_cells, std::iter::repeat_n([vtk_type, 0, 0, 0, 0, 0, 0, 0], n_cells), 1)?;
    w.write_all(b"</DataArray>\n</Cells>\n")
}

/// Writes the file's head and its `Points` (`n_points` centres, m).
fn grid_head<W: Write>(
    w: &mut W,
    n_points: usize,
    n_cells: usize,
    points: impl Iterator<Item = f64>,
) -> io::Result<()> {
    write!(
        w,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">\n<Points>\n"
    )?;
    f64_array(w, "Points", 3, 3 * n_points, points)?;
    w.write_all(b"</Points>\n")
}

/// Writes the file's tail, after the piece's data and cells.
fn grid_tail<W: Write>(w: &mut W) -> io::Result<()> {
    w.write_all(b"</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
}

/// Writes the particles of a frame as vertex cells with their fields.
pub fn particles_vtu<W: Write>(f: &Frame, w: &mut W) -> io::Result<()> {
    fn flat3(v: &[[f64; 3]]) -> impl Iterator<Item = f64> + '_ {
        v.iter().flatten().copied()
    }
    let n = f.len();
    grid_head(w, n, n, flat3(&f.position_m))?;
    w.write_all(b"<PointData Scalars=\"diameter\" Vectors=\"velocity\">\n")?;
    f64_array(w, "id", 1, n, f.id.iter().map(|i| i.0 as f64))?;
    f64_array(w, "class", 1, n, f.class.iter().map(|&c| c as f64))?;
    f64_array(w, "diameter", 1, n, f.radius_m.iter().map(|r| 2.0 * r))?;
    f64_array(w, "velocity", 3, 3 * n, flat3(&f.velocity_m_per_s))?;
    f64_array(w, "angular_velocity", 3, 3 * n, flat3(&f.angular_velocity_rad_per_s))?;
    f64_array(w, "orientation", 4, 4 * n, f.orientation.iter().flatten().copied())?;
    w.write_all(b"</PointData>\n")?;
    cells(w, n, (n, 0..n as i64), 1..=n as i64, 1)?;
    grid_tail(w)
}

/// Writes triangles over `pts` with per-triangle `cell_data` (name, components, values).
fn triangles_vtu<W: Write>(
    w: &mut W,
    pts: &[V3],
    tris: &[[u32; 3]],
    cell_data: &[(&str, usize, Vec<f64>)],
) -> io::Result<()> {
    grid_head(w, pts.len(), tris.len(), pts.iter().flat_map(|p| [p.x, p.y, p.z]))?;
    w.write_all(b"<CellData>\n")?;
    for (name, comps, v) in cell_data {
        f64_array(w, name, *comps, v.len(), v.iter().copied())?;
    }
    w.write_all(b"</CellData>\n")?;
    let conn = tris.iter().flatten().map(|&i| i as i64);
    cells(w, tris.len(), (3 * tris.len(), conn), (1..=tris.len() as i64).map(|k| 3 * k), 5)?;
    grid_tail(w)
}

/// Writes the present walls as triangle surfaces (`span_m`: the side of a drawn plane).
pub fn walls_vtu<W: Write>(walls: &[Option<Wall>], span_m: f64, w: &mut W) -> io::Result<()> {
    let (mut pts, mut tris, mut which) = (vec![], vec![], vec![]);
    for (i, w) in walls.iter().enumerate() {
        let Some(w) = w else { continue };
        let base = pts.len() as u32;
        let (p, t) = wall_mesh(w, span_m);
        pts.extend(p);
        for tr in t {
            tris.push([base + tr[0], base + tr[1], base + tr[2]]);
            which.push(i as f64);
        }
    }
    triangles_vtu(w, &pts, &tris, &[("wall", 1, which)])
}

/// A triangle mesh of an analytic wall (96 segments round).
pub fn wall_mesh(w: &Wall, span_m: f64) -> (Vec<V3>, Vec<[u32; 3]>) {
    const N: usize = 96;
    let ring = |r: f64, z: f64| -> Vec<V3> {
        (0..N)
            .map(|k| (k as f64) * std::f64::consts::TAU / N as f64)
            .map(|a| V3::new(r * a.cos(), r * a.sin(), z))
            .collect()
    };
    let band = |lo: Vec<V3>, hi: Vec<V3>| {
        let mut t = vec![];
        for k in 0..N as u32 {
            let k1 = (k + 1) % N as u32;
            t.push([k, k1, N as u32 + k]);
            t.push([k1, N as u32 + k1, N as u32 + k]);
        }
        ([lo, hi].concat(), t)
    };
    match w {
        Wall::Plane { point, normal } => {
            let u = normal.cross(&if normal.x.abs() < 0.9 { V3::x() } else { V3::y() }).normalize() * span_m;
            let v = normal.cross(&u);
            (vec![point - u - v, point + u - v, point + u + v, point - u + v], vec![[0, 1, 2], [0, 2, 3]])
        }
        Wall::Box { min, max, open_top } => {
            let c = |x: usize, y: usize, z: usize| V3::new([min.x, max.x][x], [min.y, max.y][y], [min.z, max.z][z]);
            let pts: Vec<V3> = (0..8).map(|i| c(i & 1, (i >> 1) & 1, (i >> 2) & 1)).collect();
            let mut quads = vec![[0, 1, 3, 2], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];
            if !open_top {
                quads.push([4, 5, 7, 6]);
            }
            (pts, quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect())
        }
        Wall::Cylinder { radius, z_min, z_max } => band(ring(*radius, *z_min), ring(*radius, *z_max)),
        Wall::Cone { z_bottom, r_bottom, z_top, r_top } => band(ring(*r_bottom, *z_bottom), ring(*r_top, *z_top)),
        Wall::Disk { center, normal, radius, hole_radius } => {
            let rot = nalgebra::UnitQuaternion::rotation_between(&V3::z(), normal)
                .unwrap_or_else(nalgebra::UnitQuaternion::identity);
            let place = |v: Vec<V3>| v.into_iter().map(|p| center + rot * p).collect::<Vec<V3>>();
            let inner = if *hole_radius > 0.0 { ring(*hole_radius, 0.0) } else { vec![V3::zeros(); N] };
            band(place(inner), place(ring(*radius, 0.0)))
        }
        Wall::Mesh(m) => {
            let pts: Vec<V3> = m.tris.iter().flatten().copied().collect();
            let tris = (0..m.tris.len() as u32).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
            (pts, tris)
        }
    }
}

fn pvd(frames: &[(f64, String)]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n");
    for (t, f) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{f}\"/>");
    }
    s + "</Collection>\n</VTKFile>\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use base64::Engine as _;

    /// The streamed array is the base64 of the whole raw block (count header, then values),
    /// as ParaView reads it, for lengths on both sides of the 4 KiB staging buffer.
    #[test]
    fn a_streamed_array_is_the_base64_of_its_raw_block() {
        for n in [0usize, 1, 2, 3, 511, 512, 513, 1500] {
            let v: Vec<f64> = (0..n).map(|k| (k as f64).sin() * 1e-3).collect();
            let mut raw = (8 * n as u64).to_le_bytes().to_vec();
            raw.extend(v.iter().flat_map(|x| x.to_le_bytes()));
            let mut out = vec![];
            binary(&mut out, 8 * n, v.iter().map(|x| x.to_le_bytes()), 8).unwrap();
            assert_eq!(
                String::from_utf8(out).unwrap(),
                base64::engine::general_purpose::STANDARD.encode(&raw),
                "n = {n}"
            );
            let mut out = vec![];
            let types = vec![5u8; n];
            binary(&mut out, n, types.iter().map(|&t| [t, 0, 0, 0, 0, 0, 0, 0]), 1).unwrap();
            let mut raw = (n as u64).to_le_bytes().to_vec();
            raw.extend(&types);
            assert_eq!(
                String::from_utf8(out).unwrap(),
                base64::engine::general_purpose::STANDARD.encode(&raw),
                "u8, n = {n}"
            );
        }
    }
}
