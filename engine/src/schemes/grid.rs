//! Uniform grid with a 3D-DDA traversal (Amanatides & Woo 1987).

use super::{
    known_objects, BuildError, BuildOptions, Invalid, LeafCell, LeafObjects, Scheme,
    StructureStats, TableRule, WirePiece,
};
use crate::geom::Aabb;
use crate::mem::prefetch;
use crate::scene::Scene;
use crate::trace::{PackedSpheres, TraceError, TraceSink, Tracer};
use bytemuck::zeroed_vec;
use glam::{IVec3, UVec3, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// How the grid resolution is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum GridResolution {
    /// Refinement level d = a/r: cubic cells of edge a = d·r, where r is the scene's
    /// sphere radius (or its characteristic object radius). The grid starts at the
    /// scene's lower corner and may reach a little past its upper corner.
    Refinement(f64),
    /// Explicit (nx, ny, nz) cells over the scene box.
    Explicit([u32; 3]),
    /// Woo's method: about D·N roughly cubic voxels over the scene box,
    /// n_k = ceil(e_k · (D·N / V)^{1/3}).
    Woo(f64),
}

/// Grid parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridConfig {
    /// The resolution rule.
    pub resolution: GridResolution,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            resolution: GridResolution::Refinement(2.0),
        }
    }
}

/// The largest resolution accepted on any axis.
pub const MAX_GRID_AXIS: u32 = 1 << 14;

/// A uniform grid; cell lists are stored flat (CSR) for cache-friendly traversal.
#[derive(Clone, Debug)]
pub struct Grid {
    /// The box the grid covers.
    pub bounds: Aabb,
    /// Cells per axis.
    pub res: UVec3,
    /// Cell edge lengths.
    pub cell_size: Vec3,
    /// `cell_start[c]..cell_start[c+1]` indexes `refs` for cell `c`.
    cell_start: Vec<u32>,
    refs: Vec<u32>,
    packed: PackedSpheres,
    /// Build time, set by [`super::Accel::build`].
    pub build_secs: f64,
}

/// Woo's resolution for `objects` objects over a box of extent `ext`: about
/// `density` · `objects` roughly cubic cells, `n_k = ceil(e_k · (D·N / V)^{1/3})`.
pub fn woo_resolution(ext: Vec3, objects: usize, density: f64) -> Result<UVec3, BuildError> {
    if !(density.is_finite() && density > 0.0) {
        return Err(BuildError::InvalidParameter(format!(
            "Woo voxel density D = {density}: expected a finite number > 0"
        )));
    }
    let e = ext.max(Vec3::splat(1e-6)).as_dvec3();
    let k = (density * objects.max(1) as f64 / (e.x * e.y * e.z)).cbrt();
    let n = (e * k).ceil().max(glam::DVec3::ONE);
    check_axes(n.to_array())?;
    Ok(n.as_uvec3())
}

