//! Octree with centre subdivision (Glassner 1984; Havran's Octree84-C) and a
//! parametric front-to-back traversal in the manner of Revelles, Ureña & Lastra (2000):
//! the three mid-plane crossings order the children a ray passes through.

use super::{
    known_objects, Budget, BuildError, BuildOptions, Inclusion, Invalid, LeafCell, LeafObjects,
    LeafRule, Meter, Scheme, StructureStats, TableRule, WirePiece,
};
use crate::geom::Aabb;
use crate::object::Object;
use crate::scene::Scene;
use crate::trace::{TraceError, TraceSink, Tracer};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The deepest octree accepted (root = depth 0).
pub const MAX_OCTREE_DEPTH: u32 = 20;

/// Octree parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OctreeConfig {
    /// Maximum depth; the root is depth 0.
    pub max_depth: u32,
    /// A node with at most this many objects becomes a leaf (Havran's MO).
    pub leaf_size: u32,
    /// Refine every non-empty leaf down to `max_depth`, as the paper's §4.2 assumes.
    pub refine_to_min: bool,
    /// Use the bounding cube of the scene (equal edges) as the root instead of its box.
    pub cubic_root: bool,
}

impl Default for OctreeConfig {
    fn default() -> Self {
        Self {
            max_depth: 6,
            leaf_size: 1,
            refine_to_min: false,
            cubic_root: false,
        }
    }
}

/// A node: `child` is the index of the first of 8 consecutive children, or, for a
/// leaf, `LEAF | leaf_index`.
#[derive(Clone, Copy, Debug)]
struct Node {
    child: u32,
}

const LEAF: u32 = 1 << 31;

/// Nodes with at least this many objects build their eight children in parallel (on
/// rayon's pool, when it has more than one thread), each by a builder of its own.
const PARALLEL_MIN: usize = 4096;

/// A split is useless when each child holds either all of its parent's objects or none:
/// coincident objects, or objects that all span the node, which no centre plane can
/// part. After this many useless splits in a row the node becomes a leaf, whatever its
/// count (unless `refine_to_min` asks for the minimum cell everywhere). Without it, 10⁴
/// copies of one triangle fill every cell down to `max_depth` with all 10⁴ of them.
pub const USELESS_SPLITS: u32 = 2;

/// An octree.
#[derive(Clone, Debug)]
pub struct Octree {
    /// The root box.
    pub root: Aabb,
    nodes: Vec<Node>,
    /// Per leaf: `leaf_start[l]..leaf_start[l+1]` indexes `refs`.
    leaf_start: Vec<u32>,
    refs: Vec<u32>,
    leaf_depth: Vec<u8>,
    leaf_box: Vec<Aabb>,
    max_depth: u32,
    /// Build time, set by [`super::Accel::build`].
    pub build_secs: f64,
}

/// Child `oct` of `b`: bit 0 selects the upper x half, bit 1 y, bit 2 z.
#[inline]
fn child_box(b: &Aabb, oct: usize) -> Aabb {
    let c = b.center();
    let mut lo = b.min;
    let mut hi = c;
    for a in 0..3 {
        if oct & (1 << a) != 0 {
            lo[a] = c[a];
            hi[a] = b.max[a];
        }
    }
    Aabb::new(lo, hi)
}

/// An object and its bounding box, as the builder carries them (the boxes travel
/// with the ids so that splitting a node reads memory in order).
#[derive(Clone, Copy, Debug)]
struct Item {
    b: Aabb,
    id: u32,
}

struct Builder<'a> {
    objects: &'a [Object],
    cfg: OctreeConfig,
    inclusion: Inclusion,
    /// The memory limit, shared with the builders of other subtrees.
    meter: Meter<'a>,
    tree: Octree,
}

/// Bytes of a leaf besides its references: its offset, box and depth.
const LEAF_BYTES: u64 = 4 + std::mem::size_of::<Aabb>() as u64 + 1;

