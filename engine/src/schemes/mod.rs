//! The four acceleration schemes behind one interface (build, trace, leaves, validate),
//! one file each, plus brute force as the ground truth.

pub mod brute;
pub mod bvh;
pub mod grid;
pub mod kdtree;
pub mod octree;

use crate::geom::{Aabb, Ray};
use crate::object::Object;
use crate::scene::Scene;
use crate::trace::{
    AnyHitSink, Mailbox, NoSink, TraceError, TraceOutcome, TraceRecord, TraceSink, Tracer,
};
use glam::Vec3;
use serde::{Deserialize, Serialize};

pub use bvh::{Bvh, BvhConfig, BvhKind};
pub use grid::{Grid, GridConfig, GridResolution};
pub use kdtree::{KdConfig, KdSplit, KdTree};
pub use octree::{Octree, OctreeConfig};

/// How objects are assigned to cells.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Inclusion {
    /// The object's bounding box overlaps the (closed) cell: the paper's and Havran's rule.
    #[default]
    BBox,
    /// The object itself overlaps the cell (sphere–box distance, triangle SAT, polygon).
    Exact,
}

impl Inclusion {
    /// True when object `o` (with bounding box `ob`) belongs to `cell`.
    #[inline]
    pub fn includes(self, o: &Object, ob: &Aabb, cell: &Aabb) -> bool {
        ob.overlaps(cell) && (self == Inclusion::BBox || o.overlaps_box_exact(cell))
    }
}

/// One leaf cell as the schemes list them (`cells.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeafCell {
    /// The cell's box.
    pub bounds: Aabb,
    /// Depth in the tree (0 for grid cells).
    pub depth: u32,
    /// Object ids referenced by the leaf.
    pub objects: LeafObjects,
}

/// A piece of a subdivision's wireframe ([`Scheme::wireframe`]): a box with no extent
/// along one axis, whose outline is drawn (a split rectangle), or along two, drawn as
/// the segment from `bounds.min` to `bounds.max`. A split of a node with no width along
/// another axis gives a rectangle that is a segment, or a point, which draws nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WirePiece {
    /// The rectangle or segment.
    pub bounds: Aabb,
    /// The depth of the leaves the cut that made it created (1 for the root's
    /// split; 0 for the root box's own edges and a grid's lines).
    pub depth: u32,
}

impl WirePiece {
    /// The segment from `a` to `b`, which differ along one axis only.
    fn segment(a: Vec3, b: Vec3, depth: u32) -> Self {
        Self {
            bounds: Aabb::new(a, b),
            depth,
        }
    }

    /// The 12 edges of box `b`, as segments at depth 0.
    fn box_edges(b: &Aabb) -> impl Iterator<Item = WirePiece> + '_ {
        (0..3).flat_map(move |axis| {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            (0..4).map(move |k| {
                let mut a = b.min;
                a[u] = if k & 1 == 0 { b.min[u] } else { b.max[u] };
                a[v] = if k & 2 == 0 { b.min[v] } else { b.max[v] };
                let mut e = a;
                e[axis] = b.max[axis];
                WirePiece::segment(a, e, 0)
            })
        })
    }
}

/// A leaf's object ids: a range of one array that all the leaves of a listing share, so
/// that listing 10⁵ leaves makes one allocation rather than one per leaf (the app lists
/// them after every rebuild). Dereferences to `[u32]`; serialises as a list.
#[derive(Clone, Default)]
pub struct LeafObjects {
    all: std::sync::Arc<[u32]>,
    start: u32,
    end: u32,
}

impl LeafObjects {
    /// The ids `all[range]` (whose length fits in a u32, as every structure's
    /// reference count does).
    pub fn new(all: &std::sync::Arc<[u32]>, range: std::ops::Range<usize>) -> Self {
        debug_assert!(range.start <= range.end && range.end <= all.len());
        debug_assert!(all.len() <= u32::MAX as usize);
        Self {
            all: all.clone(),
            start: range.start as u32,
            end: range.end as u32,
        }
    }
}

impl From<Vec<u32>> for LeafObjects {
    /// Ids of their own; a list longer than u32::MAX keeps its first u32::MAX.
    fn from(v: Vec<u32>) -> Self {
        let end = v.len().min(u32::MAX as usize) as u32;
        Self {
            all: v.into(),
            start: 0,
            end,
        }
    }
}

impl std::ops::Deref for LeafObjects {
    type Target = [u32];
    fn deref(&self) -> &[u32] {
        &self.all[self.start as usize..self.end as usize]
    }
}

