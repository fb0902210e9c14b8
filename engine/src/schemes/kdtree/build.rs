//! The kd-tree builder: the recursion over nodes, their items and the memory limit,
//! with the two children of large nodes built in parallel.

use super::split::{EventTable, Events, Side, Split};
use super::*;

/// An object's bounding box as the builder carries it: clipped to the node being split
/// or, within a subtree of at most [`EXACT_MAX`] objects, to that subtree's root.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Item {
    pub(super) lo: Vec3,
    pub(super) hi: Vec3,
    pub(super) id: u32,
}

/// Nodes with more objects than this choose a SAH split from [`BINS`] binned counts
/// on their longest axis (one pass over the objects, as in Wald 2007's binned BVH
/// builds); smaller nodes sweep their exact sorted event lists on all three axes
/// (Wald & Havran 2006), sorted once at the first such node and carried down, so
/// the leaves get the exact SAH planes. On 10^6 Poisson spheres, exact events at
/// every node took seven times as long, for n_i and n_s within 1%
/// (docs/PERFORMANCE.md).
pub(super) const EXACT_MAX: usize = 16;
/// Nodes with at least this many objects build their two children in parallel (on
/// rayon's pool, when it has more than one thread).
pub(super) const PARALLEL_MIN: usize = 8192;

pub(super) struct Builder<'a> {
    pub(super) objects: &'a [Object],
    pub(super) cfg: KdConfig,
    pub(super) max_depth: u32,
    pub(super) inclusion: Inclusion,
    /// The memory limit, shared with the builders of other subtrees.
    pub(super) meter: Meter<'a>,
    /// The items of every node still to be built, as a stack: a node's items are
    /// `buf[s..]`, and building it leaves `buf` truncated to `s`.
    pub(super) buf: Vec<Item>,
    /// Scratch for the right child's items during a split.
    pub(super) right: Vec<Item>,
    /// Whether the leaves' spheres will be packed (counted in the memory limit).
    pub(super) pack: bool,
    pub(super) tree: KdTree,
    /// Small nodes sort their own clipped boxes' events instead of carrying their
    /// parent's: the reference the tests compare the builder's tree with.
    #[cfg(test)]
    pub(super) sort_each_node: bool,
}

impl<'a> Builder<'a> {
    /// The memory limit's error, at what the tree holds so far.
    pub(super) fn too_large(&self) -> BuildError {
        let t = &self.tree;
        let bytes = structure_bytes(t.nodes.len(), t.leaf_nodes.len(), t.refs.len(), self.pack);
        self.meter.budget.too_large(bytes)
    }

    /// Adds an unbuilt node, charged to the memory limit; returns its index.
    pub(super) fn push_node(&mut self) -> Result<usize, BuildError> {
        let i = self.tree.nodes.len();
        if i >= 1 << 30 {
            return Err(self.too_large());
        }
        self.meter.charge(8)?;
        self.tree.nodes.push(KdNode { a: 0, b: 3 });
        Ok(i)
    }

    /// Makes `node` a leaf of the items `buf[s..]`, which it takes off `buf`.
    pub(super) fn make_leaf(
        &mut self,
        node: usize,
        s: usize,
        depth: u32,
    ) -> Result<(), BuildError> {
        let count = self.buf.len() - s;
        let start = self.reserve_refs(count)?;
        self.tree.refs.extend(self.buf[s..].iter().map(|it| it.id));
        self.buf.truncate(s);
        self.close_leaf(node, start, count, depth);
        Ok(())
    }

    /// Checks and charges a leaf of `count` references; returns where they start.
    fn reserve_refs(&mut self, count: usize) -> Result<usize, BuildError> {
        let start = self.tree.refs.len();
        if count >= 1 << 30 || start + count > u32::MAX as usize {
            return Err(self.too_large());
        }
        self.meter.charge(structure_bytes(0, 1, count, self.pack))?;
        Ok(start)
    }

    /// Whether a node of `n` objects at `depth` is a leaf without a split search: empty,
    /// within the leaf size, or at the depth limit.
    fn leaf_by_rule(&self, n: usize, depth: u32) -> bool {
        n == 0 || n <= self.cfg.leaf_size as usize || depth >= self.max_depth
    }

