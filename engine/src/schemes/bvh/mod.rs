//! Bounding volume hierarchies built by `obvhs` (a binary BVH2 or the compressed 8-wide
//! CWBVH of Ylitie et al. 2017), traversed by our own front-to-back loop so that every
//! node and leaf is counted exactly like the space-partitioning schemes count theirs.
//!
//! Unlike the grid, octree and kd-tree, a BVH partitions objects, not space: leaf boxes
//! overlap and do not tile the root box. A ray therefore cannot stop at the first leaf
//! that holds a hit; it stops when every node left on the stack starts beyond the
//! closest hit so far.
//!
//! Here: the configuration, the build over obvhs and the [`Scheme`] queries. The CWBVH
//! node decoding is in `cwbvh.rs`, the two traversals in `traverse.rs`, the structure's
//! invariants in `validate.rs`.

use crate::geom::{Aabb, Ray, ROBUST_FAR};
use crate::scene::Scene;
use crate::schemes::{
    BuildError, BuildOptions, Invalid, LeafCell, LeafObjects, LeafRule, Scheme, StructureStats,
    TableRule,
};
use crate::trace::{PackedSpheres, TraceError, TraceSink, Tracer};
use glam::{Vec3, Vec3A};
use obvhs::bvh2::builder::build_bvh2;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::builder::build_cwbvh;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::cwbvh::CwBvh;
use obvhs::BvhBuildParams;
use serde::{Deserialize, Serialize};
use std::time::Duration;

mod cwbvh;
mod traverse;
mod validate;

use cwbvh::*;

/// Which `obvhs` hierarchy to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum BvhKind {
    /// Binary BVH (PLOC build, reinsertion, SAH leaf collapse to at most 8 objects).
    Bvh2,
    /// Compressed wide BVH8 (80-byte nodes, child boxes quantised to 8 bits, at most
    /// 3 objects per leaf), converted from a PLOC BVH2.
    #[default]
    CwBvh,
}

/// Parameters of the BVH build.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct BvhConfig {
    /// The hierarchy to build.
    pub kind: BvhKind,
}

/// The `obvhs` structure itself, kept whole so that benchmarks can run `obvhs`'s own
/// `ray_traverse` on it as a peer of our counting traversal.
#[derive(Clone)]
pub enum BvhTree {
    /// No objects: `obvhs` is not asked to build over zero primitives.
    Empty,
    /// A binary BVH; primitive ids in `primitive_indices` are scene object ids, or
    /// box groups when the scene has [`Bvh::prim_objects`] groups.
    Bvh2(Bvh2),
    /// A compressed wide BVH; primitive ids as for [`BvhTree::Bvh2`].
    CwBvh(CwBvh),
}

/// Objects gathered by identical bounding boxes: group `g` holds the scene ids
/// `members[offsets[g]..offsets[g + 1]]`, in increasing order.
#[derive(Clone, Debug)]
struct BoxGroups {
    offsets: Vec<u32>,
    members: Vec<u32>,
}

impl BoxGroups {
    /// The scene objects of primitive `prim` under `groups` (itself when there are none).
    fn objects<'a>(groups: &'a Option<BoxGroups>, prim: &'a u32) -> &'a [u32] {
        match groups {
            None => std::slice::from_ref(prim),
            Some(g) => {
                let p = *prim as usize;
                &g.members[g.offsets[p] as usize..g.offsets[p + 1] as usize]
            }
        }
    }
}

/// When more than this many objects share one bounding box, `obvhs` is given each
/// distinct box once. Its PLOC pairs a node with its lowest-cost neighbour and breaks
/// ties towards the later one, so k equal boxes merge one pair per pass: O(k²) time
/// and a chain k deep (10⁴ copies of one triangle took 4 s and 1 400 interior nodes a
/// ray). Pairs of equal boxes (the two triangles of an axis-aligned quad) are common
/// and harmless, so they keep the plain build.
pub const BOX_GROUP_MIN: usize = 8;

/// A box's bits, equal exactly for identical boxes.
fn box_key(b: &obvhs::aabb::Aabb) -> [u32; 6] {
    let (lo, hi) = (b.min.to_array(), b.max.to_array());
    [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]].map(f32::to_bits)
}

/// True when some bucket of a hash of the boxes holds more than [`BOX_GROUP_MIN`]: a
/// box shared that often always does, and distinct boxes spread over twice as many
/// buckets as boxes rarely do. One pass of a multiply–xor hash into a byte per bucket,
/// a few milliseconds for 10⁶ boxes, where the exact grouping's hash map cost a fifth
/// of the BVH build.
fn may_share_boxes(prims: &[obvhs::aabb::Aabb]) -> bool {
    let bits = (2 * prims.len())
        .next_power_of_two()
        .trailing_zeros()
        .max(4);
    let mut count = vec![0u8; 1 << bits];
    prims.iter().any(|b| {
        let h = box_key(b).iter().fold(0u64, |h, &k| {
            (h.rotate_left(5) ^ u64::from(k)).wrapping_mul(0x517c_c1b7_2722_0a95)
        });
        let c = &mut count[(h >> (64 - bits)) as usize];
        *c = c.saturating_add(1);
        usize::from(*c) > BOX_GROUP_MIN
    })
}

