//! The static scene of a MuJoCo model, as `envs/scene.py` describes it, and how it is drawn.
//!
//! Each body becomes the entity `world/scene/<body>`; each geom a child entity
//! `world/scene/<body>/<geom>` with a static local transform (the geom's pose in its body) and one
//! shape: boxes as `Boxes3D`, spheres and ellipsoids as `Ellipsoids3D`, capsules as `Capsules3D`,
//! cylinders and meshes as `Mesh3D`, planes as a thin `Boxes3D` (an infinite plane as 2 m x 2 m).
use crate::errors::{BenchError, Result};
use rerun::{EntityPath, EntityPathPart, RecordingStream, RecordingStreamResult};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// The scene format version `envs/scene.py` writes (`SCENE_VERSION`).
pub const SCENE_VERSION: u32 = 1;

/// Half extent drawn for a MuJoCo plane whose size is 0 (infinite), in metres.
const INFINITE_PLANE_HALF: f64 = 2.0;
/// Half thickness of a drawn plane, in metres.
const PLANE_HALF_THICKNESS: f64 = 0.0005;
/// Segments around a cylinder drawn as a mesh.
const CYLINDER_SEGMENTS: u32 = 24;

/// MuJoCo geom types that are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GeomKind {
    Plane,
    Sphere,
    Capsule,
    Ellipsoid,
    Cylinder,
    Box,
    Mesh,
}

/// A body that carries drawn geoms. `id` is MuJoCo's body id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneBody {
    pub id: i64,
    pub name: String,
}

/// One drawn geom. `body` indexes [`SceneDescription::bodies`], `mesh`
/// [`SceneDescription::meshes`]; `size` is MuJoCo's `geom_size`; `pos`/`quat` (w, x, y, z) are
/// relative to the body; `rgba` in 0..1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneGeom {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: GeomKind,
    pub body: usize,
    pub size: [f64; 3],
    pub rgba: [f64; 4],
    pub pos: [f64; 3],
    pub quat: [f64; 4],
    #[serde(default)]
    pub mesh: Option<usize>,
}

/// A triangle mesh in its geom's frame: flat x, y, z vertices and flat triangle indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneMesh {
    pub name: String,
    pub vertices: Vec<f32>,
    pub faces: Vec<u32>,
}

/// The static scene of one environment (parse once, share across episodes with `Arc`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneDescription {
    #[serde(default = "default_version")]
    pub version: u32,
    pub bodies: Vec<SceneBody>,
    pub geoms: Vec<SceneGeom>,
    #[serde(default)]
    pub meshes: Vec<SceneMesh>,
}

fn default_version() -> u32 {
    SCENE_VERSION
}

