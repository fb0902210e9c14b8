//! kd-tree: an O(N log N) SAH builder with an empty-space bonus (binned on large nodes,
//! the exact event sweep of Wald & Havran 2006 on small ones), an "extrema" builder that cuts empty space off at the objects' extrema (the paper's
//! §4.3), 8-byte nodes as in pbrt, and a stack-based front-to-back traversal.

use super::{
    known_objects, Budget, BuildError, BuildOptions, Inclusion, Invalid, LeafCell, LeafObjects,
    LeafRule, Meter, Scheme, StructureStats, TableRule, WirePiece,
};
use crate::geom::Aabb;
use crate::mem::prefetch;
use crate::object::Object;
use crate::scene::Scene;
use crate::trace::{PackedSpheres, TraceError, TraceSink, Tracer};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The deepest kd-tree accepted; also the traversal stack's size bound.
pub const MAX_KD_DEPTH: u32 = 60;

/// How split planes are chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum KdSplit {
    /// Surface area heuristic with an empty-space bonus.
    #[default]
    Sah,
    /// Cut off empty space at the objects' extrema first, then split at the object
    /// extremum nearest the spatial median (the paper's §4.3 construction).
    Extrema,
}

/// kd-tree parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct KdConfig {
    /// Maximum depth; `None` picks 8 + 1.3·log2(N) (pbrt's rule) for SAH splits and
    /// 8 + 3·log2(N) for extrema splits (at most [`MAX_KD_DEPTH`]).
    pub max_depth: Option<u32>,
    /// Nodes with at most this many objects become leaves without a split search.
    pub leaf_size: u32,
    /// SAH cost of one traversal step.
    pub traversal_cost: f32,
    /// SAH cost of one ray–object test.
    pub intersection_cost: f32,
    /// Fraction of the intersection cost saved when one child is empty (0..1).
    /// Large bonuses under a tight depth limit spend the depth on cutting off thin
    /// slabs of empty space high in the tree; raise `max_depth` with them.
    pub empty_bonus: f32,
    /// Split strategy.
    pub split: KdSplit,
}

impl Default for KdConfig {
    fn default() -> Self {
        Self {
            max_depth: None,
            leaf_size: 0,
            traversal_cost: 1.0,
            intersection_cost: 1.5,
            empty_bonus: 0.2,
            split: KdSplit::Sah,
        }
    }
}

/// An 8-byte node. Interior: `a` holds the split position's bits, `b` holds
/// `above_child << 2 | axis`. Leaf: `a` is the first reference in `refs` and `b` is
/// `count << 2 | 3`, so a leaf's objects are found without a second lookup.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct KdNode {
    a: u32,
    b: u32,
}

impl KdNode {
    #[inline]
    fn is_leaf(self) -> bool {
        self.b & 3 == 3
    }
    #[inline]
    fn axis(self) -> usize {
        (self.b & 3) as usize
    }
    #[inline]
    fn split(self) -> f32 {
        f32::from_bits(self.a)
    }
    #[inline]
    fn above(self) -> u32 {
        self.b >> 2
    }
    /// A leaf's range in `refs`.
    #[inline]
    fn refs(self) -> std::ops::Range<usize> {
        let s = self.a as usize;
        s..s + (self.b >> 2) as usize
    }
}

/// A kd-tree.
#[derive(Clone, Debug)]
pub struct KdTree {
    /// The root box (the scene box).
    pub root: Aabb,
    nodes: Vec<KdNode>,
    /// Node index of each leaf, ascending: leaf `l` is the `l`-th leaf in depth-first
    /// order. Only recording traces and the leaf listing look it up.
    leaf_nodes: Vec<u32>,
    refs: Vec<u32>,
    packed: PackedSpheres,
    max_depth: u32,
    /// Build time, set by [`super::Accel::build`].
    pub build_secs: f64,
}

/// Bytes of a kd-tree: 8 per node, 4 per leaf (its node index), 4 per reference plus
/// 16 for its packed sphere when the leaves are packed. The builder's memory limit and
/// the stats count the same.
fn structure_bytes(nodes: usize, leaves: usize, refs: usize, packed: bool) -> u64 {
    let per_ref = if packed { 20 } else { 4 };
    (nodes * 8 + leaves * 4 + refs * per_ref) as u64
}

/// An object's bounding box clipped to the node being split, as the builder carries it.
#[derive(Clone, Copy, Debug)]
struct Item {
    lo: Vec3,
    hi: Vec3,
    id: u32,
}

/// Nodes with more objects than this choose a SAH split from [`BINS`] binned counts
/// on their longest axis (one pass over the objects, as in Wald 2007's binned BVH
/// builds); smaller nodes sweep their exact sorted event lists on all three axes
/// (Wald & Havran 2006), so the leaves get the exact SAH planes. Measured on 10^6
/// Poisson spheres: 1.3 s against 9.4 s for exact events at every node, with n_i
/// and n_s within 1% (docs/PERFORMANCE.md).
const EXACT_MAX: usize = 16;
/// Nodes with at least this many objects build their two children in parallel (on
/// rayon's pool, when it has more than one thread).
const PARALLEL_MIN: usize = 8192;
/// Bins on the longest axis for the binned SAH.
const BINS: usize = 32;

// Event kinds, in their order at equal positions: End < Planar < Start.
const END: u64 = 0;
const PLANAR: u64 = 1;
const START: u64 = 2;

/// An event as one sortable integer: the position's bits in total order, then the kind.
#[inline]
fn ev_key(pos: f32, kind: u64) -> u64 {
    let b = pos.to_bits();
    let s = if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    };
    (u64::from(s) << 2) | kind
}

/// The position of an event key.
#[inline]
fn ev_pos(k: u64) -> f32 {
    let s = (k >> 2) as u32;
    f32::from_bits(if s & 0x8000_0000 != 0 {
        s & 0x7fff_ffff
    } else {
        !s
    })
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
    Both,
}

