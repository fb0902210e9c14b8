//! The view's visible set: what the eye can see, found with the engine's own rays.
//!
//! With 10⁵ spheres and every leaf, a CPU rasteriser (lavapipe) spends its frame on
//! primitives that end up hidden. One ray per pixel centre through the structure finds
//! every object that is the first hit at some pixel, and the depth there. At one sample
//! per pixel those objects (spheres, and the triangles of meshes and polygons) are
//! exactly the ones the depth test keeps, so drawing only them gives the same picture;
//! an object that covers no pixel centre is left out, as the rasteriser leaves it out.
//! A max-depth pyramid over the pixels' depths then tells,
//! for each leaf box and wireframe piece, whether all of it lies behind what every pixel
//! it could touch already shows; those are left out too.
//!
//! What the rays found is the picture itself: [`PixelMaps`] keeps, per pixel, the sphere
//! hit there and the cell lines in front of it ([`piece_map`]), and the view shades those in
//! full-screen passes instead of rasterising the set's primitives.
//!
//! The set belongs to one camera, viewport, structure and list of cells ([`VisibleKey`]): the view uses
//! it only for that frame, drawing everything while the camera moves and until the set
//! for the new pose arrives. It is exact at one sample per pixel, up to pixels where the
//! GPU's and the engine's sphere tests round differently (`tests/render_offscreen.rs`
//! bounds the difference); with multisampling an object seen only between pixel centres
//! would be missed, so the view uses it only when it draws one sample.

mod raster;

pub use raster::{piece_map, Outline, PieceMap, LAYERS};

use super::render::draw_data::{SceneDraw, WireDraw};
use super::render::gpu_types::{BoxInstance, NONE};
use super::render::{shade_factor, CellColour, CellList};
use crate::engine::geom::Ray;
use crate::engine::object::Object;
use crate::engine::scene::Scene;
use crate::engine::schemes::Accel;
use crate::engine::trace::TraceError;
use glam::{Mat4, Vec3, Vec4Swizzles};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// Scenes with more objects than this (spheres and triangles, a polygon counting its
/// triangles) get a visible set in the view, and draw at a lower resolution while the
/// camera moves: below it a full frame is cheap.
pub const MIN_OBJECTS: usize = 20_000;

/// The largest depth over rectangles of pixels: level 0 holds each pixel's depth, each
/// further level the largest of 2 × 2 texels of the one below.
#[derive(Clone, Debug)]
pub struct DepthPyramid {
    levels: Vec<(u32, u32, Vec<f32>)>,
}

impl DepthPyramid {
    /// The pyramid over `depth`, `w × h` values, row-major from the top row. NaN is
    /// taken as infinitely far.
    pub fn new(w: u32, h: u32, mut depth: Vec<f32>) -> Self {
        let (w, h) = (w.max(1), h.max(1));
        depth.resize((w * h) as usize, f32::INFINITY);
        for d in &mut depth {
            if d.is_nan() {
                *d = f32::INFINITY;
            }
        }
        let mut levels = vec![(w, h, depth)];
        loop {
            let (pw, ph, prev) = levels.last().expect("level 0");
            let (pw, ph) = (*pw, *ph);
            if pw == 1 && ph == 1 {
                break;
            }
            let (nw, nh) = (pw.div_ceil(2), ph.div_ceil(2));
            let mut next = vec![f32::NEG_INFINITY; (nw * nh) as usize];
            for y in 0..ph {
                for x in 0..pw {
                    let n = &mut next[((y / 2) * nw + x / 2) as usize];
                    *n = n.max(prev[(y * pw + x) as usize]);
                }
            }
            levels.push((nw, nh, next));
        }
        Self { levels }
    }

    /// The size of level 0.
    pub fn size(&self) -> [u32; 2] {
        [self.levels[0].0, self.levels[0].1]
    }

    /// Level 0: each pixel's depth, row-major from the top row.
    pub fn level0(&self) -> &[f32] {
        &self.levels[0].2
    }

    /// The largest depth at the pixels `x0..=x1` × `y0..=y1`, which must lie in the
    /// image, or more (never less): reads at most 4 × 4 texels of the first level at
    /// which the rectangle spans no more.
    pub fn max_over(&self, x0: u32, y0: u32, x1: u32, y1: u32) -> f32 {
        let mut l = 0;
        while l + 1 < self.levels.len() && ((x1 >> l) - (x0 >> l) > 3 || (y1 >> l) - (y0 >> l) > 3)
        {
            l += 1;
        }
        let (w, _, d) = &self.levels[l];
        let mut m = f32::NEG_INFINITY;
        for y in (y0 >> l)..=(y1 >> l) {
            for x in (x0 >> l)..=(x1 >> l) {
                m = m.max(d[(y * w + x) as usize]);
            }
        }
        m
    }
}

