//! Tracing many rays in parallel (rayon, one mailbox per worker) and summarising
//! their counters with 95% confidence intervals.

use crate::geom::Ray;
use crate::scene::Scene;
use crate::schemes::Accel;
use crate::trace::{
    AnyHitSink, LeafSink, Mailbox, NoSink, ThroughSink, TraceError, TraceMode, TraceOutcome,
    TraceSink, WalkSink,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Mean and half-width of the normal 95% confidence interval (1.96 σ/√n).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    /// Sample mean.
    pub mean: f64,
    /// Half-width of the 95% interval.
    pub ci95: f64,
}

impl MeanCi {
    /// From samples.
    pub fn of(xs: impl Iterator<Item = f64> + Clone) -> Self {
        let (n, sum) = xs.clone().fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
        if n == 0 {
            return Self::default();
        }
        let mean = sum / n as f64;
        if n < 2 {
            return Self { mean, ci95: 0.0 };
        }
        let var = xs.map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        Self {
            mean,
            ci95: 1.96 * (var / n as f64).sqrt(),
        }
    }
}

/// The median of `xs`, sorting it in place: the middle value, or the mean of the two
/// middle ones for an even count (NaN when empty).
pub fn median(xs: &mut [f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.sort_by(f64::total_cmp);
    let m = xs.len() / 2;
    if xs.len() % 2 == 1 {
        xs[m]
    } else {
        0.5 * (xs[m - 1] + xs[m])
    }
}

/// Summary of a batch of rays (the `rays` object of `accelscope stats`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RaySummary {
    /// Number of rays.
    pub count: usize,
    /// Rays that hit an object.
    pub hits: usize,
    /// Ray–object tests per ray.
    pub n_i: MeanCi,
    /// Leaves visited per ray.
    pub n_s: MeanCi,
    /// Empty leaves visited per ray.
    pub n_empty: MeanCi,
    /// Interior nodes visited per ray.
    pub n_inner: MeanCi,
}

impl RaySummary {
    /// Summarises outcomes.
    pub fn of(out: &[TraceOutcome]) -> Self {
        let f = |g: fn(&TraceOutcome) -> u32| MeanCi::of(out.iter().map(move |o| g(o) as f64));
        Self {
            count: out.len(),
            hits: out.iter().filter(|o| o.hit.is_some()).count(),
            n_i: f(|o| o.counters.n_i),
            n_s: f(|o| o.counters.n_s),
            n_empty: f(|o| o.counters.n_empty),
            n_inner: f(|o| o.counters.n_inner),
        }
    }

    /// The fraction of rays that found no hit (left the field first); 0 for none.
    pub fn left_fraction(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.count - self.hits) as f64 / self.count as f64
        }
    }
}

/// Progress and cancellation shared with a caller on another thread.
#[derive(Debug, Default)]
pub struct Progress {
    /// Rays done.
    pub done: AtomicUsize,
    /// Set to stop early; the batch then returns `None`.
    pub cancel: AtomicBool,
}

/// Traces all rays in parallel; results are in ray order whatever the thread count.
pub fn trace_all(
    scene: &Scene,
    accel: &Accel,
    rays: &[Ray],
    mailbox: bool,
    progress: Option<&Progress>,
) -> Result<Option<Vec<TraceOutcome>>, TraceError> {
    trace_all_mode(scene, accel, rays, mailbox, TraceMode::FirstHit, progress)
}

/// [`trace_all`] for traversals of the given [`TraceMode`] (`Through` for lines).
pub fn trace_all_mode(
    scene: &Scene,
    accel: &Accel,
    rays: &[Ray],
    mailbox: bool,
    mode: TraceMode,
    progress: Option<&Progress>,
) -> Result<Option<Vec<TraceOutcome>>, TraceError> {
    fn outcomes<S: TraceSink + Default + Send>(
        scene: &Scene,
        accel: &Accel,
        rays: &[Ray],
        mailbox: bool,
        progress: Option<&Progress>,
    ) -> Result<Option<Vec<TraceOutcome>>, TraceError> {
        Ok(trace_all_with::<S>(scene, accel, rays, mailbox, progress)?.map(|(o, _)| o))
    }
    match mode {
        TraceMode::FirstHit => outcomes::<NoSink>(scene, accel, rays, mailbox, progress),
        TraceMode::Through => outcomes::<ThroughSink>(scene, accel, rays, mailbox, progress),
        TraceMode::Walk => outcomes::<WalkSink>(scene, accel, rays, mailbox, progress),
        TraceMode::AnyHit => outcomes::<AnyHitSink>(scene, accel, rays, mailbox, progress),
    }
}

