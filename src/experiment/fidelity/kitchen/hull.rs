//! The convex hull of a mesh's vertices, as MuJoCo collides it: its faces, the exact distance of
//! a point outside it, and points spread over its surface.

use nalgebra::{Point3, Vector3};

/// A convex polytope given by its faces, each a convex polygon split into triangles.
#[derive(Debug, Clone)]
pub struct ConvexHull {
    /// Outward unit normal and offset of each face plane (`n·x = d` on the face).
    planes: Vec<(Vector3<f64>, f64)>,
    /// The faces' triangles.
    triangles: Vec<[Point3<f64>; 3]>,
}

/// Points closer than this to a plane are on it (metres; mesh vertices are single precision).
const PLANAR: f64 = 1e-6;

impl ConvexHull {
    /// The hull of `points` (at least 4, not all in one plane; `None` otherwise).
    ///
    /// Every plane through three points that has all points on one side holds a face; the
    /// face is the 2-D convex hull of the points on that plane. Quadratic in the faces found
    /// and cubic in the points: meant for collision meshes of a few hundred vertices.
    pub fn new(points: &[Point3<f64>]) -> Option<Self> {
        let n = points.len();
        let mut planes: Vec<(Vector3<f64>, f64)> = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    let normal = (points[j] - points[i]).cross(&(points[k] - points[i]));
                    let Some(normal) = normal.try_normalize(1e-12) else {
                        continue;
                    };
                    let d = normal.dot(&points[i].coords);
                    let (mut above, mut below) = (false, false);
                    for p in points {
                        let s = normal.dot(&p.coords) - d;
                        above |= s > PLANAR;
                        below |= s < -PLANAR;
                        if above && below {
                            break;
                        }
                    }
                    let plane = match (above, below) {
                        (false, _) => (normal, d),
                        (true, false) => (-normal, -d),
                        (true, true) => continue,
                    };
                    if !planes
                        .iter()
                        .any(|(m, e)| (m - plane.0).norm() < 1e-9 && (e - plane.1).abs() < 1e-9)
                    {
                        planes.push(plane);
                    }
                }
            }
        }
        if planes.len() < 4 {
            return None;
        }
        let triangles = planes
            .iter()
            .flat_map(|&(normal, d)| {
                let on: Vec<Point3<f64>> = points
                    .iter()
                    .filter(|p| (normal.dot(&p.coords) - d).abs() <= PLANAR)
                    .copied()
                    .collect();
                fan(&convex_polygon(&on, &normal))
            })
            .collect();
        Some(ConvexHull { planes, triangles })
    }

    /// Whether `p` lies inside the hull or on it (within `tolerance` metres).
    pub fn contains(&self, p: &Point3<f64>, tolerance: f64) -> bool {
        self.planes
            .iter()
            .all(|(n, d)| n.dot(&p.coords) - d <= tolerance)
    }

    /// The Euclidean distance from `p` to the hull, 0 inside it.
    pub fn distance_outside(&self, p: &Point3<f64>) -> f64 {
        if self.contains(p, 0.0) {
            return 0.0;
        }
        self.triangles
            .iter()
            .map(|t| (closest_on_triangle(p, t) - p).norm())
            .fold(f64::INFINITY, f64::min)
    }

    /// Points on the hull's surface, no two neighbours further apart than about `spacing`.
    pub fn surface_samples(&self, spacing: f64) -> Vec<Point3<f64>> {
        self.triangles
            .iter()
            .flat_map(|t| triangle_samples(t, spacing))
            .collect()
    }
}