#[derive(Clone, Copy)]
struct Split {
    axis: usize,
    pos: f32,
    planar_left: bool,
}

impl Split {
    /// Which side of the plane an object clipped to `it` goes to: an object that
    /// ends on the plane goes left, one that starts on it goes right, and one lying
    /// in it goes to the side the SAH chose.
    #[inline]
    fn side(self, it: &Item) -> Side {
        let (lo, hi) = (it.lo[self.axis], it.hi[self.axis]);
        if lo == hi {
            if lo < self.pos || (lo == self.pos && self.planar_left) {
                Side::Left
            } else {
                Side::Right
            }
        } else if hi <= self.pos {
            Side::Left
        } else if lo >= self.pos {
            Side::Right
        } else {
            Side::Both
        }
    }
}

/// The children's surface areas for planes across one axis of a node's box: each is
/// linear in the plane's position, `2·(e1·e2 + l·(e1 + e2))` for a child of length `l`.
struct AxisArea {
    lo: f32,
    hi: f32,
    cap: f32,
    side: f32,
    inv_sa: f32,
}

impl AxisArea {
    fn new(nb: &Aabb, axis: usize, sa: f32) -> Self {
        let e = nb.extent();
        let (e1, e2) = (e[(axis + 1) % 3], e[(axis + 2) % 3]);
        Self {
            lo: nb.min[axis],
            hi: nb.max[axis],
            cap: 2.0 * e1 * e2,
            side: 2.0 * (e1 + e2),
            inv_sa: 1.0 / sa,
        }
    }

    /// The left and right children's surface areas over the node's.
    #[inline]
    fn ratios(&self, p: f32) -> (f32, f32) {
        (
            (self.cap + (p - self.lo) * self.side) * self.inv_sa,
            (self.cap + (self.hi - p) * self.side) * self.inv_sa,
        )
    }
}

/// Box starts and ends counted into [`BINS`] bins on one axis of a node: at candidate
/// plane `planes[j]` (0 < j < BINS), the objects left of it are those counted in
/// `starts[..j]` and those right of it all but the ones in `ends[..j]`.
struct Bins {
    planes: [f32; BINS],
    starts: [u32; BINS],
    ends: [u32; BINS],
}

impl Bins {
    fn count(nb: &Aabb, axis: usize, items: &[Item]) -> Self {
        let (lo, ext) = (nb.min[axis], nb.extent()[axis]);
        let k = BINS as f32 / ext;
        // Computed once; `sah_binned` splits at exactly these values.
        let planes: [f32; BINS] = std::array::from_fn(|j| lo + ext * (j as f32 / BINS as f32));
        // The bin b with planes[b] <= x < planes[b + 1] (`upper`: planes[b] < x <=
        // planes[b + 1]), settled against the exact planes, so that the counts at every
        // candidate agree with how `Split::side` will send the objects: a box that
        // starts on a plane goes right, one that ends on it or lies in it goes left.
        let bin = |x: f32, upper: bool| -> usize {
            // `as` saturates: below the box is bin 0.
            let mut b = (((x - lo) * k) as usize).min(BINS - 1);
            let below = |b: usize| if upper { x <= planes[b] } else { x < planes[b] };
            while b > 0 && below(b) {
                b -= 1;
            }
            while b + 1 < BINS && !below(b + 1) {
                b += 1;
            }
            b
        };
        let mut starts = [0u32; BINS];
        let mut ends = [0u32; BINS];
        for it in items {
            let (a, z) = (it.lo[axis], it.hi[axis]);
            // A planar object at a plane goes left (`planar_left`), like an end.
            starts[bin(a, a == z)] += 1;
            ends[bin(z, true)] += 1;
        }
        Self {
            planes,
            starts,
            ends,
        }
    }
}

struct Builder<'a> {
    objects: &'a [Object],
    cfg: KdConfig,
    max_depth: u32,
    inclusion: Inclusion,
    /// The memory limit, shared with the builders of other subtrees.
    meter: Meter<'a>,
    /// The items of every node still to be built, as a stack: a node's items are
    /// `buf[s..]`, and building it leaves `buf` truncated to `s`.
    buf: Vec<Item>,
    /// Scratch for the right child's items during a split.
    right: Vec<Item>,
    /// Whether the leaves' spheres will be packed (counted in the memory limit).
    pack: bool,
    tree: KdTree,
}

impl<'a> Builder<'a> {
    /// The memory limit's error, at what the tree holds so far.
    fn too_large(&self) -> BuildError {
        let t = &self.tree;
        let bytes = structure_bytes(t.nodes.len(), t.leaf_nodes.len(), t.refs.len(), self.pack);
        self.meter.budget.too_large(bytes)
    }

    /// Adds an unbuilt node, charged to the memory limit; returns its index.
    fn push_node(&mut self) -> Result<usize, BuildError> {
        let i = self.tree.nodes.len();
        if i >= 1 << 30 {
            return Err(self.too_large());
        }
        self.meter.charge(8)?;
        self.tree.nodes.push(KdNode { a: 0, b: 3 });
        Ok(i)
    }

    fn make_leaf(&mut self, node: usize, s: usize, depth: u32) -> Result<(), BuildError> {
        let start = self.tree.refs.len();
        let count = self.buf.len() - s;
        if count >= 1 << 30 || start + count > u32::MAX as usize {
            return Err(self.too_large());
        }
        self.meter.charge(structure_bytes(0, 1, count, self.pack))?;
        self.tree.refs.extend(self.buf[s..].iter().map(|it| it.id));
        self.buf.truncate(s);
        self.tree.nodes[node] = KdNode {
            a: start as u32,
            b: ((count as u32) << 2) | 3,
        };
        self.tree.leaf_nodes.push(node as u32);
        self.tree.max_depth = self.tree.max_depth.max(depth);
        Ok(())
    }

