//! The arm's collision geometry in the two kitchens: how far the primitive scene's shapes stand
//! from the mesh scene's convex hulls on each link, and which link pairs can touch.
//!
//! Gaps are two-sided, in the link's frame (the two scenes share their link frames): the
//! furthest point of a hull's surface outside every primitive of the link, and the furthest
//! point of a primitive's surface outside every hull. A pair of links can touch when some
//! arm configuration within the joint limits (sampled uniformly, fingers included) makes them
//! penetrate deeper than a threshold.

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::hull::{ConvexHull, triangle_samples};
use crate::env::kitchen::KitchenSceneKind;
use crate::mujoco::{Data, GeomType, Model, MujocoError, ObjKind};

/// Surface samples are this far apart, in metres.
const SPACING: f64 = 0.002;

/// A primitive collision shape in its body's frame.
#[derive(Debug, Clone, Copy)]
enum Primitive {
    Sphere { radius: f64 },
    Capsule { radius: f64, half: f64 },
    Cylinder { radius: f64, half: f64 },
    Box { half: [f64; 3] },
}

/// A shape placed in its body's frame.
#[derive(Debug, Clone, Copy)]
struct Placed {
    shape: Primitive,
    pos: Vector3<f64>,
    rot: UnitQuaternion<f64>,
}

fn rotation(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

impl Placed {
    fn of_geom(model: &Model, geom: usize) -> Option<Self> {
        let s = model.geom_size()[geom];
        let shape = match model.geom_type(geom) {
            GeomType::Sphere => Primitive::Sphere { radius: s[0] },
            GeomType::Capsule => Primitive::Capsule {
                radius: s[0],
                half: s[1],
            },
            GeomType::Cylinder => Primitive::Cylinder {
                radius: s[0],
                half: s[1],
            },
            GeomType::Box => Primitive::Box { half: s },
            _ => return None,
        };
        Some(Placed {
            shape,
            pos: Vector3::from(model.geom_pos()[geom]),
            rot: rotation(model.geom_quat()[geom]),
        })
    }

    /// Signed distance of `p` (body frame) to the shape: negative inside.
    fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        let x = self.rot.inverse_transform_vector(&(p.coords - self.pos));
        match self.shape {
            Primitive::Sphere { radius } => x.norm() - radius,
            Primitive::Capsule { radius, half } => {
                (x - Vector3::new(0.0, 0.0, x.z.clamp(-half, half))).norm() - radius
            }
            Primitive::Cylinder { radius, half } => {
                let d = [x.xy().norm() - radius, x.z.abs() - half];
                d[0].max(d[1]).min(0.0) + d[0].max(0.0).hypot(d[1].max(0.0))
            }
            Primitive::Box { half } => {
                let q = Vector3::from_fn(|i, _| x[i].abs() - half[i]);
                q.map(|v| v.max(0.0)).norm() + q.max().min(0.0)
            }
        }
    }

    /// Points on the shape's surface about `SPACING` apart, in the body frame.
    fn surface_samples(&self) -> Vec<Point3<f64>> {
        let local = match self.shape {
            Primitive::Sphere { radius } => sphere(radius),
            Primitive::Capsule { radius, half } => {
                let mut pts = tube(radius, half);
                for sign in [-1.0, 1.0] {
                    pts.extend(
                        sphere(radius)
                            .into_iter()
                            .filter(|p| p.z * sign >= 0.0)
                            .map(|p| p + Vector3::new(0.0, 0.0, sign * half)),
                    );
                }
                pts
            }
            Primitive::Cylinder { radius, half } => {
                let mut pts = tube(radius, half);
                for sign in [-1.0, 1.0] {
                    pts.extend(disc(radius, sign * half));
                }
                pts
            }
            Primitive::Box { half } => box_faces(half),
        };
        local
            .into_iter()
            .map(|p| Point3::from(self.rot * p.coords + self.pos))
            .collect()
    }
}