/// What one camera sees of a scene: the objects that are the first hit at some pixel
/// centre, and the depth (clip w, the distance along the view axis) at every pixel.
#[derive(Debug)]
pub struct EyeView {
    clip_from_world: Mat4,
    /// Clip w on the near plane.
    near: f32,
    /// One bit per object: seen at some pixel.
    seen: Vec<u64>,
    /// The sphere first hit at each pixel, row-major from the top row, as
    /// [`PixelMaps::spheres`] has it.
    spheres: Arc<[[u32; 4]]>,
    /// The depth at each pixel (infinite where the ray hits nothing).
    depth: DepthPyramid,
}

/// Relative margin by which a box must lie behind the pixels' depth to count as
/// hidden: the GPU's impostor shader rounds differently from the engine's ray test.
/// Far from a near plane close to the eye, the depth buffer's own steps are coarser:
/// [`EyeView::hides`] then widens it to 8 of them.
const DEPTH_MARGIN: f32 = 1e-4;

/// A step of a Depth32Float value just below 1, where the far part of a view lies.
const DEPTH_ULP: f32 = f32::EPSILON / 2.0;

impl EyeView {
    /// Traces one ray per pixel centre of a `size_px` view through `clip_from_world`
    /// (wgpu's clip space, depth 0..1), from the near plane to the far plane, as the
    /// rasteriser clips. `Ok(None)` once `cancel` is set, and when a sphere reaches the
    /// near plane's rectangle (the eye inside it, or nearly): the rasteriser clips such
    /// a sphere (or writes it at a depth out of range) and shows what lies inside and
    /// behind it, which the engine's first hit does not tell.
    pub fn trace(
        scene: &Scene,
        accel: &Accel,
        clip_from_world: Mat4,
        size_px: [u32; 2],
        cancel: &AtomicBool,
    ) -> Result<Option<Self>, TraceError> {
        let [w, h] = [size_px[0].max(1), size_px[1].max(1)];
        let world_from_clip = clip_from_world.inverse();
        let corners = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)]
            .map(|(x, y)| world_from_clip.project_point3(Vec3::new(x, y, 0.0)));
        if scene.objects.iter().any(|o| {
            meets_rectangle(
                o,
                corners[0],
                corners[1] - corners[0],
                corners[2] - corners[0],
            )
        }) {
            return Ok(None);
        }
        let near = (clip_from_world * corners[0].extend(1.0)).w;
        let seen: Vec<AtomicU64> = (0..scene.objects.len().div_ceil(64))
            .map(|_| AtomicU64::new(0))
            .collect();
        let mut depth = vec![f32::INFINITY; (w * h) as usize];
        let mut spheres = vec![[NONE; 4]; (w * h) as usize];
        depth
            .par_chunks_mut(w as usize)
            .zip(spheres.par_chunks_mut(w as usize))
            .enumerate()
            .try_for_each(|(y, (row, spheres))| -> Result<(), TraceError> {
                if cancel.load(Ordering::Relaxed) {
                    return Ok(());
                }
                let ny = 1.0 - 2.0 * (y as f32 + 0.5) / h as f32;
                for (x, (d, sphere)) in row.iter_mut().zip(spheres.iter_mut()).enumerate() {
                    let nx = 2.0 * (x as f32 + 0.5) / w as f32 - 1.0;
                    let near = world_from_clip.project_point3(Vec3::new(nx, ny, 0.0));
                    let far = world_from_clip.project_point3(Vec3::new(nx, ny, 1.0));
                    let len = (far - near).length();
                    let Ok(ray) = Ray::with_range(near, far - near, 0.0, len) else {
                        continue;
                    };
                    if let Some(hit) = accel.trace(&scene.objects, &ray, None)?.hit {
                        let p = ray.origin + ray.dir * hit.t;
                        let q = clip_from_world * p.extend(1.0);
                        *d = q.w;
                        let o = hit.object as usize;
                        seen[o / 64].fetch_or(1 << (o % 64), Ordering::Relaxed);
                        if let Object::Sphere { center, .. } = scene.objects[o] {
                            let n = (p - center).normalize_or(Vec3::Z);
                            let bright = shade_factor(n);
                            *sphere = [hit.object, bright.to_bits(), (q.z / q.w).to_bits(), 0];
                        }
                    }
                }
                Ok(())
            })?;
        if cancel.load(Ordering::Relaxed) {
            return Ok(None);
        }
        Ok(Some(Self {
            clip_from_world,
            near,
            seen: seen.into_iter().map(AtomicU64::into_inner).collect(),
            spheres: spheres.into(),
            depth: DepthPyramid::new(w, h, depth),
        }))
    }

    /// Whether `object` is the first hit at some pixel.
    pub fn sees(&self, object: u32) -> bool {
        let o = object as usize;
        self.seen
            .get(o / 64)
            .is_some_and(|w| w & (1 << (o % 64)) != 0)
    }

    /// Whether every point of the box `lo..hi` (a leaf, a split rectangle or a segment,
    /// when flat) lies behind what the pixels it could touch show, or off the view: the
    /// rasteriser's depth test would then discard all of it. Conservative: the box's
    /// nearest corner is compared with the farthest pixel within a pixel of its
    /// projection, and a box that the near plane cuts is never hidden.
    pub fn hides(&self, lo: Vec3, hi: Vec3) -> bool {
        let [w, h] = self.depth.size();
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        let mut nearest = f32::INFINITY;
        let mut clipped = false;
        for c in 0..8 {
            // A flat box (a split rectangle or a segment) has each corner twice or four
            // times: each is projected once.
            let flat = |bit: u32, a: usize| c & bit != 0 && lo[a] == hi[a];
            if flat(1, 0) || flat(2, 1) || flat(4, 2) {
                continue;
            }
            let q = self.clip_from_world * box_corner(lo, hi, c).extend(1.0);
            // Before the near plane, or behind the eye (NaN keeps the box).
            if q.z < 0.0 {
                clipped = true;
                continue;
            }
            if q.w <= 0.0 || !q.is_finite() {
                return false;
            }
            let ndc = q.xy() / q.w;
            let (sx, sy) = (
                (ndc.x + 1.0) * 0.5 * w as f32,
                (1.0 - ndc.y) * 0.5 * h as f32,
            );
            x0 = x0.min(sx);
            y0 = y0.min(sy);
            x1 = x1.max(sx);
            y1 = y1.max(sy);
            nearest = nearest.min(q.w);
        }
        if clipped {
            // Wholly clipped away by the near plane, or cut by it.
            return nearest == f32::INFINITY;
        }
        // A line is a pixel wide: one pixel of slack on every side.
        let (x0, y0, x1, y1) = (x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0);
        if x1 < 0.0 || y1 < 0.0 || x0 >= w as f32 || y0 >= h as f32 {
            return true;
        }
        let clamp = |v: f32, n: u32| (v.max(0.0) as u32).min(n - 1);
        let far = self
            .depth
            .max_over(clamp(x0, w), clamp(y0, h), clamp(x1, w), clamp(y1, h));
        let margin = DEPTH_MARGIN.max(8.0 * DEPTH_ULP * far / self.near);
        nearest > far * (1.0 + margin)
    }
}

