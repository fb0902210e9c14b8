//! The cell lines of a visible set, rasterised on the CPU into per-pixel colour keys.
//!
//! On a CPU adapter the view's still frame is bound by the rasteriser's line setup
//! (lavapipe sets up and bins lines on one thread, about 0.3 µs a line), not by its
//! pixels. The lines' pixels do not depend on anything but the camera and the viewport,
//! so the visible set's job walks them once, here, with the pixel rule of Vulkan's
//! rectangular one-pixel lines (the pixel centres within half a pixel of the line and
//! within its length) and the depth test against the depth the engine's rays traced. Each line carries the key its colour depends on (a cell's depth, or its
//! number of objects); the view then shades the keys found at each pixel in one
//! full-screen pass with the very colour function the line shader uses, so that the
//! opacity, the depth scale and the receding of the other cells still change a frame at
//! no cost.

use super::EyeView;
use crate::app::render::gpu_types::BoxInstance;
use glam::{Mat4, Vec2, Vec3, Vec4, Vec4Swizzles};
use rayon::prelude::*;

/// How the pieces of a list are outlined, as the renderer draws them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outline {
    /// A box's 12 edges (the leaf lists).
    Box,
    /// A flat box's 4 edges (a kd-tree's split rectangles).
    Rect,
    /// The segment from the box's `min` to its `max` (octree and grid lines).
    Segment,
}

/// The lines whose keys a pixel keeps, the most recent first.
pub const LAYERS: usize = 7;

/// Per pixel, eight 16-bit slots, two a word, the low half first: how many lines were
/// drawn there (saturating), then the keys of the last [`LAYERS`] of them, the most
/// recent first. The renderer blends the deepest kept key for every line not kept as
/// well, then the others in drawing order: exact for up to [`LAYERS`] lines; for more,
/// the lines under the kept ones take the deepest kept one's colour and opacity.
pub type PieceMap = Vec<[u32; 4]>;

/// `record` (a [`PieceMap`] entry) with one more line, of key `key`, on top.
fn push_line(record: [u32; 4], key: u16) -> [u32; 4] {
    // The eight slots as one number, slot s at bits 16·s.
    let r = record
        .iter()
        .rev()
        .fold(0u128, |r, &w| (r << 32) | u128::from(w));
    let count = (r as u16).saturating_add(1);
    let r = (r & !0xffff) << 16 | u128::from(key) << 16 | u128::from(count);
    std::array::from_fn(|i| (r >> (32 * i)) as u32)
}

/// A line in screen space: pixel coordinates (y down) and 1/w at both ends.
#[derive(Clone, Copy, Debug)]
struct Edge {
    a: Vec2,
    b: Vec2,
    inv_w: [f32; 2],
    key: u16,
}

/// The screen-space diagonal in pixels between two clip-space corners, as the line
/// shader's `box_px` computes it from a box's `min` and `max` (1e9 when a corner is
/// behind the eye): pieces under 1.5 pixels are not drawn.
fn box_px(a: Vec4, b: Vec4, size: Vec2) -> f32 {
    if a.w <= 0.0 || b.w <= 0.0 {
        return 1e9;
    }
    ((a.xy() / a.w - b.xy() / b.w) * 0.5 * size).length()
}

/// The lines of `b` as the renderer's outlines join its corners, in clip space: the
/// first `n` of the array returned with `n`, or none for a piece the line shader skips
/// (an outline, or under 1.5 pixels). Each corner is projected once.
fn clip_lines(
    b: &BoxInstance,
    outline: Outline,
    m: &Mat4,
    size: Vec2,
) -> ([(Vec4, Vec4); 12], usize) {
    let mut out = [(Vec4::ZERO, Vec4::ZERO); 12];
    let (lo, hi) = (Vec3::from_slice(&b.min), Vec3::from_slice(&b.max));
    let corner = |i: u32| *m * super::box_corner(lo, hi, i).extend(1.0);
    // A segment needs its two ends (corners 0 and 7), the others every corner.
    let clip: [Vec4; 8] = match outline {
        Outline::Segment => {
            let (a, b) = (corner(0), corner(7));
            std::array::from_fn(|i| if i == 0 { a } else { b })
        }
        Outline::Box | Outline::Rect => std::array::from_fn(|i| corner(i as u32)),
    };
    if b.ids[3] != 0 || box_px(clip[0], clip[7], size) < 1.5 {
        return (out, 0);
    }
    let render = crate::app::render::line_pairs;
    let pairs = match outline {
        Outline::Segment => render(crate::app::render::SEGMENT),
        Outline::Box => render(crate::app::render::EDGES),
        Outline::Rect => render(crate::app::render::OUTLINE),
    };
    // As `vs_rect`: a rectangle's corner k sets the bits of the two axes after its flat
    // one; a box's corner is its own bits.
    let ext = hi - lo;
    let flat = if ext.x == 0.0 {
        0
    } else if ext.y == 0.0 {
        1
    } else {
        2
    };
    let (u, v) = ((flat + 1) % 3, (flat + 2) % 3);
    let bits = |k: u32| match outline {
        Outline::Rect => ((k & 1) << u) | (((k >> 1) & 1) << v),
        Outline::Box | Outline::Segment => k,
    } as usize;
    let mut n = 0;
    for (o, (i, j)) in out.iter_mut().zip(pairs) {
        *o = (clip[bits(i)], clip[bits(j)]);
        n += 1;
    }
    (out, n)
}

