//! Intruder meshes, body axes (x forward, y right, z down), metres: a
//! procedural Cessna-172-class aircraft (11 m span, 8.25 m long, high wing,
//! struts, tail, fixed gear) or a Wavefront OBJ file.

use bytemuck::{Pod, Zeroable};
use nalgebra::Vector3;
use std::path::Path;

/// One flat-shaded vertex as the GPU reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub albedo: f32,
    pub _pad: f32,
}

/// A triangle mesh and the points ground truth is reported for.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Triangle list, three vertices per face, face normals.
    pub vertices: Vec<Vertex>,
    /// Unique corner points (for exact projected bounding boxes).
    pub hull_points: Vec<Vector3<f64>>,
    /// Left and right wingtip: the middle of each tip chord.
    pub wingtips_body_m: [Vector3<f64>; 2],
    pub span_m: f64,
    pub length_m: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: {message}")]
    Load { path: String, message: String },
}

/// How an OBJ file's axes map to the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelAxes {
    /// x forward, y right, z down (the body frame).
    #[default]
    Frd,
    /// y up, −z forward, x right (what modelling tools and glTF export).
    YUp,
}

#[derive(Default)]
struct Builder {
    vertices: Vec<Vertex>,
    points: Vec<Vector3<f64>>,
}

impl Builder {
    fn tri(&mut self, a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>, albedo: f32) {
        let n = (b - a).cross(&(c - a));
        let norm = n.norm();
        if norm < 1e-12 {
            return;
        }
        let n = n / norm;
        for p in [a, b, c] {
            self.vertices.push(Vertex {
                position: [p.x as f32, p.y as f32, p.z as f32],
                normal: [n.x as f32, n.y as f32, n.z as f32],
                albedo,
                _pad: 0.0,
            });
        }
    }

    fn quad(&mut self, a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>, d: Vector3<f64>, albedo: f32) {
        self.tri(a, b, c, albedo);
        self.tri(a, c, d, albedo);
    }

    /// Skins consecutive rings (same point count) and caps both ends.
    fn loft(&mut self, rings: &[Vec<Vector3<f64>>], albedo: impl Fn(usize, usize) -> f32) {
        for (s, pair) in rings.windows(2).enumerate() {
            let (r0, r1) = (&pair[0], &pair[1]);
            let m = r0.len();
            for k in 0..m {
                let k1 = (k + 1) % m;
                self.quad(r0[k], r0[k1], r1[k1], r1[k], albedo(s, k));
            }
        }
        for (ring, flip) in [(rings.first(), true), (rings.last(), false)] {
            let Some(ring) = ring else { continue };
            let c = ring.iter().sum::<Vector3<f64>>() / ring.len() as f64;
            for k in 0..ring.len() {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                if flip { self.tri(c, b, a, albedo(0, 0)) } else { self.tri(c, a, b, albedo(rings.len(), 0)) }
            }
        }
        self.points.extend(rings.iter().flatten().copied());
    }

    /// A box between two points with a square cross-section (struts, gear legs).
    fn beam(&mut self, a: Vector3<f64>, b: Vector3<f64>, half_m: f64, albedo: f32) {
        let axis = (b - a).normalize();
        let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::z() };
        let u = axis.cross(&helper).normalize() * half_m;
        let v = axis.cross(&u).normalize() * half_m;
        let ring = |p: Vector3<f64>| vec![p + u + v, p - u + v, p - u - v, p + u - v];
        self.loft(&[ring(a), ring(b)], |_, _| albedo);
    }
}

/// A wing-like airfoil ring in the x–z plane at span station y.
fn airfoil(le_x: f64, te_x: f64, y: f64, z: f64, thickness_m: f64) -> Vec<Vector3<f64>> {
    let c = le_x - te_x;
    vec![
        Vector3::new(le_x, y, z),
        Vector3::new(le_x - 0.25 * c, y, z - 0.6 * thickness_m),
        Vector3::new(le_x - 0.6 * c, y, z - 0.4 * thickness_m),
        Vector3::new(te_x, y, z),
        Vector3::new(le_x - 0.3 * c, y, z + 0.35 * thickness_m),
    ]
}