/// The distinct boxes of `prims` and the objects of each, when some box is shared by
/// more than [`BOX_GROUP_MIN`] objects; `None` otherwise.
fn box_groups(prims: &[obvhs::aabb::Aabb]) -> Option<(Vec<obvhs::aabb::Aabb>, BoxGroups)> {
    if !may_share_boxes(prims) {
        return None;
    }
    let key = box_key;
    let mut index = std::collections::HashMap::with_capacity(prims.len());
    let mut group = Vec::with_capacity(prims.len());
    let mut sizes: Vec<u32> = Vec::new();
    for b in prims {
        let next = sizes.len() as u32;
        let g = *index.entry(key(b)).or_insert(next);
        if g == next {
            sizes.push(0);
        }
        sizes[g as usize] += 1;
        group.push(g);
    }
    if sizes.iter().all(|&k| k as usize <= BOX_GROUP_MIN) {
        return None;
    }
    let mut offsets = Vec::with_capacity(sizes.len() + 1);
    offsets.push(0u32);
    for k in &sizes {
        offsets.push(offsets[offsets.len() - 1] + k);
    }
    let mut fill = offsets[..sizes.len()].to_vec();
    let mut members = vec![0u32; prims.len()];
    let mut uniq = vec![obvhs::aabb::Aabb::INVALID; sizes.len()];
    for (i, &g) in group.iter().enumerate() {
        let g = g as usize;
        members[fill[g] as usize] = i as u32;
        fill[g] += 1;
        uniq[g] = prims[i];
    }
    Some((uniq, BoxGroups { offsets, members }))
}

/// A BVH over a scene's object bounding boxes, with the tables our traversal and
/// `leaves()` need.
#[derive(Clone)]
pub struct Bvh {
    /// The hierarchy that was built.
    pub kind: BvhKind,
    /// The `obvhs` structure.
    pub tree: BvhTree,
    /// Scene object ids of every leaf, leaf after leaf (leaf `l` owns
    /// `leaf_objects[leaf_offsets[l]..leaf_offsets[l + 1]]`), so traversal never allocates.
    leaf_objects: Vec<u32>,
    /// Start of each leaf's ids in `leaf_objects`, plus the end.
    leaf_offsets: Vec<u32>,
    /// The spheres of `leaf_objects`, packed in the same order (sphere scenes only).
    packed: PackedSpheres,
    /// BVH2: the leaf index of each node (`NO_LEAF` for interior nodes).
    /// CWBVH: the leaf index of each node's first leaf child; its other leaf children
    /// follow in slot order. This mapping defines the dense leaf numbering.
    node_leaf: Vec<u32>,
    /// Box of the whole hierarchy (the union of all object boxes).
    root: Aabb,
    /// Interior nodes reachable from the root.
    interior: u64,
    /// Deepest leaf (root = 0).
    max_depth: u32,
    /// Objects in the scene the BVH was built over.
    n_objects: usize,
    /// The objects behind each `obvhs` primitive, when boxes were gathered
    /// ([`BOX_GROUP_MIN`]); `None` when primitive ids are scene ids.
    groups: Option<BoxGroups>,
    /// Build time in seconds (set by [`crate::schemes::Accel::build`]).
    pub build_secs: f64,
}

impl std::fmt::Debug for Bvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // obvhs's Bvh2 has no Debug; the counts say what matters.
        f.debug_struct("Bvh")
            .field("kind", &self.kind)
            .field("nodes", &self.node_count())
            .field("interior", &self.interior)
            .field("leaves", &self.leaf_count())
            .field("references", &self.leaf_objects.len())
            .field("max_depth", &self.max_depth)
            .field("root", &self.root)
            .field("build_secs", &self.build_secs)
            .finish()
    }
}

/// Marks a leaf in a node-table entry or a stack entry.
const NO_LEAF: u32 = u32::MAX;
/// High bit of a stack entry's id: set for leaves (the rest is the leaf index), clear for
/// interior nodes (the rest is the node index).
const LEAF_BIT: u32 = 1 << 31;
/// Traversal stack capacity. The stack holds at most one entry per level for the BVH2
/// and seven per level for the CWBVH, far below this for any sane tree; deeper trees
/// get [`TraceError::StackOverflow`], never a panic.
const STACK_CAPACITY: usize = 192;
/// Build memory per object, a generous estimate: PLOC scratch, BVH2 nodes (48 bytes,
/// about two per object), CWBVH nodes and our leaf tables.
const BUILD_BYTES_PER_OBJECT: u64 = 512;