impl Grid {
    /// Builds the grid.
    pub fn build(scene: &Scene, c: &GridConfig, opts: &BuildOptions) -> Result<Self, BuildError> {
        let sb = opts.root_box(scene);
        let ext = sb.extent().max(Vec3::splat(1e-6));
        let (res, cell_size) = match c.resolution {
            GridResolution::Refinement(d) => {
                if !(d.is_finite() && d > 0.0) {
                    return Err(BuildError::InvalidParameter(format!(
                        "grid refinement level d = {d}: expected a finite number > 0"
                    )));
                }
                let r = scene.characteristic_radius();
                let a = d * r;
                if !(a.is_finite() && a > 0.0) {
                    return Err(BuildError::InvalidParameter(format!(
                        "grid cell edge a = d·r = {d} × {r} = {a}: expected a finite number > 0 \
                         (the objects' radius r is {r}); give the grid --resolution or --woo instead"
                    )));
                }
                let n = (ext.as_dvec3() / a).ceil().max(glam::DVec3::ONE);
                check_axes(n.to_array())?;
                (n.as_uvec3(), Vec3::splat(a as f32))
            }
            GridResolution::Explicit(n) => {
                check_axes(n.map(|v| v as f64))?;
                let n = UVec3::from(n);
                (n, ext / n.as_vec3())
            }
            GridResolution::Woo(dens) => {
                let n = woo_resolution(ext, scene.objects.len(), dens)?;
                (n, ext / n.as_vec3())
            }
        };
        let ncells = res.x as u64 * res.y as u64 * res.z as u64;
        // `min + (extent / n) · n` can round an ulp short of the scene box's max; the
        // last cell then reaches the max itself, so nothing on that face is lost.
        let bounds = Aabb::new(sb.min, (sb.min + cell_size * res.as_vec3()).max(sb.max));
        // Memory guard before any allocation: offsets plus at least one reference per object.
        let needed = (ncells + 1) * 4 + scene.objects.len() as u64 * 4;
        if needed > opts.memory_limit || ncells >= u32::MAX as u64 {
            return Err(BuildError::TooLarge {
                scheme: "grid",
                needed_mib: needed >> 20,
                limit_mib: opts.memory_limit >> 20,
            });
        }
        let mut g = Grid {
            bounds,
            res,
            cell_size,
            cell_start: Vec::new(),
            refs: Vec::new(),
            packed: PackedSpheres::default(),
            build_secs: 0.0,
        };
        // Objects are sorted slab by slab (the z of their first cell; a counting sort)
        // with their cell ranges, so that the counts and references being written
        // stay in cache: in scene order every write would land in a random place of
        // arrays of many MiB.
        let nz = res.z as usize;
        let mut slab_start = vec![0u32; nz + 1];
        // Each object's cell range, computed once (the same test as the placing pass
        // below, so that the counts agree); objects outside the grid get none.
        // MAX_GRID_AXIS < 2^16, so cell coordinates fit in u16.
        let axes = g.axes();
        let ranges: Vec<Option<[[u16; 3]; 2]>> = scene
            .objects
            .iter()
            .map(|o| {
                let r = axes.cell_range(&opts.object_bounds(o))?;
                slab_start[r[2].0 as usize + 1] += 1;
                Some([r.map(|a| a.0 as u16), r.map(|a| a.1 as u16)])
            })
            .collect();
        for z in 0..nz {
            slab_start[z + 1] += slab_start[z];
        }
        // Zeroed by the allocator (fresh pages), not by a pass of stores.
        let mut sorted: Vec<Span> = zeroed_vec(slab_start[nz] as usize);
        for (i, (o, r)) in scene.objects.iter().zip(&ranges).enumerate() {
            if let Some([lo, hi]) = *r {
                let k = &mut slab_start[lo[2] as usize];
                sorted[*k as usize] = Span {
                    lo,
                    hi,
                    id: i as u32,
                    data: PackedSpheres::data(o).to_array(),
                };
                *k += 1;
            }
        }
        drop(ranges);
        drop(slab_start);
        let bbox = opts.inclusion == super::Inclusion::BBox;
        // Two passes (count, then fill) keep the build O(N + cells): `start[c + 1]`
        // counts cell c's references, becomes cell c's first slot after the prefix
        // sum, and is advanced past each reference filled, ending as cell c's end.
        let mut start: Vec<u32> = zeroed_vec(ncells as usize + 1);
        let mut total: u64 = 0;
        for sp in &sorted {
            g.for_each_cell(sp, |cell, cb| {
                // The cell range already overlaps the box; only exact inclusion tests more.
                if bbox || scene.objects[sp.id as usize].overlaps_box_exact(&g.cell_box(cb)) {
                    start[cell as usize + 1] += 1;
                    total += 1;
                }
            });
        }
        // Each reference takes 4 bytes, plus 16 for its packed sphere in sphere scenes.
        let pack = PackedSpheres::all_spheres(&scene.objects);
        let needed = (ncells + 1) * 4 + total * if pack { 20 } else { 4 };
        if needed > opts.memory_limit || total >= u32::MAX as u64 {
            return Err(BuildError::TooLarge {
                scheme: "grid",
                needed_mib: needed >> 20,
                limit_mib: opts.memory_limit >> 20,
            });
        }
        // Exclusive prefix sum, shifted by one cell: start[c + 1] = first slot of c.
        let mut acc = 0u32;
        for slot in &mut start[1..] {
            let k = *slot;
            *slot = acc;
            acc += k;
        }
        let mut refs: Vec<u32> = zeroed_vec(acc as usize);
        // Sphere scenes get their spheres packed in reference order as they are filled
        // (each object's data is read once, not once per reference).
        let mut packed = pack.then(|| zeroed_vec::<Vec4>(acc as usize));
        for sp in &sorted {
            g.for_each_cell(sp, |cell, cb| {
                if bbox || scene.objects[sp.id as usize].overlaps_box_exact(&g.cell_box(cb)) {
                    let slot = &mut start[cell as usize + 1];
                    refs[*slot as usize] = sp.id;
                    if let Some(p) = packed.as_mut() {
                        p[*slot as usize] = Vec4::from_array(sp.data);
                    }
                    *slot += 1;
                }
            });
        }
        // Within a cell, objects are in slab order (the z of their first cell), then
        // in scene order.
        g.packed = PackedSpheres::from(packed);
        g.cell_start = start;
        g.refs = refs;
        Ok(g)
    }