/// The side of a cylinder of `radius` along z from −half to half.
fn tube(radius: f64, half: f64) -> Vec<Point3<f64>> {
    let around = ((std::f64::consts::TAU * radius / SPACING).ceil() as usize).max(8);
    let along = ((2.0 * half / SPACING).ceil() as usize).max(1);
    let mut pts = Vec::new();
    for k in 0..=along {
        let z = -half + 2.0 * half * k as f64 / along as f64;
        for a in 0..around {
            let phi = std::f64::consts::TAU * a as f64 / around as f64;
            pts.push(Point3::new(radius * phi.cos(), radius * phi.sin(), z));
        }
    }
    pts
}

/// A sphere of `radius` about the origin (Fibonacci points).
fn sphere(radius: f64) -> Vec<Point3<f64>> {
    let n = ((4.0 * std::f64::consts::PI * radius * radius / (SPACING * SPACING)).ceil() as usize)
        .max(32);
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Point3::new(r * phi.cos(), r * phi.sin(), z) * radius
        })
        .collect()
}

/// A disc of `radius` in the plane z = `z`.
fn disc(radius: f64, z: f64) -> Vec<Point3<f64>> {
    let n = (radius / SPACING).ceil() as i64;
    let mut pts = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            let (x, y) = (i as f64 * SPACING, j as f64 * SPACING);
            if x.hypot(y) <= radius {
                pts.push(Point3::new(x, y, z));
            }
        }
    }
    pts
}

/// The six faces of a box of half-sizes `half`.
fn box_faces(half: [f64; 3]) -> Vec<Point3<f64>> {
    let mut pts = Vec::new();
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for sign in [-1.0, 1.0] {
            let corner = |a: f64, b: f64| {
                let mut p = Point3::origin();
                p[axis] = sign * half[axis];
                p[u] = a;
                p[v] = b;
                p
            };
            let (hu, hv) = (half[u], half[v]);
            for t in [
                [corner(-hu, -hv), corner(hu, -hv), corner(hu, hv)],
                [corner(-hu, -hv), corner(hu, hv), corner(-hu, hv)],
            ] {
                pts.extend(triangle_samples(&t, SPACING));
            }
        }
    }
    pts
}

/// How far one link's primitive shapes stand from its mesh hulls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeGap {
    /// The link (body) name.
    pub body: String,
    /// Furthest point of the mesh hulls' surface outside every primitive, in metres.
    pub mesh_outside_primitive: f64,
    /// Where that is, in the link frame.
    pub mesh_worst_at: [f64; 3],
    /// Furthest point of the primitives' surface outside every hull, in metres.
    pub primitive_outside_mesh: f64,
    /// Where that is, in the link frame.
    pub primitive_worst_at: [f64; 3],
}

/// Collidable geoms of `body` (by name) in `model`.
fn collidable_geoms(model: &Model, body: &str) -> Vec<usize> {
    let Ok(id) = model.id(ObjKind::Body, body) else {
        return Vec::new();
    };
    (0..model.ngeom())
        .filter(|&g| {
            model.geom_bodyid()[g] as usize == id
                && (model.geom_contype()[g] != 0 || model.geom_conaffinity()[g] != 0)
        })
        .collect()
}

/// The convex hulls of `body`'s collidable mesh geoms, in the body frame.
fn hulls(model: &Model, body: &str) -> Vec<ConvexHull> {
    collidable_geoms(model, body)
        .into_iter()
        .filter_map(|g| {
            let mesh = model.geom_mesh(g)?;
            let (pos, rot) = (
                Vector3::from(model.geom_pos()[g]),
                rotation(model.geom_quat()[g]),
            );
            let points: Vec<Point3<f64>> = model
                .mesh_vertices(mesh)
                .iter()
                .map(|v| {
                    let v = Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
                    Point3::from(rot * v + pos)
                })
                .collect();
            ConvexHull::new(&points)
        })
        .collect()
}

/// The furthest of `points` from a set (`outside` > 0 beyond it), skipping points buried in
/// another part of the same side (not on the side's outer surface).
fn worst(
    points: impl Iterator<Item = (usize, Point3<f64>)>,
    buried: impl Fn(usize, &Point3<f64>) -> bool + Sync,
    outside: impl Fn(&Point3<f64>) -> f64 + Sync,
) -> (f64, [f64; 3]) {
    let points: Vec<(usize, Point3<f64>)> = points.collect();
    points
        .par_iter()
        .filter(|(part, p)| !buried(*part, p))
        .map(|(_, p)| (outside(p).max(0.0), [p.x, p.y, p.z]))
        .reduce(|| (0.0, [0.0; 3]), |a, b| if b.0 > a.0 { b } else { a })
}