/// Converts our box to obvhs's.
fn to_obvhs(b: &Aabb) -> obvhs::aabb::Aabb {
    obvhs::aabb::Aabb::new(Vec3A::from(b.min), Vec3A::from(b.max))
}

/// Converts obvhs's box to ours.
fn from_obvhs(b: &obvhs::aabb::Aabb) -> Aabb {
    Aabb::new(Vec3::from(b.min), Vec3::from(b.max))
}

/// True when `outer` holds `inner` (closed boxes; an empty `inner` fits anywhere).
fn box_holds(outer: &Aabb, inner: &Aabb) -> bool {
    inner.is_empty() || (outer.min.cmple(inner.min).all() && inner.max.cmple(outer.max).all())
}

impl Bvh {
    /// Builds the hierarchy over the scene's object boxes with `obvhs`'s `medium_build`
    /// preset (no spatial splits, so every object sits in exactly one leaf).
    /// `opts.inclusion` does not apply: a BVH references each object by its box.
    pub fn build(scene: &Scene, c: &BvhConfig, opts: &BuildOptions) -> Result<Bvh, BuildError> {
        let n = scene.objects.len();
        if n >= LEAF_BIT as usize {
            return Err(BuildError::InvalidParameter(format!(
                "the BVH holds at most {} objects, the scene has {n}",
                LEAF_BIT - 1
            )));
        }
        let needed = n as u64 * BUILD_BYTES_PER_OBJECT;
        if needed > opts.memory_limit {
            return Err(BuildError::TooLarge {
                scheme: "bvh",
                needed_mib: needed.div_ceil(1 << 20),
                limit_mib: opts.memory_limit >> 20,
            });
        }
        let mut prims = Vec::with_capacity(n);
        // Boxes are padded by a millionth of the scene: a slab test on a degenerate
        // box (a zero-radius sphere, an axis-aligned polygon) is decided by rounding,
        // while the object test may still report the hit.
        // The padding grows with the coordinates' magnitude too: f32 spacing at |x| =
        // 1000 is far larger than a millionth of a small scene far from the origin.
        let b = scene.bounds;
        let scale = if b.is_empty() {
            0.0
        } else {
            b.extent()
                .max_element()
                .max(b.min.abs().max(b.max.abs()).max_element())
        };
        let pad = scale * 1e-6 + f32::MIN_POSITIVE;
        for (i, o) in scene.objects.iter().enumerate() {
            let b = o.bounds();
            let b = Aabb::new(b.min - Vec3::splat(pad), b.max + Vec3::splat(pad));
            // PLOC's Morton codes need finite boxes; a NaN would poison the whole sort.
            if !b.min.is_finite() || !b.max.is_finite() || b.is_empty() {
                return Err(BuildError::InvalidParameter(format!(
                    "object {i} has bounding box {b:?}; the BVH needs finite, non-empty boxes"
                )));
            }
            prims.push(to_obvhs(&b));
        }
        let mut bvh = Bvh {
            kind: c.kind,
            tree: BvhTree::Empty,
            leaf_objects: Vec::with_capacity(n),
            leaf_offsets: vec![0],
            packed: PackedSpheres::default(),
            node_leaf: Vec::new(),
            root: Aabb::EMPTY,
            interior: 0,
            max_depth: 0,
            n_objects: n,
            groups: None,
            build_secs: 0.0,
        };
        if n == 0 {
            return Ok(bvh);
        }
        let params = BvhBuildParams::medium_build();
        let mut core_time = Duration::ZERO;
        let prims = match box_groups(&prims) {
            Some((uniq, groups)) => {
                bvh.groups = Some(groups);
                uniq
            }
            None => prims,
        };
        match c.kind {
            BvhKind::Bvh2 => {
                let tree = build_bvh2(&prims, params, &mut core_time);
                bvh.index_bvh2(&tree);
                bvh.tree = BvhTree::Bvh2(tree);
            }
            BvhKind::CwBvh => {
                let mut tree = build_cwbvh(&prims, params, &mut core_time);
                // Root box and conservative child boxes both come from the exact object boxes.
                let exact = cw_make_conservative(&mut tree, &prims, 0);
                bvh.root = from_obvhs(&exact);
                bvh.index_cwbvh(&tree);
                bvh.tree = BvhTree::CwBvh(tree);
            }
        }
        bvh.packed = PackedSpheres::new(&scene.objects, &bvh.leaf_objects);
        Ok(bvh)
    }