    /// The SAH cost of a split with `l` objects below and `r` above, where `pl` and
    /// `pr` are the children's surface-area ratios. The bonus discounts the
    /// intersection term only (as pbrt does), so cutting off a sliver of empty space
    /// is never free.
    #[inline]
    fn cost(&self, pl: f32, pr: f32, l: usize, r: usize) -> f32 {
        let lambda = if l == 0 || r == 0 {
            1.0 - self.cfg.empty_bonus
        } else {
            1.0
        };
        self.cfg.traversal_cost
            + lambda * self.cfg.intersection_cost * (pl * l as f32 + pr * r as f32)
    }

    /// The exact SAH: a sweep over each axis's sorted events (Wald & Havran 2006, §4.2),
    /// for nodes of at most [`EXACT_MAX`] objects, whose events fit on the stack.
    fn sah_exact(&self, nb: &Aabb, s: usize) -> Option<(Split, f32)> {
        let sa = nb.surface_area();
        if sa.is_nan() || sa <= 0.0 {
            return None;
        }
        let items = &self.buf[s..];
        let n = items.len();
        debug_assert!(n <= EXACT_MAX);
        let mut buf = [0u64; 2 * EXACT_MAX];
        let mut best: Option<(Split, f32)> = None;
        for axis in 0..3 {
            if nb.max[axis] <= nb.min[axis] {
                continue;
            }
            let (lo, hi) = (nb.min[axis], nb.max[axis]);
            // Events on the node's faces are no candidates, and objects clipped to the
            // node have many: those on the lower face are counted as the sweep would
            // count them before its first candidate, those on the upper face would be
            // counted after its last, so neither is sorted.
            let (mut nl, mut nr) = (0usize, n);
            let mut m = 0;
            let mut event = |p: f32, kind: u64| {
                if p <= lo {
                    nl += usize::from(kind != END);
                    nr -= usize::from(kind != START);
                } else if p < hi || p.is_nan() {
                    buf[m] = ev_key(p, kind);
                    m += 1;
                }
            };
            // -0 and +0 are one position (`+ 0.0` turns -0 into +0).
            for it in items {
                let (a, z) = (it.lo[axis] + 0.0, it.hi[axis] + 0.0);
                if a == z {
                    event(a, PLANAR);
                } else {
                    event(a, START);
                    event(z, END);
                }
            }
            let keys = &mut buf[..m];
            keys.sort_unstable();
            let area = AxisArea::new(nb, axis, sa);
            let mut i = 0;
            while i < m {
                let at = keys[i] >> 2;
                // The events at this position, counted by kind without a store.
                let (mut pe, mut pp, mut ps) = (0usize, 0usize, 0usize);
                loop {
                    let kind = keys[i] & 3;
                    pe += usize::from(kind == END);
                    pp += usize::from(kind == PLANAR);
                    ps += usize::from(kind == START);
                    i += 1;
                    if i == m || keys[i] >> 2 != at {
                        break;
                    }
                }
                let p = ev_pos(at << 2);
                nr -= pp + pe;
                if p > lo && p < hi {
                    let (pl, pr) = area.ratios(p);
                    let cl = self.cost(pl, pr, nl + pp, nr);
                    // Planar objects go to the cheaper side; without any, both are one.
                    let cr = if pp == 0 {
                        cl
                    } else {
                        self.cost(pl, pr, nl, nr + pp)
                    };
                    let (c, planar_left) = if cl <= cr { (cl, true) } else { (cr, false) };
                    if best.as_ref().is_none_or(|b| c < b.1) {
                        best = Some((
                            Split {
                                axis,
                                pos: p,
                                planar_left,
                            },
                            c,
                        ));
                    }
                }
                nl += ps + pp;
            }
        }
        best
    }

    /// The binned SAH: counts of box starts and ends in [`BINS`] equal bins per axis,
    /// from one pass over the objects, and the cost at each bin boundary.
    fn sah_binned(&self, nb: &Aabb, s: usize, axis: usize) -> Option<(Split, f32)> {
        let sa = nb.surface_area();
        if sa.is_nan() || sa <= 0.0 {
            return None;
        }
        let items = &self.buf[s..];
        if nb.max[axis] <= nb.min[axis] {
            return None;
        }
        let Bins {
            planes,
            starts,
            ends,
        } = Bins::count(nb, axis, items);
        let mut best: Option<(Split, f32)> = None;
        let area = AxisArea::new(nb, axis, sa);
        let (mut nl, mut nr) = (0usize, items.len());
        for j in 1..BINS {
            nl += starts[j - 1] as usize;
            nr -= ends[j - 1] as usize;
            let p = planes[j];
            if !(p > nb.min[axis] && p < nb.max[axis]) {
                continue;
            }
            let (pl, pr) = area.ratios(p);
            let c = self.cost(pl, pr, nl, nr);
            if best.as_ref().is_none_or(|b| c < b.1) {
                best = Some((
                    Split {
                        axis,
                        pos: p,
                        planar_left: true,
                    },
                    c,
                ));
            }
        }
        best
    }

    /// The §4.3 rule: cut the largest empty slab off, else split at the extremum
    /// nearest the spatial median of the longest axis.
    fn extrema(&self, nb: &Aabb, s: usize) -> Option<Split> {
        let items = &self.buf[s..];
        let ext = nb.extent();
        let mut best: Option<(f32, Split)> = None;
        for axis in 0..3 {
            if ext[axis] <= 0.0 || items.is_empty() {
                continue;
            }
            let lo = items
                .iter()
                .map(|it| it.lo[axis])
                .fold(f32::INFINITY, f32::min);
            let hi = items
                .iter()
                .map(|it| it.hi[axis])
                .fold(f32::NEG_INFINITY, f32::max);
            for (gap, pos, planar_left) in [
                (lo - nb.min[axis], lo, false),
                (nb.max[axis] - hi, hi, true),
            ] {
                let rel = gap / ext[axis];
                if rel > 1e-6
                    && pos > nb.min[axis]
                    && pos < nb.max[axis]
                    && best.as_ref().is_none_or(|b| rel > b.0)
                {
                    best = Some((
                        rel,
                        Split {
                            axis,
                            pos,
                            planar_left,
                        },
                    ));
                }
            }
        }
        if let Some((_, s)) = best {
            return Some(s);
        }
        if items.len() <= (self.cfg.leaf_size as usize).max(1) {
            return None;
        }
        let axis = ext.max_position();
        let median = nb.center()[axis];
        // The extremum nearest the median; the lower one on a tie.
        items
            .iter()
            .flat_map(|it| [it.lo[axis], it.hi[axis]])
            .filter(|&p| p > nb.min[axis] && p < nb.max[axis])
            .min_by(|x, y| {
                (x - median)
                    .abs()
                    .total_cmp(&(y - median).abs())
                    .then(x.total_cmp(y))
            })
            .map(|pos| Split {
                axis,
                pos,
                planar_left: true,
            })
    }