impl Builder<'_> {
    /// The memory limit's error, at what the tree holds so far.
    fn too_large(&self) -> BuildError {
        self.meter.budget.too_large(self.tree.charged_bytes())
    }

    fn build(
        &mut self,
        node: usize,
        b: Aabb,
        depth: u32,
        objs: Vec<Item>,
        useless: u32,
    ) -> Result<(), BuildError> {
        let n = objs.len() as u32;
        let split = depth < self.cfg.max_depth
            && n > 0
            && (self.cfg.refine_to_min || (n > self.cfg.leaf_size && useless < USELESS_SPLITS));
        if !split {
            self.meter.charge(4 * u64::from(n) + LEAF_BYTES)?;
            let leaf = self.tree.leaf_box.len() as u32;
            self.tree.nodes[node].child = LEAF | leaf;
            self.tree.refs.extend(objs.iter().map(|it| it.id));
            self.tree.leaf_start.push(self.tree.refs.len() as u32);
            self.tree.leaf_depth.push(depth as u8);
            self.tree.leaf_box.push(b);
            self.tree.max_depth = self.tree.max_depth.max(depth);
            return Ok(());
        }
        let first = self.tree.nodes.len();
        self.tree.nodes[node].child = first as u32;
        self.tree.nodes.extend([Node { child: 0 }; 8]);
        if self.tree.nodes.len() >= LEAF as usize {
            return Err(self.too_large());
        }
        self.meter.charge(8 * 4)?;
        // One pass sorts the objects into the children they overlap. Every object
        // here overlaps `b`, so against a child only the centre planes can fail:
        // the lower half on axis a needs min ≤ c, the upper half needs max ≥ c.
        let c = b.center();
        let mut subs: [Vec<Item>; 8] = Default::default();
        for it in &objs {
            let lo = it.b.min.cmple(c).bitmask();
            let hi = it.b.max.cmpge(c).bitmask();
            for (oct, sub) in subs.iter_mut().enumerate() {
                // Bit a of `oct` picks the upper half on axis a.
                let o = oct as u32;
                if (!o & 7) & !lo == 0 && o & !hi == 0 {
                    sub.push(*it);
                }
            }
        }
        drop(objs);
        let parallel = n as usize >= PARALLEL_MIN && rayon::current_num_threads() > 1;
        if self.inclusion == Inclusion::Exact {
            let keep =
                |(oct, sub): (usize, &mut Vec<Item>)| self.included(sub, &child_box(&b, oct));
            if parallel {
                use rayon::prelude::*;
                subs.par_iter_mut().enumerate().for_each(keep);
            } else {
                subs.iter_mut().enumerate().for_each(keep);
            }
        }
        let useless = if subs.iter().all(|s| s.is_empty() || s.len() == n as usize) {
            useless + 1
        } else {
            0
        };
        if parallel {
            return self.build_children_in_parallel(first, &b, depth, subs, useless);
        }
        for (oct, sub) in subs.into_iter().enumerate() {
            self.build(first + oct, child_box(&b, oct), depth + 1, sub, useless)?;
        }
        Ok(())
    }

    /// Keeps the items of `sub` that child box `cb` holds under exact inclusion.
    fn included(&self, sub: &mut Vec<Item>, cb: &Aabb) {
        sub.retain(|it| self.objects[it.id as usize].overlaps_box_exact(cb));
    }

    /// Builds the eight children of the node whose child block starts at `first` at
    /// once, each by a builder of its own on the shared memory limit, and stitches them
    /// in the sequential order: the tree is the same bit for bit.
    fn build_children_in_parallel(
        &mut self,
        first: usize,
        b: &Aabb,
        depth: u32,
        subs: [Vec<Item>; 8],
        useless: u32,
    ) -> Result<(), BuildError> {
        use rayon::prelude::*;
        let this = &*self;
        let trees: Vec<Result<Octree, BuildError>> = subs
            .into_par_iter()
            .enumerate()
            .map(|(oct, sub)| {
                let cb = child_box(b, oct);
                let mut child = Builder {
                    objects: this.objects,
                    cfg: this.cfg,
                    inclusion: this.inclusion,
                    meter: Meter::new(this.meter.budget),
                    tree: Octree::empty(cb),
                };
                child.build(0, cb, depth + 1, sub, useless)?;
                child.meter.settle()?;
                Ok(child.tree)
            })
            .collect();
        for (oct, tree) in trees.into_iter().enumerate() {
            self.append(first + oct, tree?)?;
        }
        Ok(())
    }

    /// Puts subtree `sub` (built from its own root, node 0) at node `slot`: its root
    /// goes into the slot and its other nodes, leaves and references after this tree's,
    /// with their indices shifted.
    fn append(&mut self, slot: usize, sub: Octree) -> Result<(), BuildError> {
        let t = &self.tree;
        let (base, leaf_base, refs_base) = (t.nodes.len(), t.leaf_box.len(), t.refs.len());
        if base + sub.nodes.len() > LEAF as usize
            || leaf_base + sub.leaf_box.len() >= LEAF as usize
            || refs_base + sub.refs.len() > u32::MAX as usize
        {
            return Err(self.too_large());
        }
        // Sub node i >= 1 lands at base + i - 1.
        let fix = |n: Node| Node {
            child: if n.child & LEAF != 0 {
                LEAF | ((n.child & !LEAF) + leaf_base as u32)
            } else {
                n.child + base as u32 - 1
            },
        };
        let t = &mut self.tree;
        t.nodes[slot] = fix(sub.nodes[0]);
        t.nodes.extend(sub.nodes[1..].iter().map(|&n| fix(n)));
        t.leaf_start
            .extend(sub.leaf_start[1..].iter().map(|&s| s + refs_base as u32));
        t.refs.extend_from_slice(&sub.refs);
        t.leaf_depth.extend_from_slice(&sub.leaf_depth);
        t.leaf_box.extend_from_slice(&sub.leaf_box);
        t.max_depth = t.max_depth.max(sub.max_depth);
        Ok(())
    }
}