impl PartialEq for LeafObjects {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl std::fmt::Debug for LeafObjects {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl Serialize for LeafObjects {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        (**self).serialize(s)
    }
}

impl<'de> Deserialize<'de> for LeafObjects {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Vec::<u32>::deserialize(d).map(Self::from)
    }
}

/// Structure counters (Havran's names in brackets).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StructureStats {
    /// Interior nodes (N_IN).
    pub interior: u64,
    /// Leaves (N_V).
    pub leaves: u64,
    /// Empty leaves (N_EV).
    pub empty_leaves: u64,
    /// Object references in leaves (N_OIV).
    pub references: u64,
    /// Maximum leaf depth (root = 0).
    pub max_depth: u32,
    /// Bytes used by the structure (nodes, cells and reference lists).
    pub bytes: u64,
    /// Build time in seconds.
    pub build_secs: f64,
    /// Grid resolution, for grids.
    pub resolution: Option<[u32; 3]>,
}

/// The interface every scheme offers.
pub trait Scheme {
    /// Traverses the structure front to back for `tracer.ray`, calling the tracer's
    /// `enter_inner`, `visit_leaf` and `test_objects` for everything it does.
    fn trace<S: TraceSink>(&self, tracer: &mut Tracer<'_, S>) -> Result<(), TraceError>;
    /// Every leaf, empty ones included, in the numbering `TraceEvent::Leaf` uses.
    fn leaves(&self) -> Vec<LeafCell>;
    /// The union of every leaf's edges as split rectangles and segments, for a
    /// subdivision whose leaves tile the root box: a kd-tree's split planes, an
    /// octree's or a grid's lines, each far fewer to draw than 12 edges per leaf, and
    /// the same points. `None` for a BVH, whose boxes overlap.
    fn wireframe(&self) -> Option<Vec<WirePiece>> {
        None
    }
    /// Structure counters.
    fn stats(&self) -> StructureStats;
    /// Checks the structure's own invariants (not the leaf–object assignment, which
    /// [`validate_leaves`] checks for all schemes alike).
    fn validate(&self, scene: &Scene) -> Result<(), Invalid>;
}

/// A broken invariant of a built structure, found by [`Accel::validate`]: what a
/// correct build never produces, named with the indices that show it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Invalid {
    /// The structure was built over another number of objects than the scene has.
    #[error("the structure was built over {built} objects, the scene has {scene}")]
    OtherScene {
        /// Objects at build time.
        built: usize,
        /// Objects in the scene now.
        scene: usize,
    },
    /// A leaf or cell references an object index the scene does not have.
    #[error("a leaf references object {object}, the scene has {n_objects}")]
    UnknownObject {
        /// The index referenced.
        object: u32,
        /// The scene's object count.
        n_objects: usize,
    },
    /// A BVH object is referenced by other than exactly one leaf.
    #[error("object {object} is referenced by {leaves} leaves, expected 1")]
    Referenced {
        /// The object.
        object: usize,
        /// Leaves that reference it.
        leaves: u32,
    },
    /// A leaf breaks a rule of its structure.
    #[error("leaf {leaf} {rule}")]
    Leaf {
        /// The leaf's index.
        leaf: usize,
        /// The rule it breaks.
        rule: LeafRule,
    },
    /// An index or offset table is inconsistent.
    #[error("{0}")]
    Table(TableRule),
    /// The leaves' volumes do not add up to the root box's.
    #[error("leaf volumes add to {total}, the root box has {root}")]
    Tiling {
        /// Sum of the leaf volumes.
        total: f64,
        /// The root box's volume.
        root: f64,
    },
    /// A leaf lacks objects the inclusion rule gives for its box.
    #[error("leaf {leaf} misses objects {objects:?} that overlap it")]
    MissingObjects {
        /// The leaf.
        leaf: usize,
        /// The objects it lacks.
        objects: Vec<u32>,
    },
    /// A leaf holds objects the inclusion rule does not give for its box.
    #[error("leaf {leaf} holds objects {objects:?} that do not overlap it")]
    ExtraObjects {
        /// The leaf.
        leaf: usize,
        /// The objects it should not hold.
        objects: Vec<u32>,
    },
    /// A node's child box sticks out of the box its parent gives it.
    #[error(
        "node {node} child {child} box {child_box:?} sticks out of its parent's box {parent:?}"
    )]
    Nesting {
        /// The parent node.
        node: usize,
        /// The child (a node index for BVH2, a slot for CWBVH).
        child: usize,
        /// The child's box.
        child_box: Aabb,
        /// The box it should lie in.
        parent: Aabb,
    },
    /// A node points to a node the table does not have.
    #[error("node {node} points to node {child}, out of range")]
    Dangling {
        /// The node.
        node: usize,
        /// The index it points to.
        child: usize,
    },
    /// Walking the nodes from the root visits more nodes than there are.
    #[error("the node graph has a cycle")]
    Cycle,
    /// The tree is deeper than the traversal's fixed stack allows.
    #[error("the tree is {depth} levels deep; traversal could need more than its {capacity} stack entries")]
    TooDeep {
        /// The tree's depth.
        depth: u32,
        /// The traversal stack's entries.
        capacity: usize,
    },
    /// The root box does not hold the objects' box.
    #[error("the root box {root:?} does not hold the objects' box {objects:?}")]
    RootTooSmall {
        /// The root box.
        root: Aabb,
        /// The union of the objects' boxes.
        objects: Aabb,
    },
}

