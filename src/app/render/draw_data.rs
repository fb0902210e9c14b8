//! Turns engine data (a scene, its leaves, one [`TraceRecord`]) into plain draw data.
//! Nothing here traverses or intersects: the ray's cells, tests and hit come from the
//! record alone.

use super::gpu_types::{
    rgba, BoxInstance, LineVertex, MeshVertex, SphereInstance, VolumeInstance, NONE,
};
use super::palette::{
    OUTCOME_BEYOND, OUTCOME_BITS, OUTCOME_CLOSEST, OUTCOME_MISSED, VOLUME_CANDIDATE,
    VOLUME_INTERSECTION,
};
use crate::engine::geom::{Aabb, Ray};
use crate::engine::object::Object;
use crate::engine::scene::Scene;
use crate::engine::schemes::{LeafCell, WirePiece};
use crate::engine::trace::{TraceEvent, TraceRecord};
use glam::Vec3;

/// Colour of the selected ray.
pub const RAY_COLOUR: u32 = rgba(255, 240, 80, 255);
/// Colour of the part of the ray inside cells visited so far.
pub const RAY_VISITED_COLOUR: u32 = rgba(255, 120, 40, 255);
/// Colour of the ray's origin marker.
pub const ORIGIN_COLOUR: u32 = rgba(250, 250, 250, 255);
/// Colour of the hit-point marker.
pub const HIT_COLOUR: u32 = rgba(255, 40, 200, 255);
/// Colour (with alpha) of the candidate space.
pub const CANDIDATE_COLOUR: u32 = rgba(70, 140, 255, 40);
/// Colour (with alpha) of the intersection space.
pub const INTERSECTION_COLOUR: u32 = rgba(255, 200, 40, 120);

/// Static draw data of a scene and a structure: uploaded once per change.
#[derive(Clone, Debug, Default)]
pub struct SceneDraw {
    /// One impostor per sphere.
    pub spheres: Vec<SphereInstance>,
    /// Triangles of the triangle and polygon objects.
    pub mesh: Vec<MeshVertex>,
    /// Every leaf.
    pub leaves_all: Vec<BoxInstance>,
    /// The leaves that hold objects.
    pub leaves_nonempty: Vec<BoxInstance>,
    /// Deepest leaf.
    pub max_depth: u32,
    /// Most objects in one leaf.
    pub max_occupancy: u32,
    /// Number of objects.
    pub n_objects: usize,
    /// Scene bounds.
    pub bounds: Aabb,
}

impl SceneDraw {
    /// Draw data for `scene` and the structure's `leaves`.
    pub fn new(scene: &Scene, leaves: &[LeafCell]) -> Self {
        let mut spheres = Vec::new();
        let mut mesh = Vec::new();
        let push_tri = |tri: &[Vec3; 3], object: u32, mesh: &mut Vec<MeshVertex>| {
            let n = (tri[1] - tri[0])
                .cross(tri[2] - tri[0])
                .normalize_or(Vec3::Z);
            for p in tri {
                mesh.push(MeshVertex {
                    p_in_world: p.to_array(),
                    normal: n.to_array(),
                    object,
                    _pad: 0,
                });
            }
        };
        for (i, o) in scene.objects.iter().enumerate() {
            let id = i as u32;
            match o {
                Object::Sphere { center, radius } => spheres.push(SphereInstance {
                    center_radius: [center.x, center.y, center.z, *radius],
                    object: id,
                    colour: 0,
                    _pad: [0; 2],
                }),
                Object::Triangle(t) => push_tri(t, id, &mut mesh),
                Object::Polygon(p) => {
                    for t in p.triangulate() {
                        push_tri(&t, id, &mut mesh);
                    }
                }
            }
        }
        let boxes: Vec<BoxInstance> = leaves
            .iter()
            .enumerate()
            .map(|(i, l)| box_instance(i as u32, l, 0))
            .collect();
        let leaves_nonempty = boxes.iter().copied().filter(|b| b.ids[2] > 0).collect();
        Self {
            spheres,
            mesh,
            leaves_nonempty,
            max_depth: leaves.iter().map(|l| l.depth).max().unwrap_or(0),
            max_occupancy: leaves
                .iter()
                .map(|l| l.objects.len() as u32)
                .max()
                .unwrap_or(0),
            leaves_all: boxes,
            n_objects: scene.objects.len(),
            bounds: scene.bounds,
        }
    }
}