/// Clips the clip-space segment `a`–`b` to 0 ≤ z ≤ w (wgpu's near and far planes) and
/// projects it to pixels; `None` when nothing of it is left.
fn project(a: Vec4, b: Vec4, size: Vec2, key: u16) -> Option<Edge> {
    let (mut a, mut b) = (a, b);
    for dist in [|p: Vec4| p.z, |p: Vec4| p.w - p.z] {
        let (da, db) = (dist(a), dist(b));
        if da < 0.0 && db < 0.0 {
            return None;
        }
        if da < 0.0 {
            a = a.lerp(b, da / (da - db));
        } else if db < 0.0 {
            b = b.lerp(a, db / (db - da));
        }
    }
    if a.w <= 0.0 || b.w <= 0.0 || !a.is_finite() || !b.is_finite() {
        return None;
    }
    let px = |p: Vec4| {
        Vec2::new(
            (p.x / p.w + 1.0) * 0.5 * size.x,
            (1.0 - p.y / p.w) * 0.5 * size.y,
        )
    };
    let (mut pa, mut pb) = (px(a), px(b));
    let (mut ia, mut ib) = (1.0 / a.w, 1.0 / b.w);
    // Clipped to the image and a guard band of two pixels, in screen space (where 1/w
    // is affine), so that a far end does not cost the pixel test its precision.
    let d = pb - pa;
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for (p, q) in [
        (-d.x, pa.x + 2.0),
        (d.x, size.x + 2.0 - pa.x),
        (-d.y, pa.y + 2.0),
        (d.y, size.y + 2.0 - pa.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let (a0, di) = (pa, ib - ia);
    (pa, pb) = (a0 + d * t0, a0 + d * t1);
    (ia, ib) = (ia + di * t0, ia + di * t1);
    Some(Edge {
        a: pa,
        b: pb,
        inv_w: [ia, ib],
        key,
    })
}

/// The pixels of `e` in rows `rows` of a `w`-wide image, with the 1/w there: those
/// whose centre lies in the rectangle one pixel wide around the line, as Vulkan's
/// rectangular lines (lavapipe's) cover them: projected onto the segment within it
/// (half-open at its far end, so that lines joined end to end share no pixel), and less
/// than half a pixel from it.
fn pixels(e: &Edge, w: u32, rows: std::ops::Range<u32>, mut put: impl FnMut(u32, u32, f32)) {
    let d = e.b - e.a;
    let len2 = d.length_squared();
    if len2 == 0.0 || !len2.is_finite() {
        return;
    }
    let half = 0.5 * len2.sqrt();
    let x_major = d.x.abs() >= d.y.abs();
    let (major, minor) = if x_major { (0, 1) } else { (1, 0) };
    // Along the major axis, the rectangle reaches half a pixel past the ends at most;
    // across it, y (or x) lies within `reach` of the line at a given column (or row).
    let reach = half / d[major].abs();
    let (lo, hi) = (
        e.a[major].min(e.b[major]) - 0.5,
        e.a[major].max(e.b[major]) + 0.5,
    );
    let (mut first, mut end) = (lo.floor().max(0.0), hi.ceil());
    if x_major {
        end = end.min(w as f32);
        if d.y != 0.0 {
            // Only the columns whose rows can fall in `rows`.
            let t0 = (rows.start as f32 - 1.0 - e.a.y) / d.y;
            let t1 = (rows.end as f32 + 1.0 - e.a.y) / d.y;
            let (x0, x1) = (e.a.x + d.x * t0, e.a.x + d.x * t1);
            let (x0, x1) = (x0.min(x1), x0.max(x1));
            first = first.max((x0 - 1.0).floor());
            end = end.min((x1 + 1.0).ceil());
        }
    } else {
        first = first.max(rows.start as f32);
        end = end.min(rows.end as f32);
    }
    let (mut i, end) = (first as i64, end as i64);
    while i < end {
        let c = i as f32 + 0.5;
        let t = (c - e.a[major]) / d[major];
        let m = e.a[minor] + t * d[minor];
        let mut j = (m - reach - 0.5).floor() as i64;
        while (j as f32) + 0.5 < m + reach {
            let (x, y) = if x_major { (i, j) } else { (j, i) };
            let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) - e.a;
            let u = p.dot(d);
            let inside = (0.0..len2).contains(&u) && p.perp_dot(d).abs() < half;
            let in_image =
                x >= 0 && (x as u32) < w && y >= rows.start as i64 && y < rows.end as i64;
            if inside && in_image {
                let inv_w = e.inv_w[0] + (u / len2) * (e.inv_w[1] - e.inv_w[0]);
                put(x as u32, y as u32, inv_w);
            }
            j += 1;
        }
        i += 1;
    }
}

/// Rasterises `lists` (drawn one after another, each piece in order) as the renderer
/// draws them for `view`: the pieces under 1.5 pixels skipped, each line depth tested
/// against the traced depth, each keyed by `key` of its piece.
pub fn piece_map(
    view: &EyeView,
    lists: &[(&[BoxInstance], Outline)],
    key: impl Fn(&BoxInstance) -> u16 + Sync,
) -> PieceMap {
    let [w, h] = view.depth.size();
    let size = Vec2::new(w as f32, h as f32);
    let m = view.clip_from_world;
    // Screen-space edges in draw order (a parallel extend keeps the order).
    let mut edges: Vec<Edge> = Vec::new();
    for &(list, outline) in lists {
        edges.par_extend(list.par_iter().flat_map_iter(|b| {
            let (lines, n) = clip_lines(b, outline, &m, size);
            let k = key(b);
            lines
                .into_iter()
                .take(n)
                .filter_map(move |(p, q)| project(p, q, size, k))
        }));
    }
    let depth = view.depth.level0();
    let mut map = vec![[0u32; 4]; (w * h) as usize];
    // Bands of rows, each walking every edge in order, so that "last drawn" is kept.
    let band = h.div_ceil(16).max(1);
    map.par_chunks_mut((band * w) as usize)
        .enumerate()
        .for_each(|(k, out)| {
            let r0 = k as u32 * band;
            let rows = r0..(r0 + band).min(h);
            for e in &edges {
                let (ya, yb) = (e.a.y.min(e.b.y), e.a.y.max(e.b.y));
                if yb < rows.start as f32 - 1.0 || ya > rows.end as f32 + 1.0 {
                    continue;
                }
                pixels(e, w, rows.clone(), |x, y, inv_w| {
                    let i = (y * w + x) as usize;
                    // Depth test: not behind what the pixel's ray hit first.
                    if inv_w * depth[i] >= 1.0 {
                        let cell = &mut out[i - (r0 * w) as usize];
                        *cell = push_line(*cell, e.key);
                    }
                });
            }
        });
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(a: (f32, f32), b: (f32, f32)) -> Edge {
        Edge {
            a: Vec2::new(a.0, a.1),
            b: Vec2::new(b.0, b.1),
            inv_w: [1.0, 1.0],
            key: 0,
        }
    }

    fn lit(e: &Edge, rows: std::ops::Range<u32>) -> Vec<(u32, u32)> {
        let mut v = Vec::new();
        pixels(e, 16, rows, |x, y, _| v.push((x, y)));
        v.sort_unstable();
        v
    }

    /// An axis-aligned line lights the pixels whose centres it spans, half-open at
    /// its far end, in either direction; a diagonal one the centres within half a pixel
    /// of it (more than one per column), only within the band of rows asked for.
    #[test]
    fn a_line_lights_the_pixel_centres_of_its_rectangle() {
        let across = edge((1.2, 3.5), (6.8, 3.5));
        // Centres at distance 0 on row 3; rows 2 and 4 are a whole pixel away.
        assert_eq!(
            lit(&across, 0..16),
            (1..7).map(|x| (x, 3)).collect::<Vec<_>>()
        );
        let back = edge((6.8, 3.5), (1.2, 3.5));
        assert_eq!(lit(&back, 0..16), lit(&across, 0..16));
        // The diagonal from (1, 1) to (7, 7): centres (i + 0.5, i + 0.5) on it, their
        // neighbours (i + 0.5 ± 1, i + 0.5) at 0.707 from it.
        let diag = edge((1.0, 1.0), (7.0, 7.0));
        assert_eq!(
            lit(&diag, 0..16),
            (1..7).map(|i| (i, i)).collect::<Vec<_>>()
        );
        assert_eq!(lit(&diag, 3..5), vec![(3, 3), (4, 4)]);
        // A quarter pixel lower: (i + 0.5, i + 0.5) at 0.18 from it, the neighbours
        // (i + 0.5, i + 1.5) at 0.53 and (i + 1.5, i + 0.5) at 0.88, outside.
        let off = edge((1.0, 1.25), (7.0, 7.25));
        assert_eq!(lit(&off, 0..16).len(), 6);
        // A shallow line y = 2.5 + x / 4 covers one or two rows per column.
        let shallow = edge((0.0, 2.5), (8.0, 4.5));
        let px = lit(&shallow, 0..16);
        assert!(px.contains(&(0, 2)) && px.contains(&(7, 4)));
        assert!((8..=12).contains(&px.len()), "{px:?}");
        // A line drawn leftwards and upwards, in a band of rows: the same pixels as
        // the whole image has in those rows.
        let left = edge((14.0, 2.0), (1.0, 9.0));
        let band: Vec<_> = lit(&left, 0..16)
            .into_iter()
            .filter(|p| (4..7).contains(&p.1))
            .collect();
        assert!(band.len() >= 5);
        assert_eq!(lit(&left, 4..7), band);
        // Two lines end to end share no pixel.
        let (l, r) = (edge((1.0, 2.5), (5.0, 2.5)), edge((5.0, 2.5), (9.0, 2.5)));
        let (a, b) = (lit(&l, 0..16), lit(&r, 0..16));
        assert!(a.iter().all(|p| !b.contains(p)) && a.len() + b.len() == 8);
    }

    /// A pixel's record counts its lines and keeps the last seven keys, the newest in
    /// slot 1 (the high half of the first word).
    #[test]
    fn a_record_keeps_the_count_and_the_last_seven_keys() {
        let slots = |r: [u32; 4]| -> Vec<u32> {
            (0..8)
                .map(|s| (r[s / 2] >> (16 * (s % 2))) & 0xffff)
                .collect()
        };
        let mut r = [0; 4];
        for key in 1..=9u16 {
            r = push_line(r, key * 10);
        }
        assert_eq!(slots(r), [9, 90, 80, 70, 60, 50, 40, 30]);
        assert_eq!(slots(push_line([0; 4], 5)), [1, 5, 0, 0, 0, 0, 0, 0]);
        assert_eq!(r[0], 9 | 90 << 16);
        // The count saturates.
        assert_eq!(slots(push_line([0xffff, 0, 0, 0], 1))[0], 0xffff);
    }

    /// Near-plane clipping keeps the part in front of the eye, and a segment wholly
    /// behind it is dropped.
    #[test]
    fn segments_are_clipped_to_the_depth_range() {
        let size = Vec2::new(100.0, 100.0);
        let e = project(
            Vec4::new(0.0, 0.0, -1.0, 1.0),
            Vec4::new(1.0, 0.0, 1.0, 2.0),
            size,
            7,
        )
        .expect("half in front");
        // z = 0 at t = 1/2: clip (0.5, 0, 0, 1.5).
        assert!((e.a.x - (0.5 / 1.5 + 1.0) * 50.0).abs() < 1e-3);
        assert!((e.inv_w[0] - 1.0 / 1.5).abs() < 1e-6);
        assert_eq!(e.key, 7);
        // Far off the image to the left: cut at the guard band, 1/w interpolated.
        let far = project(
            Vec4::new(-100.0, 0.0, 0.5, 1.0),
            Vec4::new(0.0, 0.0, 0.5, 1.0),
            size,
            0,
        )
        .expect("reaches the image");
        assert!((far.a.x + 2.0).abs() < 1e-3 && (far.b.x - 50.0).abs() < 1e-3);
        assert!((far.inv_w[0] - 1.0).abs() < 1e-6);
        assert!(project(
            Vec4::new(-100.0, 0.0, 0.5, 1.0),
            Vec4::new(-90.0, 0.0, 0.5, 1.0),
            size,
            0
        )
        .is_none());
        assert!(project(
            Vec4::new(0.0, 0.0, -1.0, 1.0),
            Vec4::new(1.0, 0.0, -0.5, 2.0),
            size,
            0
        )
        .is_none());
    }
}