/// Every reference in `refs` names one of the scene's objects.
pub(crate) fn known_objects(refs: &[u32], scene: &Scene) -> Result<(), Invalid> {
    match refs.iter().find(|&&o| o as usize >= scene.objects.len()) {
        Some(&object) => Err(Invalid::UnknownObject {
            object,
            n_objects: scene.objects.len(),
        }),
        None => Ok(()),
    }
}

/// A rule a single leaf can break (see [`Invalid::Leaf`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LeafRule {
    /// Reached twice by the walk, or its index is past the leaf count.
    #[error("is reached twice or is out of range")]
    ReachedTwice,
    /// Not reachable from the root.
    #[error("is not reachable from the root")]
    Unreachable,
    /// Deeper than the recorded maximum depth.
    #[error("has depth {depth} over the maximum {max}")]
    TooDeep {
        /// Its depth.
        depth: u32,
        /// The recorded maximum.
        max: u32,
    },
    /// Its box does not hold an object's box.
    #[error("box {leaf_box:?} does not hold object {object} box {object_box:?}")]
    DoesNotHold {
        /// The leaf's box.
        leaf_box: Aabb,
        /// The object.
        object: u32,
        /// The object's box.
        object_box: Aabb,
    },
    /// Its stored box differs from the one the traversal derives.
    #[error("has a stale box")]
    StaleBox,
    /// Met by the walk out of the leaf list's order.
    #[error("(node {node}) is out of leaf order")]
    OutOfOrder {
        /// Its node.
        node: u32,
    },
    /// Its box is inverted.
    #[error("has an inverted box")]
    InvertedBox,
    /// Its box sticks out of the root box.
    #[error("sticks out of the root box")]
    OutsideRoot,
}

/// An index or offset table that is inconsistent (see [`Invalid::Table`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TableRule {
    /// The grid's cell offset table has the wrong length.
    #[error("cell offset table has the wrong length")]
    CellOffsetsLength,
    /// The grid's cell offsets decrease somewhere.
    #[error("cell offsets are not monotone")]
    CellOffsetsNotMonotone,
    /// The octree's node count is not 1 + 8 × its interior nodes.
    #[error("node count is not 1 + 8 × interior")]
    NodeCount,
    /// A kd-tree leaf's reference range runs past the reference list.
    #[error("a leaf's reference range runs past the reference list")]
    RefsPastEnd,
    /// The kd-tree's leaf list is not in ascending node order.
    #[error("the leaf list is not in ascending node order")]
    LeafListOrder,
    /// Some nodes are not reachable from the root.
    #[error("{reachable} of {nodes} nodes are reachable from the root")]
    NodesReachable {
        /// Nodes reached from the root.
        reachable: usize,
        /// Nodes in the table.
        nodes: usize,
    },
    /// The walk reaches another number of leaves than the leaf list has.
    #[error("{reachable} leaves are reachable from the root, the leaf list has {listed}")]
    LeafCount {
        /// Leaves the walk reaches.
        reachable: usize,
        /// Leaves listed.
        listed: usize,
    },
}

/// Which scheme to build, with its parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SchemeConfig {
    /// Uniform grid.
    Grid(GridConfig),
    /// Octree.
    Octree(OctreeConfig),
    /// kd-tree.
    KdTree(KdConfig),
    /// BVH from obvhs.
    Bvh(BvhConfig),
}

impl SchemeConfig {
    /// The scheme's short name.
    pub fn name(&self) -> &'static str {
        match self {
            SchemeConfig::Grid(_) => "grid",
            SchemeConfig::Octree(_) => "octree",
            SchemeConfig::KdTree(_) => "kdtree",
            SchemeConfig::Bvh(_) => "bvh",
        }
    }
}

/// Why a structure could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// A parameter is out of range; the message names it and what was expected.
    #[error("{0}")]
    InvalidParameter(String),
    /// The structure would need more memory than allowed.
    #[error("the {scheme} would need about {needed_mib} MiB, over the limit of {limit_mib} MiB; lower the resolution or depth, or raise the limit with --memory-limit-mib")]
    TooLarge {
        /// The scheme.
        scheme: &'static str,
        /// Estimated need.
        needed_mib: u64,
        /// The limit.
        limit_mib: u64,
    },
}

