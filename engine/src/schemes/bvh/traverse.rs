//! The front-to-back traversals of the BVH2 and the CWBVH, with their fixed stack.

use super::cwbvh::*;
use super::*;

/// One pending node or leaf with the ray interval in its box.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Entry {
    pub(super) id: u32,
    pub(super) t0: f32,
    pub(super) t1: f32,
}

/// A fixed-size stack whose overflow is an error.
pub(super) struct Stack {
    pub(super) items: [Entry; STACK_CAPACITY],
    pub(super) len: usize,
}

impl Stack {
    pub(super) fn new() -> Self {
        Self {
            items: [Entry::default(); STACK_CAPACITY],
            len: 0,
        }
    }

    #[inline]
    pub(super) fn push(&mut self, e: Entry) -> Result<(), TraceError> {
        let slot = self
            .items
            .get_mut(self.len)
            .ok_or(TraceError::StackOverflow(STACK_CAPACITY))?;
        *slot = e;
        self.len += 1;
        Ok(())
    }

    #[inline]
    pub(super) fn pop(&mut self) -> Option<Entry> {
        self.len = self.len.checked_sub(1)?;
        Some(self.items[self.len])
    }
}
/// The ray in SIMD lanes, for clipping against obvhs's boxes without conversion.
pub(super) struct RayLanes {
    pub(super) origin: Vec3A,
    pub(super) inv_dir: Vec3A,
    /// All of `1 / dir` is finite, so no slab product can be `0 · ∞ = NaN` and the
    /// SIMD minima and maxima equal `f32::min` / `f32::max`.
    pub(super) fast: bool,
}

impl RayLanes {
    pub(super) fn new(ray: &Ray) -> Self {
        Self {
            origin: ray.origin.into(),
            inv_dir: ray.inv_dir.into(),
            fast: ray.inv_dir.is_finite(),
        }
    }
}

/// The ray's interval in `b`, clipped to `[t_min, t_max]`: bit-identical to
/// [`Aabb::clip`] (same products, same minima and maxima), but branch-free SIMD for
/// every ray that is not axis-parallel; those take `Aabb::clip` itself.
#[inline(always)]
pub(super) fn clip(b: &obvhs::aabb::Aabb, ray: &Ray, lanes: &RayLanes) -> Option<(f32, f32)> {
    if !lanes.fast {
        return from_obvhs(b).clip(ray);
    }
    let ta = (b.min - lanes.origin) * lanes.inv_dir;
    let tb = (b.max - lanes.origin) * lanes.inv_dir;
    let t0 = ta.min(tb).max_element().max(ray.t_min);
    let t1 = (ta.max(tb).min_element() * ROBUST_FAR).min(ray.t_max);
    (t0 <= t1).then_some((t0, t1))
}
impl Bvh {
    /// Front-to-back traversal of the binary BVH.
    pub(super) fn trace_bvh2<S: TraceSink>(
        &self,
        tree: &Bvh2,
        tracer: &mut Tracer<'_, S>,
    ) -> Result<(), TraceError> {
        let ray = tracer.ray;
        let lanes = RayLanes::new(&ray);
        let root = &tree.nodes[0];
        // Clip the ray to the root box; a miss visits nothing.
        let Some((t0, t1)) = clip(root.aabb(), &ray, &lanes) else {
            return Ok(());
        };
        let root = Entry {
            id: self.bvh2_id(root, 0),
            t0,
            t1,
        };
        self.walk(tracer, root, |id, tracer, stack, next| {
            let first = tree.nodes[id as usize].first_index as usize;
            let mut near = self.bvh2_child(tree, first, &ray, &lanes, tracer.t_best);
            let mut far = self.bvh2_child(tree, first + 1, &ray, &lanes, tracer.t_best);
            // Order the children by entry distance so the nearer one goes first.
            if let (Some(a), Some(b)) = (near, far) {
                if b.t0 < a.t0 {
                    std::mem::swap(&mut near, &mut far);
                }
            }
            match (near, far) {
                (Some(a), Some(b)) => {
                    stack.push(b)?;
                    *next = Some(a);
                }
                (Some(a), None) | (None, Some(a)) => *next = Some(a),
                (None, None) => {}
            }
            Ok(())
        })
    }