/// A subdivision's wireframe ([`crate::engine::schemes::Accel::wireframe`]) as draw
/// data: the same edges as every leaf's box, each drawn about once. The view draws it instead
/// of the leaf boxes when every leaf is shown coloured by depth; a line is coloured by
/// the depth of the cut that made it.
#[derive(Clone, Debug, Default)]
pub struct WireDraw {
    /// Split rectangles, each drawn as its outline.
    pub rects: Vec<BoxInstance>,
    /// Segments, each from its box's `min` to its `max`.
    pub lines: Vec<BoxInstance>,
}

impl WireDraw {
    /// Draw data for the wireframe `pieces`.
    pub fn new(pieces: &[WirePiece]) -> Self {
        let mut out = Self::default();
        for p in pieces {
            let (lo, hi) = (p.bounds.min, p.bounds.max);
            let inst = BoxInstance {
                min: lo.extend(0.0).to_array(),
                max: hi.extend(0.0).to_array(),
                ids: [NONE, p.depth, 0, 0],
            };
            match (0..3).filter(|&a| lo[a] == hi[a]).count() {
                1 => out.rects.push(inst),
                2 => out.lines.push(inst),
                _ => {}
            }
        }
        out
    }
}

fn box_instance(i: u32, l: &LeafCell, outline: u32) -> BoxInstance {
    BoxInstance {
        min: [l.bounds.min.x, l.bounds.min.y, l.bounds.min.z, 0.0],
        max: [l.bounds.max.x, l.bounds.max.y, l.bounds.max.z, 0.0],
        ids: [i, l.depth, l.objects.len() as u32, outline],
    }
}

/// Draw data of one traced ray, built from its record only.
#[derive(Clone, Debug, Default)]
pub struct RayDraw {
    /// Per object: 0, or ((test event index + 1) << 2) | outcome (1 miss, 2 hit beyond, 3 closest).
    pub object_state: Vec<u32>,
    /// Per leaf: (Leaf event index + 1 or 0, visit ordinal).
    pub leaf_visit: Vec<u32>,
    /// The visited leaves, in visit order.
    pub visited: Vec<BoxInstance>,
    /// The ray and its per-cell pieces.
    pub lines: Vec<LineVertex>,
    /// Origin and hit markers.
    pub markers: Vec<SphereInstance>,
    /// The intersection space first, then the candidate space of each visited non-empty cell.
    pub volumes: Vec<VolumeInstance>,
    /// Events in the record.
    pub n_events: u32,
    /// Leaves visited.
    pub n_s: u32,
}

/// Where a ray's drawing ends: at the hit, else where it leaves `bounds`.
pub fn ray_end_t(record: &TraceRecord, bounds: &Aabb) -> f32 {
    if let Some(h) = record.outcome.hit {
        return h.t;
    }
    let diag = bounds.extent().length().max(1.0);
    match Ray::new(record.origin, record.dir) {
        Ok(ray) => match bounds.clip(&ray) {
            Some((_, t1)) if t1.is_finite() && t1 > 0.0 => t1,
            _ => diag,
        },
        Err(_) => diag,
    }
}