/// A memory limit shared by the builders of one structure, the parallel ones included.
/// Each builder charges what it adds through a [`Meter`]; the charge that passes the
/// limit stops the build, whichever subtree it comes from, so a lopsided subtree may use
/// all the room its siblings leave.
pub(crate) struct Budget {
    used: std::sync::atomic::AtomicU64,
    limit: u64,
    scheme: &'static str,
}

impl Budget {
    /// A budget of `limit` bytes for `scheme`, of which `used` are taken.
    pub(crate) fn new(scheme: &'static str, limit: u64, used: u64) -> Self {
        Self {
            used: used.into(),
            limit,
            scheme,
        }
    }

    /// The error for a structure of `needed` bytes.
    pub(crate) fn too_large(&self, needed: u64) -> BuildError {
        BuildError::TooLarge {
            scheme: self.scheme,
            needed_mib: needed.div_ceil(1 << 20),
            limit_mib: self.limit >> 20,
        }
    }
}

/// One builder's account with a [`Budget`]: charges are added up here and passed to the
/// shared count in batches of [`Meter::BATCH`] bytes, so that parallel builders do not
/// contend for it on every node. A build may pass the limit by one batch per builder
/// before it stops; [`Meter::settle`] passes the rest at the end.
pub(crate) struct Meter<'a> {
    budget: &'a Budget,
    pending: u64,
}

impl<'a> Meter<'a> {
    const BATCH: u64 = 1 << 16;

    /// A meter on `budget`.
    pub(crate) fn new(budget: &'a Budget) -> Self {
        Self { budget, pending: 0 }
    }

    /// Charges `bytes`.
    #[inline]
    pub(crate) fn charge(&mut self, bytes: u64) -> Result<(), BuildError> {
        self.pending += bytes;
        if self.pending >= Self::BATCH {
            self.settle()?;
        }
        Ok(())
    }

    /// Passes what is pending to the shared count; errs if the total is over the limit.
    pub(crate) fn settle(&mut self) -> Result<(), BuildError> {
        use std::sync::atomic::Ordering;
        let add = std::mem::take(&mut self.pending);
        let total = self.budget.used.fetch_add(add, Ordering::Relaxed) + add;
        if total > self.budget.limit {
            return Err(self.budget.too_large(total));
        }
        Ok(())
    }
}

/// Settings that apply to every scheme's build.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildOptions {
    /// Object-to-cell inclusion rule.
    pub inclusion: Inclusion,
    /// Memory limit for the structure in bytes.
    pub memory_limit: u64,
    /// The grid's, octree's and kd-tree's root box is the scene box grown by this
    /// fraction of its extent on every side. A small margin keeps cell planes off
    /// the dyadic vertex coordinates of scenes like SPD tetra, where objects would
    /// otherwise merely touch cells; with 1e-5 the octree reproduces Havran's
    /// published tetra counts exactly.
    pub root_margin: f32,
    /// Polygons of more than three vertices are boxed as slabs this thick on each side
    /// of their plane ([`Object::slab_bounds`]) by the grid, the octree and the
    /// kd-tree, for bounding-box inclusion and their root box: the rule fitted to
    /// Havran's SPD statistics, which `spd` builds with
    /// ([`crate::spd::POLYGON_SLAB`]). 0, the default, keeps the objects' tight boxes;
    /// a negative or non-finite value is refused by [`Accel::build`]. The BVH ignores
    /// it.
    #[serde(default)]
    pub polygon_slab: f32,
}

impl BuildOptions {
    /// Object `o`'s box as the grid, the octree and the kd-tree include it
    /// ([`Self::polygon_slab`]).
    #[inline]
    pub fn object_bounds(&self, o: &Object) -> Aabb {
        o.slab_bounds(self.polygon_slab)
    }

