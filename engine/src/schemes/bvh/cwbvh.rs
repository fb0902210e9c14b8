//! Decoding the compressed 8-wide BVH's quantised child boxes, and making them
//! conservative.

use super::traverse::{clip, RayLanes};
use super::*;

/// The world-space scale of one quantisation step of a CWBVH node, per axis.
#[inline]
pub(super) fn cw_extent(node: &CwBvhNode) -> Vec3A {
    node.compute_extent()
}

/// Decodes child `slot`'s quantised box: `p + q · e` per plane (Ylitie et al. 2017, §3.1),
/// the same arithmetic as `CwBvhNode::child_aabb`. Traversal, `leaves()` and
/// validation all decode through here, so they agree to the bit.
#[inline(always)]
pub(super) fn cw_child_box(node: &CwBvhNode, slot: usize, e: Vec3A, p: Vec3A) -> obvhs::aabb::Aabb {
    let lo = Vec3A::new(
        node.child_min_x[slot] as f32,
        node.child_min_y[slot] as f32,
        node.child_min_z[slot] as f32,
    );
    let hi = Vec3A::new(
        node.child_max_x[slot] as f32,
        node.child_max_y[slot] as f32,
        node.child_max_z[slot] as f32,
    );
    obvhs::aabb::Aabb::new(lo * e + p, hi * e + p)
}

/// Child `slot`'s decoded box as our box.
pub(super) fn cw_child_cell(node: &CwBvhNode, slot: usize) -> Aabb {
    from_obvhs(&cw_child_box(node, slot, cw_extent(node), node.p.into()))
}

/// True for a CWBVH child slot that holds an interior node.
#[inline]
pub(super) fn cw_is_inner(node: &CwBvhNode, slot: usize) -> bool {
    node.imask & (1 << slot) != 0
}

/// Widens CWBVH child `slot` of `node` by whole quantisation steps until its decoded
/// box holds `exact`. The f32 round trip of quantisation can lose an ulp; this makes
/// the decoded boxes conservative, so no hit is ever culled. Returns false if the
/// 8-bit range does not allow it (validation then reports the leak).
pub(super) fn cw_widen_slot(node: &mut CwBvhNode, slot: usize, exact: &Aabb) -> bool {
    // 256 steps per plane cover the whole 8-bit range, so the loop always ends.
    for _ in 0..256 {
        let b = cw_child_cell(node, slot);
        if box_holds(&b, exact) {
            return true;
        }
        let mins = [
            &mut node.child_min_x[slot],
            &mut node.child_min_y[slot],
            &mut node.child_min_z[slot],
        ];
        let mut moved = false;
        for (a, q) in mins.into_iter().enumerate() {
            if b.min[a] > exact.min[a] && *q > 0 {
                *q -= 1;
                moved = true;
            }
        }
        let maxs = [
            &mut node.child_max_x[slot],
            &mut node.child_max_y[slot],
            &mut node.child_max_z[slot],
        ];
        for (a, q) in maxs.into_iter().enumerate() {
            if b.max[a] < exact.max[a] && *q < u8::MAX {
                *q += 1;
                moved = true;
            }
        }
        if !moved {
            return false;
        }
    }
    false
}

/// The ray's intervals `(t0, t1)` in all eight decoded child boxes of `node` (empty
/// slots included; `t0 > t1` means a miss), clipped to `[t_min, t_max]`.
/// Bit-identical to `clip(&cw_child_box(..))` per slot; the fast path is laid out as
/// structure-of-arrays so the compiler can run the eight slabs in SIMD lanes.
#[inline(always)]
pub(super) fn cw_clip_children(
    node: &CwBvhNode,
    ray: &Ray,
    lanes: &RayLanes,
) -> ([f32; 8], [f32; 8]) {
    let mut t0 = [ray.t_min; 8];
    let mut t1 = [f32::INFINITY; 8];
    if !lanes.fast {
        let (e, p) = (cw_extent(node), Vec3A::from(node.p));
        for slot in 0..8 {
            if let Some((a, b)) = clip(&cw_child_box(node, slot, e, p), ray, lanes) {
                (t0[slot], t1[slot]) = (a, b);
            } else {
                (t0[slot], t1[slot]) = (f32::INFINITY, f32::NEG_INFINITY);
            }
        }
        return (t0, t1);
    }
    let e = cw_extent(node);
    let p = Vec3A::from(node.p);
    let planes = [
        (&node.child_min_x, &node.child_max_x),
        (&node.child_min_y, &node.child_max_y),
        (&node.child_min_z, &node.child_max_z),
    ];
    for (a, (q_lo, q_hi)) in planes.into_iter().enumerate() {
        let (ea, pa, oa, ia) = (e[a], p[a], lanes.origin[a], lanes.inv_dir[a]);
        for c in 0..8 {
            // Decode the two planes (q · e + p), then their ray distances.
            let ta = (q_lo[c] as f32 * ea + pa - oa) * ia;
            let tb = (q_hi[c] as f32 * ea + pa - oa) * ia;
            // No NaN can occur here (finite inverse direction), so the order of the
            // minima and maxima does not change the result.
            t0[c] = t0[c].max(ta.min(tb));
            t1[c] = t1[c].min(ta.max(tb));
        }
    }
    // As in `clip`: the far distance is scaled by 1 + 2γ₃, then clipped to t_max.
    for t in &mut t1 {
        *t = (*t * ROBUST_FAR).min(ray.t_max);
    }
    (t0, t1)
}

/// Makes every CWBVH child box of `node_index` and below hold the exact union of its
/// objects' boxes (see [`cw_widen_slot`]), returning the node's exact box.
pub(super) fn cw_make_conservative(
    tree: &mut CwBvh,
    prims: &[obvhs::aabb::Aabb],
    node_index: usize,
) -> obvhs::aabb::Aabb {
    let mut total = obvhs::aabb::Aabb::INVALID;
    for slot in 0..8 {
        let node = tree.nodes[node_index];
        if node.is_child_empty(slot) {
            continue;
        }
        let exact = if cw_is_inner(&node, slot) {
            cw_make_conservative(tree, prims, node.child_node_index(slot) as usize)
        } else {
            let (first, count) = node.child_primitives(slot);
            (first..first + count).fold(obvhs::aabb::Aabb::INVALID, |b, k| {
                b.union(&prims[tree.primitive_indices[k as usize] as usize])
            })
        };
        cw_widen_slot(&mut tree.nodes[node_index], slot, &from_obvhs(&exact));
        total = total.union(&exact);
    }
    total
}
