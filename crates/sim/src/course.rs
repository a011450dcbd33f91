//! Courses: a taught path, the terrain along it, and a name. The paper's three courses are
//! [`Course::fig4`], [`Course::circle`] and [`Course::offroad`]; their pictures are in
//! `crates/sim/docs/*.svg` (written by `cargo run -p fastslow-sim --example course_svgs`).

use std::f64::consts::PI;

use fastslow_dynamics::{DEFAULT_VERTEX_SPACING, Path};
use nalgebra::Vector2;

use crate::error::SimError;
use crate::params::Terrain;

/// A terrain patch covering vertices `start..end` (end exclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TerrainPatch {
    /// First vertex of the patch.
    pub start: usize,
    /// One past the last vertex.
    pub end: usize,
    /// Surface of the patch.
    pub terrain: Terrain,
}

/// A path with terrain: what the robot repeats.
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    name: String,
    path: Path,
    default_terrain: Terrain,
    patches: Vec<TerrainPatch>,
    by_vertex: Vec<Terrain>,
}

impl Course {
    /// Names of the built-in courses.
    pub const NAMES: [&'static str; 3] = ["fig4", "circle", "offroad"];

    /// A course on `path` with `default_terrain` everywhere except in `patches`.
    ///
    /// # Errors
    /// [`SimError::BadPatch`] for an empty patch, one beyond the last vertex, or overlapping an
    /// earlier one.
    pub fn new(
        name: impl Into<String>,
        path: Path,
        default_terrain: Terrain,
        patches: Vec<TerrainPatch>,
    ) -> Result<Self, SimError> {
        let n = path.num_vertices();
        let mut by_vertex = vec![default_terrain; n];
        let mut covered = vec![false; n];
        for (index, p) in patches.iter().enumerate() {
            let bad = |reason| SimError::BadPatch {
                index,
                start: p.start,
                end: p.end,
                vertices: n,
                reason,
            };
            if p.start >= p.end {
                return Err(bad("is empty"));
            }
            if p.end > n {
                return Err(bad("extends beyond the last vertex"));
            }
            for v in p.start..p.end {
                if covered[v] {
                    return Err(bad("overlaps an earlier patch"));
                }
                covered[v] = true;
                by_vertex[v] = p.terrain;
            }
        }
        Ok(Self {
            name: name.into(),
            path,
            default_terrain,
            patches,
            by_vertex,
        })
    }

    /// A built-in course by name (`fig4`, `circle`, `offroad`; case-insensitive).
    ///
    /// # Errors
    /// [`SimError::UnknownCourse`] for any other name.
    pub fn by_name(name: &str) -> Result<Self, SimError> {
        match name.trim().to_ascii_lowercase().as_str() {
            "fig4" => Ok(Self::fig4()),
            "circle" | "fig5" | "fig6" => Ok(Self::circle()),
            "offroad" | "fig7" => Ok(Self::offroad()),
            _ => Err(SimError::UnknownCourse(name.to_string())),
        }
    }

    /// The course name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The taught path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Terrain outside the patches.
    pub fn default_terrain(&self) -> Terrain {
        self.default_terrain
    }

    /// The terrain patches.
    pub fn patches(&self) -> &[TerrainPatch] {
        &self.patches
    }

    /// Terrain at a vertex (the last vertex's beyond the end).
    pub fn terrain_at(&self, vertex: usize) -> Terrain {
        self.by_vertex[vertex.min(self.by_vertex.len() - 1)]
    }

    /// The paper's Fig. 4 course: a 65 m open path with gentle left and right curves (radii
    /// 7–10 m, reached through 3 m clothoid transitions) over concrete (0–16 m), sand (16–34 m),
    /// gravel (34–52 m) and concrete again (52–65 m). 163 vertices, 0.40 m apart. The curvature
    /// changes sign three times so the rotational dynamics are excited in both directions.
    pub fn fig4() -> Self {
        let mut segs = vec![straight(4.0)];
        segs.extend(turn(60.0, 8.0, 3.0));
        segs.push(straight(3.0));
        segs.extend(turn(-100.0, 7.0, 3.0));
        segs.push(straight(3.0));
        segs.extend(turn(70.0, 8.0, 3.0));
        segs.push(straight(2.0));
        segs.extend(turn(-30.0, 10.0, 3.0));
        let path = profile_path(&segs, 65.0);
        let at = |m: f64| (m / path.mean_spacing()).round() as usize;
        let n = path.num_vertices();
        let patches = vec![
            patch(at(16.0), at(34.0), Terrain::Sand),
            patch(at(34.0), at(52.0), Terrain::Gravel),
            patch(at(52.0), n, Terrain::Concrete),
        ];
        Self::new("fig4", path, Terrain::Concrete, patches).expect("constant patches are valid")
    }

    /// The paper's Fig. 5/6 course: two counter-clockwise laps of a circle of 100 vertices a
    /// lap, 0.40 m apart, so the radius is $40 / 2\pi = 6.366$ m, a lap is 40 m, vertex 100 is
    /// exactly the start of lap 2 (the same point as vertex 0) and the path has vertices
    /// 0..=200. It starts at the bottom of the circle heading $+x$. Concrete throughout, so a
    /// nominal model is right before the disturbance.
    pub fn circle() -> Self {
        let per_lap = 100;
        let radius = per_lap as f64 * DEFAULT_VERTEX_SPACING / (2.0 * PI);
        let vertices = (0..=2 * per_lap)
            .map(|i| {
                let phi = 2.0 * PI * i as f64 / per_lap as f64 - PI / 2.0;
                Vector2::new(radius * phi.cos(), radius * (phi.sin() + 1.0))
            })
            .collect();
        let path = Path::from_vertices(vertices).expect("circle vertices are valid");
        Self::new("circle", path, Terrain::Concrete, Vec::new()).expect("no patches")
    }

    /// The paper's Fig. 7 course: a 175 m **open** off-road course (each traverse starts at
    /// vertex 0 and ends at the last vertex, 438 vertices 0.40 m apart) with tight turns of
    /// 4–5 m radius (reached through 2 m clothoid transitions) between fast straights of
    /// 18–30 m, on grass with gravel and sand patches. Open rather than closed so that every
    /// traverse sees the same start transient.
    pub fn offroad() -> Self {
        let mut segs = vec![straight(20.0)];
        segs.extend(turn(90.0, 5.0, 2.0));
        segs.push(straight(25.0));
        segs.extend(turn(135.0, 4.0, 2.0));
        segs.push(straight(18.0));
        segs.extend(turn(-120.0, 5.0, 2.0));
        segs.push(straight(30.0));
        segs.extend(turn(100.0, 4.5, 2.0));
        segs.push(straight(12.0));
        segs.extend(turn(-60.0, 15.0, 3.0));
        let path = profile_path(&segs, 175.0);
        let at = |m: f64| (m / path.mean_spacing()).round() as usize;
        let patches = vec![
            patch(at(28.0), at(52.0), Terrain::Gravel),
            patch(at(78.0), at(96.0), Terrain::Sand),
            patch(at(120.0), at(150.0), Terrain::Gravel),
        ];
        Self::new("offroad", path, Terrain::Grass, patches).expect("constant patches are valid")
    }
}

fn patch(start: usize, end: usize, terrain: Terrain) -> TerrainPatch {
    TerrainPatch {
        start,
        end,
        terrain,
    }
}

/// A piece of a curvature profile: `length` metres over which curvature goes linearly from
/// `k0` to `k1` (a clothoid; constant curvature when equal).
#[derive(Debug, Clone, Copy)]
struct Piece {
    length: f64,
    k0: f64,
    k1: f64,
}

fn straight(length: f64) -> Piece {
    Piece {
        length,
        k0: 0.0,
        k1: 0.0,
    }
}

/// A turn by `angle_deg` (positive left) at `radius`, entered and left through clothoids of
/// length `ramp` (each turns by $\kappa\\,\text{ramp}/2$).
fn turn(angle_deg: f64, radius: f64, ramp: f64) -> [Piece; 3] {
    let k = angle_deg.signum() / radius;
    let hold = (angle_deg.abs().to_radians() - k.abs() * ramp) / k.abs();
    debug_assert!(hold >= 0.0, "turn too short for its ramps");
    [
        Piece {
            length: ramp,
            k0: 0.0,
            k1: k,
        },
        Piece {
            length: hold,
            k0: k,
            k1: k,
        },
        Piece {
            length: ramp,
            k0: k,
            k1: 0.0,
        },
    ]
}

/// Integrate a curvature profile from the origin heading $+x$, padded with a final straight to
/// `total` metres, and resample it at [`DEFAULT_VERTEX_SPACING`].
fn profile_path(pieces: &[Piece], total: f64) -> Path {
    let used: f64 = pieces.iter().map(|p| p.length).sum();
    let mut pieces = pieces.to_vec();
    pieces.push(straight(total - used));
    // Dense table every ~1 cm, midpoint-rule heading: position error ≪ 1 mm.
    let mut pts = vec![Vector2::zeros()];
    let mut psi: f64 = 0.0;
    let mut p = Vector2::zeros();
    for piece in &pieces {
        let n = ((piece.length / 0.01).round() as usize).max(1);
        let h = piece.length / n as f64;
        for i in 0..n {
            let k = piece.k0 + (piece.k1 - piece.k0) * (i as f64 + 0.5) / n as f64;
            let mid = psi + 0.5 * h * k;
            p += h * Vector2::new(mid.cos(), mid.sin());
            psi += h * k;
            pts.push(p);
        }
    }
    let step = total / (pts.len() - 1) as f64;
    let table = move |s: f64| {
        let x = (s / step).clamp(0.0, (pts.len() - 1) as f64);
        let i = (x.floor() as usize).min(pts.len() - 2);
        let f = x - i as f64;
        pts[i] * (1.0 - f) + pts[i + 1] * f
    };
    Path::from_curve(table, 0.0, total, DEFAULT_VERTEX_SPACING).expect("profile is valid")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lengths, vertex counts and spacing are as documented, and no course comes closer than
    /// 4 m to itself away from its own neighbourhood (except the circle's intended second lap).
    #[test]
    fn courses_are_as_documented() {
        let fig4 = Course::fig4();
        assert!((fig4.path().length() - 65.0).abs() < 0.01);
        assert_eq!(fig4.path().num_vertices(), 163);
        let circle = Course::circle();
        assert_eq!(circle.path().num_vertices(), 201);
        assert!((circle.path().arc_length_at(100) - 40.0).abs() < 1e-5);
        assert!((circle.path().length() - 80.0).abs() < 1e-5);
        let off = Course::offroad();
        assert!((off.path().length() - 175.0).abs() < 0.01);
        assert_eq!(off.path().num_vertices(), 438);
        for c in [&fig4, &off] {
            let v = c.path().vertices();
            for i in 0..v.len() {
                for j in i + 30..v.len() {
                    assert!(
                        (v[i] - v[j]).norm() > 4.0,
                        "{}: vertices {i} and {j} are close",
                        c.name()
                    );
                }
            }
            let spacing = c.path().mean_spacing();
            assert!((spacing - 0.4).abs() < 0.005);
        }
        // Tight turns on the off-road course, gentle curves on fig4.
        let kmax = |c: &Course| {
            (0..2000)
                .map(|i| {
                    c.path()
                        .curvature(c.path().length() * i as f64 / 2000.0)
                        .abs()
                })
                .fold(0.0, f64::max)
        };
        assert!((kmax(&off) - 0.25).abs() < 0.01);
        assert!((kmax(&fig4) - 1.0 / 7.0).abs() < 0.01);
    }

    #[test]
    fn terrain_patches() {
        let fig4 = Course::fig4();
        assert_eq!(fig4.terrain_at(0), Terrain::Concrete);
        assert_eq!(fig4.terrain_at(50), Terrain::Sand);
        assert_eq!(fig4.terrain_at(100), Terrain::Gravel);
        assert_eq!(fig4.terrain_at(160), Terrain::Concrete);
        assert_eq!(fig4.terrain_at(10_000), Terrain::Concrete);
        let off = Course::offroad();
        let seen: std::collections::HashSet<_> = (0..off.path().num_vertices())
            .map(|v| off.terrain_at(v))
            .collect();
        assert_eq!(seen.len(), 3);
        let path = Course::circle().path().clone();
        let bad = Course::new(
            "x",
            path.clone(),
            Terrain::Ice,
            vec![patch(5, 300, Terrain::Sand)],
        );
        assert!(matches!(bad, Err(SimError::BadPatch { index: 0, .. })));
        let overlap = Course::new(
            "x",
            path,
            Terrain::Ice,
            vec![patch(5, 30, Terrain::Sand), patch(29, 40, Terrain::Grass)],
        );
        assert!(matches!(overlap, Err(SimError::BadPatch { index: 1, .. })));
        assert!(matches!(
            Course::by_name("moon"),
            Err(SimError::UnknownCourse(_))
        ));
        assert_eq!(Course::by_name("Circle").unwrap().name(), "circle");
    }
}
