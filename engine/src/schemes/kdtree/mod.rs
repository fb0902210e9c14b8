//! kd-tree: an O(N log N) SAH builder with an empty-space bonus (binned on large nodes,
//! the exact event sweep of Wald & Havran 2006 on small ones), an "extrema" builder that cuts empty space off at the objects' extrema (the paper's
//! §4.3), 8-byte nodes as in pbrt, and a stack-based front-to-back traversal.
//!
//! Here: the configuration, the node layout and the [`Scheme`] queries. The builder's
//! recursion is in `build.rs`, the choice of a node's split plane in `split.rs`, the
//! traversal in `traverse.rs`.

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

mod build;
mod split;
mod traverse;

use build::{Builder, Item};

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
        for (name, v, ok, expected) in [
            (
                "traversal cost",
                c.traversal_cost,
                c.traversal_cost >= 0.0,
                "≥ 0",
            ),
            (
                "intersection cost",
                c.intersection_cost,
                c.intersection_cost > 0.0,
                "> 0",
            ),
            (
                "empty bonus",
                c.empty_bonus,
                (0.0..1.0).contains(&c.empty_bonus),
                "in [0, 1)",
            ),
        ] {
            if !(v.is_finite() && ok) {
                return Err(BuildError::InvalidParameter(format!(
                    "kd-tree {name} = {v}: expected a finite number {expected}"
                )));
            }
        }
        let root = opts.root_box(scene);
        // Generous capacities: untouched pages cost nothing, while growing by
        // reallocation copies and faults in fresh pages at every doubling.
        let mut buf = Vec::with_capacity(4 * n);
        for (i, o) in scene.objects.iter().enumerate() {
            let b = opts.object_bounds(o);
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
            #[cfg(test)]
            sort_each_node: tests::SORT_EACH_NODE.with(|f| f.get()),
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
        self.traverse(tr)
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
    use super::build::{EXACT_MAX, PARALLEL_MIN};
    use super::split::{AxisArea, Bins, Side, Split, BINS};
    use super::*;

    /// A builder over no objects, for tests of a node's split on items of their own.
    fn bare_builder(budget: &super::super::Budget) -> Builder<'_> {
        Builder {
            objects: &[],
            cfg: KdConfig::default(),
            max_depth: 30,
            inclusion: Inclusion::BBox,
            meter: Meter::new(budget),
            buf: Vec::new(),
            right: Vec::new(),
            pack: false,
            tree: KdTree::empty(Aabb::new(Vec3::ZERO, Vec3::ONE)),
            sort_each_node: false,
        }
    }

    thread_local! {
        /// Makes [`KdTree::build`] on this thread build the tests' reference tree
        /// (`Builder::sort_each_node`).
        pub(super) static SORT_EACH_NODE: std::cell::Cell<bool> =
            const { std::cell::Cell::new(false) };
    }

    /// The builder's tree (small subtrees carrying their events down) is the tree of
    /// small nodes that sort their own clipped boxes' events, bit for bit: nodes,
    /// references, leaf order and depth, over Poisson spheres and over a scene whose
    /// positions repeat on a coarse grid (touching spheres, spheres of radius 0,
    /// triangles lying in axis planes, -0), for both inclusion rules, three costs, three
    /// leaf sizes and a tight depth limit.
    #[test]
    fn carried_events_build_the_tree_of_per_node_sorts() {
        use crate::scene::poisson::{generate, PoissonParams};
        let poisson = generate(&PoissonParams {
            n: 4000,
            rho: 0.05,
            radius: 1.0,
            seed: 5,
        })
        .unwrap();
        let mut rng = crate::rng::Pcg32::new(21, 7);
        // Coordinates on a grid of quarters (-0 among them), so that boxes share
        // positions, touch and lie in the planes the SAH picks.
        let at = |rng: &mut crate::rng::Pcg32| {
            let v = rng.below(33) as f32 * 0.25 - 4.0;
            if v == 0.0 && rng.below(2) == 0 {
                -0.0
            } else {
                v
            }
        };
        let mut objects = Vec::new();
        for i in 0..3000 {
            let c = Vec3::new(at(&mut rng), at(&mut rng), at(&mut rng));
            objects.push(match i % 3 {
                0 => Object::Sphere {
                    center: c,
                    radius: [0.0, 0.25, 0.5][rng.below(3) as usize],
                },
                1 => {
                    // A triangle lying in a plane across a random axis.
                    let flat = rng.below(3) as usize;
                    let mut v = [c; 3];
                    for (k, p) in v.iter_mut().enumerate().skip(1) {
                        for a in (0..3).filter(|&a| a != flat) {
                            p[a] = c[a] + if (k + a) % 2 == 0 { 0.5 } else { 0.25 };
                        }
                    }
                    Object::Triangle(v)
                }
                _ => Object::Triangle([
                    c,
                    c + Vec3::new(0.75, 0.25, 0.5),
                    c + Vec3::new(0.25, 1.0, -0.5),
                ]),
            });
        }
        let grid = Scene::from_objects("quarter grid", objects);
        for scene in [&poisson, &grid] {
            for inclusion in [Inclusion::BBox, Inclusion::Exact] {
                for ci in [1.5, 0.3, 4.0] {
                    for (leaf_size, max_depth) in [(0, None), (1, None), (2, None), (0, Some(12))] {
                        let cfg = KdConfig {
                            intersection_cost: ci,
                            leaf_size,
                            max_depth,
                            ..KdConfig::default()
                        };
                        let opts = BuildOptions {
                            inclusion,
                            ..BuildOptions::default()
                        };
                        let build = |reference: bool| {
                            SORT_EACH_NODE.with(|f| f.set(reference));
                            let t = KdTree::build(scene, &cfg, &opts);
                            SORT_EACH_NODE.with(|f| f.set(false));
                            t.unwrap()
                        };
                        let (got, want) = (build(false), build(true));
                        let case = format!(
                            "{} {inclusion:?} ci {ci} leaf {leaf_size} depth {max_depth:?}",
                            scene.name
                        );
                        assert!(
                            want.nodes.len() > 1000,
                            "{case}: {} nodes",
                            want.nodes.len()
                        );
                        assert!(got.nodes == want.nodes, "{case}: nodes differ");
                        assert_eq!(got.refs, want.refs, "{case}");
                        assert_eq!(got.leaf_nodes, want.leaf_nodes, "{case}");
                        assert_eq!(got.max_depth, want.max_depth, "{case}");
                    }
                }
            }
        }
    }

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
        let mut b = bare_builder(&budget);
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

    /// A child's events made from its parent's ([`Events::child`]) give the sweep of
    /// events made afresh from the objects clipped to the child, down chains of each
    /// node's best split into a random child, over objects with shared positions, -0,
    /// objects lying in the planes (sent either way), touching them or on the faces,
    /// and straddling objects left out of a child as exact inclusion may; the side of
    /// a plane the builder reads from the subtree root's boxes is that of the node's.
    #[test]
    fn childrens_events_sweep_as_their_own() {
        use super::split::Events;
        let budget = super::super::Budget::new("kdtree", u64::MAX, 0);
        let mut b = bare_builder(&budget);
        let mut rng = crate::rng::Pcg32::new(12, 5);
        let root = Aabb::new(Vec3::new(-1.0, 0.0, -2.0), Vec3::new(1.0, 3.0, 2.0));
        let (mut levels, mut touching, mut in_plane) = (0, 0, [0usize; 4]);
        for case in 0..3000 {
            let n = 1 + rng.below(EXACT_MAX as u32) as usize;
            b.cfg.intersection_cost = [0.1, 0.5, 1.5, 4.0][case % 4];
            let items: Vec<Item> = (0..n)
                .map(|id| {
                    let (mut lo, mut hi) = (Vec3::ZERO, Vec3::ZERO);
                    for a in 0..3 {
                        // Eight positions per axis, so that they repeat; every fifth
                        // object lies in a plane.
                        // Zero comes as -0 or +0.
                        let at = |rng: &mut crate::rng::Pcg32| {
                            let v = root.min[a] + root.extent()[a] * rng.below(9) as f32 / 8.0;
                            if v == 0.0 && rng.below(2) == 0 {
                                -0.0
                            } else {
                                v
                            }
                        };
                        let x = at(&mut rng);
                        let y = if rng.below(5) == 0 { x } else { at(&mut rng) };
                        lo[a] = x.min(y);
                        hi[a] = x.max(y);
                    }
                    Item {
                        lo,
                        hi,
                        id: id as u32,
                    }
                })
                .collect();
            let (table, ev) = Events::of(&items, &root);
            let (mut nb, mut set, mut ev) = (root, ((1u32 << n) - 1) as u16, ev);
            loop {
                let count = set.count_ones() as usize;
                let Some((split, _, cut)) = b.sweep_cut(&nb, &table, &ev, count) else {
                    break;
                };
                let (lb, rb) = split.children(&nb);
                let above = rng.below(2) == 1;
                let cb = if above { rb } else { lb };
                // The boxes as the builder's partition clips them: to the node's box.
                let in_node = |i: usize| Item {
                    lo: items[i].lo.max(nb.min),
                    hi: items[i].hi.min(nb.max),
                    id: i as u32,
                };
                let child: u16 = (0..n)
                    .filter(|&i| set >> i & 1 != 0)
                    .filter(|&i| {
                        // The side of the boxes clipped to the subtree's root, as the
                        // builder reads it, is the side of those clipped to the node.
                        let side = split.side(&items[i]);
                        assert!(side == split.side(&in_node(i)), "case {case}, item {i}");
                        match side {
                            // Exact inclusion may drop a straddling object from a child.
                            Side::Both => rng.below(4) != 0,
                            Side::Left => !above,
                            Side::Right => above,
                        }
                    })
                    .map(|i| 1 << i)
                    .sum();
                for i in (0..n).filter(|&i| child >> i & 1 != 0) {
                    let it = in_node(i);
                    let (lo, hi) = (it.lo[split.axis], it.hi[split.axis]);
                    let flat_in_plane = lo == hi && lo == split.pos;
                    in_plane[usize::from(above) * 2 + usize::from(split.planar_left)] +=
                        usize::from(flat_in_plane);
                    touching += usize::from(!flat_in_plane && (lo == split.pos || hi == split.pos));
                }
                let got = ev.child(&table, set & !child, split, cut, above);
                let clipped: Vec<Item> = (0..n)
                    .filter(|&i| child >> i & 1 != 0)
                    .map(|i| Item {
                        lo: items[i].lo.max(cb.min),
                        hi: items[i].hi.min(cb.max),
                        id: i as u32,
                    })
                    .collect();
                let count = clipped.len();
                let (fresh_table, fresh) = Events::of(&clipped, &cb);
                let want = b.sweep(&cb, &fresh_table, &fresh, count);
                let key = |s: Option<(Split, f32)>| {
                    s.map(|(sp, c)| (sp.axis, sp.pos.to_bits(), sp.planar_left, c.to_bits()))
                };
                assert_eq!(
                    key(b.sweep(&cb, &table, &got, count)),
                    key(want),
                    "case {case}: {items:?}"
                );
                levels += 1;
                (nb, set, ev) = (cb, child, got);
            }
        }
        // Objects touching the plane, and lying in it sent below (planar_left) and above
        // (not): never the other way.
        assert_eq!([in_plane[0], in_plane[3]], [0, 0]);
        assert!(
            levels > 5000 && touching > 1000 && in_plane[1] > 50 && in_plane[2] > 50,
            "{levels} levels, {touching} touching the plane, {in_plane:?} lying in it"
        );
    }
}