    /// Splits the items of `buf[s..e]`: the left child's are pushed onto `buf`, the
    /// right child's onto `right`. Straddling objects are clipped to each child; with
    /// exact inclusion an object that misses a child's box is dropped from it.
    fn partition(&mut self, s: usize, e: usize, split: Split, lb: &Aabb, rb: &Aabb) {
        let exact = self.inclusion == Inclusion::Exact;
        for i in s..e {
            let it = self.buf[i];
            match split.side(&it) {
                Side::Left => self.buf.push(it),
                Side::Right => self.right.push(it),
                Side::Both => {
                    let o = &self.objects[it.id as usize];
                    if !exact || o.overlaps_box_exact(lb) {
                        self.buf.push(Item {
                            lo: it.lo,
                            hi: it.hi.min(lb.max),
                            id: it.id,
                        });
                    }
                    if !exact || o.overlaps_box_exact(rb) {
                        self.right.push(Item {
                            lo: it.lo.max(rb.min),
                            hi: it.hi,
                            id: it.id,
                        });
                    }
                }
            }
        }
    }

    /// A builder for a subtree over `items`, with this one's settings and memory limit.
    fn child(&self, items: Vec<Item>) -> Self {
        Builder {
            objects: self.objects,
            cfg: self.cfg,
            max_depth: self.max_depth,
            inclusion: self.inclusion,
            meter: Meter::new(self.meter.budget),
            buf: items,
            right: Vec::new(),
            pack: self.pack,
            tree: KdTree::empty(self.tree.root),
        }
    }

    /// Builds the whole tree over box `nb` from `buf`, its root at depth `depth`.
    fn run(mut self, nb: Aabb, depth: u32) -> Result<KdTree, BuildError> {
        self.push_node()?;
        self.build(0, nb, 0, depth)?;
        self.meter.settle()?;
        Ok(self.tree)
    }

    /// Appends a subtree built by [`Self::child`] after the nodes so far, shifting its
    /// node and reference indices; returns the index of its root.
    fn append(&mut self, sub: KdTree) -> Result<usize, BuildError> {
        let t = &self.tree;
        let base = t.nodes.len();
        let refs_base = t.refs.len();
        let (nodes, refs) = (base + sub.nodes.len(), refs_base + sub.refs.len());
        // The sequential build's checks: node indices below 2^30 and reference starts
        // in u32 (the subtree's bytes are charged already).
        if nodes > 1 << 30 || refs > u32::MAX as usize {
            return Err(self.too_large());
        }
        let t = &mut self.tree;
        t.nodes.extend(sub.nodes.iter().map(|&n| {
            if n.is_leaf() {
                KdNode {
                    a: n.a + refs_base as u32,
                    b: n.b,
                }
            } else {
                KdNode {
                    a: n.a,
                    b: ((n.above() + base as u32) << 2) | n.axis() as u32,
                }
            }
        }));
        t.leaf_nodes
            .extend(sub.leaf_nodes.iter().map(|&l| l + base as u32));
        t.refs.extend_from_slice(&sub.refs);
        t.max_depth = t.max_depth.max(sub.max_depth);
        Ok(base)
    }

    /// Builds node `node` over box `nb` from the items `buf[s..]`.
    fn build(&mut self, node: usize, nb: Aabb, s: usize, depth: u32) -> Result<(), BuildError> {
        let e = self.buf.len();
        let n = e - s;
        if n == 0 || n <= self.cfg.leaf_size as usize || depth >= self.max_depth {
            return self.make_leaf(node, s, depth);
        }
        let split = match self.cfg.split {
            KdSplit::Sah => {
                let leaf_cost = self.cfg.intersection_cost * n as f32;
                let found = if n > EXACT_MAX {
                    // The longest axis first: large nodes are split across it almost
                    // always, at a third of the cost of binning all three. When it has
                    // no split worth making (objects that all span it, such as long
                    // thin triangles or walls), the other two axes are binned too.
                    let long = nb.extent().max_position();
                    let mut best = self.sah_binned(&nb, s, long);
                    if best.as_ref().is_none_or(|b| b.1 >= leaf_cost) {
                        for axis in (0..3).filter(|&a| a != long) {
                            let other = self.sah_binned(&nb, s, axis);
                            if let Some(o) = other {
                                if best.as_ref().is_none_or(|b| o.1 < b.1) {
                                    best = Some(o);
                                }
                            }
                        }
                    }
                    best
                } else {
                    self.sah_exact(&nb, s)
                };
                match found {
                    Some((sp, c)) if c < leaf_cost => Some(sp),
                    _ => None,
                }
            }
            KdSplit::Extrema => self.extrema(&nb, s),
        };
        let Some(split) = split else {
            return self.make_leaf(node, s, depth);
        };
        let (axis, pos) = (split.axis, split.pos);
        let mut lb = nb;
        lb.max[axis] = pos;
        let mut rb = nb;
        rb.min[axis] = pos;
        self.right.clear();
        self.partition(s, e, split, &lb, &rb);
        let nl = self.buf.len() - e;
        let nr = self.right.len();
        if nl == n && nr == n {
            // No object separated: splitting further cannot help.
            self.buf.truncate(e);
            return self.make_leaf(node, s, depth);
        }
        if n >= PARALLEL_MIN && rayon::current_num_threads() > 1 {
            // Both children at once, each by a builder of its own on the shared
            // memory limit, then stitched in the sequential order: the tree is the
            // same bit for bit.
            let left = self.child(self.buf[e..].to_vec());
            let right_items = std::mem::take(&mut self.right);
            let right = self.child(right_items);
            self.buf.truncate(s);
            let (lt, rt) = rayon::join(|| left.run(lb, depth + 1), || right.run(rb, depth + 1));
            let below = self.append(lt?)?;
            let above = self.append(rt?)?;
            debug_assert_eq!(below, node + 1);
            self.tree.nodes[node] = KdNode {
                a: pos.to_bits(),
                b: ((above as u32) << 2) | axis as u32,
            };
            return Ok(());
        }
        // The right items go over the node's own (there are at most as many), and the
        // left ones on top of them, where the left child (built first) finds them.
        self.buf.copy_within(e..e + nl, s + nr);
        self.buf[s..s + nr].copy_from_slice(&self.right);
        self.buf.truncate(s + nr + nl);
        let below = self.push_node()?;
        self.build(below, lb, s + nr, depth + 1)?;
        let above = self.push_node()?;
        self.tree.nodes[node] = KdNode {
            a: pos.to_bits(),
            b: ((above as u32) << 2) | axis as u32,
        };
        self.build(above, rb, s, depth + 1)
    }
}