    /// The root box for `scene` (a unit box for an empty scene).
    pub fn root_box(&self, scene: &Scene) -> Aabb {
        let b = if self.polygon_slab > 0.0 {
            scene
                .objects
                .iter()
                .fold(scene.bounds, |b, o| b.union(self.object_bounds(o)))
        } else {
            scene.bounds
        };
        let b = if b.is_empty() {
            Aabb::new(glam::Vec3::ZERO, glam::Vec3::ONE)
        } else {
            b
        };
        // An axis thinner than a thousandth of the scene (a flat or point-like scene)
        // is padded to a ten-thousandth of it on each side: rays are then never
        // clipped against a zero-thickness slab, where rounding decides, and an octree
        // can halve it several times before its planes run into f32 resolution.
        let scale = b
            .extent()
            .max_element()
            .max(b.min.abs().max(b.max.abs()).max_element());
        let scale = scale.max(1e-3);
        let e = b.extent();
        let m = glam::Vec3::from_array(std::array::from_fn(|a| {
            if e[a] < 1e-3 * scale {
                1e-4 * scale
            } else {
                e[a] * self.root_margin
            }
        }));
        Aabb::new(b.min - m, b.max + m)
    }
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            inclusion: Inclusion::BBox,
            memory_limit: default_memory_limit(),
            root_margin: 1e-5,
            polygon_slab: 0.0,
        }
    }
}

/// Half of the memory this process may still allocate ([`crate::mem::available_bytes`]:
/// the machine's, its address-space limit's and its cgroup's, whichever is least).
pub fn default_memory_limit() -> u64 {
    crate::mem::available_bytes() / 2
}

/// A built structure of any kind.
#[derive(Clone, Debug)]
pub enum Accel {
    /// Uniform grid.
    Grid(Grid),
    /// Octree.
    Octree(Octree),
    /// kd-tree.
    KdTree(KdTree),
    /// BVH.
    Bvh(Bvh),
}

macro_rules! dispatch {
    ($self:expr, $s:ident => $e:expr) => {
        match $self {
            Accel::Grid($s) => $e,
            Accel::Octree($s) => $e,
            Accel::KdTree($s) => $e,
            Accel::Bvh($s) => $e,
        }
    };
}

impl Accel {
    /// Builds the scheme over the scene, timing it.
    pub fn build(
        scene: &Scene,
        config: &SchemeConfig,
        opts: &BuildOptions,
    ) -> Result<Self, BuildError> {
        scene
            .check_range()
            .map_err(|e| BuildError::InvalidParameter(e.to_string()))?;
        if !(opts.polygon_slab.is_finite() && opts.polygon_slab >= 0.0) {
            return Err(BuildError::InvalidParameter(format!(
                "polygon slab {}: expected a finite length ≥ 0",
                opts.polygon_slab
            )));
        }
        let start = std::time::Instant::now();
        let mut accel = match config {
            SchemeConfig::Grid(c) => Accel::Grid(Grid::build(scene, c, opts)?),
            SchemeConfig::Octree(c) => Accel::Octree(Octree::build(scene, c, opts)?),
            SchemeConfig::KdTree(c) => Accel::KdTree(KdTree::build(scene, c, opts)?),
            SchemeConfig::Bvh(c) => Accel::Bvh(Bvh::build(scene, c, opts)?),
        };
        let secs = start.elapsed().as_secs_f64();
        dispatch!(&mut accel, s => s.build_secs = secs);
        Ok(accel)
    }

    /// The scheme's short name.
    pub fn name(&self) -> &'static str {
        match self {
            Accel::Grid(_) => "grid",
            Accel::Octree(_) => "octree",
            Accel::KdTree(_) => "kdtree",
            Accel::Bvh(_) => "bvh",
        }
    }

    /// Traces one ray, counting only.
    pub fn trace(
        &self,
        objects: &[Object],
        ray: &Ray,
        mailbox: Option<&mut Mailbox>,
    ) -> Result<TraceOutcome, TraceError> {
        Ok(self.trace_into(objects, ray, mailbox, NoSink)?.0)
    }

    /// Traces one ray, handing its events to `sink`; returns the outcome and the sink.
    pub fn trace_into<S: TraceSink>(
        &self,
        objects: &[Object],
        ray: &Ray,
        mailbox: Option<&mut Mailbox>,
        sink: S,
    ) -> Result<(TraceOutcome, S), TraceError> {
        let mut tracer = Tracer::new(objects, *ray, mailbox, sink);
        tracer.rebase_far(&self.root_box());
        dispatch!(self, s => s.trace(&mut tracer))?;
        Ok(tracer.finish())
    }

    /// Traces one ray for occlusion ([`TraceMode::AnyHit`](crate::trace::TraceMode::AnyHit)): stops at the first object
    /// found to meet it, as shadow rays are traced.
    pub fn trace_any(
        &self,
        objects: &[Object],
        ray: &Ray,
        mailbox: Option<&mut Mailbox>,
    ) -> Result<TraceOutcome, TraceError> {
        Ok(self.trace_into(objects, ray, mailbox, AnyHitSink)?.0)
    }

    /// Traces one ray and records every event.
    pub fn trace_recorded(
        &self,
        objects: &[Object],
        ray: &Ray,
        mailbox: Option<&mut Mailbox>,
    ) -> Result<TraceRecord, TraceError> {
        let (outcome, events) = self.trace_into(objects, ray, mailbox, Vec::new())?;
        Ok(TraceRecord {
            origin: ray.origin,
            dir: ray.dir,
            outcome,
            events,
        })
    }

    /// Every leaf.
    pub fn leaves(&self) -> Vec<LeafCell> {
        dispatch!(self, s => s.leaves())
    }

    /// The subdivision's wireframe ([`Scheme::wireframe`]); `None` for a BVH.
    pub fn wireframe(&self) -> Option<Vec<WirePiece>> {
        dispatch!(self, s => s.wireframe())
    }

    /// Structure counters.
    pub fn stats(&self) -> StructureStats {
        dispatch!(self, s => {
            let mut st = s.stats();
            st.build_secs = s.build_secs;
            st
        })
    }

    /// The scheme's own invariants, then the leaf–object assignment where the scheme
    /// partitions space (not for the BVH, whose leaves overlap by design), under the
    /// options it was built with.
    pub fn validate(&self, scene: &Scene, opts: &BuildOptions) -> Result<(), Invalid> {
        dispatch!(self, s => s.validate(scene))?;
        match self {
            Accel::Bvh(_) => Ok(()),
            _ => validate_leaves(scene, &self.leaves(), self.root_box(), opts),
        }
    }

    /// The box the space-partitioning schemes subdivide.
    pub fn root_box(&self) -> Aabb {
        match self {
            Accel::Grid(g) => g.bounds,
            Accel::Octree(o) => o.root,
            Accel::KdTree(k) => k.root,
            Accel::Bvh(b) => b.root_box(),
        }
    }
}