impl RayDraw {
    /// Draw data for `record` over a structure with `leaves`, for a scene of
    /// `n_objects` objects inside `bounds`; `radius` is the r of the candidate and
    /// intersection spaces.
    pub fn new(
        record: &TraceRecord,
        leaves: &[LeafCell],
        n_objects: usize,
        bounds: &Aabb,
        radius: f32,
    ) -> Self {
        let mut object_state = vec![0u32; n_objects.max(1)];
        let mut leaf_visit = vec![0u32; (leaves.len() * 2).max(2)];
        let mut visited = Vec::new();
        let mut volumes = Vec::new();
        let mut lines = Vec::new();
        let t_end = ray_end_t(record, bounds);
        let at = |t: f32| record.origin + record.dir * t;
        let hit = record.outcome.hit;
        let mut n_s = 0u32;
        // The whole ray, always shown.
        for p in [record.origin, at(t_end)] {
            lines.push(line_vertex(p, RAY_COLOUR, 0));
        }
        // Intersection space: every sphere of radius r whose centre is this close to the segment.
        volumes.push(VolumeInstance {
            a: [record.origin.x, record.origin.y, record.origin.z, radius],
            b: {
                let e = at(t_end);
                [e.x, e.y, e.z, 0.0]
            },
            ids: [INTERSECTION_COLOUR, VOLUME_INTERSECTION, 0, 0],
        });
        for (e, ev) in record.events.iter().enumerate() {
            let stamp = e as u32 + 1;
            match *ev {
                TraceEvent::Leaf {
                    leaf,
                    t_enter,
                    t_exit,
                } => {
                    n_s += 1;
                    let Some(cell) = leaves.get(leaf as usize) else {
                        continue;
                    };
                    let i = leaf as usize * 2;
                    if leaf_visit[i] == 0 {
                        leaf_visit[i] = stamp;
                        leaf_visit[i + 1] = n_s;
                        visited.push(box_instance(leaf, cell, 1));
                    }
                    // The piece of the ray inside this cell.
                    let t0 = t_enter.max(0.0).min(t_end);
                    let t1 = t_exit.min(t_end).max(t0);
                    lines.push(line_vertex(at(t0), RAY_VISITED_COLOUR, stamp));
                    lines.push(line_vertex(at(t1), RAY_VISITED_COLOUR, stamp));
                    if !cell.objects.is_empty() {
                        let c = cell.bounds.center();
                        let h = cell.bounds.extent() * 0.5;
                        volumes.push(VolumeInstance {
                            a: [c.x, c.y, c.z, radius],
                            b: [h.x, h.y, h.z, 0.0],
                            ids: [CANDIDATE_COLOUR, VOLUME_CANDIDATE, stamp, 0],
                        });
                    }
                }
                TraceEvent::Test { object, t } => {
                    let Some(s) = object_state.get_mut(object as usize) else {
                        continue;
                    };
                    let closest = hit.is_some_and(|h| h.object == object);
                    let outcome = match t {
                        None => OUTCOME_MISSED,
                        Some(_) if closest => OUTCOME_CLOSEST,
                        Some(_) => OUTCOME_BEYOND,
                    };
                    // A later test of the same object (no mailbox) keeps the best outcome
                    // (the codes rise from missed to closest).
                    let mask = (1 << OUTCOME_BITS) - 1;
                    if *s == 0 || (*s & mask) < outcome {
                        let first = if *s == 0 { stamp } else { *s >> OUTCOME_BITS };
                        *s = (first << OUTCOME_BITS) | outcome;
                    }
                }
                TraceEvent::Inner { .. } | TraceEvent::MailboxSkip { .. } => {}
            }
        }
        // A quarter of the objects' radius, kept between 0.6% and 2% of the scene so
        // that a mesh of large triangles (a Cornell box's walls) or a tiny scene does
        // not get a marker out of scale with it.
        let extent = bounds.extent().max_element();
        let marker_r = (radius * 0.25)
            .min(extent * 0.02)
            .max(extent * 0.006)
            .max(f32::MIN_POSITIVE);
        let mut markers = vec![SphereInstance {
            center_radius: [record.origin.x, record.origin.y, record.origin.z, marker_r],
            object: NONE,
            colour: ORIGIN_COLOUR,
            _pad: [0; 2],
        }];
        if hit.is_some() {
            let p = at(t_end);
            markers.push(SphereInstance {
                center_radius: [p.x, p.y, p.z, marker_r],
                object: NONE,
                colour: HIT_COLOUR,
                _pad: [0; 2],
            });
        }
        Self {
            object_state,
            leaf_visit,
            visited,
            lines,
            markers,
            volumes,
            n_events: record.events.len() as u32,
            n_s,
        }
    }
}

