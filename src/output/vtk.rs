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

use super::{write_atomic, OutputError};
use crate::engine::Frame;
use crate::geometry::{Wall, V3};
use crate::scene::{ClassShape, Scene};
use base64::Engine as _;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A hull's vertices (centred, scaled to its class diameter, m) and triangles.
type HullMesh = (Vec<V3>, Vec<[u32; 3]>);

/// Writes frames at a fixed interval of simulated time.
pub struct VtkWriter {
    dir: PathBuf,
    every_s: f64,
    next_s: f64,
    /// Hull vertices (centred, scaled to the class diameter) and triangles per class; None for spheres.
    hulls: Vec<Option<HullMesh>>,
    particles: Vec<(f64, String)>,
    hull_frames: Vec<(f64, String)>,
    wall_frames: Vec<(f64, String)>,
    last_walls: Option<Vec<bool>>,
    count: usize,
}

/// What a [`VtkWriter`] has written so far (saved in checkpoints, so a resumed run goes on
/// numbering frames and keeps the whole series in its `.pvd` files).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct VtkState {
    next_s: f64,
    particles: Vec<(f64, String)>,
    hull_frames: Vec<(f64, String)>,
    wall_frames: Vec<(f64, String)>,
    last_walls: Option<Vec<bool>>,
    count: usize,
}

impl VtkWriter {
    /// The frames written so far.
    pub fn state(&self) -> VtkState {
        VtkState {
            next_s: self.next_s,
            particles: self.particles.clone(),
            hull_frames: self.hull_frames.clone(),
            wall_frames: self.wall_frames.clone(),
            last_walls: self.last_walls.clone(),
            count: self.count,
        }
    }

    /// Goes on from a saved [`VtkState`].
    pub fn restore(&mut self, s: VtkState) {
        self.next_s = s.next_s;
        self.particles = s.particles;
        self.hull_frames = s.hull_frames;
        self.wall_frames = s.wall_frames;
        self.last_walls = s.last_walls;
        self.count = s.count;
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
                    let v = h.vertices.iter().map(|p| V3::new(p[0] - com[0], p[1] - com[1], p[2] - com[2]) * k);
                    Some((v.collect(), h.triangles.clone()))
                }
            })
            .collect();
        Ok(VtkWriter {
            dir: dir.to_path_buf(),
            every_s,
            next_s: 0.0,
            hulls,
            particles: vec![],
            hull_frames: vec![],
            wall_frames: vec![],
            last_walls: None,
            count: 0,
        })
    }

    /// Whether a frame is due at simulated time `t_s`.
    pub fn due(&self, t_s: f64) -> bool {
        t_s + 1e-12 >= self.next_s
    }

    /// Simulated time of the last frame written, s.
    pub fn last_time_s(&self) -> Option<f64> {
        self.particles.last().map(|p| p.0)
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.count
    }

    /// Writes one frame of `frame`; `walls` are the scene's walls, None where removed.
    pub fn write(&mut self, frame: &Frame, walls: &[Option<Wall>], span_m: f64) -> Result<(), OutputError> {
        let k = self.count;
        let t = frame.time_s;
        let name = format!("particles_{k:05}.vtu");
        write_atomic(&self.dir.join(&name), particles_vtu(frame).as_bytes())?;
        self.particles.push((t, name));
        write_atomic(&self.dir.join("particles.pvd"), pvd(&self.particles).as_bytes())?;
        if self.hulls.iter().any(Option::is_some) {
            let name = format!("hulls_{k:05}.vtu");
            write_atomic(&self.dir.join(&name), self.hulls_vtu(frame).as_bytes())?;
            self.hull_frames.push((t, name));
            write_atomic(&self.dir.join("hulls.pvd"), pvd(&self.hull_frames).as_bytes())?;
        }
        let present: Vec<bool> = walls.iter().map(Option::is_some).collect();
        if self.last_walls.as_ref() != Some(&present) {
            let name = format!("walls_{k:05}.vtu");
            write_atomic(&self.dir.join(&name), walls_vtu(walls, span_m).as_bytes())?;
            self.wall_frames.push((t, name));
            write_atomic(&self.dir.join("walls.pvd"), pvd(&self.wall_frames).as_bytes())?;
            self.last_walls = Some(present);
        }
        self.count += 1;
        while self.next_s <= t + 1e-12 {
            self.next_s += self.every_s;
        }
        Ok(())
    }

    fn hulls_vtu(&self, f: &Frame) -> String {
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
        triangles_vtu(&pts, &tris, &cell_data)
    }
}