const WHITE: f32 = 0.86;
const GLASS: f32 = 0.18;
const TYRE: f32 = 0.12;

impl Mesh {
    /// A Cessna 172-class aircraft scaled to `span_m` × `length_m`
    /// (the shape is drawn at 11.0 m × 8.25 m).
    pub fn cessna172(span_m: f64, length_m: f64) -> Self {
        let mut b = Builder::default();
        // Fuselage: (x, half-width, half-height, centre z) stations, nose to tail.
        let stations = [
            (3.25, 0.10, 0.10, 0.05),
            (3.00, 0.33, 0.33, 0.05),
            (2.60, 0.50, 0.50, 0.00),
            (1.60, 0.55, 0.70, -0.15),
            (0.80, 0.57, 0.78, -0.20),
            (-0.60, 0.55, 0.72, -0.20),
            (-1.60, 0.42, 0.55, -0.25),
            (-3.00, 0.25, 0.36, -0.35),
            (-4.60, 0.12, 0.25, -0.45),
            (-5.00, 0.05, 0.18, -0.45),
        ];
        let ring_n = 10;
        let rings: Vec<Vec<Vector3<f64>>> = stations
            .iter()
            .map(|&(x, hw, hh, zc)| {
                (0..ring_n)
                    .map(|k| {
                        let a = k as f64 / ring_n as f64 * std::f64::consts::TAU;
                        // A rounded-square section (superellipse, exponent 3).
                        let (s, c) = a.sin_cos();
                        let f = |t: f64| t.signum() * t.abs().powf(2.0 / 3.0);
                        Vector3::new(x, hw * f(c), zc + hh * f(s))
                    })
                    .collect()
            })
            .collect();
        // Cabin glass: the upper sides between the windshield and the rear window.
        b.loft(&rings, |seg, k| {
            let upper = (k as f64 / ring_n as f64 * std::f64::consts::TAU).sin() < -0.2;
            if (3..=4).contains(&seg) && upper { GLASS } else { WHITE }
        });
        // High wing with 1.7° dihedral; constant chord to y = 2.5 m, tapered to the tip.
        let dihedral = 1.7f64.to_radians().tan();
        let wz = |y: f64| -1.0 - (y.abs() - 0.5).max(0.0) * dihedral;
        let wing: Vec<Vec<Vector3<f64>>> = [-5.5, -2.5, 0.0, 2.5, 5.5]
            .iter()
            .map(|&y: &f64| {
                let tip = y.abs() > 5.0;
                let (le, te, t) = if tip { (0.75, -0.37, 0.14) } else { (0.90, -0.73, 0.20) };
                airfoil(le, te, y, wz(y), t)
            })
            .collect();
        b.loft(&wing, |_, _| WHITE);
        let tip_mid = |y: f64| Vector3::new((0.75 - 0.37) / 2.0, y, wz(y));
        // Struts from the lower fuselage to the wing.
        for side in [-1.0, 1.0] {
            b.beam(Vector3::new(0.1, side * 0.5, 0.45), Vector3::new(0.2, side * 2.6, wz(2.6) + 0.08), 0.04, WHITE);
        }
        // Horizontal tail.
        let htail: Vec<Vec<Vector3<f64>>> = [-1.7, 0.0, 1.7]
            .iter()
            .map(
                |&y: &f64| {
                    if y == 0.0 { airfoil(-3.7, -5.0, y, -0.4, 0.10) } else { airfoil(-4.1, -4.9, y, -0.4, 0.06) }
                },
            )
            .collect();
        b.loft(&htail, |_, _| WHITE);
        // Fin: sections stacked in z, swept back.
        let fin_section = |le: f64, te: f64, z: f64, t: f64| {
            let c = le - te;
            vec![
                Vector3::new(le, 0.0, z),
                Vector3::new(le - 0.3 * c, 0.5 * t, z),
                Vector3::new(te, 0.0, z),
                Vector3::new(le - 0.3 * c, -0.5 * t, z),
            ]
        };
        b.loft(&[fin_section(-3.4, -5.0, -0.5, 0.12), fin_section(-4.5, -5.0, -2.0, 0.07)], |_, _| WHITE);
        // Fixed tricycle gear: legs and tyres.
        for side in [-1.0, 1.0] {
            let foot = Vector3::new(-0.1, side * 1.2, 1.15);
            b.beam(Vector3::new(-0.1, side * 0.45, 0.55), foot, 0.04, WHITE);
            b.beam(foot - Vector3::new(0.28, 0.0, 0.0), foot + Vector3::new(0.28, 0.0, 0.0), 0.14, TYRE);
        }
        let nose_foot = Vector3::new(2.3, 0.0, 1.15);
        b.beam(Vector3::new(2.3, 0.0, 0.45), nose_foot, 0.04, WHITE);
        b.beam(nose_foot - Vector3::new(0.22, 0.0, 0.0), nose_foot + Vector3::new(0.22, 0.0, 0.0), 0.12, TYRE);
        // Propeller disc, edge-on blades: two dark blades.
        b.beam(Vector3::new(3.2, 0.0, -0.9), Vector3::new(3.2, 0.0, 1.0), 0.05, TYRE);

        let mut mesh = Mesh {
            vertices: b.vertices,
            hull_points: b.points,
            wingtips_body_m: [tip_mid(-5.5), tip_mid(5.5)],
            span_m: 11.0,
            length_m: 8.25,
        };
        mesh.scale(length_m / 8.25, span_m / 11.0, length_m / 8.25);
        mesh
    }