fn line_vertex(p: Vec3, colour: u32, event: u32) -> LineVertex {
    LineVertex {
        p_in_world: p.to_array(),
        colour,
        event,
        _pad: [0; 3],
    }
}

/// What the step cursor shows: the cell entered last, the tests made there, and the
/// running counters, all read from the record's first `cursor` events.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepSummary {
    /// The last leaf entered and its t range.
    pub leaf: Option<(u32, f32, f32)>,
    /// Tests made in that leaf so far: object and hit distance.
    pub tests: Vec<(u32, Option<f32>)>,
    /// Objects skipped by the mailbox in that leaf.
    pub skipped: Vec<u32>,
    /// Running N_I.
    pub n_i: u32,
    /// Running N_S.
    pub n_s: u32,
    /// Running empty leaves.
    pub n_empty: u32,
    /// Running interior nodes.
    pub n_inner: u32,
}

impl StepSummary {
    /// Summary of `events[..cursor]`.
    pub fn at(events: &[TraceEvent], cursor: usize) -> Self {
        let mut s = Self::default();
        let mut tests_in_leaf = 0usize;
        for ev in &events[..cursor.min(events.len())] {
            match *ev {
                TraceEvent::Inner { .. } => s.n_inner += 1,
                TraceEvent::Leaf {
                    leaf,
                    t_enter,
                    t_exit,
                } => {
                    if s.n_s > 0 && tests_in_leaf == 0 {
                        s.n_empty += 1;
                    }
                    s.n_s += 1;
                    s.leaf = Some((leaf, t_enter, t_exit));
                    s.tests.clear();
                    s.skipped.clear();
                    tests_in_leaf = 0;
                }
                TraceEvent::Test { object, t } => {
                    s.n_i += 1;
                    tests_in_leaf += 1;
                    s.tests.push((object, t));
                }
                TraceEvent::MailboxSkip { object } => {
                    tests_in_leaf += 1;
                    s.skipped.push(object);
                }
            }
        }
        if s.n_s > 0 && tests_in_leaf == 0 {
            s.n_empty += 1;
        }
        s
    }
}

/// Cursor positions at the end of each visited cell (just before the next `Leaf`
/// event, or at the end): where "step" and "back" stop.
pub fn step_stops(events: &[TraceEvent]) -> Vec<usize> {
    let mut stops: Vec<usize> = events
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, e)| matches!(e, TraceEvent::Leaf { .. }))
        .map(|(i, _)| i)
        .filter(|&i| {
            events[..i]
                .iter()
                .any(|e| matches!(e, TraceEvent::Leaf { .. }))
        })
        .collect();
    stops.push(events.len());
    stops.dedup();
    stops
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::trace::{TraceOutcome, TraceRecord};

    /// The origin marker stays in scale with the scene: between 0.6% and 2% of its
    /// extent, whatever the objects' radius (a Cornell box's walls made it an eighth of
    /// the scene).
    #[test]
    fn markers_keep_to_the_scene_scale() {
        let record = TraceRecord {
            origin: Vec3::ZERO,
            dir: Vec3::X,
            outcome: TraceOutcome {
                hit: None,
                counters: Default::default(),
            },
            events: Vec::new(),
        };
        let bounds = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        for (radius, want) in [(0.5, 0.04), (0.1, 0.025), (1e-4, 0.012)] {
            let d = RayDraw::new(&record, &[], 1, &bounds, radius);
            let r = d.markers[0].center_radius[3];
            assert!(
                (r - want).abs() < 1e-6,
                "radius {radius}: marker {r}, want {want}"
            );
        }
    }
}