impl SceneDescription {
    /// Parses and checks the JSON of `envs.scene.scene_json(model)`.
    pub fn from_json(json: &str) -> Result<Self> {
        let scene: SceneDescription = serde_json::from_str(json)
            .map_err(|e| BenchError::invalid("scene json", e.to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    /// Checks versions, indices and array lengths; the error names the culprit.
    pub fn validate(&self) -> Result<()> {
        if self.version != SCENE_VERSION {
            return Err(BenchError::invalid(
                "scene version",
                format!("{} (this harness reads {SCENE_VERSION})", self.version),
            ));
        }
        for (j, g) in self.geoms.iter().enumerate() {
            let culprit = || format!("scene geom {j} '{}'", g.name);
            if g.body >= self.bodies.len() {
                return Err(BenchError::invalid(
                    culprit(),
                    format!("body {} outside {} bodies", g.body, self.bodies.len()),
                ));
            }
            match (g.kind, g.mesh) {
                (GeomKind::Mesh, None) => {
                    return Err(BenchError::invalid(culprit(), "mesh geom without a mesh"))
                }
                (GeomKind::Mesh, Some(m)) if m >= self.meshes.len() => {
                    return Err(BenchError::invalid(
                        culprit(),
                        format!("mesh {m} outside {} meshes", self.meshes.len()),
                    ))
                }
                _ => {}
            }
            let all = g.size.iter().chain(&g.rgba).chain(&g.pos).chain(&g.quat);
            if all.clone().any(|v| !v.is_finite()) {
                return Err(BenchError::invalid(
                    culprit(),
                    "non-finite size/rgba/pos/quat",
                ));
            }
        }
        for m in &self.meshes {
            let culprit = || format!("scene mesh '{}'", m.name);
            if m.vertices.len() % 3 != 0 || m.faces.len() % 3 != 0 {
                return Err(BenchError::invalid(
                    culprit(),
                    format!(
                        "{} vertex and {} face values are not multiples of 3",
                        m.vertices.len(),
                        m.faces.len()
                    ),
                ));
            }
            let nv = (m.vertices.len() / 3) as u32;
            if let Some(bad) = m.faces.iter().find(|&&i| i >= nv) {
                return Err(BenchError::invalid(
                    culprit(),
                    format!("face index {bad} outside {nv} vertices"),
                ));
            }
        }
        Ok(())
    }

    /// Entity path of every body, in the order of `bodies` (names made unique).
    pub fn body_paths(&self) -> Vec<EntityPath> {
        let mut seen = HashSet::new();
        self.bodies
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let name = unique(&mut seen, &b.name, i);
                EntityPath::new(vec![
                    "world".into(),
                    "scene".into(),
                    EntityPathPart::new(name),
                ])
            })
            .collect()
    }

    /// Logs every geom once, as static data under its body's entity.
    pub(crate) fn log_static(&self, rec: &RecordingStream) -> RecordingStreamResult<()> {
        use rerun::archetypes as a;
        let bodies = self.body_paths();
        let mut seen = HashSet::new();
        for (j, g) in self.geoms.iter().enumerate() {
            let base = if g.name.is_empty() {
                format!("_{j}")
            } else {
                g.name.replace('/', "_")
            };
            let name = unique(&mut seen, &format!("{}/{base}", g.body), j);
            let leaf = name
                .split_once('/')
                .map_or(name.as_str(), |(_, n)| n)
                .to_owned();
            let path = bodies[g.body].join(&EntityPath::new(vec![EntityPathPart::new(leaf)]));
            let local = a::Transform3D::from_translation(f32x3(g.pos))
                .with_quaternion(rerun::Quaternion::from_wxyz(f32x4(g.quat)));
            rec.log_static(path.clone(), &local)?;
            let color = rgba_u8(g.rgba);
            let s = g.size;
            match g.kind {
                GeomKind::Box => rec.log_static(
                    path,
                    &a::Boxes3D::from_half_sizes([f32x3(s)])
                        .with_colors([color])
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
                GeomKind::Plane => {
                    let half = |v: f64| if v > 0.0 { v } else { INFINITE_PLANE_HALF };
                    rec.log_static(
                        path,
                        &a::Boxes3D::from_centers_and_half_sizes(
                            [[0.0, 0.0, -PLANE_HALF_THICKNESS as f32]],
                            [f32x3([half(s[0]), half(s[1]), PLANE_HALF_THICKNESS])],
                        )
                        .with_colors([color])
                        .with_fill_mode(rerun::FillMode::Solid),
                    )?
                }
                GeomKind::Sphere | GeomKind::Ellipsoid => {
                    let half = if g.kind == GeomKind::Sphere {
                        [s[0]; 3]
                    } else {
                        s
                    };
                    rec.log_static(
                        path,
                        &a::Ellipsoids3D::from_half_sizes([f32x3(half)])
                            .with_colors([color])
                            .with_fill_mode(rerun::FillMode::Solid),
                    )?
                }
                GeomKind::Capsule => rec.log_static(
                    path,
                    // rerun's capsule runs from the origin along +z; MuJoCo's is centred.
                    &a::Capsules3D::from_lengths_and_radii([2.0 * s[1] as f32], [s[0] as f32])
                        .with_translations([[0.0, 0.0, -(s[1] as f32)]])
                        .with_colors([color]),
                )?,
                GeomKind::Cylinder => {
                    let (v, f) = cylinder_mesh(s[0] as f32, s[1] as f32, CYLINDER_SEGMENTS);
                    rec.log_static(path, &mesh3d(&v, &f, color))?
                }
                GeomKind::Mesh => {
                    // validate() guarantees the index.
                    let m = &self.meshes[g.mesh.unwrap_or_default()];
                    rec.log_static(path, &mesh3d(&m.vertices, &m.faces, color))?
                }
            }
        }
        Ok(())
    }
}

fn unique(seen: &mut HashSet<String>, name: &str, index: usize) -> String {
    let name = if name.is_empty() {
        format!("_{index}")
    } else {
        name.to_owned()
    };
    if seen.insert(name.clone()) {
        name
    } else {
        let alt = format!("{name}_{index}");
        seen.insert(alt.clone());
        alt
    }
}

pub(crate) fn f32x3(v: [f64; 3]) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

pub(crate) fn f32x4(v: [f64; 4]) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, v[3] as f32]
}