    /// Whether a child with box `b` keeps object `id` that straddles its plane: always
    /// with bounding-box inclusion, only if the object meets the box with exact.
    fn keeps(&self, id: u32, b: &Aabb) -> bool {
        self.inclusion != Inclusion::Exact || self.objects[id as usize].overlaps_box_exact(b)
    }

    /// Makes `node` the interior node of `split`, its upper child at node `above` (the
    /// lower one follows it).
    fn make_interior(&mut self, node: usize, split: Split, above: usize) {
        self.tree.nodes[node] = KdNode {
            a: split.pos.to_bits(),
            b: ((above as u32) << 2) | split.axis as u32,
        };
    }

    /// Makes `node` the leaf of the `count` references from `start`.
    fn close_leaf(&mut self, node: usize, start: usize, count: usize, depth: u32) {
        self.tree.nodes[node] = KdNode {
            a: start as u32,
            b: ((count as u32) << 2) | 3,
        };
        self.tree.leaf_nodes.push(node as u32);
        self.tree.max_depth = self.tree.max_depth.max(depth);
    }

    /// Splits the items of `buf[s..e]`: the left child's are pushed onto `buf`, the
    /// right child's onto `right`. Straddling objects are clipped to each child; with
    /// exact inclusion an object that misses a child's box is dropped from it.
    pub(super) fn partition(&mut self, s: usize, e: usize, split: Split, lb: &Aabb, rb: &Aabb) {
        for i in s..e {
            let it = self.buf[i];
            match split.side(&it) {
                Side::Left => self.buf.push(it),
                Side::Right => self.right.push(it),
                Side::Both => {
                    if self.keeps(it.id, lb) {
                        self.buf.push(Item {
                            lo: it.lo,
                            hi: it.hi.min(lb.max),
                            id: it.id,
                        });
                    }
                    if self.keeps(it.id, rb) {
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
    pub(super) fn child(&self, items: Vec<Item>) -> Self {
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
            #[cfg(test)]
            sort_each_node: self.sort_each_node,
        }
    }

    /// Builds the whole tree over box `nb` from `buf`, its root at depth `depth`.
    pub(super) fn run(mut self, nb: Aabb, depth: u32) -> Result<KdTree, BuildError> {
        self.push_node()?;
        self.build(0, nb, 0, depth)?;
        self.meter.settle()?;
        Ok(self.tree)
    }

    /// Appends a subtree built by [`Self::child`] after the nodes so far, shifting its
    /// node and reference indices; returns the index of its root.
    pub(super) fn append(&mut self, sub: KdTree) -> Result<usize, BuildError> {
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
    pub(super) fn build(
        &mut self,
        node: usize,
        nb: Aabb,
        s: usize,
        depth: u32,
    ) -> Result<(), BuildError> {
        let e = self.buf.len();
        let n = e - s;
        if self.leaf_by_rule(n, depth) {
            return self.make_leaf(node, s, depth);
        }
        #[cfg(test)]
        let carry = !self.sort_each_node;
        #[cfg(not(test))]
        let carry = true;
        if self.cfg.split == KdSplit::Sah && n <= EXACT_MAX && carry {
            return self.build_small(node, nb, s, depth);
        }
        let split = match self.cfg.split {
            // Only the tests' reference build gets here with a small node.
            KdSplit::Sah if n <= EXACT_MAX => self
                .sah_exact(&nb, s)
                .filter(|&(_, c)| c < self.cfg.intersection_cost * n as f32)
                .map(|(sp, _)| sp),
            KdSplit::Sah => {
                let leaf_cost = self.cfg.intersection_cost * n as f32;
                // The longest axis first: large nodes are split across it almost
                // always, at a third of the cost of binning all three. When it has no
                // split worth making (objects that all span it, such as long thin
                // triangles or walls), the other two axes are binned too.
                let long = nb.extent().max_position();
                let mut found = self.sah_binned(&nb, s, long);
                if found.as_ref().is_none_or(|b| b.1 >= leaf_cost) {
                    for axis in (0..3).filter(|&a| a != long) {
                        let other = self.sah_binned(&nb, s, axis);
                        if let Some(o) = other {
                            if found.as_ref().is_none_or(|b| o.1 < b.1) {
                                found = Some(o);
                            }
                        }
                    }
                }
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
        let (lb, rb) = split.children(&nb);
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
            self.make_interior(node, split, above);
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
        self.make_interior(node, split, above);
        self.build(above, rb, s, depth + 1)
    }

    /// Builds node `node` over box `nb` from the items `buf[s..]`, at most
    /// [`EXACT_MAX`] of them, with the SAH: their events are sorted once, and each
    /// node below keeps its parent's events of the objects it holds, in order, so
    /// that the sweeps need no sort (Wald & Havran 2006's O(N log N) scheme). The
    /// items keep their boxes as clipped to this node. The tree is the one that
    /// sorting each node's own clipped boxes would give (a test compares them): a box
    /// clipped to a node below differs from this one only where it is cut at one of
    /// that node's faces, where the sweep counts an event the same on either side,
    /// and the cut never makes it flat (an object that only touches a split plane
    /// goes to the one side that holds it), so the side of a plane it lies on is the
    /// same too.
    fn build_small(
        &mut self,
        node: usize,
        nb: Aabb,
        s: usize,
        depth: u32,
    ) -> Result<(), BuildError> {
        let n = self.buf.len() - s;
        debug_assert!(n <= EXACT_MAX);
        let mut items = [Item::default(); EXACT_MAX];
        items[..n].copy_from_slice(&self.buf[s..]);
        self.buf.truncate(s);
        let (table, events) = Events::of(&items[..n], &nb);
        self.small(
            node,
            nb,
            &items,
            &table,
            ((1u32 << n) - 1) as u16,
            events,
            depth,
        )
    }

    /// Builds node `node` over box `nb` from the items of `set` (bit `i` for
    /// `items[i]`), whose events are `ev` in table `t`: [`Self::build`]'s rules for a
    /// node of the SAH.
    #[allow(clippy::too_many_arguments)]
    fn small(
        &mut self,
        node: usize,
        nb: Aabb,
        items: &[Item; EXACT_MAX],
        t: &EventTable,
        set: u16,
        ev: Events,
        depth: u32,
    ) -> Result<(), BuildError> {
        let n = set.count_ones() as usize;
        let split = if self.leaf_by_rule(n, depth) {
            None
        } else {
            let leaf_cost = self.cfg.intersection_cost * n as f32;
            self.sweep_cut(&nb, t, &ev, n)
                .filter(|&(_, c, _)| c < leaf_cost)
                .map(|(sp, _, cut)| (sp, cut))
        };
        let Some((split, cut)) = split else {
            return self.small_leaf(node, items, set, depth);
        };
        let (lb, rb) = split.children(&nb);
        let (mut left, mut right) = (0u16, 0u16);
        let mut rest = set;
        while rest != 0 {
            let bit = rest & rest.wrapping_neg();
            rest ^= bit;
            let it = &items[bit.trailing_zeros() as usize];
            match split.side(it) {
                Side::Left => left |= bit,
                Side::Right => right |= bit,
                Side::Both => {
                    if self.keeps(it.id, &lb) {
                        left |= bit;
                    }
                    if self.keeps(it.id, &rb) {
                        right |= bit;
                    }
                }
            }
        }
        if left == set && right == set {
            // No object separated: splitting further cannot help.
            return self.small_leaf(node, items, set, depth);
        }
        let below = self.push_node()?;
        self.small(
            below,
            lb,
            items,
            t,
            left,
            ev.child(t, set & !left, split, cut, false),
            depth + 1,
        )?;
        let above = self.push_node()?;
        self.make_interior(node, split, above);
        self.small(
            above,
            rb,
            items,
            t,
            right,
            ev.child(t, set & !right, split, cut, true),
            depth + 1,
        )
    }

    /// Makes `node` the leaf of the items of `set`, in their order in `items`.
    fn small_leaf(
        &mut self,
        node: usize,
        items: &[Item; EXACT_MAX],
        set: u16,
        depth: u32,
    ) -> Result<(), BuildError> {
        let n = set.count_ones() as usize;
        let start = self.reserve_refs(n)?;
        let mut rest = set;
        while rest != 0 {
            self.tree
                .refs
                .push(items[rest.trailing_zeros() as usize].id);
            rest &= rest - 1;
        }
        self.close_leaf(node, start, n, depth);
        Ok(())
    }
}
