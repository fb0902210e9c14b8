//! The kd-tree's stack-based front-to-back traversal.

use super::*;

impl KdTree {
    /// Traces one ray through the tree (see [`Scheme::trace`]).
    pub(super) fn traverse<S: TraceSink>(&self, tr: &mut Tracer<'_, S>) -> Result<(), TraceError> {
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
}