    /// Loads a Wavefront OBJ (triangulated on load), scaled so its span (y
    /// extent in body axes) is `span_m`. Wingtips: the mean of the vertices
    /// within 1 % of the span from each y extreme.
    pub fn load_obj(path: &Path, axes: ModelAxes, span_m: f64) -> Result<Self, MeshError> {
        let err = |message: String| MeshError::Load { path: path.display().to_string(), message };
        let opts = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
        let (models, _) = tobj::load_obj(path, &opts).map_err(|e| err(e.to_string()))?;
        let mut b = Builder::default();
        for m in &models {
            let p = &m.mesh.positions;
            let at = |i: u32| -> Option<Vector3<f64>> {
                let i = i as usize * 3;
                let v = Vector3::new(f64::from(*p.get(i)?), f64::from(*p.get(i + 1)?), f64::from(*p.get(i + 2)?));
                Some(match axes {
                    ModelAxes::Frd => v,
                    ModelAxes::YUp => Vector3::new(-v.z, v.x, -v.y),
                })
            };
            for f in m.mesh.indices.chunks_exact(3) {
                let (Some(a), Some(c1), Some(c2)) = (at(f[0]), at(f[1]), at(f[2])) else {
                    return Err(err("face index out of range".into()));
                };
                b.tri(a, c1, c2, WHITE);
                b.points.extend([a, c1, c2]);
            }
        }
        if b.vertices.is_empty() {
            return Err(err("no triangles".into()));
        }
        let (lo, hi) = bounds(&b.points);
        let span = hi.y - lo.y;
        if span <= 0.0 {
            return Err(err("the model has no extent along its y (span) axis".into()));
        }
        let tip = |target: f64| {
            let near: Vec<_> = b.points.iter().filter(|p| (p.y - target).abs() <= 0.01 * span).collect();
            near.iter().copied().sum::<Vector3<f64>>() / near.len().max(1) as f64
        };
        let mut mesh = Mesh {
            wingtips_body_m: [tip(lo.y), tip(hi.y)],
            vertices: b.vertices,
            hull_points: b.points,
            span_m: span,
            length_m: hi.x - lo.x,
        };
        let k = span_m / span;
        mesh.scale(k, k, k);
        Ok(mesh)
    }