    /// Lower boundary of cell `k` on axis `a`; cell `k` spans
    /// `[boundary(a, k), boundary(a, k + 1)]`, so neighbours share exact floats.
    #[inline]
    fn boundary(&self, a: usize, k: u32) -> f32 {
        self.axis(a).boundary(k)
    }

    /// The box of the cell at integer coordinates `c`.
    pub fn cell_box(&self, c: UVec3) -> Aabb {
        Aabb::new(
            Vec3::new(
                self.boundary(0, c.x),
                self.boundary(1, c.y),
                self.boundary(2, c.z),
            ),
            Vec3::new(
                self.boundary(0, c.x + 1),
                self.boundary(1, c.y + 1),
                self.boundary(2, c.z + 1),
            ),
        )
    }

    #[inline]
    fn linear(&self, c: UVec3) -> u32 {
        c.x + self.res.x * (c.y + self.res.y * c.z)
    }

    /// Axis `a` of the grid as plain numbers.
    #[inline]
    fn axis(&self, a: usize) -> Axis {
        Axis {
            min: self.bounds.min[a],
            max: self.bounds.max[a],
            size: self.cell_size[a],
            n: self.res[a],
        }
    }

    /// The three axes, for [`Axes::cell_range`].
    fn axes(&self) -> Axes {
        Axes {
            min: self.bounds.min,
            max: self.bounds.max,
            size: self.cell_size,
            inv: self.cell_size.recip(),
            n: self.res.as_ivec3(),
            each: [self.axis(0), self.axis(1), self.axis(2)],
        }
    }

    #[inline]
    fn for_each_cell(&self, sp: &Span, mut f: impl FnMut(u32, UVec3)) {
        let [x0, y0, z0] = sp.lo.map(u32::from);
        let [x1, y1, z1] = sp.hi.map(u32::from);
        for k in z0..=z1 {
            for j in y0..=y1 {
                let row = self.res.x * (j + self.res.y * k);
                for i in x0..=x1 {
                    f(row + i, UVec3::new(i, j, k));
                }
            }
        }
    }