/// Whether a sphere among `o` reaches the rectangle `a + s·u + t·v` (0 ≤ s, t ≤ 1), or
/// is not finite.
fn meets_rectangle(o: &Object, a: Vec3, u: Vec3, v: Vec3) -> bool {
    let Object::Sphere { center, radius } = o else {
        return false;
    };
    let d = *center - a;
    let s = (d.dot(u) / u.length_squared()).clamp(0.0, 1.0);
    let t = (d.dot(v) / v.length_squared()).clamp(0.0, 1.0);
    let gap = (a + u * s + v * t - *center).length_squared();
    gap <= radius * radius || gap.is_nan()
}

/// Which frames a visible set is right for: the structure, its wireframe, the camera
/// and the viewport. Keys are equal when their matrices are equal bit for bit (a NaN
/// equals itself).
#[derive(Clone, Copy, Debug)]
pub struct VisibleKey {
    /// The structure's generation.
    pub scene: u64,
    /// The wireframe's generation, when one was drawn from.
    pub wires: Option<u64>,
    /// World to clip space.
    pub clip_from_world: Mat4,
    /// Viewport in pixels.
    pub size_px: [u32; 2],
    /// The list of cells the frames draw, whose lines the set rasterises, and their
    /// colour mode.
    pub cells: (CellList, CellColour),
}

/// Corner `i` of the box `lo`–`hi` (bit 0: upper x, bit 1: upper y, bit 2: upper z), as
/// the shaders' `corner` numbers them.
pub(crate) fn box_corner(lo: Vec3, hi: Vec3, i: u32) -> Vec3 {
    Vec3::new(
        if i & 1 == 0 { lo.x } else { hi.x },
        if i & 2 == 0 { lo.y } else { hi.y },
        if i & 4 == 0 { lo.z } else { hi.z },
    )
}