    /// Numbers the BVH2's leaves depth first and fills the per-leaf object lists.
    fn index_bvh2(&mut self, tree: &Bvh2) {
        self.node_leaf = vec![NO_LEAF; tree.nodes.len()];
        self.root = from_obvhs(tree.nodes[0].aabb());
        // Depth-first over reachable nodes; obvhs may leave unused slots after collapse.
        let mut todo = vec![(0usize, 0u32)];
        while let Some((i, depth)) = todo.pop() {
            let node = &tree.nodes[i];
            if node.is_leaf() {
                self.node_leaf[i] = self.leaf_offsets.len() as u32 - 1;
                let first = node.first_index as usize;
                let ids = &tree.primitive_indices[first..first + node.prim_count as usize];
                self.push_leaf(ids);
                self.max_depth = self.max_depth.max(depth);
            } else {
                self.interior += 1;
                let first = node.first_index as usize;
                // Push the right child first so the left one is numbered first.
                todo.push((first + 1, depth + 1));
                todo.push((first, depth + 1));
            }
        }
    }

    /// Numbers the CWBVH's leaf children node by node, in slot order.
    fn index_cwbvh(&mut self, tree: &CwBvh) {
        self.node_leaf = vec![NO_LEAF; tree.nodes.len()];
        self.interior = tree.nodes.len() as u64;
        let mut todo = vec![(0usize, 0u32)];
        while let Some((i, depth)) = todo.pop() {
            let node = &tree.nodes[i];
            self.node_leaf[i] = self.leaf_offsets.len() as u32 - 1;
            for slot in 0..8 {
                if node.is_child_empty(slot) {
                    continue;
                }
                if cw_is_inner(node, slot) {
                    todo.push((node.child_node_index(slot) as usize, depth + 1));
                } else {
                    let (first, count) = node.child_primitives(slot);
                    let ids = &tree.primitive_indices[first as usize..(first + count) as usize];
                    self.push_leaf(ids);
                    // A leaf child sits one level below the node that holds it.
                    self.max_depth = self.max_depth.max(depth + 1);
                }
            }
        }
    }

    /// Appends a leaf holding the objects of `obvhs` primitives `prims`.
    fn push_leaf(&mut self, prims: &[u32]) {
        for p in prims {
            self.leaf_objects
                .extend_from_slice(BoxGroups::objects(&self.groups, p));
        }
        self.leaf_offsets.push(self.leaf_objects.len() as u32);
    }

    /// The scene objects that `obvhs` primitive `prim` stands for: itself, or every
    /// object of its box group ([`BOX_GROUP_MIN`]).
    pub fn prim_objects<'a>(&'a self, prim: &'a u32) -> &'a [u32] {
        BoxGroups::objects(&self.groups, prim)
    }

    /// True when `obvhs` primitive ids are scene object ids (no box groups).
    pub fn prims_are_objects(&self) -> bool {
        self.groups.is_none()
    }

    /// The box of the whole hierarchy (empty for an empty scene).
    pub fn root_box(&self) -> Aabb {
        self.root
    }

    /// Number of leaves.
    pub fn leaf_count(&self) -> usize {
        self.leaf_offsets.len() - 1
    }

    /// Number of nodes in the `obvhs` node array (leaves included for the BVH2).
    pub fn node_count(&self) -> usize {
        match &self.tree {
            BvhTree::Empty => 0,
            BvhTree::Bvh2(t) => t.nodes.len(),
            BvhTree::CwBvh(t) => t.nodes.len(),
        }
    }

    /// The scene ids of leaf `leaf`'s objects.
    #[inline]
    fn leaf_ids(&self, leaf: u32) -> &[u32] {
        let l = leaf as usize;
        &self.leaf_objects[self.leaf_offsets[l] as usize..self.leaf_offsets[l + 1] as usize]
    }

    /// A loop bound no correct traversal reaches: each node and leaf is entered at most
    /// once per ray.
    fn step_bound(&self) -> u64 {
        2 * (self.node_count() as u64 + self.leaf_count() as u64) + 8
    }
}

impl Scheme for Bvh {
    fn trace<S: TraceSink>(&self, tracer: &mut Tracer<'_, S>) -> Result<(), TraceError> {
        tracer.set_step_bound(self.step_bound());
        match &self.tree {
            BvhTree::Empty => Ok(()),
            BvhTree::Bvh2(t) => self.trace_bvh2(t, tracer),
            BvhTree::CwBvh(t) => self.trace_cwbvh(t, tracer),
        }
    }

    fn leaves(&self) -> Vec<LeafCell> {
        let mut cells = vec![
            LeafCell {
                bounds: Aabb::EMPTY,
                depth: 0,
                objects: LeafObjects::default(),
            };
            self.leaf_count()
        ];
        let all: std::sync::Arc<[u32]> = self.leaf_objects.as_slice().into();
        self.for_each_leaf(|leaf, bounds, depth| {
            let l = leaf as usize;
            cells[l] = LeafCell {
                bounds,
                depth,
                objects: LeafObjects::new(
                    &all,
                    self.leaf_offsets[l] as usize..self.leaf_offsets[l + 1] as usize,
                ),
            };
        });
        cells
    }