/// Checks that leaves tile `root` without overlap (their volumes add up and no two
/// overlap in volume), and that each leaf references exactly the objects that `opts`'
/// inclusion rule gives for its box, with the objects boxed as `opts` boxes them
/// ([`BuildOptions::object_bounds`]). Leaves of a partition must hold every object
/// they overlap.
pub fn validate_leaves(
    scene: &Scene,
    leaves: &[LeafCell],
    root: Aabb,
    opts: &BuildOptions,
) -> Result<(), Invalid> {
    let total: f64 = leaves.iter().map(|l| l.bounds.volume() as f64).sum();
    let root_v = root.volume() as f64;
    if (total - root_v).abs() > 1e-4 * root_v.max(1e-30) {
        return Err(Invalid::Tiling {
            total,
            root: root_v,
        });
    }
    for (i, l) in leaves.iter().enumerate() {
        let inside = l.bounds.intersection(root);
        if (inside.volume() as f64 - l.bounds.volume() as f64).abs() > 1e-4 * root_v {
            return Err(Invalid::Leaf {
                leaf: i,
                rule: LeafRule::OutsideRoot,
            });
        }
        let mut want: Vec<u32> = scene
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| {
                opts.inclusion
                    .includes(o, &opts.object_bounds(o), &l.bounds)
            })
            .map(|(j, _)| j as u32)
            .collect();
        let mut got = l.objects.to_vec();
        want.sort_unstable();
        got.sort_unstable();
        // The bounds-clipped box may make an object touch a cell only on a face;
        // leaves must hold at least every object that overlaps them with volume.
        let missing: Vec<u32> = want
            .iter()
            .copied()
            .filter(|o| got.binary_search(o).is_err())
            .filter(|&o| {
                let ob = opts
                    .object_bounds(&scene.objects[o as usize])
                    .intersection(l.bounds);
                ob.extent().min_element() > 0.0
            })
            .collect();
        if !missing.is_empty() {
            return Err(Invalid::MissingObjects {
                leaf: i,
                objects: missing,
            });
        }
        let extra: Vec<u32> = got
            .iter()
            .copied()
            .filter(|o| want.binary_search(o).is_err())
            .collect();
        if !extra.is_empty() {
            return Err(Invalid::ExtraObjects {
                leaf: i,
                objects: extra,
            });
        }
    }
    Ok(())
}

/// Helpers for the schemes' parallel-build tests.
#[cfg(test)]
pub(crate) mod test_util {
    use super::{BuildError, BuildOptions};

    /// A rayon pool of `n` threads.
    pub fn pool(n: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("pool")
    }