impl Octree {
    /// Builds the octree over the scene box (or its bounding cube).
    pub fn build(scene: &Scene, c: &OctreeConfig, opts: &BuildOptions) -> Result<Self, BuildError> {
        if c.max_depth > MAX_OCTREE_DEPTH {
            return Err(BuildError::InvalidParameter(format!(
                "octree max depth {}: expected 0..={MAX_OCTREE_DEPTH}",
                c.max_depth
            )));
        }
        let mut root = opts.root_box(scene);
        if c.cubic_root {
            let e = root.extent().max_element();
            root = Aabb::new(root.min, root.min + Vec3::splat(e));
        }
        let all: Vec<Item> = scene
            .objects
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                let b = opts.object_bounds(o);
                opts.inclusion
                    .includes(o, &b, &root)
                    .then_some(Item { b, id: i as u32 })
            })
            .collect();
        // The empty tree's root node and first leaf offset are there from the start.
        let budget = Budget::new("octree", opts.memory_limit, 4 + LEAF_BYTES);
        let mut b = Builder {
            objects: &scene.objects,
            cfg: *c,
            inclusion: opts.inclusion,
            meter: Meter::new(&budget),
            tree: Octree::empty(root),
        };
        b.build(0, root, 0, all, 0)?;
        b.meter.settle()?;
        Ok(b.tree)
    }

    /// The bytes the builder charges to the memory limit for this tree: nodes,
    /// references, and each leaf's offset, box and depth.
    fn charged_bytes(&self) -> u64 {
        self.nodes.len() as u64 * 4
            + self.refs.len() as u64 * 4
            + self.leaf_start.len() as u64 * LEAF_BYTES
    }

    /// A tree of one unbuilt root node over `root`.
    fn empty(root: Aabb) -> Self {
        Octree {
            root,
            nodes: vec![Node { child: 0 }],
            leaf_start: vec![0],
            refs: Vec::new(),
            leaf_depth: Vec::new(),
            leaf_box: Vec::new(),
            max_depth: 0,
            build_secs: 0.0,
        }
    }

    #[inline]
    fn leaf_objects(&self, leaf: u32) -> &[u32] {
        let s = self.leaf_start[leaf as usize] as usize;
        let e = self.leaf_start[leaf as usize + 1] as usize;
        &self.refs[s..e]
    }

    /// Visits node `node` (box `b`) for the ray segment `[t0, t1]`; returns true when
    /// the ray may stop. Recursion depth is bounded by [`MAX_OCTREE_DEPTH`].
    fn visit<S: TraceSink>(
        &self,
        tr: &mut Tracer<'_, S>,
        node: u32,
        b: Aabb,
        t0: f32,
        t1: f32,
        depth: u32,
    ) -> Result<bool, TraceError> {
        tr.step()?;
        if depth > MAX_OCTREE_DEPTH {
            return Err(TraceError::StackOverflow(depth as usize));
        }
        let child = self.nodes[node as usize].child;
        if child & LEAF != 0 {
            let leaf = child & !LEAF;
            return Ok(tr.visit_leaf(leaf, t0, t1, self.leaf_objects(leaf)));
        }
        tr.enter_inner(node);
        let ray = tr.ray;
        let mid = b.center();
        // Parametric distance to each mid-plane (infinite when parallel).
        let mut tm = [f32::INFINITY; 3];
        let mut oct = 0usize;
        for a in 0..3 {
            let d = ray.dir[a];
            if d != 0.0 {
                tm[a] = (mid[a] - ray.origin[a]) * ray.inv_dir[a];
            }
            // Which half holds the ray just after t0.
            let upper = if d > 0.0 {
                tm[a] <= t0
            } else if d < 0.0 {
                tm[a] > t0
            } else {
                ray.origin[a] >= mid[a]
            };
            if upper {
                oct |= 1 << a;
            }
        }
        // Mid-plane crossings inside the segment, in ray order.
        let mut cross: [(f32, usize); 3] = [(f32::INFINITY, 0); 3];
        let mut nc = 0;
        for (a, &t) in tm.iter().enumerate() {
            if t > t0 && t < t1 {
                cross[nc] = (t, a);
                nc += 1;
            }
        }
        cross[..nc].sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let mut ts = t0;
        let mut k = 0;
        loop {
            // Crossings at the same t flip together, so no zero-length child is visited.
            let te = if k < nc { cross[k].0 } else { t1 };
            if ts > tr.t_best {
                return Ok(true);
            }
            let c = self.nodes[node as usize].child + oct as u32;
            if self.visit(tr, c, child_box(&b, oct), ts, te, depth + 1)? {
                return Ok(true);
            }
            if k >= nc {
                return Ok(false);
            }
            while k < nc && cross[k].0 == te {
                oct ^= 1 << cross[k].1;
                k += 1;
            }
            ts = te;
        }
    }

    fn collect_interior(&self) -> u64 {
        self.nodes.iter().filter(|n| n.child & LEAF == 0).count() as u64
    }
}