fn rgba_u8(c: [f64; 4]) -> rerun::Color {
    let u = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    rerun::Color::from_unmultiplied_rgba(u(c[0]), u(c[1]), u(c[2]), u(c[3]))
}

fn mesh3d(vertices: &[f32], faces: &[u32], color: rerun::Color) -> rerun::archetypes::Mesh3D {
    let pos: Vec<[f32; 3]> = vertices
        .chunks_exact(3)
        .map(|v| [v[0], v[1], v[2]])
        .collect();
    let tri: Vec<[u32; 3]> = faces.chunks_exact(3).map(|f| [f[0], f[1], f[2]]).collect();
    let normals = vertex_normals(&pos, &tri);
    rerun::archetypes::Mesh3D::new(pos)
        .with_triangle_indices(tri)
        .with_vertex_normals(normals)
        .with_albedo_factor(color.0)
}

/// Area-weighted vertex normals (unit length; zero for unused vertices).
pub(crate) fn vertex_normals(pos: &[[f32; 3]], tri: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut n = vec![[0.0f32; 3]; pos.len()];
    for t in tri {
        let [a, b, c] = [pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]];
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cross = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        for &i in t {
            for k in 0..3 {
                n[i as usize][k] += cross[k];
            }
        }
    }
    for v in &mut n {
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if len > 0.0 {
            *v = [v[0] / len, v[1] / len, v[2] / len];
        }
    }
    n
}