impl VisibleKey {
    /// Whether the two keys see the same pieces: all but the cell list whose lines the
    /// set rasterises. A set for another list still draws these frames, its lines
    /// rasterised from the lists it keeps.
    pub fn same_view(&self, o: &Self) -> bool {
        let bits = |m: &Mat4| m.to_cols_array().map(f32::to_bits);
        self.scene == o.scene
            && self.wires == o.wires
            && self.size_px == o.size_px
            && bits(&self.clip_from_world) == bits(&o.clip_from_world)
    }
}

impl PartialEq for VisibleKey {
    fn eq(&self, o: &Self) -> bool {
        self.same_view(o) && self.cells == o.cells
    }
}

/// The draw data of the visible set: a [`SceneDraw`] and a [`WireDraw`] less the
/// hidden pieces (every list is kept, so that a frame drawing another list of cells
/// than the key's still draws from the set), and what the engine found at each pixel.
#[derive(Clone, Debug, Default)]
pub struct VisibleDraw {
    /// The spheres and the triangles of the triangle and polygon objects seen at some
    /// pixel, and the leaves not wholly hidden.
    pub scene: SceneDraw,
    /// The wireframe pieces not wholly hidden (none without a wireframe).
    pub wires: WireDraw,
    /// The spheres and cell lines at each pixel, which the view shades in full-screen
    /// passes instead of rasterising the spheres and lines themselves.
    pub pixels: PixelMaps,
}

/// What a visible set shows at each pixel (row-major from the top row), for the view to
/// shade in full-screen passes: the sphere first hit there and, for the one list of
/// cells the set was made for, the number of its lines drawn in front of that hit and
/// the colour keys of the last [`LAYERS`] ([`piece_map`]). At one sample per pixel this
/// gives the picture that rasterising the spheres and the lines gives, up to the
/// rasterisers' rounding at a line's ends and on a silhouette, and pixels where more
/// than [`LAYERS`] translucent lines meet (`tests/render_offscreen.rs` bounds the
/// difference).
#[derive(Clone, Debug, Default)]
pub struct PixelMaps {
    /// The image size.
    pub size_px: [u32; 2],
    /// Per pixel: the object, the bits of its brightness ([`shade_factor`]) and of its
    /// depth (wgpu's 0..1) of the sphere first hit there, or [`NONE`] first (nothing
    /// hit, or not a sphere).
    pub spheres: Arc<[[u32; 4]]>,
    /// The list of cells [`PixelMaps::lines`] is made for, and their colour mode.
    pub cells: (CellList, CellColour),
    /// Per pixel, the cell lines drawn there ([`PieceMap`]): each line keyed by its cell's depth (colour by depth) or number of
    /// objects (by occupancy). Empty without a list, when the list is empty, for the
    /// colour by visit order (it changes with the step cursor), and when a leaf holds
    /// more than 65 535 objects: the view then rasterises the lines.
    pub lines: PieceMap,
}

impl VisibleDraw {
    /// Keeps what `view` does not hide of `draw` and `wires`; the pixel maps' cell
    /// lines are those of `cells`.
    pub fn new(
        view: &EyeView,
        draw: &SceneDraw,
        wires: Option<&WireDraw>,
        cells: (CellList, CellColour),
    ) -> Self {
        let keep = |boxes: &[BoxInstance]| -> Vec<BoxInstance> {
            boxes
                .par_iter()
                .filter(|b| !view.hides(Vec3::from_slice(&b.min), Vec3::from_slice(&b.max)))
                .copied()
                .collect()
        };
        // The non-empty leaves are those of every leaf that hold objects (`ids[2]`).
        let leaves_all = keep(&draw.leaves_all);
        let scene = SceneDraw {
            spheres: draw
                .spheres
                .iter()
                .filter(|s| view.sees(s.object))
                .copied()
                .collect(),
            // Three vertices a triangle, each with its object.
            mesh: draw
                .mesh
                .chunks_exact(3)
                .filter(|t| view.sees(t[0].object))
                .flatten()
                .copied()
                .collect(),
            leaves_nonempty: leaves_all
                .iter()
                .copied()
                .filter(|b| b.ids[2] > 0)
                .collect(),
            leaves_all,
            // Of the whole scene: the colours scale by them.
            max_depth: draw.max_depth,
            max_occupancy: draw.max_occupancy,
            n_objects: draw.n_objects,
            bounds: draw.bounds,
        };
        let wires = WireDraw {
            rects: wires.map(|w| keep(&w.rects)).unwrap_or_default(),
            lines: wires.map(|w| keep(&w.lines)).unwrap_or_default(),
        };
        let pixels = PixelMaps::new(view, &scene, &wires, cells);
        Self {
            scene,
            wires,
            pixels,
        }
    }
}