    /// The loop both layouts share: take the near child kept from the last step (else
    /// the top of the stack), prune it if a hit found since lies before its box, test a
    /// leaf's objects (other leaves may overlap it, so a hit does not stop the walk), or
    /// let `expand` push an interior node's children and pick the next one.
    #[inline(always)]
    pub(super) fn walk<S: TraceSink>(
        &self,
        tracer: &mut Tracer<'_, S>,
        root: Entry,
        mut expand: impl FnMut(
            u32,
            &mut Tracer<'_, S>,
            &mut Stack,
            &mut Option<Entry>,
        ) -> Result<(), TraceError>,
    ) -> Result<(), TraceError> {
        let mut stack = Stack::new();
        let mut next = Some(root);
        loop {
            tracer.step()?;
            let Some(e) = next.take().or_else(|| stack.pop()) else {
                return Ok(());
            };
            if e.t0 > tracer.t_best {
                continue;
            }
            if e.id & LEAF_BIT != 0 {
                let leaf = e.id & !LEAF_BIT;
                let l = leaf as usize;
                let range = self.leaf_offsets[l] as usize..self.leaf_offsets[l + 1] as usize;
                let packed = self.packed.get(range.clone());
                tracer.visit_leaf_packed(leaf, e.t0, e.t1, &self.leaf_objects[range], packed);
                continue;
            }
            tracer.enter_inner(e.id);
            expand(e.id, tracer, &mut stack, &mut next)?;
        }
    }

    /// The stack id of BVH2 node `i`.
    #[inline]
    pub(super) fn bvh2_id(&self, node: &Bvh2Node, i: usize) -> u32 {
        if node.is_leaf() {
            self.node_leaf[i] | LEAF_BIT
        } else {
            i as u32
        }
    }

    /// Clips the ray to BVH2 node `i`'s box; `None` if it misses or starts past `t_best`.
    #[inline]
    pub(super) fn bvh2_child(
        &self,
        tree: &Bvh2,
        i: usize,
        ray: &Ray,
        lanes: &RayLanes,
        t_best: f32,
    ) -> Option<Entry> {
        let node = &tree.nodes[i];
        let (t0, t1) = clip(node.aabb(), ray, lanes)?;
        (t0 <= t_best).then(|| Entry {
            id: self.bvh2_id(node, i),
            t0,
            t1,
        })
    }

    /// Front-to-back traversal of the compressed wide BVH.
    pub(super) fn trace_cwbvh<S: TraceSink>(
        &self,
        tree: &CwBvh,
        tracer: &mut Tracer<'_, S>,
    ) -> Result<(), TraceError> {
        let ray = tracer.ray;
        let lanes = RayLanes::new(&ray);
        // Clip the ray to the exact root box; a miss visits nothing.
        let Some((t0, t1)) = clip(&to_obvhs(&self.root), &ray, &lanes) else {
            return Ok(());
        };
        self.walk(
            tracer,
            Entry { id: 0, t0, t1 },
            |id, tracer, stack, next| {
                let node = &tree.nodes[id as usize];
                // Decode all eight child boxes and clip the ray to them.
                let (c0s, c1s) = cw_clip_children(node, &ray, &lanes);
                let mut leaf = self.node_leaf[id as usize];
                // Children hit before t_best, kept sorted by entry distance, farthest first.
                let mut hits = [Entry::default(); 8];
                let mut n_hits = 0;
                for slot in 0..8 {
                    if node.is_child_empty(slot) {
                        continue;
                    }
                    let id = if cw_is_inner(node, slot) {
                        node.child_node_index(slot)
                    } else {
                        // Leaf children are numbered in slot order from the node's first leaf.
                        leaf += 1;
                        (leaf - 1) | LEAF_BIT
                    };
                    let (c0, c1) = (c0s[slot], c1s[slot]);
                    if c0 > c1 || c0 > tracer.t_best {
                        continue;
                    }
                    // Insert by descending entry distance so the nearest ends up last.
                    let mut k = n_hits;
                    while k > 0 && hits[k - 1].t0 < c0 {
                        hits[k] = hits[k - 1];
                        k -= 1;
                    }
                    hits[k] = Entry { id, t0: c0, t1: c1 };
                    n_hits += 1;
                }
                if let Some((nearest, rest)) = hits[..n_hits].split_last() {
                    // Push the farther children; go on with the nearest one directly.
                    for &h in rest {
                        stack.push(h)?;
                    }
                    *next = Some(*nearest);
                }
                Ok(())
            },
        )
    }
}
