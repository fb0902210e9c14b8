//! The BVH's invariants: object references, leaf reachability and depth, box
//! nesting, and the traversal stack's bound.

use super::cwbvh::*;
use super::*;

impl Bvh {
    /// The invariants [`Scheme::validate`] checks.
    pub(super) fn check(&self, scene: &Scene) -> Result<(), Invalid> {
        if scene.objects.len() != self.n_objects {
            return Err(Invalid::OtherScene {
                built: self.n_objects,
                scene: scene.objects.len(),
            });
        }
        // Every object is referenced by exactly one leaf (no spatial splits).
        let mut refs = vec![0u32; self.n_objects];
        for &o in &self.leaf_objects {
            let r = refs.get_mut(o as usize).ok_or(Invalid::UnknownObject {
                object: o,
                n_objects: self.n_objects,
            })?;
            *r += 1;
        }
        if let Some((o, r)) = refs.iter().enumerate().find(|(_, &r)| r != 1) {
            return Err(Invalid::Referenced {
                object: o,
                leaves: *r,
            });
        }
        // Each leaf is reached exactly once, its box holds its objects' boxes, and its
        // depth is within the recorded maximum.
        let mut seen = vec![false; self.leaf_count()];
        let mut err = None;
        self.for_each_leaf(|leaf, bounds, depth| {
            if err.is_some() {
                return;
            }
            let l = leaf as usize;
            if l >= seen.len() || seen[l] {
                err = Some(Invalid::Leaf {
                    leaf: l,
                    rule: LeafRule::ReachedTwice,
                });
                return;
            }
            seen[l] = true;
            if depth > self.max_depth {
                err = Some(Invalid::Leaf {
                    leaf: l,
                    rule: LeafRule::TooDeep {
                        depth,
                        max: self.max_depth,
                    },
                });
            }
            for &o in self.leaf_ids(leaf) {
                let ob = scene.objects[o as usize].bounds();
                if !box_holds(&bounds, &ob) {
                    err = Some(Invalid::Leaf {
                        leaf: l,
                        rule: LeafRule::DoesNotHold {
                            leaf_box: bounds,
                            object: o,
                            object_box: ob,
                        },
                    });
                }
            }
        });
        if let Some(e) = err {
            return Err(e);
        }
        if let Some(l) = seen.iter().position(|s| !s) {
            return Err(Invalid::Leaf {
                leaf: l,
                rule: LeafRule::Unreachable,
            });
        }
        let all = scene
            .objects
            .iter()
            .fold(Aabb::EMPTY, |b, o| b.union(o.bounds()));
        if !box_holds(&self.root, &all) {
            return Err(Invalid::RootTooSmall {
                root: self.root,
                objects: all,
            });
        }
        // The traversal keeps at most one pending sibling per BVH2 level and seven per
        // CWBVH level; a deeper tree could overflow the fixed stack on some rays.
        let per_level = if self.kind == BvhKind::CwBvh { 7 } else { 1 };
        if self.max_depth as usize * per_level > STACK_CAPACITY {
            return Err(Invalid::TooDeep {
                depth: self.max_depth,
                capacity: STACK_CAPACITY,
            });
        }
        match &self.tree {
            BvhTree::Empty => Ok(()),
            BvhTree::Bvh2(t) => validate_bvh2_nesting(t),
            BvhTree::CwBvh(t) => validate_cwbvh_nesting(t),
        }
    }
}

/// Every BVH2 child box lies inside its parent's box (exactly: obvhs refits parents as
/// unions of their children).
pub(super) fn validate_bvh2_nesting(t: &Bvh2) -> Result<(), Invalid> {
    let mut todo = vec![0usize];
    let mut visited = 0usize;
    while let Some(i) = todo.pop() {
        visited += 1;
        if visited > t.nodes.len() {
            return Err(Invalid::Cycle);
        }
        let node = &t.nodes[i];
        if node.is_leaf() {
            continue;
        }
        let parent = from_obvhs(node.aabb());
        for c in [node.first_index as usize, node.first_index as usize + 1] {
            let child = t
                .nodes
                .get(c)
                .ok_or(Invalid::Dangling { node: i, child: c })?;
            let cb = from_obvhs(child.aabb());
            if !box_holds(&parent, &cb) {
                return Err(Invalid::Nesting {
                    node: i,
                    child: c,
                    child_box: cb,
                    parent,
                });
            }
            todo.push(c);
        }
    }
    Ok(())
}

/// Every CWBVH node's decoded child boxes lie inside the box its parent decodes for it,
/// up to one quantisation step of the node: the node's own frame starts at its exact
/// minimum but rounds its maximum up to whole steps.
pub(super) fn validate_cwbvh_nesting(t: &CwBvh) -> Result<(), Invalid> {
    // (node, its parent's index and the box the parent gives it)
    let mut todo = vec![(0usize, None::<(usize, Aabb)>)];
    let mut visited = 0usize;
    while let Some((i, parent)) = todo.pop() {
        visited += 1;
        if visited > t.nodes.len() {
            return Err(Invalid::Cycle);
        }
        let node = t.nodes.get(i).ok_or(Invalid::Dangling {
            node: parent.map_or(0, |p| p.0),
            child: i,
        })?;
        let e = Vec3::from(cw_extent(node));
        for slot in 0..8 {
            if node.is_child_empty(slot) {
                continue;
            }
            let b = cw_child_cell(node, slot);
            if let Some((_, pb)) = parent {
                // One step of slack on the high side, plus f32 rounding on both.
                let slack = pb.min.abs().max(pb.max.abs()) * 1e-6;
                let grown = Aabb::new(pb.min - slack, pb.max + e + slack);
                if !box_holds(&grown, &b) {
                    return Err(Invalid::Nesting {
                        node: i,
                        child: slot,
                        child_box: b,
                        parent: pb,
                    });
                }
            }
            if cw_is_inner(node, slot) {
                todo.push((node.child_node_index(slot) as usize, Some((i, b))));
            }
        }
    }
    if visited != t.nodes.len() {
        return Err(Invalid::Table(TableRule::NodesReachable {
            reachable: visited,
            nodes: t.nodes.len(),
        }));
    }
    Ok(())
}