impl Scheme for Octree {
    fn trace<S: TraceSink>(&self, tr: &mut Tracer<'_, S>) -> Result<(), TraceError> {
        let Some((t0, t1)) = self.root.clip(&tr.ray) else {
            return Ok(());
        };
        tr.set_step_bound(2 * self.nodes.len() as u64 + 8);
        // A far ray arrives here already started at its entry (`Tracer::rebase_far`),
        // so its mid-plane crossings in f32 t stay apart.
        self.visit(tr, 0, self.root, t0, t1, 0)?;
        Ok(())
    }

    fn wireframe(&self) -> Option<Vec<WirePiece>> {
        // The children's edges along each axis lie on the 9 lines through the node at
        // {min, centre, max} of the other two axes; the 4 at its corners are the node's
        // own edges, so each interior node adds 5 per axis, each the node's length.
        // Interior nodes by depth and integer position: a line on a node's upper face
        // is left to the neighbour there when that one is subdivided too, since it
        // draws the same line (the same floats: both boxes come from the same halvings)
        // on its lower face.
        let mut interior = Vec::new();
        let mut stack = vec![(0u32, self.root, 0u32, [0u32; 3])];
        while let Some((n, b, d, pos)) = stack.pop() {
            let c = self.nodes[n as usize].child;
            if c & LEAF != 0 {
                continue;
            }
            interior.push((b, d, pos));
            for oct in 0..8 {
                let p = std::array::from_fn(|a| 2 * pos[a] + ((oct >> a) & 1) as u32);
                stack.push((c + oct as u32, child_box(&b, oct), d + 1, p));
            }
        }
        let subdivided: std::collections::HashSet<(u32, [u32; 3])> =
            interior.iter().map(|&(_, d, pos)| (d, pos)).collect();
        let mut out: Vec<WirePiece> = WirePiece::box_edges(&self.root).collect();
        for (b, d, pos) in interior {
            let mid = b.center();
            for axis in 0..3 {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let at = |k: usize, w: usize| [b.min[w], mid[w], b.max[w]][k];
                for (ku, kv) in [(1, 0), (1, 1), (1, 2), (0, 1), (2, 1)] {
                    let upper = [(ku, u), (kv, v)].into_iter().find(|&(k, _)| k == 2);
                    if let Some((_, w)) = upper {
                        let mut q = pos;
                        q[w] += 1;
                        if subdivided.contains(&(d, q)) {
                            continue;
                        }
                    }
                    let mut a = b.min;
                    a[u] = at(ku, u);
                    a[v] = at(kv, v);
                    let mut e = a;
                    e[axis] = b.max[axis];
                    out.push(WirePiece::segment(a, e, d + 1));
                }
            }
        }
        Some(out)
    }