impl PixelMaps {
    /// The maps of `view` over the visible set's `scene` and `wires`, with the lines of
    /// `cells`.
    fn new(
        view: &EyeView,
        scene: &SceneDraw,
        wires: &WireDraw,
        cells: (CellList, CellColour),
    ) -> Self {
        let outlines: &[(&[BoxInstance], Outline)] = match cells.0 {
            CellList::None => &[],
            CellList::Wireframe => &[
                (&wires.rects, Outline::Rect),
                (&wires.lines, Outline::Segment),
            ],
            CellList::All => &[(&scene.leaves_all, Outline::Box)],
            CellList::NonEmpty => &[(&scene.leaves_nonempty, Outline::Box)],
        };
        let pieces = || outlines.iter().flat_map(|(l, _)| l.iter());
        let key: Option<fn(&BoxInstance) -> u16> = match cells.1 {
            CellColour::Depth => Some(|b| b.ids[1].min(0xffff) as u16),
            CellColour::Occupancy if pieces().all(|b| b.ids[2] <= 0xffff) => {
                Some(|b| b.ids[2] as u16)
            }
            _ => None,
        };
        let lines = match key {
            Some(key) if pieces().next().is_some() => piece_map(view, outlines, key),
            _ => Vec::new(),
        };
        Self {
            size_px: view.depth.size(),
            spheres: Arc::clone(&view.spheres),
            cells,
            lines,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall at view depth 10 across the whole image: boxes behind it are hidden, in
    /// front of it or cut by the near plane they are not, wholly behind the eye or off
    /// the view they are; flat boxes (split rectangles, segments) likewise.
    #[test]
    fn boxes_behind_the_depth_or_off_the_view_are_hidden() {
        // The eye at the origin looking down −z; near 1, far 100.
        let m = glam::camera::rh::proj::directx::perspective(1.0, 1.0, 1.0, 100.0);
        let (w, h) = (64, 64);
        let eye = EyeView {
            clip_from_world: m,
            near: 1.0,
            seen: vec![0b101],
            spheres: Arc::new([]),
            depth: DepthPyramid::new(w, h, vec![10.0; (w * h) as usize]),
        };
        let cube = |z: f32| (Vec3::new(-0.5, -0.5, z - 0.5), Vec3::new(0.5, 0.5, z + 0.5));
        let hidden = |(lo, hi): (Vec3, Vec3)| eye.hides(lo, hi);
        assert!(hidden(cube(-20.0)), "behind the wall");
        assert!(!hidden(cube(-5.0)), "in front of it");
        assert!(!hidden(cube(-10.2)), "reaching in front of it");
        assert!(!hidden(cube(-1.0)), "cut by the near plane");
        assert!(hidden(cube(5.0)), "behind the eye");
        assert!(
            hidden((Vec3::new(50.0, -0.5, -20.5), Vec3::new(51.0, 0.5, -19.5))),
            "off the view"
        );
        // A split rectangle and a segment behind the wall, and the same in front.
        let rect = |z: f32| (Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, 1.0, z));
        let segment = |z: f32| (Vec3::new(-1.0, 0.0, z), Vec3::new(1.0, 0.0, z));
        assert!(hidden(rect(-30.0)) && hidden(segment(-30.0)));
        assert!(!hidden(rect(-3.0)) && !hidden(segment(-3.0)));
        assert!(eye.sees(0) && !eye.sees(1) && eye.sees(2) && !eye.sees(64));
    }

    #[test]
    fn the_pyramid_gives_the_largest_depth_of_any_rectangle() {
        let (w, h) = (13u32, 7u32);
        let depth: Vec<f32> = (0..w * h).map(|i| ((i * 37) % 101) as f32).collect();
        let p = DepthPyramid::new(w, h, depth.clone());
        for (x0, y0, x1, y1) in [(0, 0, 12, 6), (3, 2, 3, 2), (1, 1, 9, 4), (11, 0, 12, 6)] {
            let brute = (y0..=y1)
                .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
                .map(|(x, y)| depth[(y * w + x) as usize])
                .fold(f32::NEG_INFINITY, f32::max);
            let m = p.max_over(x0, y0, x1, y1);
            // Conservative: at least the rectangle's largest, at most the image's.
            assert!(m >= brute, "{m} < {brute} at {x0},{y0}..{x1},{y1}");
            assert!(m <= 100.0);
        }
        assert_eq!(p.max_over(3, 2, 3, 2), depth[(2 * w + 3) as usize]);
    }
}