    /// Checks that `build` under a 1 MiB memory limit stops with the memory error on
    /// one thread and on four.
    pub fn assert_too_large_on_any_pool<T: Send>(
        build: impl Fn(&BuildOptions) -> Result<T, BuildError> + Sync,
    ) {
        let small = BuildOptions {
            memory_limit: 1 << 20,
            ..BuildOptions::default()
        };
        for p in [pool(1), pool(4)] {
            let r = p.install(|| build(&small));
            assert!(
                matches!(r, Err(BuildError::TooLarge { limit_mib: 1, .. })),
                "{:?}",
                r.err()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Leaves that share one id array read their own ranges, compare and serialise
    /// by content, like the plain lists they replace.
    #[test]
    fn shared_leaf_objects_read_their_own_ranges() {
        let all: std::sync::Arc<[u32]> = vec![7, 3, 9, 4, 4].into();
        let a = LeafObjects::new(&all, 0..2);
        let b = LeafObjects::new(&all, 2..5);
        let empty = LeafObjects::new(&all, 5..5);
        assert_eq!((&*a, &*b, &*empty), (&[7, 3][..], &[9, 4, 4][..], &[][..]));
        assert_eq!(b, LeafObjects::from(vec![9, 4, 4]));
        assert_ne!(a, b);
        assert_eq!(format!("{b:?}"), "[9, 4, 4]");
        let json = serde_json::to_string(&b).expect("serialise");
        assert_eq!(json, "[9,4,4]");
        let back: LeafObjects = serde_json::from_str(&json).expect("deserialise");
        assert_eq!(back, b);
        assert_eq!(LeafObjects::default().len(), 0);
    }

    /// A polygon boxed as a slab reaches the cell across its plane, in the grid, the
    /// octree and the kd-tree, and a slab on the scene's face grows the root box.
    #[test]
    fn polygon_slabs_reach_the_cells_across_their_plane() {
        use crate::object::Polygon;
        let square = |z: f32| {
            let c = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
            Object::Polygon(
                Polygon::new(c.iter().map(|&[x, y]| Vec3::new(x, y, z)).collect())
                    .expect("valid square"),
            )
        };
        // A square 0.01 below the plane z = 0.5 between two cells, and a sphere that
        // fills the unit cube and every cell: the grid's two cells, the octree's
        // eight.
        let sphere = Object::Sphere {
            center: Vec3::splat(0.5),
            radius: 0.5,
        };
        let scene = Scene::from_objects("slab", vec![square(0.49), sphere.clone()]);
        let grid = SchemeConfig::Grid(grid::GridConfig {
            resolution: grid::GridResolution::Explicit([1, 1, 2]),
        });
        let octree = SchemeConfig::Octree(octree::OctreeConfig {
            max_depth: 1,
            leaf_size: 1,
            refine_to_min: false,
            cubic_root: false,
        });
        for (slab, refs) in [(0.0, [3, 12]), (0.005, [3, 12]), (0.02, [4, 16])] {
            let opts = BuildOptions {
                polygon_slab: slab,
                root_margin: 0.0,
                ..BuildOptions::default()
            };
            for (cfg, want) in [&grid, &octree].into_iter().zip(refs) {
                let a = Accel::build(&scene, cfg, &opts).expect("build");
                a.validate(&scene, &opts).expect("valid");
                assert_eq!(a.stats().references, want, "slab {slab}: {}", a.name());
            }
            let kd = Accel::build(&scene, &SchemeConfig::KdTree(KdConfig::default()), &opts)
                .expect("kd-tree");
            kd.validate(&scene, &opts).expect("valid kd-tree");
        }
        // On the top face, the slab grows the root box above it; the sphere's box
        // stays the bottom.
        let top = Scene::from_objects("top", vec![square(1.0), sphere]);
        let opts = BuildOptions {
            polygon_slab: 0.02,
            root_margin: 0.0,
            ..BuildOptions::default()
        };
        let root = opts.root_box(&top);
        assert_eq!((root.min.z, root.max.x), (0.0, 1.0));
        assert!((root.max.z - 1.02).abs() < 1e-6, "{root:?}");
        // A slab that is no length is refused.
        for slab in [f32::NAN, f32::INFINITY, -0.01] {
            let opts = BuildOptions {
                polygon_slab: slab,
                ..BuildOptions::default()
            };
            let e = Accel::build(&top, &grid, &opts).expect_err("refused");
            assert!(e.to_string().contains("polygon slab"), "{e}");
        }
    }

    /// The axis-aligned segments a wireframe piece draws, keyed by their axis and the
    /// bits of their two fixed coordinates, as (key, start, end); points are dropped.
    fn segments(p: &WirePiece) -> Vec<((usize, u32, u32), f32, f32)> {
        let b = p.bounds;
        let flat: Vec<usize> = (0..3).filter(|&a| b.min[a] == b.max[a]).collect();
        let seg = |axis: usize, at: Vec3| {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            (
                (axis, at[u].to_bits(), at[v].to_bits()),
                b.min[axis],
                b.max[axis],
            )
        };
        match flat.len() {
            2 => {
                let axis = (0..3).find(|a| !flat.contains(a)).expect("one long axis");
                vec![seg(axis, b.min)]
            }
            1 => {
                let (u, v) = ((flat[0] + 1) % 3, (flat[0] + 2) % 3);
                let mut out = Vec::new();
                for (along, across) in [(u, v), (v, u)] {
                    for at in [b.min[across], b.max[across]] {
                        let mut p = b.min;
                        p[across] = at;
                        out.push(seg(along, p));
                    }
                }
                out
            }
            0 => panic!("a wireframe piece with volume: {b:?}"),
            _ => Vec::new(),
        }
    }

    /// Whether the union of `have` covers every segment of `want`, exactly.
    fn covers(
        have: &[((usize, u32, u32), f32, f32)],
        want: &[((usize, u32, u32), f32, f32)],
    ) -> Result<(), String> {
        let mut by_line: std::collections::HashMap<_, Vec<(f32, f32)>> = Default::default();
        for &(k, a, b) in have {
            by_line.entry(k).or_default().push((a, b));
        }
        for v in by_line.values_mut() {
            v.sort_by(|x, y| x.0.total_cmp(&y.0));
        }
        for &(k, a, b) in want {
            let mut reach = a;
            for &(s, e) in by_line.get(&k).map_or(&[][..], |v| v) {
                if s <= reach {
                    reach = reach.max(e);
                }
            }
            if reach < b {
                return Err(format!("{k:?} [{a}, {b}] covered only to {reach}"));
            }
        }
        Ok(())
    }

    /// Each subdivision's wireframe is exactly the union of its leaves' edges: every
    /// leaf edge lies on its pieces and every piece on leaf edges, no segment comes
    /// twice (some do in a kd-tree), and there are far fewer segments to draw.
    #[test]
    fn wireframes_are_the_union_of_the_leaf_edges() {
        let scene = crate::scene::poisson::generate(&crate::scene::poisson::PoissonParams {
            n: 300,
            rho: 0.05,
            radius: 1.0,
            seed: 5,
        })
        .expect("scene");
        let configs = [
            SchemeConfig::Grid(GridConfig::default()),
            SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Explicit([3, 4, 5]),
            }),
            SchemeConfig::Octree(OctreeConfig::default()),
            SchemeConfig::Octree(OctreeConfig {
                max_depth: 4,
                refine_to_min: true,
                cubic_root: true,
                ..OctreeConfig::default()
            }),
            SchemeConfig::KdTree(KdConfig::default()),
            SchemeConfig::KdTree(KdConfig {
                intersection_cost: 0.3,
                ..KdConfig::default()
            }),
            SchemeConfig::KdTree(KdConfig {
                split: KdSplit::Extrema,
                ..KdConfig::default()
            }),
        ];
        for cfg in configs {
            let accel = Accel::build(&scene, &cfg, &BuildOptions::default()).expect("build");
            let leaves = accel.leaves();
            let wire = accel.wireframe().expect("a subdivision");
            let edges: Vec<_> = leaves
                .iter()
                .flat_map(|l| WirePiece::box_edges(&l.bounds).collect::<Vec<_>>())
                .flat_map(|p| segments(&p))
                .collect();
            let lines: Vec<_> = wire.iter().flat_map(segments).collect();
            let name = format!("{cfg:?}");
            // Each line once: no two pieces draw the same segment, but for kd-tree
            // siblings split at the same plane, whose rectangles share an edge (under
            // 2% of the segments with SAH splits, 7% with extrema splits here).
            let mut keys: Vec<_> = lines
                .iter()
                .map(|&(k, a, b)| (k, a.to_bits(), b.to_bits()))
                .collect();
            keys.sort_unstable();
            let n = keys.len();
            keys.dedup();
            let repeated = n - keys.len();
            match cfg {
                SchemeConfig::KdTree(_) => assert!(repeated * 10 < n, "{name}: {repeated} of {n}"),
                _ => assert_eq!(repeated, 0, "{name}: {repeated} repeated segments"),
            }
            covers(&lines, &edges).unwrap_or_else(|e| panic!("{name}: leaf edge missed: {e}"));
            covers(&edges, &lines).unwrap_or_else(|e| panic!("{name}: stray line: {e}"));
            assert!(leaves.len() > 20, "{name}: {} leaves", leaves.len());
            assert!(
                2 * lines.len() < edges.len(),
                "{name}: {} lines for {} edges",
                lines.len(),
                edges.len()
            );
        }
        let bvh = Accel::build(
            &scene,
            &SchemeConfig::Bvh(BvhConfig::default()),
            &Default::default(),
        );
        assert!(bvh.expect("bvh").wireframe().is_none());
    }
}