impl KdTree {
    /// Builds the tree over the scene box.
    pub fn build(scene: &Scene, c: &KdConfig, opts: &BuildOptions) -> Result<Self, BuildError> {
        let n = scene.objects.len();
        let max_depth = c
            .max_depth
            .unwrap_or_else(|| {
                // Extrema splits spend up to six levels per object cutting off empty
                // space, on top of the log2 N levels that separate objects.
                let per_level = if c.split == KdSplit::Extrema {
                    3.0
                } else {
                    1.3
                };
                (8.0 + per_level * (n.max(1) as f64).log2()).round() as u32
            })
            .min(MAX_KD_DEPTH);
        if let Some(d) = c.max_depth {
            if d > MAX_KD_DEPTH {
                return Err(BuildError::InvalidParameter(format!(
                    "kd-tree max depth {d}: expected 0..={MAX_KD_DEPTH}"
                )));
            }
        }
        for (name, v, ok) in [
            ("traversal cost", c.traversal_cost, c.traversal_cost >= 0.0),
            (
                "intersection cost",
                c.intersection_cost,
                c.intersection_cost > 0.0,
            ),
            (
                "empty bonus",
                c.empty_bonus,
                (0.0..1.0).contains(&c.empty_bonus),
            ),
        ] {
            if !(v.is_finite() && ok) {
                return Err(BuildError::InvalidParameter(format!(
                    "kd-tree {name} = {v}: expected a finite number{}",
                    if name == "empty bonus" {
                        " in [0, 1)"
                    } else {
                        " > 0"
                    }
                )));
            }
        }
        let root = opts.root_box(scene);
        // Generous capacities: untouched pages cost nothing, while growing by
        // reallocation copies and faults in fresh pages at every doubling.
        let mut buf = Vec::with_capacity(4 * n);
        for (i, o) in scene.objects.iter().enumerate() {
            let b = o.bounds();
            if opts.inclusion.includes(o, &b, &root) {
                let b = b.intersection(root);
                buf.push(Item {
                    lo: b.min,
                    hi: b.max,
                    id: i as u32,
                });
            }
        }
        let budget = Budget::new("kd-tree", opts.memory_limit, 0);
        let b = Builder {
            objects: &scene.objects,
            cfg: *c,
            max_depth,
            inclusion: opts.inclusion,
            meter: Meter::new(&budget),
            buf,
            right: Vec::new(),
            pack: PackedSpheres::all_spheres(&scene.objects),
            tree: KdTree {
                nodes: Vec::with_capacity(6 * n + 1),
                leaf_nodes: Vec::with_capacity(3 * n),
                refs: Vec::with_capacity(4 * n),
                ..KdTree::empty(root)
            },
        };
        let mut t = b.run(root, 0)?;
        t.nodes.shrink_to_fit();
        t.refs.shrink_to_fit();
        t.leaf_nodes.shrink_to_fit();
        t.packed = PackedSpheres::new(&scene.objects, &t.refs);
        Ok(t)
    }

    /// A tree with no nodes yet, over `root`.
    fn empty(root: Aabb) -> Self {
        KdTree {
            root,
            nodes: Vec::new(),
            leaf_nodes: Vec::new(),
            refs: Vec::new(),
            packed: PackedSpheres::default(),
            max_depth: 0,
            build_secs: 0.0,
        }
    }

    /// The index of the leaf at node `node` (for events and the leaf listing).
    fn leaf_index(&self, node: u32) -> u32 {
        self.leaf_nodes
            .binary_search(&node)
            .map_or(u32::MAX, |l| l as u32)
    }

    /// Calls `f(node index, node, box, depth)` for every node, depth first with the
    /// lower child first.
    fn walk(&self, mut f: impl FnMut(u32, KdNode, Aabb, u32)) {
        let mut stack = vec![(0u32, self.root, 0u32)];
        while let Some((n, b, d)) = stack.pop() {
            let node = self.nodes[n as usize];
            f(n, node, b, d);
            if node.is_leaf() {
                continue;
            }
            let (axis, p) = (node.axis(), node.split());
            let mut lb = b;
            lb.max[axis] = p;
            let mut rb = b;
            rb.min[axis] = p;
            stack.push((node.above(), rb, d + 1));
            stack.push((n + 1, lb, d + 1));
        }
    }

