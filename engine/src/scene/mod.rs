//! Scenes: objects plus what the NFF format carries (view, lights, materials), and the
//! generators and loaders that make them.

pub mod nff;
pub mod obj;
pub mod poisson;
pub mod spec;
pub mod triangles;

use crate::geom::{Aabb, MAX_COORDINATE};
use crate::object::Object;
use glam::Vec3;
use serde::{Deserialize, Serialize};

pub use spec::{load_scene, SceneSpec};

/// A camera as NFF describes it (`v` block).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct View {
    /// Eye position.
    pub from: Vec3,
    /// Look-at point.
    pub at: Vec3,
    /// Up vector.
    pub up: Vec3,
    /// Full vertical field of view in degrees (NFF `angle`).
    pub angle_deg: f32,
    /// Near distance (NFF `hither`).
    pub hither: f32,
    /// Image size in pixels (NFF `resolution`).
    pub resolution: [u32; 2],
}

/// A point light (NFF `l`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// Position.
    pub position: Vec3,
    /// Colour, if given.
    pub color: Option<Vec3>,
}

/// A surface material (NFF `f`): `color Kd Ks shine T index_of_refraction`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Base colour.
    pub color: Vec3,
    /// Diffuse coefficient.
    pub kd: f32,
    /// Specular coefficient; reflection rays are spawned when it is > 0.
    pub ks: f32,
    /// Phong exponent.
    pub shine: f32,
    /// Transmittance; refraction rays are spawned when it is > 0.
    pub t: f32,
    /// Index of refraction.
    pub ior: f32,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            color: Vec3::splat(0.8),
            kd: 1.0,
            ks: 0.0,
            shine: 0.0,
            t: 0.0,
            ior: 1.0,
        }
    }
}

/// The parameters of the paper's model, kept with a scene made from it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoissonModel {
    /// Intensity ρ (centres per unit volume).
    pub rho: f64,
    /// Sphere radius r.
    pub radius: f64,
    /// Number of spheres n.
    pub n: usize,
    /// The cube holding the centres, of volume n/ρ.
    pub centre_box: Aabb,
}

/// A scene: objects and everything needed to shoot rays at them.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Scene {
    /// A short name (the spec or file name).
    pub name: String,
    /// The objects.
    pub objects: Vec<Object>,
    /// The union of the objects' bounding boxes.
    pub bounds: Aabb,
    /// The camera, if the file gives one.
    pub view: Option<View>,
    /// Point lights.
    pub lights: Vec<Light>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Material index per object (empty when the scene has no materials).
    pub object_material: Vec<u32>,
    /// Background colour, if given.
    pub background: Option<Vec3>,
    /// The Poisson model, for scenes made from it.
    pub model: Option<PoissonModel>,
    /// Things the loader noticed but did not reject (a missing MTL file, say).
    pub warnings: Vec<String>,
}

impl Scene {
    /// The characteristic radius r of the scene's objects: the model's r for Poisson
    /// scenes, otherwise the mean over objects of the sphere radius or half the largest
    /// bounding-box edge; 1 for an empty scene. The grid's a = d·r and the candidate and
    /// intersection spaces drawn by the app both use it.
    pub fn characteristic_radius(&self) -> f64 {
        if let Some(m) = self.model {
            return m.radius;
        }
        if self.objects.is_empty() {
            return 1.0;
        }
        let sum: f64 = self
            .objects
            .iter()
            .map(|o| match o {
                Object::Sphere { radius, .. } => *radius as f64,
                _ => 0.5 * o.bounds().extent().max_element() as f64,
            })
            .sum();
        let r = sum / self.objects.len() as f64;
        if r > 0.0 {
            r
        } else {
            1.0
        }
    }