fn b64<T: Copy>(values: &[T], to_le: impl Fn(T) -> Vec<u8>) -> String {
    let mut raw = Vec::with_capacity(8 + std::mem::size_of_val(values));
    let bytes: Vec<u8> = values.iter().flat_map(|v| to_le(*v)).collect();
    raw.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    raw.extend_from_slice(&bytes);
    base64::engine::general_purpose::STANDARD.encode(raw)
}

fn f64_array(name: &str, comps: usize, v: &[f64]) -> String {
    format!(
        "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"binary\">{}</DataArray>\n",
        b64(v, |x| x.to_le_bytes().to_vec())
    )
}

fn cells(conn: &[i64], offsets: &[i64], vtk_type: u8) -> String {
    let types = vec![vtk_type; offsets.len()];
    format!(
        "<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"binary\">{}</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"binary\">{}</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"binary\">{}</DataArray>\n</Cells>\n",
        b64(conn, |x| x.to_le_bytes().to_vec()),
        b64(offsets, |x| x.to_le_bytes().to_vec()),
        b64(&types, |x| vec![x])
    )
}

fn grid(n_points: usize, n_cells: usize, points: &[f64], body: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">\n<Points>\n{}</Points>\n{body}</Piece>\n</UnstructuredGrid>\n</VTKFile>\n",
        f64_array("Points", 3, points)
    )
}

/// The particles of a frame as vertex cells with their fields.
pub fn particles_vtu(f: &Frame) -> String {
    let n = f.len();
    let flat3 = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<f64>>();
    let mut pd = String::from("<PointData Scalars=\"diameter\" Vectors=\"velocity\">\n");
    pd += &f64_array("id", 1, &f.id.iter().map(|i| i.0 as f64).collect::<Vec<_>>());
    pd += &f64_array("class", 1, &f.class.iter().map(|&c| c as f64).collect::<Vec<_>>());
    pd += &f64_array("diameter", 1, &f.radius_m.iter().map(|r| 2.0 * r).collect::<Vec<_>>());
    pd += &f64_array("velocity", 3, &flat3(&f.velocity_m_per_s));
    pd += &f64_array("angular_velocity", 3, &flat3(&f.angular_velocity_rad_per_s));
    pd += &f64_array("orientation", 4, &f.orientation.iter().flatten().copied().collect::<Vec<_>>());
    pd += "</PointData>\n";
    let conn: Vec<i64> = (0..n as i64).collect();
    let offsets: Vec<i64> = (1..=n as i64).collect();
    pd += &cells(&conn, &offsets, 1);
    grid(n, n, &flat3(&f.position_m), &pd)
}

fn triangles_vtu(pts: &[V3], tris: &[[u32; 3]], cell_data: &[(&str, usize, Vec<f64>)]) -> String {
    let mut body = String::from("<CellData>\n");
    for (name, comps, v) in cell_data {
        body += &f64_array(name, *comps, v);
    }
    body += "</CellData>\n";
    let conn: Vec<i64> = tris.iter().flatten().map(|&i| i as i64).collect();
    let offsets: Vec<i64> = (1..=tris.len() as i64).map(|k| 3 * k).collect();
    body += &cells(&conn, &offsets, 5);
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    grid(pts.len(), tris.len(), &flat, &body)
}

/// The present walls as triangle surfaces (`span_m`: the side of a drawn plane).
pub fn walls_vtu(walls: &[Option<Wall>], span_m: f64) -> String {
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
    triangles_vtu(&pts, &tris, &[("wall", 1, which)])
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