    /// Calls `f(leaf, node index, node, box, depth)` for every leaf, in leaf-index
    /// order. Nodes are stored depth first with the lower child next to its parent, so
    /// this walk (lower child first) meets the leaves in ascending node order: the
    /// order of `leaf_nodes`, whose position is the leaf index (`validate` checks it).
    fn walk_leaves(&self, mut f: impl FnMut(u32, u32, KdNode, Aabb, u32)) {
        let mut leaf = 0u32;
        self.walk(|n, node, b, d| {
            if node.is_leaf() {
                f(leaf, n, node, b, d);
                leaf += 1;
            }
        });
    }
}

impl Scheme for KdTree {
    fn trace<S: TraceSink>(&self, tr: &mut Tracer<'_, S>) -> Result<(), TraceError> {
        let ray = tr.ray;
        let Some((mut tmin, mut tmax)) = self.root.clip(&ray) else {
            return Ok(());
        };
        tr.set_step_bound(2 * self.nodes.len() as u64 + 8);
        // Rounding in t grows with the coordinates' magnitude and the origin's distance.
        let r = self.root;
        let slack = 2e-6
            * (r.extent().max_element()
                + r.min.abs().max(r.max.abs()).max_element()
                + (ray.origin - r.center()).abs().max_element());
        tr.set_stop_slack(slack);
        let mut stack = [(0u32, 0f32, 0f32); MAX_KD_DEPTH as usize + 4];
        let mut sp = 0usize;
        let mut node = 0u32;
        loop {
            tr.step()?;
            // Entries are not in ray order once an in-plane ray has pushed a whole
            // segment, so a node that starts past the closest hit is dropped on its own.
            if tmin > tr.t_best + slack {
                if sp == 0 {
                    return Ok(());
                }
                sp -= 1;
                (node, tmin, tmax) = stack[sp];
                continue;
            }
            let n = self.nodes[node as usize];
            if !n.is_leaf() {
                tr.enter_inner(node);
                let axis = n.axis();
                let split = n.split();
                let (o, d) = (ray.origin[axis], ray.dir[axis]);
                let (below, above) = (node + 1, n.above());
                // Objects that only touch the plane sit on one side of it, so a ray
                // that runs in the plane, starts on it, or meets it exactly at a
                // segment end visits both sides (zero-length there, if need be).
                let (near, far, t_split) = if d == 0.0 {
                    if o != split {
                        node = if o < split { below } else { above };
                        continue;
                    }
                    (below, above, f32::NAN)
                } else {
                    // Compute parametric distance along ray to split plane.
                    let t = (split - o) * ray.inv_dir[axis];
                    if d > 0.0 {
                        (below, above, t)
                    } else {
                        (above, below, t)
                    }
                };
                // A split within `slack` of the segment's ends sends the ray to both
                // children (one of them over a zero-length piece): an object that only
                // touches the plane, or a corner shared by several cells, is then still
                // tested when the ray passes through that point.
                if t_split > tmax + slack {
                    node = near;
                } else if t_split < tmin - slack {
                    node = far;
                } else {
                    if sp >= stack.len() {
                        return Err(TraceError::StackOverflow(sp));
                    }
                    // In-plane rays (NaN split) visit both halves over the whole segment,
                    // one after the other: leaves of the first half beyond a hit found
                    // in the second are visited too (the only exception to the leaf rule,
                    // for rays exactly in a split plane).
                    let ts = if t_split.is_nan() {
                        tmin
                    } else {
                        t_split.clamp(tmin, tmax)
                    };
                    stack[sp] = (far, ts, tmax);
                    sp += 1;
                    node = near;
                    if !t_split.is_nan() {
                        tmax = ts;
                    }
                }
            } else {
                let leaf = if S::RECORDS { self.leaf_index(node) } else { 0 };
                // Whether to stop is decided when the next entry is popped.
                let range = n.refs();
                let packed = self.packed.get(range.clone());
                // Prefetch the node popped next, so that its cache miss overlaps
                // this leaf's tests.
                if sp > 0 {
                    prefetch(&self.nodes[stack[sp - 1].0 as usize]);
                }
                tr.visit_leaf_packed(leaf, tmin, tmax, &self.refs[range], packed);
                if sp == 0 {
                    return Ok(());
                }
                sp -= 1;
                (node, tmin, tmax) = stack[sp];
            }
        }
    }

    fn wireframe(&self) -> Option<Vec<WirePiece>> {
        // Each interior node's split rectangle, clipped to its box: every edge of a
        // leaf lies on the outline of the deeper of the two cuts that make its faces
        // (or on the root box).
        let mut out: Vec<WirePiece> = WirePiece::box_edges(&self.root).collect();
        self.walk(|_, node, b, d| {
            if !node.is_leaf() {
                let mut rect = b;
                rect.min[node.axis()] = node.split();
                rect.max[node.axis()] = node.split();
                out.push(WirePiece {
                    bounds: rect,
                    depth: d + 1,
                });
            }
        });
        Some(out)
    }

    fn leaves(&self) -> Vec<LeafCell> {
        let mut out = Vec::with_capacity(self.leaf_nodes.len());
        let all: std::sync::Arc<[u32]> = self.refs.as_slice().into();
        self.walk_leaves(|_, _, node, b, d| {
            out.push(LeafCell {
                bounds: b,
                depth: d,
                objects: LeafObjects::new(&all, node.refs()),
            })
        });
        out
    }

    fn stats(&self) -> StructureStats {
        let leaves = self.leaf_nodes.len() as u64;
        StructureStats {
            interior: self.nodes.len() as u64 - leaves,
            leaves,
            empty_leaves: self
                .leaf_nodes
                .iter()
                .filter(|&&n| self.nodes[n as usize].refs().is_empty())
                .count() as u64,
            references: self.refs.len() as u64,
            max_depth: self.max_depth,
            bytes: structure_bytes(
                self.nodes.len(),
                self.leaf_nodes.len(),
                self.refs.len(),
                self.packed.bytes() > 0,
            ),
            build_secs: self.build_secs,
            resolution: None,
        }
    }

