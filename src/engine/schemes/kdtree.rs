//! kd-tree: an O(N log N) SAH builder with an empty-space bonus (Wald & Havran 2006),
//! an "extrema" builder that cuts empty space off at the objects' extrema (the paper's
//! §4.3), 8-byte nodes as in pbrt, and a stack-based front-to-back traversal.

use super::{BuildError, BuildOptions, Inclusion, LeafCell, Scheme, StructureStats};
use crate::engine::geom::Aabb;
use crate::engine::object::Object;
use crate::engine::scene::Scene;
use crate::engine::trace::{TraceError, TraceSink, Tracer};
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
/// `above_child << 2 | axis`. Leaf: `a` is the leaf index and `b` is 3.
#[derive(Clone, Copy, Debug)]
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
}

/// A kd-tree.
#[derive(Clone, Debug)]
pub struct KdTree {
    /// The root box (the scene box).
    pub root: Aabb,
    nodes: Vec<KdNode>,
    leaf_start: Vec<u32>,
    refs: Vec<u32>,
    max_depth: u32,
    /// Build time, set by [`super::Accel::build`].
    pub build_secs: f64,
}

/// A split candidate event; sorted by position, then End < Planar < Start.
#[derive(Clone, Copy, Debug)]
struct Ev {
    pos: f32,
    obj: u32,
    kind: u8,
}
const END: u8 = 0;
const PLANAR: u8 = 1;
const START: u8 = 2;

#[inline]
fn ev_order(x: &Ev, y: &Ev) -> std::cmp::Ordering {
    x.pos.total_cmp(&y.pos).then(x.kind.cmp(&y.kind))
}

fn push_events(out: &mut [Vec<Ev>; 3], obj: u32, b: &Aabb) {
    for (a, list) in out.iter_mut().enumerate() {
        if b.min[a] == b.max[a] {
            list.push(Ev {
                pos: b.min[a],
                obj,
                kind: PLANAR,
            });
        } else {
            list.push(Ev {
                pos: b.min[a],
                obj,
                kind: START,
            });
            list.push(Ev {
                pos: b.max[a],
                obj,
                kind: END,
            });
        }
    }
}

const BOTH: u8 = 0;
const LEFT: u8 = 1;
const RIGHT: u8 = 2;

struct Split {
    axis: usize,
    pos: f32,
    planar_left: bool,
}

struct Builder<'a> {
    objects: &'a [Object],
    boxes: Vec<Aabb>,
    cfg: KdConfig,
    max_depth: u32,
    inclusion: Inclusion,
    limit: u64,
    side: Vec<u8>,
    tree: KdTree,
}