    /// Prefetches the first packed sphere of the cell the ray enters next, so that its
    /// cache miss overlaps the tests of the current cell.
    #[inline]
    fn touch_next(&self, lin: u32, cell: &[u32; 3], step: &[i32; 3], t_next: &[f32; 3], t1: f32) {
        // The axis crossed first (the lowest on a tie), by selects rather than jumps.
        let a01 = if t_next[1] < t_next[0] { 1 } else { 0 };
        let a = if t_next[2] < t_next[a01] { 2 } else { a01 };
        if t_next[a] >= t1 || t_next[a].is_nan() {
            return;
        }
        let c = cell[a] as i64 + step[a] as i64;
        if c < 0 || c >= self.res.to_array()[a] as i64 {
            return;
        }
        let stride = [1, self.res.x, self.res.x * self.res.y][a];
        let next = if step[a] > 0 {
            lin + stride
        } else {
            lin - stride
        };
        let r = self.ref_range(next);
        if let Some(p) = self.packed.get(r.start..r.end.min(r.start + 1)) {
            if let Some(first) = p.first() {
                prefetch(first);
            }
        }
    }

    #[inline]
    fn ref_range(&self, cell: u32) -> std::ops::Range<usize> {
        self.cell_start[cell as usize] as usize..self.cell_start[cell as usize + 1] as usize
    }

    #[inline]
    fn cell_objects(&self, cell: u32) -> &[u32] {
        &self.refs[self.ref_range(cell)]
    }
}

/// One axis of a grid: cell `k` spans `[boundary(k), boundary(k + 1)]`.
#[derive(Clone, Copy, Debug)]
struct Axis {
    min: f32,
    max: f32,
    size: f32,
    n: u32,
}

impl Axis {
    /// Lower boundary of cell `k` (`max` itself for `k = n`), so that neighbours share
    /// exact floats. The traversal and the build both use it.
    #[inline]
    fn boundary(self, k: u32) -> f32 {
        if k >= self.n {
            self.max
        } else {
            self.min + k as f32 * self.size
        }
    }

    /// The range of cells whose closed extent meets `[lo, hi]`.
    #[inline]
    fn range(self, lo: f32, hi: f32) -> Option<(u32, u32)> {
        if hi < self.min || lo > self.max {
            return None;
        }
        let n = self.n;
        // A guess that may be one off (the settling below is exact); `as` truncates
        // and saturates (negatives and NaN to 0), which is floor, then clamp.
        let inv = 1.0 / self.size;
        let guess = |x: f32| -> u32 { (((x - self.min) * inv) as u32).min(n - 1) };
        let mut i0 = guess(lo);
        // The guess may be one off at a boundary: settle against the exact floats.
        while i0 > 0 && self.boundary(i0) >= lo {
            i0 -= 1;
        }
        while i0 + 1 < n && self.boundary(i0 + 1) < lo {
            i0 += 1;
        }
        let mut i1 = guess(hi);
        while i1 + 1 < n && self.boundary(i1 + 1) <= hi {
            i1 += 1;
        }
        while i1 > i0 && self.boundary(i1) > hi {
            i1 -= 1;
        }
        Some((i0, i1))
    }
}

/// A grid's axes, for computing many cell ranges.
struct Axes {
    min: Vec3,
    max: Vec3,
    size: Vec3,
    inv: Vec3,
    n: IVec3,
    each: [Axis; 3],
}