    /// Checks that every object lies within ±[`MAX_COORDINATE`], the range where the
    /// f32 intersection tests stay finite; the error names the first that does not.
    /// The loaders and generators refuse such input with their own context already;
    /// every structure build ([`crate::schemes::Accel::build`]) checks again, so a
    /// scene made any other way is covered too.
    pub fn check_range(&self) -> Result<(), SceneError> {
        // NaN for a box that is not finite (glam's max would skip a NaN component).
        let reach = |o: &Object| {
            let b = o.bounds();
            if b.min.is_finite() && b.max.is_finite() {
                b.min.abs().max(b.max.abs()).max_element()
            } else {
                f32::NAN
            }
        };
        match self
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| (i, o, reach(o)))
            .find(|&(_, _, r)| r.is_nan() || r > MAX_COORDINATE)
        {
            None => Ok(()),
            Some((i, o, r)) => Err(SceneError::OutOfRange(format!(
                "{}: object {i} (a {}) reaches {r:e}; expected coordinates within \
                 ±{MAX_COORDINATE:e}, where the f32 intersection tests stay finite",
                self.name,
                o.kind_name(),
            ))),
        }
    }

    /// A scene of just these objects.
    pub fn from_objects(name: impl Into<String>, objects: Vec<Object>) -> Self {
        let mut s = Self {
            name: name.into(),
            objects,
            ..Default::default()
        };
        s.recompute_bounds();
        s
    }

    /// Recomputes [`Scene::bounds`] from the objects.
    pub fn recompute_bounds(&mut self) {
        self.bounds = self
            .objects
            .iter()
            .fold(Aabb::EMPTY, |b, o| b.union(o.bounds()));
    }

    /// The material of object `i`.
    pub fn material_of(&self, i: usize) -> Material {
        self.object_material
            .get(i)
            .and_then(|&m| self.materials.get(m as usize))
            .copied()
            .unwrap_or_default()
    }

    /// Bytes used by the objects (for the memory report).
    pub fn bytes(&self) -> usize {
        self.objects
            .iter()
            .map(|o| {
                std::mem::size_of::<Object>()
                    + match o {
                        Object::Polygon(p) => p.verts.len() * std::mem::size_of::<Vec3>(),
                        _ => 0,
                    }
            })
            .sum()
    }
}

/// Why a scene could not be made. Every message names the file and line, or the
/// parameter, and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A syntax or value error at a line of a file.
    #[error("{file}:{line}: {msg}")]
    Parse {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What was wrong and what was expected.
        msg: String,
    },
    /// A file-level problem (unreadable, a directory, empty, bad encoding).
    #[error("{file}: {msg}")]
    File {
        /// The file.
        file: String,
        /// What was wrong.
        msg: String,
    },
    /// A malformed scene spec string or an invalid parameter.
    #[error("scene spec: {0}")]
    Spec(String),
    /// The scene would not fit in the memory limit.
    #[error("{0}")]
    TooLarge(String),
    /// An object lies beyond the accepted coordinates ([`Scene::check_range`]).
    #[error("{0}")]
    OutOfRange(String),
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn the_characteristic_radius_averages_spheres_and_half_box_edges() {
        // A sphere of radius 1 and a triangle whose box's largest edge is 4: (1 + 2) / 2.
        let mixed = Scene::from_objects(
            "mixed",
            vec![
                Object::Sphere {
                    center: Vec3::ZERO,
                    radius: 1.0,
                },
                Object::Triangle([Vec3::ZERO, Vec3::new(4.0, 0.0, 0.0), Vec3::Y]),
            ],
        );
        assert_eq!(mixed.characteristic_radius(), 1.5);
        assert_eq!(
            Scene::from_objects("empty", vec![]).characteristic_radius(),
            1.0
        );
    }

    #[test]
    fn objects_beyond_the_accepted_coordinates_are_named() {
        let sphere = |x: f32, radius: f32| Object::Sphere {
            center: Vec3::new(x, 0.0, 0.0),
            radius,
        };
        let ok = Scene::from_objects("ok", vec![sphere(0.0, 1.0), sphere(-9e11, 1e11)]);
        assert!(ok.check_range().is_ok());
        let far = Scene::from_objects("far", vec![sphere(0.0, 1.0), sphere(2e12, 1.0)]);
        let msg = far.check_range().expect_err("beyond").to_string();
        assert!(
            msg.starts_with("far: object 1 (a sphere) reaches 2e12")
                && msg.contains("within ±1e12"),
            "{msg}"
        );
        let nan = Scene::from_objects("nan", vec![sphere(f32::NAN, 1.0)]);
        assert!(nan.check_range().is_err());
    }
}
