//! Brute force: every object tested for every ray. The ground truth for tests.

use crate::geom::Ray;
use crate::object::Object;
use crate::trace::Hit;

/// The closest hit by testing all objects; ties go to the lower index, as in
/// [`crate::trace::Tracer::test_objects`].
pub fn closest_hit(objects: &[Object], ray: &Ray) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut t_max = ray.t_max;
    for (i, o) in objects.iter().enumerate() {
        if let Some(t) = o.intersect(ray, t_max) {
            if best.is_none_or(|b| t < b.t) {
                best = Some(Hit {
                    object: i as u32,
                    t,
                });
                t_max = t;
            }
        }
    }
    best
}