impl Axes {
    /// The cells a box overlaps, as an inclusive range per axis: [`Axis::range`] on
    /// each axis. The first guesses are checked on all three axes at once; when one
    /// needs settling (a box face on or near a cell boundary), the exact per-axis
    /// search runs. Both give the same ranges.
    #[inline]
    fn cell_range(&self, b: &Aabb) -> Option<[(u32, u32); 3]> {
        if (b.max.cmplt(self.min) | b.min.cmpgt(self.max)).any() {
            return None;
        }
        let one = IVec3::ONE;
        // `as` saturates (NaN to 0), as in `Axis::range`'s guess.
        let guess = |x: Vec3| {
            ((x - self.min) * self.inv)
                .as_ivec3()
                .clamp(IVec3::ZERO, self.n - one)
        };
        let (i0, i1) = (guess(b.min), guess(b.max));
        // Axis::boundary(k) for k <= n - 1 and for k + 1 <= n.
        let at = |k: IVec3| self.min + k.as_vec3() * self.size;
        let above = |k: IVec3| Vec3::select((k + one).cmpge(self.n), self.max, at(k + one));
        // The first checks of `Axis::range`'s four settling loops.
        let settle = (i0.cmpgt(IVec3::ZERO) & at(i0).cmpge(b.min))
            | ((i0 + one).cmplt(self.n) & above(i0).cmplt(b.min))
            | ((i1 + one).cmplt(self.n) & above(i1).cmple(b.max))
            | (i1.cmpgt(i0) & at(i1).cmpgt(b.max));
        if settle.any() {
            let [x, y, z] = &self.each;
            return Some([
                x.range(b.min.x, b.max.x)?,
                y.range(b.min.y, b.max.y)?,
                z.range(b.min.z, b.max.z)?,
            ]);
        }
        let (i0, i1) = (i0.as_uvec3(), i1.as_uvec3());
        Some([(i0.x, i1.x), (i0.y, i1.y), (i0.z, i1.z)])
    }
}

/// An object's inclusive cell range, as the build carries it.
#[derive(Clone, Copy, Debug, bytemuck::Zeroable)]
#[repr(C)]
struct Span {
    lo: [u16; 3],
    hi: [u16; 3],
    id: u32,
    /// The packed sphere (centre and radius), carried along so that the fill pass reads
    /// nothing scattered.
    data: [f32; 4],
}

fn check_axes(n: [f64; 3]) -> Result<(), BuildError> {
    for (a, v) in n.iter().enumerate() {
        if !(v.is_finite() && *v >= 1.0 && *v <= MAX_GRID_AXIS as f64) {
            return Err(BuildError::InvalidParameter(format!(
                "grid resolution {} on axis {}: expected 1..={MAX_GRID_AXIS} cells",
                v,
                ["x", "y", "z"][a]
            )));
        }
    }
    Ok(())
}

impl Scheme for Grid {
    fn trace<S: TraceSink>(&self, tr: &mut Tracer<'_, S>) -> Result<(), TraceError> {
        let ray = tr.ray;
        let Some((t0, t1)) = self.bounds.clip(&ray) else {
            return Ok(());
        };
        tr.set_step_bound((self.res.x + self.res.y + self.res.z) as u64 + 3);
        // Locate the entry cell; on a face, take the cell the ray moves into.
        let p = ray.at(t0);
        let mut cell = [0u32; 3];
        let mut step = [0i32; 3];
        let mut t_next = [f32::INFINITY; 3];
        for a in 0..3 {
            let n = self.res[a];
            // `as` truncates and saturates (negatives and NaN to 0): floor, then
            // clamp, without a call to libm's floorf.
            let mut c = (((p[a] - self.bounds.min[a]) / self.cell_size[a]) as u32).min(n - 1);
            if ray.dir[a] < 0.0 && c > 0 && p[a] <= self.boundary(a, c) {
                c -= 1;
            } else if ray.dir[a] > 0.0 && c + 1 < n && p[a] >= self.boundary(a, c + 1) {
                c += 1;
            }
            cell[a] = c;
            if ray.dir[a] > 0.0 {
                step[a] = 1;
                t_next[a] = (self.boundary(a, c + 1) - ray.origin[a]) * ray.inv_dir[a];
            } else if ray.dir[a] < 0.0 {
                step[a] = -1;
                t_next[a] = (self.boundary(a, c) - ray.origin[a]) * ray.inv_dir[a];
            }
        }
        let mut t_enter = t0;
        loop {
            tr.step()?;
            let t_exit = t_next[0].min(t_next[1]).min(t_next[2]).min(t1);
            let lin = self.linear(UVec3::from(cell));
            // Test this cell's objects; stop once the closest hit lies in it.
            let range = self.ref_range(lin);
            let packed = self.packed.get(range.clone());
            self.touch_next(lin, &cell, &step, &t_next, t1);
            if tr.visit_leaf_packed(lin, t_enter, t_exit, &self.refs[range], packed) || t_exit >= t1
            {
                return Ok(());
            }
            // Advance every axis whose boundary is crossed at t_exit (several at an
            // edge or corner, so that no zero-length cell is visited). Without
            // branches on which axis that is: each axis computes its step and its next
            // boundary, and keeps them only if it crosses (selects, not jumps), because
            // the crossing axis changes from step to step as no predictor can follow.
            for a in 0..3 {
                let crosses = t_next[a] <= t_exit;
                let c = cell[a] as i64 + if crosses { step[a] as i64 } else { 0 };
                if c < 0 || c >= self.res[a] as i64 {
                    return Ok(());
                }
                cell[a] = c as u32;
                let b = if step[a] > 0 { cell[a] + 1 } else { cell[a] };
                let t = (self.boundary(a, b) - ray.origin[a]) * ray.inv_dir[a];
                t_next[a] = if crosses { t } else { t_next[a] };
            }
            t_enter = t_exit;
        }
    }