    fn validate(&self, scene: &Scene) -> Result<(), Invalid> {
        known_objects(&self.refs, scene)?;
        if self
            .nodes
            .iter()
            .any(|n| n.is_leaf() && n.refs().end > self.refs.len())
        {
            return Err(Invalid::Table(TableRule::RefsPastEnd));
        }
        // Traces report a leaf's position in `leaf_nodes` (a binary search), and the
        // walk counts leaves in the order it meets them: both agree only if the list
        // ascends and the walk meets exactly its nodes in that order.
        if self.leaf_nodes.windows(2).any(|w| w[0] >= w[1]) {
            return Err(Invalid::Table(TableRule::LeafListOrder));
        }
        let mut count = 0usize;
        let mut bad = None;
        self.walk_leaves(|l, n, _, b, _| {
            count += 1;
            if self.leaf_nodes.get(l as usize) != Some(&n) {
                bad = Some(Invalid::Leaf {
                    leaf: l as usize,
                    rule: LeafRule::OutOfOrder { node: n },
                });
            }
            if b.is_empty() {
                bad = Some(Invalid::Leaf {
                    leaf: l as usize,
                    rule: LeafRule::InvertedBox,
                });
            }
        });
        if let Some(e) = bad {
            return Err(e);
        }
        if count != self.leaf_nodes.len() {
            return Err(Invalid::Table(TableRule::LeafCount {
                reachable: count,
                listed: self.leaf_nodes.len(),
            }));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Built on several threads, the tree is the one-thread tree bit for bit: nodes,
    /// references, leaf order, depth and packed spheres, for both inclusion rules and
    /// two cost settings.
    #[test]
    fn parallel_builds_equal_the_sequential_tree() {
        use crate::scene::poisson::{generate, PoissonParams};
        use crate::schemes::test_util::{assert_too_large_on_any_pool, pool};
        let scene = generate(&PoissonParams {
            n: 40_000,
            rho: 0.05,
            radius: 1.0,
            seed: 3,
        })
        .unwrap();
        let (one, four) = (pool(1), pool(4));
        for inclusion in [Inclusion::BBox, Inclusion::Exact] {
            for ci in [1.5, 0.3] {
                let cfg = KdConfig {
                    intersection_cost: ci,
                    ..KdConfig::default()
                };
                let opts = BuildOptions {
                    inclusion,
                    ..BuildOptions::default()
                };
                let build =
                    |p: &rayon::ThreadPool| p.install(|| KdTree::build(&scene, &cfg, &opts));
                let (a, b) = (build(&one).unwrap(), build(&four).unwrap());
                assert!(a.nodes.len() > 2 * PARALLEL_MIN, "{}", a.nodes.len());
                assert!(a.nodes == b.nodes, "{inclusion:?} ci {ci}: nodes differ");
                assert_eq!(a.refs, b.refs);
                assert_eq!(a.leaf_nodes, b.leaf_nodes);
                assert_eq!(a.max_depth, b.max_depth);
                assert_eq!(a.packed.as_slice(), b.packed.as_slice());
            }
        }
        // Over the memory limit, both stop with the same kind of error.
        assert_too_large_on_any_pool(|o| KdTree::build(&scene, &KdConfig::default(), o));
    }

    /// The leaf walk meets every leaf once, in `leaf_nodes` order, with the box its
    /// splits make, so the leaf listing needs no sort or search.
    #[test]
    fn the_leaf_walk_follows_leaf_order() {
        use crate::scene::poisson::{generate, PoissonParams};
        let scene = generate(&PoissonParams {
            n: 5000,
            rho: 0.05,
            radius: 1.0,
            seed: 4,
        })
        .unwrap();
        let t = KdTree::build(&scene, &KdConfig::default(), &BuildOptions::default()).unwrap();
        let mut seen = 0;
        t.walk_leaves(|l, n, node, b, _| {
            assert_eq!(l, seen);
            assert_eq!(t.leaf_nodes[l as usize], n);
            assert_eq!(t.nodes[n as usize], node);
            assert!(t.root.contains(b.min) && t.root.contains(b.max), "{b:?}");
            seen += 1;
        });
        assert_eq!(seen as usize, t.leaf_nodes.len());
    }

    /// The binned counts at every candidate plane equal what the partition then does,
    /// for boxes that start, end or lie exactly on the planes and boxes between them.
    #[test]
    fn binned_counts_match_the_partition_at_every_plane() {
        let nb = Aabb::new(Vec3::new(-0.7, 0.0, 0.0), Vec3::new(2.3, 1.0, 1.0));
        let axis = 0;
        let planes = Bins::count(&nb, axis, &[]).planes;
        let mut items = Vec::new();
        let item = |a: f32, b: f32| Item {
            lo: Vec3::new(a, 0.0, 0.0),
            hi: Vec3::new(b, 1.0, 1.0),
            id: 0,
        };
        for j in 0..BINS {
            let p = planes[j];
            let q = if j + 1 < BINS {
                planes[j + 1]
            } else {
                nb.max.x
            };
            let mid = 0.5 * (p + q);
            items.extend([
                item(p, p),
                item(mid, mid),
                item(p, q),
                item(p, mid),
                item(mid, q),
                item(nb.min.x, p.max(nb.min.x)),
                item(p.next_down().max(nb.min.x), p.next_up().min(nb.max.x)),
            ]);
        }
        let bins = Bins::count(&nb, axis, &items);
        let (mut nl, mut nr) = (0usize, items.len());
        for j in 1..BINS {
            nl += bins.starts[j - 1] as usize;
            nr -= bins.ends[j - 1] as usize;
            let split = Split {
                axis,
                pos: bins.planes[j],
                planar_left: true,
            };
            let sides: Vec<Side> = items.iter().map(|it| split.side(it)).collect();
            let left = sides.iter().filter(|&&s| s != Side::Right).count();
            let right = sides.iter().filter(|&&s| s != Side::Left).count();
            assert_eq!((nl, nr), (left, right), "plane {j} at {}", bins.planes[j]);
        }
    }

    impl Builder<'_> {
        /// The exact SAH by brute force, the reference [`Builder::sah_exact`] is checked
        /// against: every extreme strictly inside the node is a candidate, and its
        /// sides are counted over all objects as the SAH defines them (objects lying in
        /// the plane go to the cheaper side). The lowest of the cheapest candidates of
        /// an axis wins, and an axis only beats an earlier one if strictly cheaper.
        fn sah_brute(&self, nb: &Aabb, s: usize) -> Option<(Split, f32)> {
            let sa = nb.surface_area();
            if sa.is_nan() || sa <= 0.0 {
                return None;
            }
            let items = &self.buf[s..];
            let mut best: Option<(Split, f32)> = None;
            for axis in 0..3 {
                let (lo, hi) = (nb.min[axis], nb.max[axis]);
                if hi <= lo {
                    continue;
                }
                let span = |it: &Item| (it.lo[axis] + 0.0, it.hi[axis] + 0.0);
                let area = AxisArea::new(nb, axis, sa);
                let mut axis_best: Option<(Split, f32)> = None;
                for p in items.iter().flat_map(|it| <[f32; 2]>::from(span(it))) {
                    if !(p > lo && p < hi) {
                        continue;
                    }
                    let (mut l, mut r, mut on) = (0, 0, 0);
                    for (a, z) in items.iter().map(span) {
                        if a == z {
                            l += usize::from(a < p);
                            r += usize::from(a > p);
                            on += usize::from(a == p);
                        } else {
                            l += usize::from(a < p);
                            r += usize::from(z > p);
                        }
                    }
                    let (pl, pr) = area.ratios(p);
                    let (cl, cr) = (self.cost(pl, pr, l + on, r), self.cost(pl, pr, l, r + on));
                    let (c, planar_left) = if on == 0 || cl <= cr {
                        (cl, true)
                    } else {
                        (cr, false)
                    };
                    let better = axis_best
                        .as_ref()
                        .is_none_or(|(b, bc)| c < *bc || (c == *bc && p < b.pos));
                    if better {
                        axis_best = Some((
                            Split {
                                axis,
                                pos: p,
                                planar_left,
                            },
                            c,
                        ));
                    }
                }
                if let Some((sp, c)) = axis_best {
                    if best.as_ref().is_none_or(|b| c < b.1) {
                        best = Some((sp, c));
                    }
                }
            }
            best
        }
    }

    /// The exact SAH's sweep (which counts the events on a node's faces without
    /// sorting them) picks the plane, side and cost of the brute-force SAH, on random
    /// nodes with shared positions, objects lying in planes, objects on or beyond the
    /// node's faces and -0.
    #[test]
    fn exact_sah_equals_the_brute_force_sah() {
        let budget = super::super::Budget::new("kdtree", u64::MAX, 0);
        let mut b = Builder {
            objects: &[],
            cfg: KdConfig::default(),
            max_depth: 30,
            inclusion: Inclusion::BBox,
            meter: Meter::new(&budget),
            buf: Vec::new(),
            right: Vec::new(),
            pack: false,
            tree: KdTree::empty(Aabb::new(Vec3::ZERO, Vec3::ONE)),
        };
        let mut rng = crate::rng::Pcg32::new(11, 3);
        // Two nodes: one with -0 inside it on x and z and on its lower face on y, and
        // one whose lower face on x is -0 itself.
        let nodes = [
            Aabb::new(Vec3::new(-1.0, 0.0, -2.0), Vec3::new(1.0, 3.0, 2.0)),
            Aabb::new(Vec3::new(-0.0, -1.0, -2.0), Vec3::new(1.0, 3.0, 0.5)),
        ];
        // Coordinates from a few grid values, so that positions repeat, plus the
        // node's faces, -0, values beyond the faces, infinities and random values.
        let coord = |rng: &mut crate::rng::Pcg32, nb: &Aabb, a: usize| -> f32 {
            let (lo, hi) = (nb.min[a], nb.max[a]);
            match rng.below(9) {
                0 => lo,
                1 => hi,
                2 => -0.0,
                3 => lo + (hi - lo) * rng.below(5) as f32 / 4.0,
                4 => lo - 0.5,
                5 => hi + 0.5,
                6 if rng.below(2) == 0 => f32::INFINITY,
                6 => f32::NEG_INFINITY,
                _ => lo + (hi - lo) * rng.next_f64() as f32,
            }
        };
        let mut planar = 0;
        for case in 0..4000 {
            let n = 1 + rng.below(EXACT_MAX as u32) as usize;
            b.cfg.intersection_cost = [0.1, 0.5, 1.5, 4.0][case % 4];
            let nb = nodes[(case / 4) % 2];
            b.buf.clear();
            for id in 0..n {
                let (mut lo, mut hi) = (Vec3::ZERO, Vec3::ZERO);
                for a in 0..3 {
                    let (x, y) = (coord(&mut rng, &nb, a), coord(&mut rng, &nb, a));
                    // Every fifth object lies in a plane across some axis.
                    let y = if rng.below(5) == 0 { x } else { y };
                    planar += usize::from(x == y);
                    lo[a] = x.min(y);
                    hi[a] = x.max(y);
                }
                b.buf.push(Item {
                    lo,
                    hi,
                    id: id as u32,
                });
            }
            let got = b
                .sah_exact(&nb, 0)
                .map(|(sp, c)| (sp.axis, sp.pos.to_bits(), sp.planar_left, c.to_bits()));
            let want = b
                .sah_brute(&nb, 0)
                .map(|(sp, c)| (sp.axis, sp.pos.to_bits(), sp.planar_left, c.to_bits()));
            assert_eq!(got, want, "case {case}: {:?}", b.buf);
        }
        assert!(planar > 1000, "planar objects: {planar}");
    }
}