impl Builder<'_> {
    fn bytes(&self) -> u64 {
        (self.tree.nodes.len() * 8 + self.tree.leaf_start.len() * 4 + self.tree.refs.len() * 4)
            as u64
    }

    fn make_leaf(&mut self, node: usize, objs: &[u32], depth: u32) {
        let leaf = self.tree.leaf_start.len() as u32 - 1;
        self.tree.nodes[node] = KdNode { a: leaf, b: 3 };
        self.tree.refs.extend_from_slice(objs);
        self.tree.leaf_start.push(self.tree.refs.len() as u32);
        self.tree.max_depth = self.tree.max_depth.max(depth);
    }

    /// The SAH sweep over one axis's sorted events (Wald & Havran 2006, §4.2).
    fn sah(&self, nb: &Aabb, ev: &[Vec<Ev>; 3], n: usize) -> Option<(Split, f32)> {
        let sa = nb.surface_area();
        if sa.is_nan() || sa <= 0.0 {
            return None;
        }
        let (ct, ci, eb) = (
            self.cfg.traversal_cost,
            self.cfg.intersection_cost,
            self.cfg.empty_bonus,
        );
        let mut best: Option<(Split, f32)> = None;
        for (axis, list) in ev.iter().enumerate() {
            if nb.max[axis] <= nb.min[axis] {
                continue;
            }
            let (mut nl, mut nr) = (0usize, n);
            let mut i = 0;
            while i < list.len() {
                let p = list[i].pos;
                let (mut pe, mut pp, mut ps) = (0, 0, 0);
                while i < list.len() && list[i].pos == p && list[i].kind == END {
                    pe += 1;
                    i += 1;
                }
                while i < list.len() && list[i].pos == p && list[i].kind == PLANAR {
                    pp += 1;
                    i += 1;
                }
                while i < list.len() && list[i].pos == p && list[i].kind == START {
                    ps += 1;
                    i += 1;
                }
                let np = pp;
                nr -= pp + pe;
                if p > nb.min[axis] && p < nb.max[axis] {
                    let mut lb = *nb;
                    lb.max[axis] = p;
                    let mut rb = *nb;
                    rb.min[axis] = p;
                    let (pl, pr) = (lb.surface_area() / sa, rb.surface_area() / sa);
                    // The bonus discounts the intersection term only (as pbrt does), so
                    // cutting off a sliver of empty space is never free.
                    let cost = |l: usize, r: usize| {
                        let lambda = if l == 0 || r == 0 { 1.0 - eb } else { 1.0 };
                        ct + lambda * ci * (pl * l as f32 + pr * r as f32)
                    };
                    let (cl, cr) = (cost(nl + np, nr), cost(nl, nr + np));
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

    /// The §4.3 rule: cut the largest empty slab off, else split at the extremum
    /// nearest the spatial median of the longest axis.
    fn extrema(&self, nb: &Aabb, ev: &[Vec<Ev>; 3], n: usize) -> Option<Split> {
        let ext = nb.extent();
        let mut best: Option<(f32, Split)> = None;
        for (axis, list) in ev.iter().enumerate() {
            if ext[axis] <= 0.0 || list.is_empty() {
                continue;
            }
            let lo = list[0].pos;
            let hi = list[list.len() - 1].pos;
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
        if n <= (self.cfg.leaf_size as usize).max(1) {
            return None;
        }
        let axis = ext.max_position();
        let median = nb.center()[axis];
        ev[axis]
            .iter()
            .filter(|e| e.pos > nb.min[axis] && e.pos < nb.max[axis])
            .min_by(|x, y| (x.pos - median).abs().total_cmp(&(y.pos - median).abs()))
            .map(|e| Split {
                axis,
                pos: e.pos,
                planar_left: true,
            })
    }

    fn build(
        &mut self,
        node: usize,
        nb: Aabb,
        objs: Vec<u32>,
        ev: [Vec<Ev>; 3],
        depth: u32,
    ) -> Result<(), BuildError> {
        let n = objs.len();
        if n == 0 || n <= self.cfg.leaf_size as usize || depth >= self.max_depth {
            self.make_leaf(node, &objs, depth);
            return Ok(());
        }
        let split = match self.cfg.split {
            KdSplit::Sah => match self.sah(&nb, &ev, n) {
                Some((s, c)) if c < self.cfg.intersection_cost * n as f32 => Some(s),
                _ => None,
            },
            KdSplit::Extrema => self.extrema(&nb, &ev, n),
        };
        let Some(split) = split else {
            self.make_leaf(node, &objs, depth);
            return Ok(());
        };
        let Split {
            axis,
            pos,
            planar_left,
        } = split;
        // Classify objects against the plane from the split axis's events.
        for &o in &objs {
            self.side[o as usize] = BOTH;
        }
        for e in &ev[axis] {
            let s = &mut self.side[e.obj as usize];
            match e.kind {
                END if e.pos <= pos => *s = LEFT,
                START if e.pos >= pos => *s = RIGHT,
                PLANAR => {
                    *s = if e.pos < pos || (e.pos == pos && planar_left) {
                        LEFT
                    } else {
                        RIGHT
                    }
                }
                _ => {}
            }
        }
        let mut lb = nb;
        lb.max[axis] = pos;
        let mut rb = nb;
        rb.min[axis] = pos;
        // Straddling objects are clipped to each child; with exact inclusion an
        // object that misses a child's box is dropped from it.
        let mut lo = Vec::new();
        let mut ro = Vec::new();
        let mut lnew: [Vec<Ev>; 3] = Default::default();
        let mut rnew: [Vec<Ev>; 3] = Default::default();
        for &o in &objs {
            let ob = self.boxes[o as usize];
            match self.side[o as usize] {
                LEFT => lo.push(o),
                RIGHT => ro.push(o),
                _ => {
                    let obj = &self.objects[o as usize];
                    if self.inclusion == Inclusion::BBox || obj.overlaps_box_exact(&lb) {
                        lo.push(o);
                        push_events(&mut lnew, o, &ob.intersection(lb));
                    }
                    if self.inclusion == Inclusion::BBox || obj.overlaps_box_exact(&rb) {
                        ro.push(o);
                        push_events(&mut rnew, o, &ob.intersection(rb));
                    }
                }
            }
        }
        if lo.len() == n && ro.len() == n {
            // No object separated: splitting further cannot help.
            self.make_leaf(node, &objs, depth);
            return Ok(());
        }
        let mut lev: [Vec<Ev>; 3] = Default::default();
        let mut rev: [Vec<Ev>; 3] = Default::default();
        for a in 0..3 {
            lnew[a].sort_unstable_by(ev_order);
            rnew[a].sort_unstable_by(ev_order);
            let (mut l, mut r) = (Vec::new(), Vec::new());
            for e in &ev[a] {
                match self.side[e.obj as usize] {
                    LEFT => l.push(*e),
                    RIGHT => r.push(*e),
                    _ => {}
                }
            }
            lev[a] = merge(l, std::mem::take(&mut lnew[a]));
            rev[a] = merge(r, std::mem::take(&mut rnew[a]));
        }
        drop(ev);
        drop(objs);
        let below = self.tree.nodes.len();
        self.tree.nodes.push(KdNode { a: 0, b: 3 });
        self.build(below, lb, lo, lev, depth + 1)?;
        let above = self.tree.nodes.len();
        if above >= (1 << 30) || self.bytes() > self.limit {
            return Err(BuildError::TooLarge {
                scheme: "kd-tree",
                needed_mib: self.bytes() >> 20,
                limit_mib: self.limit >> 20,
            });
        }
        self.tree.nodes.push(KdNode { a: 0, b: 3 });
        self.tree.nodes[node] = KdNode {
            a: pos.to_bits(),
            b: ((above as u32) << 2) | axis as u32,
        };
        self.build(above, rb, ro, rev, depth + 1)
    }
}

fn merge(a: Vec<Ev>, b: Vec<Ev>) -> Vec<Ev> {
    if b.is_empty() {
        return a;
    }
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if ev_order(&a[i], &b[j]).is_le() {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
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
        let boxes: Vec<Aabb> = scene.objects.iter().map(|o| o.bounds()).collect();
        let mut ev: [Vec<Ev>; 3] = Default::default();
        for list in ev.iter_mut() {
            list.reserve(2 * n);
        }
        let mut objs = Vec::with_capacity(n);
        for (i, b) in boxes.iter().enumerate() {
            if opts.inclusion.includes(&scene.objects[i], b, &root) {
                objs.push(i as u32);
                push_events(&mut ev, i as u32, &b.intersection(root));
            }
        }
        for list in ev.iter_mut() {
            list.sort_unstable_by(ev_order);
        }
        let mut b = Builder {
            objects: &scene.objects,
            boxes,
            cfg: *c,
            max_depth,
            inclusion: opts.inclusion,
            limit: opts.memory_limit,
            side: vec![BOTH; n],
            tree: KdTree {
                root,
                nodes: vec![KdNode { a: 0, b: 3 }],
                leaf_start: vec![0],
                refs: Vec::new(),
                max_depth: 0,
                build_secs: 0.0,
            },
        };
        b.build(0, root, objs, ev, 0)?;
        let mut t = b.tree;
        t.nodes.shrink_to_fit();
        t.refs.shrink_to_fit();
        t.leaf_start.shrink_to_fit();
        Ok(t)
    }

    #[inline]
    fn leaf_objects(&self, leaf: u32) -> &[u32] {
        let s = self.leaf_start[leaf as usize] as usize;
        let e = self.leaf_start[leaf as usize + 1] as usize;
        &self.refs[s..e]
    }

    /// Calls `f(leaf, box, depth)` for every leaf, in leaf-index order.
    fn walk_leaves(&self, mut f: impl FnMut(u32, Aabb, u32)) {
        let mut stack = vec![(0u32, self.root, 0u32)];
        let mut found = Vec::new();
        while let Some((n, b, d)) = stack.pop() {
            let node = self.nodes[n as usize];
            if node.is_leaf() {
                found.push((node.a, b, d));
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
        found.sort_unstable_by_key(|x| x.0);
        for (l, b, d) in found {
            f(l, b, d);
        }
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
                let leaf = n.a;
                // Whether to stop is decided when the next entry is popped.
                tr.visit_leaf(leaf, tmin, tmax, self.leaf_objects(leaf));
                if sp == 0 {
                    return Ok(());
                }
                sp -= 1;
                (node, tmin, tmax) = stack[sp];
            }
        }
    }

    fn leaves(&self) -> Vec<LeafCell> {
        let mut out = Vec::with_capacity(self.leaf_start.len() - 1);
        self.walk_leaves(|l, b, d| {
            out.push(LeafCell {
                bounds: b,
                depth: d,
                objects: self.leaf_objects(l).to_vec(),
            })
        });
        out
    }

    fn stats(&self) -> StructureStats {
        let leaves = self.leaf_start.len() as u64 - 1;
        StructureStats {
            interior: self.nodes.len() as u64 - leaves,
            leaves,
            empty_leaves: (0..leaves as u32)
                .filter(|&l| self.leaf_objects(l).is_empty())
                .count() as u64,
            references: self.refs.len() as u64,
            max_depth: self.max_depth,
            bytes: (self.nodes.len() * 8 + self.leaf_start.len() * 4 + self.refs.len() * 4) as u64,
            build_secs: self.build_secs,
            resolution: None,
        }
    }

    fn validate(&self, scene: &Scene) -> Result<(), String> {
        if self.refs.iter().any(|&o| o as usize >= scene.objects.len()) {
            return Err("a leaf references an object that does not exist".into());
        }
        let mut seen = vec![false; self.leaf_start.len() - 1];
        let mut bad = None;
        self.walk_leaves(|l, b, _| {
            if std::mem::replace(&mut seen[l as usize], true) {
                bad = Some(format!("leaf {l} is reached twice"));
            }
            if b.is_empty() {
                bad = Some(format!("leaf {l} has an inverted box"));
            }
        });
        if let Some(e) = bad {
            return Err(e);
        }
        if seen.iter().any(|s| !s) {
            return Err("a leaf is not reachable from the root".into());
        }
        Ok(())
    }
}