    fn wireframe(&self) -> Option<Vec<WirePiece>> {
        // The lattice: along each axis, one line through every pair of boundaries of
        // the other two.
        let mut out = Vec::new();
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for j in 0..=self.res[v] {
                for i in 0..=self.res[u] {
                    let mut a = Vec3::ZERO;
                    a[axis] = self.boundary(axis, 0);
                    a[u] = self.boundary(u, i);
                    a[v] = self.boundary(v, j);
                    let mut e = a;
                    e[axis] = self.boundary(axis, self.res[axis]);
                    out.push(WirePiece::segment(a, e, 0));
                }
            }
        }
        Some(out)
    }

    fn leaves(&self) -> Vec<LeafCell> {
        let mut out = Vec::with_capacity(self.cell_start.len().saturating_sub(1));
        let all: std::sync::Arc<[u32]> = self.refs.as_slice().into();
        for k in 0..self.res.z {
            for j in 0..self.res.y {
                for i in 0..self.res.x {
                    let c = UVec3::new(i, j, k);
                    out.push(LeafCell {
                        bounds: self.cell_box(c),
                        depth: 0,
                        objects: LeafObjects::new(&all, self.ref_range(self.linear(c))),
                    });
                }
            }
        }
        out
    }

    fn stats(&self) -> StructureStats {
        let cells = self.cell_start.len() as u64 - 1;
        let empty = (0..cells as u32)
            .filter(|&c| self.cell_objects(c).is_empty())
            .count() as u64;
        StructureStats {
            interior: 0,
            leaves: cells,
            empty_leaves: empty,
            references: self.refs.len() as u64,
            max_depth: 0,
            bytes: (self.cell_start.len() * 4 + self.refs.len() * 4) as u64 + self.packed.bytes(),
            build_secs: self.build_secs,
            resolution: Some(self.res.to_array()),
        }
    }

    fn validate(&self, scene: &Scene) -> Result<(), Invalid> {
        let cells = self.res.x as usize * self.res.y as usize * self.res.z as usize;
        if self.cell_start.len() != cells + 1 {
            return Err(Invalid::Table(TableRule::CellOffsetsLength));
        }
        if self.cell_start.windows(2).any(|w| w[0] > w[1]) {
            return Err(Invalid::Table(TableRule::CellOffsetsNotMonotone));
        }
        known_objects(&self.refs, scene)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::Object;
    use crate::schemes::{Accel, SchemeConfig};

    /// The three-axis cell range equals the exact per-axis search, for boxes with faces
    /// on, an ulp either side of, and between cell boundaries, inside and outside the
    /// grid, and degenerate (a point or a plane).
    #[test]
    fn cell_ranges_agree_with_the_per_axis_search() {
        let scene = Scene::from_objects(
            "box",
            vec![Object::Sphere {
                center: Vec3::new(0.3, -1.1, 2.0),
                radius: 3.7,
            }],
        );
        let mut rng = crate::rng::Pcg32::new(7, 1);
        let mut checked = [0usize; 2];
        for res in [[1, 1, 1], [3, 5, 7], [16, 9, 40], [200, 1, 3]] {
            let g = Grid::build(
                &scene,
                &GridConfig {
                    resolution: GridResolution::Explicit(res),
                },
                &BuildOptions::default(),
            )
            .unwrap();
            let axes = g.axes();
            // A coordinate on axis a: a boundary, an ulp off one, a random point, or
            // beyond the grid.
            let coord = |a: usize, rng: &mut crate::rng::Pcg32| -> f32 {
                let k = (rng.next_u32() % (g.res[a] + 3)) as i64 - 1;
                let b = g.bounds.min[a] + k as f32 * g.cell_size[a];
                match rng.next_u32() % 4 {
                    0 => b,
                    1 => b.next_up(),
                    2 => b.next_down(),
                    _ => b + g.cell_size[a] * rng.next_f64() as f32,
                }
            };
            for _ in 0..20_000 {
                let (mut lo, mut hi) = (Vec3::ZERO, Vec3::ZERO);
                for a in 0..3 {
                    let (x, y) = (coord(a, &mut rng), coord(a, &mut rng));
                    let y = if rng.next_u32().is_multiple_of(8) {
                        x
                    } else {
                        y
                    };
                    (lo[a], hi[a]) = (x.min(y), x.max(y));
                }
                let b = Aabb::new(lo, hi);
                let exact = (|| {
                    Some([
                        g.axis(0).range(lo.x, hi.x)?,
                        g.axis(1).range(lo.y, hi.y)?,
                        g.axis(2).range(lo.z, hi.z)?,
                    ])
                })();
                assert_eq!(axes.cell_range(&b), exact, "box {b:?} in grid {res:?}");
                checked[usize::from(exact.is_some())] += 1;
            }
        }
        // Both outcomes were exercised.
        assert!(checked[0] > 1000 && checked[1] > 1000, "{checked:?}");
    }

    /// `min + (extent / n) · n` can round below the scene's max (here on y at 19 and
    /// 38 cells). With no root margin, objects lying in the max faces must still be
    /// in the last cells, or rays would miss them.
    #[test]
    fn objects_on_the_max_faces_are_kept_at_any_resolution() {
        let (lo, hi) = (Vec3::new(0.1, -0.3, 0.7), Vec3::new(0.7, 0.9, 1.3));
        let mut objects = vec![Object::Sphere {
            center: (lo + hi) * 0.5,
            radius: 0.1,
        }];
        // A triangle in each max face (x, y, z), reaching the box's max corner.
        for a in 0..3 {
            let mut p = [hi; 3];
            p[1][(a + 1) % 3] = lo[(a + 1) % 3];
            p[2][(a + 2) % 3] = lo[(a + 2) % 3];
            objects.push(Object::Triangle(p));
        }
        let scene = Scene::from_objects("faces", objects);
        let opts = BuildOptions {
            root_margin: 0.0,
            ..BuildOptions::default()
        };
        for n in 1..=40 {
            let cfg = SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Explicit([n, n + 1, n + 2]),
            });
            let g = Accel::build(&scene, &cfg, &opts).expect("build");
            g.validate(&scene, &opts)
                .unwrap_or_else(|e| panic!("resolution {n}: {e}"));
            let mut seen = vec![false; scene.objects.len()];
            for l in g.leaves() {
                for &o in l.objects.iter() {
                    seen[o as usize] = true;
                }
            }
            assert!(
                seen.iter().all(|&s| s),
                "resolution {n}: an object is in no cell"
            );
        }
    }
}