    fn stats(&self) -> StructureStats {
        let (node_bytes, index_bytes) = match &self.tree {
            BvhTree::Empty => (0, 0),
            BvhTree::Bvh2(t) => (
                t.nodes.len() * std::mem::size_of::<Bvh2Node>(),
                t.primitive_indices.len() * 4,
            ),
            BvhTree::CwBvh(t) => (
                t.nodes.len() * std::mem::size_of::<CwBvhNode>(),
                t.primitive_indices.len() * 4,
            ),
        };
        // An empty BVH has no tables to speak of (the lone end offset is not a structure).
        let table_bytes = if self.leaf_count() == 0 {
            0
        } else {
            4 * (self.leaf_objects.len() + self.leaf_offsets.len() + self.node_leaf.len())
        };
        StructureStats {
            interior: self.interior,
            leaves: self.leaf_count() as u64,
            empty_leaves: 0,
            references: self.leaf_objects.len() as u64,
            max_depth: self.max_depth,
            bytes: (node_bytes + index_bytes + table_bytes) as u64 + self.packed.bytes(),
            build_secs: self.build_secs,
            resolution: None,
        }
    }

    fn validate(&self, scene: &Scene) -> Result<(), Invalid> {
        self.check(scene)
    }
}

impl Bvh {
    /// Calls `f(leaf, box, depth)` for every leaf reachable from the root.
    fn for_each_leaf(&self, mut f: impl FnMut(u32, Aabb, u32)) {
        match &self.tree {
            BvhTree::Empty => {}
            BvhTree::Bvh2(t) => {
                let mut todo = vec![(0usize, 0u32)];
                while let Some((i, depth)) = todo.pop() {
                    let node = &t.nodes[i];
                    if node.is_leaf() {
                        f(self.node_leaf[i], from_obvhs(node.aabb()), depth);
                    } else {
                        let first = node.first_index as usize;
                        todo.push((first, depth + 1));
                        todo.push((first + 1, depth + 1));
                    }
                }
            }
            BvhTree::CwBvh(t) => {
                let mut todo = vec![(0usize, 0u32)];
                while let Some((i, depth)) = todo.pop() {
                    let node = &t.nodes[i];
                    let mut leaf = self.node_leaf[i];
                    for slot in 0..8 {
                        if node.is_child_empty(slot) {
                            continue;
                        }
                        if cw_is_inner(node, slot) {
                            todo.push((node.child_node_index(slot) as usize, depth + 1));
                        } else {
                            f(leaf, cw_child_cell(node, slot), depth + 1);
                            leaf += 1;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::Object;
    use crate::rng::Pcg32;
    use crate::schemes::brute::closest_hit;
    use crate::schemes::Accel;
    use crate::schemes::SchemeConfig;
    use crate::trace::TraceEvent;

    const KINDS: [BvhKind; 2] = [BvhKind::Bvh2, BvhKind::CwBvh];

    fn spheres(n: usize, seed: u64) -> Scene {
        let mut rng = Pcg32::new(seed, 1);
        // n spheres of radius 1 in a cube of volume n / 0.05 (ρ = 0.05, as in the paper).
        let side = (n as f32 / 0.05).cbrt();
        let objects = (0..n)
            .map(|_| Object::Sphere {
                center: rng.in_box(Vec3::ZERO, Vec3::splat(side)),
                radius: 1.0,
            })
            .collect();
        Scene::from_objects("spheres", objects)
    }

    fn triangles(n: usize, seed: u64) -> Scene {
        let mut rng = Pcg32::new(seed, 2);
        // Denser than the spheres: a triangle blocks less than a sphere of the same box.
        let side = (n as f32 / 0.2).cbrt();
        let objects = (0..n)
            .map(|_| {
                let c = rng.in_box(Vec3::ZERO, Vec3::splat(side));
                let v = [0, 1, 2].map(|_| c + rng.in_box(Vec3::splat(-1.5), Vec3::splat(1.5)));
                Object::Triangle(v)
            })
            .collect();
        Scene::from_objects("triangles", objects)
    }

    fn random_ray(rng: &mut Pcg32, bounds: &Aabb) -> Ray {
        // Origins around the scene (some outside it), directions uniform on the sphere.
        let pad = bounds.extent() * 0.25;
        let o = rng.in_box(bounds.min - pad, bounds.max + pad);
        Ray::new(o, rng.on_sphere()).expect("unit direction")
    }

    fn build(scene: &Scene, kind: BvhKind) -> Accel {
        Accel::build(
            scene,
            &SchemeConfig::Bvh(BvhConfig { kind }),
            &BuildOptions::default(),
        )
        .expect("build")
    }

    fn check_against_brute(scene: &Scene, seed: u64) {
        for kind in KINDS {
            let accel = build(scene, kind);
            accel
                .validate(scene, &Default::default())
                .expect("valid structure");
            let mut rng = Pcg32::new(seed, 7);
            let mut hits = 0;
            for i in 0..20_000 {
                let ray = random_ray(&mut rng, &scene.bounds);
                let want = closest_hit(&scene.objects, &ray);
                let got = accel.trace(&scene.objects, &ray, None).expect("trace");
                assert_eq!(got.hit, want, "{kind:?} ray {i}: {ray:?}");
                hits += want.is_some() as u32;
            }
            // The comparison means something only if many rays hit.
            assert!(hits > 2_500, "{kind:?}: only {hits} of 20000 rays hit");
        }
    }

    #[test]
    fn spheres_agree_with_brute_force() {
        check_against_brute(&spheres(400, 11), 3);
    }

    #[test]
    fn triangles_agree_with_brute_force() {
        check_against_brute(&triangles(400, 12), 4);
    }

    #[test]
    fn counters_match_the_recorded_events_and_the_exported_leaves() {
        for scene in [spheres(300, 21), triangles(300, 22)] {
            for kind in KINDS {
                let accel = build(&scene, kind);
                let leaves = accel.leaves();
                let root = accel.root_box();
                let mut rng = Pcg32::new(5, 9);
                let mut checked_completeness = 0;
                for _ in 0..2_000 {
                    let ray = random_ray(&mut rng, &scene.bounds);
                    let rec = accel
                        .trace_recorded(&scene.objects, &ray, None)
                        .expect("trace");
                    let plain = accel.trace(&scene.objects, &ray, None).expect("trace");
                    assert_eq!(rec.outcome, plain, "recording changes nothing");
                    let c = rec.outcome.counters;
                    let count = |f: fn(&TraceEvent) -> bool| {
                        rec.events.iter().filter(|e| f(e)).count() as u32
                    };
                    assert_eq!(c.n_i, count(|e| matches!(e, TraceEvent::Test { .. })));
                    assert_eq!(c.n_s, count(|e| matches!(e, TraceEvent::Leaf { .. })));
                    assert_eq!(c.n_inner, count(|e| matches!(e, TraceEvent::Inner { .. })));
                    assert_eq!(c.n_empty, 0, "BVH leaves are never empty");
                    // BVH leaves do not cover their parents' boxes, so a ray can enter the
                    // root box and reach no leaf; it always enters the root, though, and a
                    // ray that hits anything has visited the leaf that holds it.
                    if root.clip(&ray).is_some() {
                        assert!(
                            c.n_inner >= 1,
                            "{kind:?}: root box hit but root not entered"
                        );
                    } else {
                        assert_eq!((c.n_s, c.n_inner), (0, 0));
                    }
                    if rec.outcome.hit.is_some() {
                        assert!(c.n_s >= 1 && c.n_i >= 1, "{kind:?}: a hit without a leaf");
                    }
                    // Each leaf event matches the exported leaf, and each test belongs to
                    // the leaf visited last.
                    let mut visited = vec![false; leaves.len()];
                    let mut current: Option<&LeafCell> = None;
                    for e in &rec.events {
                        match *e {
                            TraceEvent::Leaf {
                                leaf,
                                t_enter,
                                t_exit,
                            } => {
                                let cell = &leaves[leaf as usize];
                                assert_eq!(cell.bounds.clip(&ray), Some((t_enter, t_exit)));
                                assert!(!visited[leaf as usize], "leaf {leaf} visited twice");
                                visited[leaf as usize] = true;
                                current = Some(cell);
                            }
                            TraceEvent::Test { object, .. } => {
                                let cell = current.expect("a test comes after a leaf");
                                assert!(cell.objects.contains(&object));
                            }
                            TraceEvent::Inner { node } => {
                                assert!((node as usize) < accel_node_count(&accel));
                            }
                            TraceEvent::MailboxSkip { .. } => panic!("no mailbox was given"),
                        }
                    }
                    // Every leaf whose objects' box the ray enters before the final hit
                    // must have been visited (margin for f32 rounding of the box clip).
                    let t_end = rec.outcome.hit.map_or(f32::INFINITY, |h| h.t);
                    for (l, cell) in leaves.iter().enumerate() {
                        let exact = cell.objects.iter().fold(Aabb::EMPTY, |b, &o| {
                            b.union(scene.objects[o as usize].bounds())
                        });
                        if let Some((t0, _)) = exact.clip(&ray) {
                            if t0 < t_end * (1.0 - 1e-4) - 1e-4 {
                                assert!(
                                    visited[l],
                                    "{kind:?}: leaf {l} at t={t0} skipped (hit {t_end})"
                                );
                                checked_completeness += 1;
                            }
                        }
                    }
                }
                assert!(checked_completeness > 1_000);
            }
        }
    }

    fn accel_node_count(a: &Accel) -> usize {
        match a {
            Accel::Bvh(b) => b.node_count(),
            #[allow(unreachable_patterns)]
            _ => 0,
        }
    }

    #[test]
    fn stats_and_leaves_agree() {
        let scene = spheres(500, 31);
        for kind in KINDS {
            let accel = build(&scene, kind);
            let st = accel.stats();
            let leaves = accel.leaves();
            assert_eq!(st.leaves as usize, leaves.len());
            assert_eq!(st.references, 500);
            assert_eq!(st.empty_leaves, 0);
            assert_eq!(st.resolution, None);
            assert!(st.interior >= 1 && st.bytes > 0 && st.build_secs > 0.0);
            assert_eq!(
                st.max_depth,
                leaves.iter().map(|l| l.depth).max().unwrap_or(0)
            );
            let max_per_leaf = if kind == BvhKind::CwBvh { 3 } else { 8 };
            assert!(leaves
                .iter()
                .all(|l| !l.objects.is_empty() && l.objects.len() <= max_per_leaf));
            assert!(box_holds(&accel.root_box(), &scene.bounds));
        }
    }

    #[test]
    fn empty_scene_builds_and_misses() {
        let scene = Scene::from_objects("empty", Vec::new());
        for kind in KINDS {
            let accel = build(&scene, kind);
            accel.validate(&scene, &Default::default()).expect("valid");
            assert!(accel.leaves().is_empty());
            let st = accel.stats();
            assert_eq!(
                (st.interior, st.leaves, st.references, st.bytes),
                (0, 0, 0, 0)
            );
            assert!(accel.root_box().is_empty());
            let ray = Ray::new(Vec3::ZERO, Vec3::X).expect("ray");
            let out = accel.trace(&scene.objects, &ray, None).expect("trace");
            assert_eq!(out.hit, None);
            assert_eq!(out.counters, Default::default());
        }
    }

    #[test]
    fn single_object() {
        let scene = Scene::from_objects(
            "one",
            vec![Object::Sphere {
                center: Vec3::new(5.0, 0.0, 0.0),
                radius: 1.0,
            }],
        );
        for kind in KINDS {
            let accel = build(&scene, kind);
            accel.validate(&scene, &Default::default()).expect("valid");
            let leaves = accel.leaves();
            assert_eq!(leaves.len(), 1);
            assert_eq!(*leaves[0].objects, [0]);
            let ray = Ray::new(Vec3::ZERO, Vec3::X).expect("ray");
            let out = accel.trace(&scene.objects, &ray, None).expect("trace");
            assert_eq!(out.hit.map(|h| (h.object, h.t)), Some((0, 4.0)));
            assert_eq!((out.counters.n_i, out.counters.n_s), (1, 1));
            let miss = Ray::new(Vec3::ZERO, -Vec3::X).expect("ray");
            let out = accel.trace(&scene.objects, &miss, None).expect("trace");
            assert_eq!(out.hit, None);
            assert_eq!(out.counters, Default::default());
        }
    }

    #[test]
    fn axis_parallel_rays_agree_with_brute_force() {
        // Zero direction components take the scalar Aabb::clip path instead of SIMD.
        let scene = spheres(300, 71);
        let dirs = [
            Vec3::X,
            -Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, -1.0, 2.0),
        ];
        for kind in KINDS {
            let accel = build(&scene, kind);
            let mut rng = Pcg32::new(9, 9);
            let mut hits = 0;
            for i in 0..5_000 {
                let o = rng.in_box(scene.bounds.min, scene.bounds.max);
                let ray = Ray::new(o, dirs[i % dirs.len()]).expect("ray");
                let want = closest_hit(&scene.objects, &ray);
                let got = accel.trace(&scene.objects, &ray, None).expect("trace");
                assert_eq!(got.hit, want, "{kind:?} ray {i}");
                hits += want.is_some() as u32;
            }
            assert!(hits > 1_000, "{kind:?}: {hits} hits");
        }
    }

    #[test]
    fn ray_range_is_respected() {
        let scene = spheres(200, 41);
        for kind in KINDS {
            let accel = build(&scene, kind);
            let mut rng = Pcg32::new(8, 8);
            for _ in 0..2_000 {
                let r = random_ray(&mut rng, &scene.bounds);
                let ray = Ray::with_range(r.origin, r.dir, 2.0, 15.0).expect("ray");
                let want = closest_hit(&scene.objects, &ray);
                let got = accel.trace(&scene.objects, &ray, None).expect("trace");
                assert_eq!(got.hit, want);
            }
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let scene = Scene::from_objects(
            "nan",
            vec![Object::Sphere {
                center: Vec3::new(f32::NAN, 0.0, 0.0),
                radius: 1.0,
            }],
        );
        let err = Bvh::build(&scene, &BvhConfig::default(), &BuildOptions::default())
            .expect_err("NaN box");
        assert!(matches!(err, BuildError::InvalidParameter(m) if m.contains("object 0")));
        let opts = BuildOptions {
            memory_limit: 1,
            ..Default::default()
        };
        let err = Bvh::build(&spheres(10, 1), &BvhConfig::default(), &opts).expect_err("limit");
        assert!(matches!(err, BuildError::TooLarge { .. }));
    }

    #[test]
    fn validate_catches_a_leaf_that_does_not_hold_its_objects() {
        let scene = spheres(100, 61);
        for kind in KINDS {
            let mut bvh =
                Bvh::build(&scene, &BvhConfig { kind }, &BuildOptions::default()).expect("build");
            bvh.validate(&scene).expect("valid before tampering");
            match &mut bvh.tree {
                BvhTree::Bvh2(t) => {
                    let leaf = t.nodes.iter_mut().find(|n| n.is_leaf()).expect("a leaf");
                    let mut b = *leaf.aabb();
                    b.max.x = b.min.x;
                    leaf.set_aabb(b);
                }
                BvhTree::CwBvh(t) => {
                    let node = &mut t.nodes[0];
                    let slot = (0..8)
                        .find(|&s| !node.is_child_empty(s) && !cw_is_inner(node, s))
                        .unwrap_or(0);
                    node.child_max_x[slot] = node.child_min_x[slot];
                }
                BvhTree::Empty => unreachable!("100 objects"),
            }
            assert!(
                bvh.validate(&scene).is_err(),
                "{kind:?}: tampering not caught"
            );
        }
    }

    /// The cheap pre-check finds a box shared by more than `BOX_GROUP_MIN` objects, and
    /// lets 10⁵ distinct boxes (and pairs of equal ones) through to the plain build.
    #[test]
    fn shared_boxes_are_found_and_distinct_ones_pass() {
        let boxes: Vec<obvhs::aabb::Aabb> = spheres(100_000, 3)
            .objects
            .iter()
            .map(|o| to_obvhs(&o.bounds()))
            .collect();
        assert!(!may_share_boxes(&boxes));
        let mut pairs = boxes.clone();
        pairs.extend_from_slice(&boxes[..1000]);
        assert!(
            box_groups(&pairs).is_none(),
            "pairs of equal boxes keep the plain build"
        );
        let mut shared = boxes.clone();
        shared.extend(std::iter::repeat_n(boxes[7], BOX_GROUP_MIN));
        assert!(may_share_boxes(&shared));
        let (uniq, groups) = box_groups(&shared).expect("a group of 9");
        assert_eq!(uniq.len(), boxes.len());
        assert_eq!(
            BoxGroups::objects(&Some(groups), &7).len(),
            BOX_GROUP_MIN + 1
        );
    }

    #[test]
    fn obvhs_own_traversal_finds_the_same_hits() {
        // The obvhs trees kept in the struct stay usable by obvhs itself (the benchmark's peer).
        let scene = spheres(300, 51);
        for kind in KINDS {
            let bvh =
                Bvh::build(&scene, &BvhConfig { kind }, &BuildOptions::default()).expect("build");
            let mut rng = Pcg32::new(6, 6);
            for _ in 0..2_000 {
                let ray = random_ray(&mut rng, &scene.bounds);
                let want = closest_hit(&scene.objects, &ray).map(|h| h.object);
                let oray = obvhs::ray::Ray::new_inf(ray.origin.into(), ray.dir.into());
                let mut hit = obvhs::ray::RayHit::none();
                let isect = |indices: &[u32], id: usize| {
                    scene.objects[indices[id] as usize]
                        .intersect(&ray, f32::INFINITY)
                        .unwrap_or(f32::INFINITY)
                };
                let got = match &bvh.tree {
                    BvhTree::Bvh2(t) => t
                        .ray_traverse(oray, &mut hit, |_, id| isect(&t.primitive_indices, id))
                        .then(|| t.primitive_indices[hit.primitive_id as usize]),
                    BvhTree::CwBvh(t) => t
                        .ray_traverse(oray, &mut hit, |_, id| isect(&t.primitive_indices, id))
                        .then(|| t.primitive_indices[hit.primitive_id as usize]),
                    BvhTree::Empty => None,
                };
                assert_eq!(got, want);
            }
        }
    }
}