/// [`trace_all`] that also counts, for each of the structure's `n_leaves` leaves, the
/// rays that entered it (a ray entering a leaf twice counts twice; indices past
/// `n_leaves` are ignored). This is what the app's heat of visited cells draws.
pub fn trace_all_leaf_counts(
    scene: &Scene,
    accel: &Accel,
    rays: &[Ray],
    mailbox: bool,
    n_leaves: usize,
    progress: Option<&Progress>,
) -> Result<Option<LeafCounts>, TraceError> {
    let Some((outcomes, sinks)) =
        trace_all_with::<LeafSink>(scene, accel, rays, mailbox, progress)?
    else {
        return Ok(None);
    };
    // Each chunk lists the leaves its rays entered in one vector; the counts are made
    // once here, instead of a zeroed array per chunk.
    let mut counts = vec![0u32; n_leaves];
    for leaf in sinks.iter().flat_map(|s| &s.0) {
        if let Some(c) = counts.get_mut(*leaf as usize) {
            *c += 1;
        }
    }
    Ok(Some(LeafCounts {
        outcomes,
        leaf_rays: counts,
    }))
}

/// What [`trace_all_leaf_counts`] returns.
#[derive(Clone, Debug)]
pub struct LeafCounts {
    /// One outcome per ray, in ray order.
    pub outcomes: Vec<TraceOutcome>,
    /// Per leaf, the number of rays that entered it.
    pub leaf_rays: Vec<u32>,
}

/// The outcomes in ray order and each chunk's sink; `None` when cancelled.
type Traced<S> = Option<(Vec<TraceOutcome>, Vec<S>)>;

/// The batch loop for one kind of sink, whose constant mode the traversal is built
/// for: the outcomes in ray order, and each chunk's sink after its rays. `None` when
/// cancelled.
fn trace_all_with<S: TraceSink + Default + Send>(
    scene: &Scene,
    accel: &Accel,
    rays: &[Ray],
    mailbox: bool,
    progress: Option<&Progress>,
) -> Result<Traced<S>, TraceError> {
    let n = scene.objects.len();
    let chunks = rays
        .par_chunks(1024)
        .map_init(
            || mailbox.then(|| Mailbox::new(n)),
            |mb, chunk| {
                if progress.is_some_and(|p| p.cancel.load(Ordering::Relaxed)) {
                    return Ok((Vec::new(), S::default()));
                }
                let mut sink = S::default();
                let mut outs = Vec::with_capacity(chunk.len());
                for r in chunk {
                    let (o, s) = accel.trace_into(&scene.objects, r, mb.as_mut(), sink)?;
                    outs.push(o);
                    sink = s;
                }
                if let Some(p) = progress {
                    p.done.fetch_add(chunk.len(), Ordering::Relaxed);
                }
                Ok((outs, sink))
            },
        )
        .collect::<Result<Vec<_>, TraceError>>()?;
    let mut out = Vec::with_capacity(rays.len());
    let mut sinks = Vec::with_capacity(chunks.len());
    for (o, s) in chunks {
        out.extend(o);
        sinks.push(s);
    }
    if progress.is_some_and(|p| p.cancel.load(Ordering::Relaxed)) || out.len() != rays.len() {
        return Ok(None);
    }
    Ok(Some((out, sinks)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_ci_by_hand() {
        // Samples 1, 2, 3, 4: mean 2.5, sample variance 5/3, ci = 1.96·sqrt(5/12).
        let m = MeanCi::of([1.0, 2.0, 3.0, 4.0].into_iter());
        assert_eq!(m.mean, 2.5);
        assert!((m.ci95 - 1.96 * (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn median_of_odd_even_and_no_values() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}