/// Per arm link that has a collision mesh in the mesh scene, the two-sided gap between the two
/// scenes' collision shapes.
pub fn shape_gaps(primitive: &Model, mesh: &Model) -> Vec<ShapeGap> {
    const BURIED: f64 = 1e-4;
    arm_bodies()
        .into_iter()
        .filter_map(|body| {
            let hulls = hulls(mesh, body);
            if hulls.is_empty() {
                return None;
            }
            let shapes: Vec<Placed> = collidable_geoms(primitive, body)
                .into_iter()
                .filter_map(|g| Placed::of_geom(primitive, g))
                .collect();
            let hull_points = hulls
                .iter()
                .enumerate()
                .flat_map(|(i, h)| h.surface_samples(SPACING).into_iter().map(move |p| (i, p)));
            let (mesh_out, mesh_at) = worst(
                hull_points,
                |i, p| {
                    hulls
                        .iter()
                        .enumerate()
                        .any(|(j, h)| j != i && h.contains(p, -BURIED))
                },
                |p| {
                    shapes
                        .iter()
                        .map(|s| s.signed_distance(p))
                        .fold(f64::INFINITY, f64::min)
                },
            );
            let shape_points = shapes
                .iter()
                .enumerate()
                .flat_map(|(i, s)| s.surface_samples().into_iter().map(move |p| (i, p)));
            let (prim_out, prim_at) = worst(
                shape_points,
                |i, p| {
                    shapes
                        .iter()
                        .enumerate()
                        .any(|(j, s)| j != i && s.signed_distance(p) < -BURIED)
                },
                |p| {
                    hulls
                        .iter()
                        .map(|h| h.distance_outside(p))
                        .fold(f64::INFINITY, f64::min)
                },
            );
            Some(ShapeGap {
                body: body.to_string(),
                mesh_outside_primitive: if shapes.is_empty() {
                    f64::INFINITY
                } else {
                    mesh_out
                },
                mesh_worst_at: mesh_at,
                primitive_outside_mesh: prim_out,
                primitive_worst_at: prim_at,
            })
        })
        .collect()
}

/// The arm's bodies, base to fingers (the same names in both scenes).
pub fn arm_bodies() -> [&'static str; 10] {
    [
        "panda0_link0",
        "panda0_link1",
        "panda0_link2",
        "panda0_link3",
        "panda0_link4",
        "panda0_link5",
        "panda0_link6",
        "panda0_link7",
        "panda0_leftfinger",
        "panda0_rightfinger",
    ]
}

/// How often two arm links penetrated over the sampled configurations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TouchingPair {
    /// The two links, base side first.
    pub bodies: (String, String),
    /// Configurations in which they penetrated deeper than the threshold.
    pub count: usize,
    /// The deepest penetration seen, in metres.
    pub deepest: f64,
}

