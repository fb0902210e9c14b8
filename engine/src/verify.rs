//! Checks a traversal from the outside: given the leaves a scheme lists and a ray's
//! record, did it visit exactly the leaves the ray meets before it stops, and do the
//! counters follow from those leaves? Used by the tests and by `accelscope verify`.

use crate::geom::{Aabb, Ray};
use crate::schemes::LeafCell;
use crate::trace::{TraceEvent, TraceRecord};
use glam::Vec3;
use std::collections::HashSet;

/// The leaf rule for partitioning schemes. With `t_stop` the closest hit or the exit
/// from `root`, the visited leaves must be exactly those whose box meets the ray for
/// some t in `[t_min, t_stop]`. Boxes the ray only grazes (it runs within `eps` of
/// their boundary, say along a shared face, or misses them by less than `eps`) may go
/// either way: floating point, or the scheme's tie rule, decides them. `n_s` must be the number of visited leaves, and `n_i` the size of
/// the union (mailbox) or the sum (no mailbox) of their object lists.
pub fn check_leaf_rule(
    leaves: &[LeafCell],
    root: &Aabb,
    ray: &Ray,
    rec: &TraceRecord,
    mailbox: bool,
    eps: f32,
) -> Result<(), String> {
    let visited: Vec<u32> = rec
        .events
        .iter()
        .filter_map(|e| match e {
            TraceEvent::Leaf { leaf, .. } => Some(*leaf),
            _ => None,
        })
        .collect();
    let set: HashSet<u32> = visited.iter().copied().collect();
    if set.len() != visited.len() {
        return Err(format!("a leaf was visited twice: {visited:?}"));
    }
    if rec.outcome.counters.n_s as usize != visited.len() {
        return Err(format!(
            "n_s = {} but {} leaves were visited",
            rec.outcome.counters.n_s,
            visited.len()
        ));
    }
    let t_stop = match rec.outcome.hit {
        Some(h) => h.t,
        None => match root.clip(ray) {
            Some((_, t1)) => t1,
            None => ray.t_min,
        },
    };
    let mut seg = *ray;
    seg.t_max = t_stop;
    for (i, l) in leaves.iter().enumerate() {
        // Required: the ray passes through the box's interior (shrunk by eps).
        let shrunk = Aabb::new(
            l.bounds.min + Vec3::splat(eps),
            l.bounds.max - Vec3::splat(eps),
        );
        let strict = !shrunk.is_empty() && shrunk.clip(&seg).is_some_and(|(a, b)| b - a > eps);
        let grown = Aabb::new(
            l.bounds.min - Vec3::splat(eps),
            l.bounds.max + Vec3::splat(eps),
        );
        let mut loose_seg = seg;
        loose_seg.t_max = t_stop + eps;
        let loose = grown.clip(&loose_seg).is_some();
        let v = set.contains(&(i as u32));
        if strict && !v {
            return Err(format!(
                "leaf {i} {:?} meets the ray before it stops but was not visited",
                l.bounds
            ));
        }
        if v && !loose {
            return Err(format!(
                "leaf {i} {:?} was visited but does not meet the ray segment",
                l.bounds
            ));
        }
    }
    let n_i: usize = if mailbox {
        visited
            .iter()
            .flat_map(|&l| leaves[l as usize].objects.iter().copied())
            .collect::<HashSet<u32>>()
            .len()
    } else {
        visited
            .iter()
            .map(|&l| leaves[l as usize].objects.len())
            .sum()
    };
    if rec.outcome.counters.n_i as usize != n_i {
        return Err(format!(
            "n_i = {} but the visited leaves hold {n_i} {}",
            rec.outcome.counters.n_i,
            if mailbox {
                "distinct objects"
            } else {
                "references"
            }
        ));
    }
    let empty = visited
        .iter()
        .filter(|&&l| leaves[l as usize].objects.is_empty())
        .count();
    if rec.outcome.counters.n_empty as usize != empty {
        return Err(format!(
            "n_empty = {} but {empty} visited leaves are empty",
            rec.outcome.counters.n_empty
        ));
    }
    Ok(())
}