    fn scale(&mut self, sx: f64, sy: f64, sz: f64) {
        let s = Vector3::new(sx, sy, sz);
        for v in &mut self.vertices {
            v.position = [v.position[0] * sx as f32, v.position[1] * sy as f32, v.position[2] * sz as f32];
            // Normals of a non-uniformly scaled surface scale by the inverse.
            let n = Vector3::new(f64::from(v.normal[0]) / sx, f64::from(v.normal[1]) / sy, f64::from(v.normal[2]) / sz)
                .normalize();
            v.normal = [n.x as f32, n.y as f32, n.z as f32];
        }
        for p in &mut self.hull_points {
            *p = p.component_mul(&s);
        }
        for t in &mut self.wingtips_body_m {
            *t = t.component_mul(&s);
        }
        self.span_m *= sy;
        self.length_m *= sx;
    }

    /// Radius of the sphere about the body origin holding the mesh, m.
    /// The silhouette's area seen along `view_dir_body` (unit, body frame),
    /// m²: half the sum of every face's projected area, exact for a closed
    /// convex mesh and close for ours (overlaps counted twice are small).
    pub fn silhouette_area_m2(&self, view_dir_body: &Vector3<f64>) -> f64 {
        let v = |k: usize| {
            let p = self.vertices[k].position;
            Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
        };
        let mut sum = 0.0;
        for t in (0..self.vertices.len() / 3).map(|i| 3 * i) {
            let (a, b, c) = (v(t), v(t + 1), v(t + 2));
            sum += (b - a).cross(&(c - a)).dot(view_dir_body).abs() / 2.0;
        }
        sum / 2.0
    }

    pub fn radius_m(&self) -> f64 {
        self.hull_points.iter().map(|p| p.norm()).fold(0.0, f64::max)
    }

    /// Axis-aligned bounds of the mesh, body frame.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        bounds(&self.hull_points)
    }
}

fn bounds(points: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silhouettes_of_the_c172_are_what_its_shape_says() {
        let m = Mesh::cessna172(11.0, 8.3);
        let from_front = m.silhouette_area_m2(&Vector3::x());
        let from_side = m.silhouette_area_m2(&Vector3::y());
        let from_above = m.silhouette_area_m2(&Vector3::z());
        // Plan view: the wing (~11 m × 1.5 m) dominates; the front is a thin wing and the fuselage disc.
        assert!(from_above > 12.0 && from_above < 30.0, "{from_above}");
        assert!(from_front > 1.0 && from_front < from_side && from_side < from_above, "{from_front} {from_side}");
    }

    #[test]
    fn cessna_has_the_true_dimensions() {
        let m = Mesh::cessna172(11.0, 8.25);
        let (lo, hi) = m.bounds();
        assert!((hi.y - lo.y - 11.0).abs() < 1e-9);
        assert!((hi.x - lo.x - 8.25).abs() < 1e-9);
        assert!((m.wingtips_body_m[1].y - 5.5).abs() < 1e-12);
        assert!(m.vertices.len() < 3000);
    }

    #[test]
    fn obj_loads_and_scales_to_the_span() {
        let dir = std::env::temp_dir().join(format!("saa-obj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("wing.obj");
        // A flat plank 2 units across x (right in y-up axes), 0.5 deep.
        std::fs::write(&path, "v -1 0 0\nv 1 0 0\nv 1 0 0.5\nv -1 0 0.5\nf 1 2 3 4\n").unwrap();
        let m = Mesh::load_obj(&path, ModelAxes::YUp, 11.0).unwrap();
        assert!((m.span_m - 11.0).abs() < 1e-9);
        assert!((m.wingtips_body_m[0].y + 5.5).abs() < 1e-9);
        assert_eq!(m.vertices.len(), 6);
        let bad = dir.join("bad.obj");
        std::fs::write(&bad, "f 1 2 3\n").unwrap();
        assert!(Mesh::load_obj(&bad, ModelAxes::Frd, 11.0).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