/// The arm link pairs of `kind`'s scene that penetrate deeper than `depth` metres in some of
/// `samples` arm configurations drawn uniformly within the joint limits (stream `seed`),
/// contacts as MuJoCo's collision filters and `<exclude>`s let it find them.
pub fn touching_pairs(
    model: &Arc<Model>,
    kind: KitchenSceneKind,
    samples: usize,
    seed: u64,
    depth: f64,
) -> Result<Vec<TouchingPair>, MujocoError> {
    let bodies = arm_bodies();
    let body_ids: Vec<usize> = bodies
        .iter()
        .map(|b| model.id(ObjKind::Body, b))
        .collect::<Result<_, _>>()?;
    let joints: Vec<usize> = kind.joints()[..9]
        .iter()
        .map(|j| model.id(ObjKind::Joint, j))
        .collect::<Result<_, _>>()?;
    const CHUNK: usize = 500;
    let chunks: Vec<usize> = (0..samples.div_ceil(CHUNK)).collect();
    let found = chunks
        .par_iter()
        .map(|&chunk| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(chunk as u64);
            let mut data = Data::new(model.clone())?;
            let mut seen: BTreeMap<(usize, usize), (usize, f64)> = BTreeMap::new();
            for _ in chunk * CHUNK..((chunk + 1) * CHUNK).min(samples) {
                data.reset();
                for &j in &joints {
                    let [lo, hi] = model.jnt_range()[j];
                    data.qpos_mut()[model.jnt_qposadr()[j] as usize] = rng.random_range(lo..=hi);
                }
                data.collide()?;
                let mut deepest: BTreeMap<(usize, usize), f64> = BTreeMap::new();
                for c in data.contacts() {
                    let link = |g: usize| {
                        let b = model.geom_bodyid()[g] as usize;
                        body_ids.iter().position(|&id| id == b)
                    };
                    if let (Some(a), Some(b)) = (link(c.geom1), link(c.geom2))
                        && -c.dist > depth
                    {
                        let e = deepest.entry((a.min(b), a.max(b))).or_insert(0.0);
                        *e = e.max(-c.dist);
                    }
                }
                for (pair, d) in deepest {
                    let e = seen.entry(pair).or_insert((0, 0.0));
                    e.0 += 1;
                    e.1 = f64::max(e.1, d);
                }
            }
            Ok(seen)
        })
        .collect::<Result<Vec<_>, MujocoError>>()?;
    let mut total: BTreeMap<(usize, usize), (usize, f64)> = BTreeMap::new();
    for seen in found {
        for (pair, (n, d)) in seen {
            let e = total.entry(pair).or_insert((0, 0.0));
            e.0 += n;
            e.1 = e.1.max(d);
        }
    }
    Ok(total
        .into_iter()
        .map(|((a, b), (count, deepest))| TouchingPair {
            bodies: (bodies[a].to_string(), bodies[b].to_string()),
            count,
            deepest,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placed(shape: Primitive) -> Placed {
        // turned and moved, so the frame change is exercised too
        Placed {
            shape,
            pos: Vector3::new(0.1, -0.2, 0.3),
            rot: UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
        }
    }

    #[test]
    fn surface_samples_lie_on_each_shape_and_distances_are_euclidean() {
        let shapes = [
            Primitive::Sphere { radius: 0.05 },
            Primitive::Capsule {
                radius: 0.03,
                half: 0.06,
            },
            Primitive::Cylinder {
                radius: 0.04,
                half: 0.02,
            },
            Primitive::Box {
                half: [0.02, 0.05, 0.03],
            },
        ];
        for shape in shapes {
            let s = placed(shape);
            let samples = s.surface_samples();
            assert!(samples.len() > 100, "{shape:?}");
            for p in &samples {
                assert!(s.signed_distance(p).abs() < 1e-12, "{shape:?} {p}");
            }
            let centre = Point3::from(s.pos);
            assert!(s.signed_distance(&centre) < 0.0);
        }
        // 0.1 beyond a box face, and beyond its corner
        let b = Placed {
            shape: Primitive::Box {
                half: [1.0, 1.0, 1.0],
            },
            pos: Vector3::zeros(),
            rot: UnitQuaternion::identity(),
        };
        assert!((b.signed_distance(&Point3::new(1.1, 0.0, 0.0)) - 0.1).abs() < 1e-12);
        let corner = b.signed_distance(&Point3::new(2.0, 2.0, 2.0));
        assert!((corner - 3f64.sqrt()).abs() < 1e-12);
        // a capsule's end cap and a cylinder's rim
        let c = Placed {
            shape: Primitive::Capsule {
                radius: 0.5,
                half: 1.0,
            },
            ..b
        };
        assert!((c.signed_distance(&Point3::new(0.0, 0.0, 2.0)) - 0.5).abs() < 1e-12);
        let y = Placed {
            shape: Primitive::Cylinder {
                radius: 1.0,
                half: 1.0,
            },
            ..b
        };
        let rim = y.signed_distance(&Point3::new(2.0, 0.0, 2.0));
        assert!((rim - 2f64.sqrt()).abs() < 1e-12);
    }
}