/// A closed cylinder of `radius` from z = -half to +half: rings of `seg` vertices and two caps,
/// triangles wound counter-clockwise seen from outside.
pub(crate) fn cylinder_mesh(radius: f32, half: f32, seg: u32) -> (Vec<f32>, Vec<u32>) {
    let mut v = Vec::with_capacity(3 * (2 * seg as usize + 2));
    for z in [-half, half] {
        for i in 0..seg {
            let a = std::f32::consts::TAU * i as f32 / seg as f32;
            v.extend_from_slice(&[radius * a.cos(), radius * a.sin(), z]);
        }
    }
    let (bottom, top) = (2 * seg, 2 * seg + 1);
    v.extend_from_slice(&[0.0, 0.0, -half, 0.0, 0.0, half]);
    let mut f = Vec::with_capacity(12 * seg as usize);
    for i in 0..seg {
        let j = (i + 1) % seg;
        let (b0, b1, t0, t1) = (i, j, seg + i, seg + j);
        f.extend_from_slice(&[b0, b1, t1, b0, t1, t0]);
        f.extend_from_slice(&[bottom, b1, b0, top, t0, t1]);
    }
    (v, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    const JSON: &str = r#"{"version":1,"bodies":[{"id":0,"name":"world"},{"id":1,"name":"b"}],
        "geoms":[{"name":"g","type":"box","body":1,"size":[0.1,0.2,0.3],"rgba":[1,0,0,1],
                  "pos":[0,0,0],"quat":[1,0,0,0],"mesh":null},
                 {"name":"m","type":"mesh","body":0,"size":[0,0,0],"rgba":[1,1,1,1],
                  "pos":[0,0,0],"quat":[1,0,0,0],"mesh":0}],
        "meshes":[{"name":"tri","vertices":[0,0,0,1,0,0,0,1,0],"faces":[0,1,2]}],
        "skipped":{"collision_duplicate":0},"rule":"ignored extra fields"}"#;

    #[test]
    fn parses_python_json_and_ignores_extra_fields() {
        let s = SceneDescription::from_json(JSON).unwrap();
        assert_eq!(s.geoms[0].kind, GeomKind::Box);
        assert_eq!(s.geoms[1].mesh, Some(0));
        assert_eq!(s.meshes[0].faces, vec![0, 1, 2]);
        let paths: Vec<String> = s.body_paths().iter().map(|p| p.to_string()).collect();
        assert_eq!(paths, ["/world/scene/world", "/world/scene/b"]);
    }

    #[test]
    fn rejects_bad_indices_with_the_culprit_named() {
        let bad_body = JSON.replace(r#""body":1"#, r#""body":5"#);
        let e = SceneDescription::from_json(&bad_body)
            .unwrap_err()
            .to_string();
        assert!(e.contains("geom 0 'g'") && e.contains("body 5"), "{e}");
        let bad_face = JSON.replace("[0,1,2]", "[0,1,3]");
        let e = SceneDescription::from_json(&bad_face)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("mesh 'tri'") && e.contains("face index 3"),
            "{e}"
        );
        let bad_type = JSON.replace(r#""type":"box""#, r#""type":"hfield""#);
        assert!(SceneDescription::from_json(&bad_type).is_err());
        let short = JSON.replace("[0.1,0.2,0.3]", "[0.1,0.2]");
        assert!(SceneDescription::from_json(&short).is_err());
    }

    #[test]
    fn duplicate_body_names_get_distinct_paths() {
        let mut s = SceneDescription::from_json(JSON).unwrap();
        s.bodies[1].name = "world".into();
        let p = s.body_paths();
        assert_ne!(p[0], p[1]);
    }

    #[test]
    fn cylinder_mesh_is_closed_and_outward() {
        let (v, f) = cylinder_mesh(0.5, 1.0, 8);
        let pos: Vec<[f32; 3]> = v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let tri: Vec<[u32; 3]> = f.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        // closed surface: every edge used exactly twice, once in each direction
        let mut edges = std::collections::HashMap::new();
        for t in &tri {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1);
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} unmatched");
        }
        // outward: each face normal points away from the axis centre (divergence theorem sign)
        let mut volume = 0.0f64;
        for t in &tri {
            let [a, b, c] = [pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]];
            let cross = [
                b[1] * c[2] - b[2] * c[1],
                b[2] * c[0] - b[0] * c[2],
                b[0] * c[1] - b[1] * c[0],
            ];
            volume += f64::from(a[0] * cross[0] + a[1] * cross[1] + a[2] * cross[2]) / 6.0;
        }
        // an inscribed octagon prism: (8/2) r^2 sin(2pi/8) * height
        let expected = 4.0 * 0.25 * (std::f64::consts::TAU / 8.0).sin() * 2.0;
        assert!((volume - expected).abs() < 1e-5, "{volume} vs {expected}");
    }

    #[test]
    fn normals_of_a_flat_triangle_point_along_z() {
        let n = vertex_normals(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
        );
        for v in n {
            assert_eq!(v, [0.0, 0.0, 1.0]);
        }
    }
}