    fn leaves(&self) -> Vec<LeafCell> {
        let all: std::sync::Arc<[u32]> = self.refs.as_slice().into();
        (0..self.leaf_box.len())
            .map(|l| LeafCell {
                bounds: self.leaf_box[l],
                depth: self.leaf_depth[l] as u32,
                objects: LeafObjects::new(
                    &all,
                    self.leaf_start[l] as usize..self.leaf_start[l + 1] as usize,
                ),
            })
            .collect()
    }

    fn stats(&self) -> StructureStats {
        let leaves = self.leaf_box.len() as u64;
        StructureStats {
            interior: self.collect_interior(),
            leaves,
            empty_leaves: (0..leaves as u32)
                .filter(|&l| self.leaf_objects(l).is_empty())
                .count() as u64,
            references: self.refs.len() as u64,
            max_depth: self.max_depth,
            // Traversal needs the nodes, the leaf offsets and the references.
            bytes: (self.nodes.len() * 4 + self.leaf_start.len() * 4 + self.refs.len() * 4) as u64,
            build_secs: self.build_secs,
            resolution: None,
        }
    }

    fn validate(&self, scene: &Scene) -> Result<(), Invalid> {
        if self.nodes.len() != 1 + 8 * self.collect_interior() as usize {
            return Err(Invalid::Table(TableRule::NodeCount));
        }
        known_objects(&self.refs, scene)?;
        // Each leaf's stored box is the one the traversal derives.
        let mut stack = vec![(0u32, self.root)];
        while let Some((n, b)) = stack.pop() {
            let c = self.nodes[n as usize].child;
            if c & LEAF != 0 {
                if self.leaf_box[(c & !LEAF) as usize] != b {
                    return Err(Invalid::Leaf {
                        leaf: (c & !LEAF) as usize,
                        rule: LeafRule::StaleBox,
                    });
                }
            } else {
                for oct in 0..8 {
                    stack.push((c + oct as u32, child_box(&b, oct)));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::poisson::{generate, PoissonParams};
    use crate::schemes::test_util::{assert_too_large_on_any_pool, pool};

    /// Built on several threads, the octree is the one-thread octree bit for bit: node
    /// links, leaf order, references, depths and boxes, for both inclusion rules and
    /// with refinement to the maximum depth.
    #[test]
    fn parallel_builds_equal_the_sequential_tree() {
        let scene = generate(&PoissonParams {
            // Large enough that the root's children build their own children in
            // parallel too.
            n: 60_000,
            rho: 0.05,
            radius: 1.0,
            seed: 5,
        })
        .expect("scene");
        let (one, four) = (pool(1), pool(4));
        for inclusion in [Inclusion::BBox, Inclusion::Exact] {
            for refine_to_min in [false, true] {
                let cfg = OctreeConfig {
                    refine_to_min,
                    max_depth: 5,
                    ..OctreeConfig::default()
                };
                let opts = BuildOptions {
                    inclusion,
                    ..BuildOptions::default()
                };
                let build = |p: &rayon::ThreadPool| {
                    p.install(|| Octree::build(&scene, &cfg, &opts))
                        .expect("build")
                };
                let (a, b) = (build(&one), build(&four));
                let links = |t: &Octree| t.nodes.iter().map(|n| n.child).collect::<Vec<_>>();
                assert!(a.leaf_box.len() > 1000, "{}", a.leaf_box.len());
                assert!(
                    links(&a) == links(&b),
                    "{inclusion:?} {refine_to_min}: nodes differ"
                );
                assert_eq!(a.leaf_start, b.leaf_start);
                assert_eq!(a.refs, b.refs);
                assert_eq!(a.leaf_depth, b.leaf_depth);
                assert_eq!(a.leaf_box, b.leaf_box);
                assert_eq!(a.max_depth, b.max_depth);
                b.validate(&scene).expect("valid");
            }
        }
        // Over the memory limit, both stop with the memory error.
        assert_too_large_on_any_pool(|o| Octree::build(&scene, &OctreeConfig::default(), o));
    }

    /// The parallel build shares one memory limit: a lopsided tree that fits on one
    /// thread fits on four, and one that does not fit fails on both. Here one big sphere,
    /// refined to the maximum depth, makes most of the nodes in an octant that holds one
    /// object of 20 001, so sharing the limit by objects would fail it.
    #[test]
    fn a_lopsided_tree_has_the_whole_limit_on_any_number_of_threads() {
        let mut rng = crate::rng::Pcg32::new(9, 9);
        let mut objects: Vec<Object> = (0..20_000)
            .map(|_| Object::Sphere {
                center: rng.in_box(Vec3::ZERO, Vec3::splat(10.0)),
                radius: 0.05,
            })
            .collect();
        objects.push(Object::Sphere {
            center: Vec3::splat(90.0),
            radius: 5.0,
        });
        let scene = Scene::from_objects("lopsided", objects);
        let cfg = OctreeConfig {
            max_depth: 7,
            refine_to_min: true,
            ..OctreeConfig::default()
        };
        let with_limit = |p: &rayon::ThreadPool, memory_limit| {
            let opts = BuildOptions {
                memory_limit,
                ..BuildOptions::default()
            };
            p.install(|| Octree::build(&scene, &cfg, &opts))
        };
        let (one, four) = (pool(1), pool(4));
        let whole = with_limit(&one, u64::MAX).expect("unlimited");
        let bytes = whole.charged_bytes();
        assert!(bytes > 1 << 18, "{bytes}");
        for p in [&one, &four] {
            let t = with_limit(p, bytes).expect("fits at its own size");
            assert_eq!(t.refs, whole.refs);
            assert!(matches!(
                with_limit(p, bytes / 2),
                Err(BuildError::TooLarge { .. })
            ));
        }
    }
}