/// The points of one plane in convex-polygon order (Andrew's monotone chain in plane
/// coordinates), interior and collinear points dropped.
fn convex_polygon(points: &[Point3<f64>], normal: &Vector3<f64>) -> Vec<Point3<f64>> {
    let u = normal
        .cross(&Vector3::x())
        .try_normalize(1e-6)
        .unwrap_or_else(|| normal.cross(&Vector3::y()).normalize());
    let v = normal.cross(&u);
    let mut flat: Vec<(f64, f64, Point3<f64>)> = points
        .iter()
        .map(|p| (u.dot(&p.coords), v.dot(&p.coords), *p))
        .collect();
    flat.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let turn =
        |o: &(f64, f64, Point3<f64>), a: &(f64, f64, Point3<f64>), b: &(f64, f64, Point3<f64>)| {
            (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
        };
    let mut chain: Vec<(f64, f64, Point3<f64>)> = Vec::new();
    for pass in 0..2 {
        let start = chain.len();
        let ordered: Box<dyn Iterator<Item = &(f64, f64, Point3<f64>)>> = if pass == 0 {
            Box::new(flat.iter())
        } else {
            Box::new(flat.iter().rev())
        };
        for p in ordered {
            while chain.len() >= start + 2
                && turn(&chain[chain.len() - 2], &chain[chain.len() - 1], p) <= 1e-14
            {
                chain.pop();
            }
            chain.push(*p);
        }
        chain.pop();
    }
    chain.into_iter().map(|(_, _, p)| p).collect()
}

/// A convex polygon as triangles sharing its first vertex.
fn fan(polygon: &[Point3<f64>]) -> Vec<[Point3<f64>; 3]> {
    (1..polygon.len().saturating_sub(1))
        .map(|i| [polygon[0], polygon[i], polygon[i + 1]])
        .collect()
}

/// Points of a triangle on a barycentric grid of about `spacing`.
pub(super) fn triangle_samples(t: &[Point3<f64>; 3], spacing: f64) -> Vec<Point3<f64>> {
    let longest = [
        (t[1] - t[0]).norm(),
        (t[2] - t[1]).norm(),
        (t[0] - t[2]).norm(),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    let steps = (longest / spacing).ceil().max(1.0) as usize;
    let mut out = Vec::new();
    for i in 0..=steps {
        for j in 0..=steps - i {
            let (a, b) = (i as f64 / steps as f64, j as f64 / steps as f64);
            out.push(t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b);
        }
    }
    out
}

/// The point of triangle `t` closest to `p` (Ericson, *Real-Time Collision Detection* §5.1.5).
fn closest_on_triangle(p: &Point3<f64>, t: &[Point3<f64>; 3]) -> Point3<f64> {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> ConvexHull {
        let mut corners = Vec::new();
        for x in [-1.0, 1.0] {
            for y in [-1.0, 1.0] {
                for z in [-1.0, 1.0] {
                    corners.push(Point3::new(x, y, z));
                }
            }
        }
        // an interior point and a point in the middle of a face change nothing
        corners.push(Point3::new(0.1, 0.2, 0.3));
        corners.push(Point3::new(1.0, 0.0, 0.0));
        ConvexHull::new(&corners).unwrap()
    }

    #[test]
    fn a_cube_has_six_faces_of_two_triangles() {
        let hull = cube();
        assert_eq!(hull.planes.len(), 6);
        assert_eq!(hull.triangles.len(), 12);
    }

    #[test]
    fn distances_outside_a_cube_are_euclidean() {
        let hull = cube();
        assert_eq!(hull.distance_outside(&Point3::new(0.5, -0.5, 0.9)), 0.0);
        assert!((hull.distance_outside(&Point3::new(3.0, 0.0, 0.0)) - 2.0).abs() < 1e-12);
        // beyond an edge and beyond a corner
        let edge = hull.distance_outside(&Point3::new(2.0, 2.0, 0.0));
        assert!((edge - 2f64.sqrt()).abs() < 1e-12, "{edge}");
        let corner = hull.distance_outside(&Point3::new(2.0, 2.0, 2.0));
        assert!((corner - 3f64.sqrt()).abs() < 1e-12, "{corner}");
    }

    #[test]
    fn surface_samples_lie_on_the_surface_and_cover_it() {
        let hull = cube();
        let samples = hull.surface_samples(0.1);
        assert!(samples.len() > 6 * 20 * 20 / 2);
        for p in &samples {
            let depth = p.coords.abs().max();
            assert!((depth - 1.0).abs() < 1e-12, "{p}");
        }
    }

    #[test]
    fn flat_point_sets_have_no_hull() {
        let square: Vec<Point3<f64>> = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
            .iter()
            .map(|&(x, y)| Point3::new(x, y, 0.0))
            .collect();
        assert!(ConvexHull::new(&square).is_none());
    }
}
