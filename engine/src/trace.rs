//! What one ray does: counters, the optional event record, mailboxes, and the shared
//! object-testing step that every scheme calls so that counting is identical everywhere.

use crate::geom::Ray;
use crate::object::{intersect_sphere, test_packed_spheres, Object};
use glam::Vec4;
use serde::{Deserialize, Serialize};

/// The closest hit of a ray.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hit {
    /// Index of the object in the scene.
    pub object: u32,
    /// Distance along the (unit) direction.
    pub t: f32,
}

/// The exact per-ray counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RayCounters {
    /// Ray–object intersection tests (N_I).
    pub n_i: u32,
    /// Leaf cells visited, empty ones included (N_S; Havran's N_ETS).
    pub n_s: u32,
    /// Empty leaves visited (Havran's N_EETS).
    pub n_empty: u32,
    /// Interior nodes visited. `n_inner + n_s` is Havran's N_TS for trees.
    pub n_inner: u32,
}

/// One step of a traversal, as recorded for the view and for checking.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TraceEvent {
    /// An interior node was visited.
    Inner {
        /// Node index in the scheme's own numbering.
        node: u32,
    },
    /// A leaf was entered; `leaf` indexes the scheme's `leaves()` list.
    Leaf {
        /// Leaf index.
        leaf: u32,
        /// Ray distance where the leaf is entered.
        t_enter: f32,
        /// Ray distance where the leaf is left.
        t_exit: f32,
    },
    /// An object was tested; `t` is its hit distance if the test succeeded.
    Test {
        /// Object index.
        object: u32,
        /// The hit distance, or `None` for a miss.
        t: Option<f32>,
    },
    /// An object was skipped because the mailbox had it already.
    MailboxSkip {
        /// Object index.
        object: u32,
    },
}

/// Receives traversal events. The default methods do nothing, so the counting-only
/// path compiles to nothing extra.
pub trait TraceSink {
    /// Whether [`TraceSink::event`] keeps anything. Schemes skip work that only feeds
    /// events (such as looking up a leaf's index) when it is false.
    const RECORDS: bool = false;
    /// What the traversal is for. A constant of the sink, so that the first-hit path
    /// tests no mode in its loop.
    const MODE: TraceMode = TraceMode::FirstHit;
    /// See [`TraceEvent`].
    #[inline(always)]
    fn event(&mut self, _e: TraceEvent) {}
}

/// A sink that keeps nothing: the fast path.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoSink;
impl TraceSink for NoSink {}

/// A sink that keeps nothing and traces [`TraceMode::Through`]: lines.
#[derive(Clone, Copy, Debug, Default)]
pub struct ThroughSink;
impl TraceSink for ThroughSink {
    const MODE: TraceMode = TraceMode::Through;
}

/// A sink that keeps nothing and traces [`TraceMode::AnyHit`]: occlusion.
#[derive(Clone, Copy, Debug, Default)]
pub struct AnyHitSink;
impl TraceSink for AnyHitSink {
    const MODE: TraceMode = TraceMode::AnyHit;
}

/// A sink that keeps nothing and traces [`TraceMode::Walk`]: leaves only.
#[derive(Clone, Copy, Debug, Default)]
pub struct WalkSink;
impl TraceSink for WalkSink {
    const MODE: TraceMode = TraceMode::Walk;
}

/// A sink that keeps only the leaves entered, in order (as [`TraceEvent::Leaf`]'s
/// `leaf`). [`crate::schemes::Accel::trace_into`] hands it back, so many rays can
/// append to one.
#[derive(Debug, Default)]
pub struct LeafSink(pub Vec<u32>);
impl TraceSink for LeafSink {
    const RECORDS: bool = true;
    #[inline]
    fn event(&mut self, e: TraceEvent) {
        if let TraceEvent::Leaf { leaf, .. } = e {
            self.0.push(leaf);
        }
    }
}

impl TraceSink for Vec<TraceEvent> {
    const RECORDS: bool = true;
    #[inline]
    fn event(&mut self, e: TraceEvent) {
        self.push(e);
    }
}

/// A per-thread mailbox: an object tested once for a ray is not tested again.
#[derive(Clone, Debug, Default)]
pub struct Mailbox {
    stamps: Vec<u32>,
    ray: u32,
}

impl Mailbox {
    /// A mailbox for `n` objects.
    pub fn new(n: usize) -> Self {
        Self {
            stamps: vec![0; n],
            ray: 0,
        }
    }

    /// Starts a new ray.
    pub(crate) fn next_ray(&mut self, n: usize) {
        if self.stamps.len() != n {
            self.stamps = vec![0; n];
            self.ray = 0;
        }
        self.ray = self.ray.wrapping_add(1);
        if self.ray == 0 {
            self.stamps.fill(0);
            self.ray = 1;
        }
    }

    /// True if the object was already tested for this ray; marks it otherwise.
    #[inline]
    pub(crate) fn seen(&mut self, object: u32) -> bool {
        let s = &mut self.stamps[object as usize];
        if *s == self.ray {
            true
        } else {
            *s = self.ray;
            false
        }
    }
}

/// The spheres of a leaf-ordered reference list, copied next to each other (centre
/// and radius, 16 bytes each) so that testing a leaf reads consecutive memory instead
/// of one scattered [`Object`] per reference. Built only when every object is a
/// sphere; the test itself is [`Object::intersect`]'s, so results are identical.
#[derive(Clone, Debug, Default)]
pub struct PackedSpheres(Option<Vec<Vec4>>);

impl PackedSpheres {
    /// Packs `refs` when all of `objects` are spheres.
    pub fn new(objects: &[Object], refs: &[u32]) -> Self {
        Self(Self::all_spheres(objects).then(|| {
            refs.iter()
                .map(|&o| Self::data(&objects[o as usize]))
                .collect()
        }))
    }

    /// Whether a scene's objects can be packed: all spheres, and at least one.
    pub fn all_spheres(objects: &[Object]) -> bool {
        !objects.is_empty() && objects.iter().all(|o| matches!(o, Object::Sphere { .. }))
    }

    /// A sphere's packed data: centre and radius (zero for other objects).
    #[inline]
    pub fn data(o: &Object) -> Vec4 {
        match o {
            Object::Sphere { center, radius } => center.extend(*radius),
            _ => Vec4::ZERO,
        }
    }

    /// The packed data of `refs[range]`, if packed.
    #[inline]
    pub fn get(&self, range: std::ops::Range<usize>) -> Option<&[Vec4]> {
        self.0.as_deref().map(|p| &p[range])
    }

    /// All the packed data, if packed.
    #[inline]
    pub fn as_slice(&self) -> Option<&[Vec4]> {
        self.0.as_deref()
    }

    /// Bytes used.
    pub fn bytes(&self) -> u64 {
        self.0.as_ref().map_or(0, |p| p.len() as u64 * 16)
    }
}

impl From<Option<Vec<Vec4>>> for PackedSpheres {
    /// Data packed by a scheme's own build, in its reference order.
    fn from(p: Option<Vec<Vec4>>) -> Self {
        Self(p)
    }
}

/// What a traversal is for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum TraceMode {
    /// Ray shooting: find the first hit and stop in the leaf that holds it.
    #[default]
    FirstHit,
    /// Test every object of every leaf the ray crosses up to its `t_max`, never
    /// stopping at a hit (the closest hit is still kept): how the `lines` ray kind is
    /// traced, so that its counts are those of Crofton's surface-area formula.
    Through,
    /// Visit the leaves the ray crosses up to its `t_max` without testing any object:
    /// the geometry that [`crate::predict`] walks.
    Walk,
    /// Shadow-ray occlusion: stop at the first object found to meet the ray within its
    /// range, closest or not, without testing the rest of its leaf. Whether there is a
    /// hit is the same as with [`TraceMode::FirstHit`]; the hit kept may be a farther one.
    AnyHit,
}

/// Why a trace stopped without an answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TraceError {
    /// The loop bound was reached: a bug or a corrupt structure, never a hang.
    #[error("traversal exceeded its step bound of {0} steps")]
    StepBound(u64),
    /// A kd-tree or octree stack would have overflowed.
    #[error("traversal stack overflow (depth {0})")]
    StackOverflow(usize),
}

/// The state of one ray in flight. Schemes call [`Tracer::visit_leaf`],
/// [`Tracer::enter_inner`] and [`Tracer::test_objects`]; they never count on their own.
pub struct Tracer<'a, S: TraceSink> {
    /// The scene's objects.
    pub objects: &'a [Object],
    /// The ray.
    pub ray: Ray,
    /// Counters so far.
    pub counters: RayCounters,
    /// The closest hit so far.
    pub hit: Option<Hit>,
    /// Upper end of the search: the closest hit so far, or the ray's `t_max`.
    pub t_best: f32,
    mailbox: Option<&'a mut Mailbox>,
    /// Where events go.
    pub sink: S,
    steps: u64,
    step_bound: u64,
    stop_slack: f32,
    /// The t of `ray`'s origin along the ray asked for: 0, or for a far ray
    /// ([`Tracer::rebase_far`]) where it enters the structure. Events and the hit are
    /// reported with it added.
    shift: f32,
}

impl<'a, S: TraceSink> Tracer<'a, S> {
    /// A tracer for `ray`; `mailbox` turns mailboxing on.
    pub fn new(
        objects: &'a [Object],
        ray: Ray,
        mut mailbox: Option<&'a mut Mailbox>,
        sink: S,
    ) -> Self {
        if let Some(m) = mailbox.as_deref_mut() {
            m.next_ray(objects.len());
        }
        Self {
            objects,
            ray,
            counters: RayCounters::default(),
            hit: None,
            t_best: ray.t_max,
            mailbox,
            sink,
            steps: 0,
            step_bound: u64::MAX,
            stop_slack: 0.0,
            shift: 0.0,
        }
    }

    /// Traces a ray that starts far from `root` (the structure's box) from where it
    /// enters it ([`crate::geom::Aabb::rebase_far`]), so that every scheme traverses and tests it
    /// with the precision of the scene's own coordinates. Call before the traversal.
    pub fn rebase_far(&mut self, root: &crate::geom::Aabb) {
        if let Some((near, shift)) = root.rebase_far(&self.ray) {
            self.ray = near;
            self.t_best = near.t_max;
            self.shift = shift;
        }
    }

    /// Sets the loop bound for this traversal (schemes set it from their size).
    pub fn set_step_bound(&mut self, bound: u64) {
        self.step_bound = bound;
    }

    /// Stop only when the closest hit lies at least `slack` before a leaf's exit.
    /// Schemes whose leaves hold an object that merely touches a cell face on one
    /// side only (the kd-tree) set it, so that a hit computed a few ulps past the
    /// face does not hide an equally close hit in the next leaf.
    pub fn set_stop_slack(&mut self, slack: f32) {
        self.stop_slack = slack;
    }

    /// Counts one loop iteration; errs past the bound.
    #[inline]
    pub fn step(&mut self) -> Result<(), TraceError> {
        self.steps += 1;
        if self.steps > self.step_bound {
            Err(TraceError::StepBound(self.step_bound))
        } else {
            Ok(())
        }
    }

    /// Records an interior node visit.
    #[inline]
    pub fn enter_inner(&mut self, node: u32) {
        self.counters.n_inner += 1;
        self.sink.event(TraceEvent::Inner { node });
    }

    /// Records a leaf visit and tests its objects. Returns true when the ray can stop:
    /// the closest hit lies within this leaf's extent (`t_best <= t_exit`).
    #[inline]
    pub fn visit_leaf(&mut self, leaf: u32, t_enter: f32, t_exit: f32, objects: &[u32]) -> bool {
        self.visit_leaf_packed(leaf, t_enter, t_exit, objects, None)
    }

    /// [`Tracer::visit_leaf`] for a leaf that may carry its spheres' data inline
    /// (`packed[k]` = centre and radius of `objects[k]`), as [`PackedSpheres`] keeps it.
    #[inline]
    pub fn visit_leaf_packed(
        &mut self,
        leaf: u32,
        t_enter: f32,
        t_exit: f32,
        objects: &[u32],
        packed: Option<&[Vec4]>,
    ) -> bool {
        self.counters.n_s += 1;
        if objects.is_empty() {
            self.counters.n_empty += 1;
        }
        if S::RECORDS {
            self.sink.event(TraceEvent::Leaf {
                leaf,
                t_enter: t_enter + self.shift,
                t_exit: t_exit + self.shift,
            });
        }
        if S::MODE == TraceMode::Walk {
            return false;
        }
        match packed {
            // Nothing to record or skip: the ids are read only for hits, so that
            // the leaf's id list costs no cache misses.
            Some(p) if !S::RECORDS && self.mailbox.is_none() && S::MODE != TraceMode::AnyHit => {
                self.counters.n_i += p.len() as u32;
                let ray = self.ray;
                test_packed_spheres(&ray, p, self.t_best, |k, t| {
                    self.offer(objects[k], t);
                    self.t_best
                });
            }
            Some(p) => self.test_with(objects, |ray, k, _, t_max| {
                intersect_sphere(p[k].truncate(), p[k].w, ray, t_max)
            }),
            None => self.test_objects(objects),
        }
        self.t_best + self.stop_slack <= t_exit
    }

    /// Tests each object (skipping mailboxed ones) and keeps the closest hit.
    #[inline]
    pub fn test_objects(&mut self, objects: &[u32]) {
        let all = self.objects;
        self.test_with(objects, |ray, _, o, t_max| {
            all[o as usize].intersect(ray, t_max)
        });
    }

    /// The one testing loop: `isect(ray, k, object, t_max)` tests `objects[k]`.
    #[inline(always)]
    fn test_with(&mut self, objects: &[u32], isect: impl Fn(&Ray, usize, u32, f32) -> Option<f32>) {
        for (k, &o) in objects.iter().enumerate() {
            if let Some(m) = self.mailbox.as_deref_mut() {
                if m.seen(o) {
                    self.sink.event(TraceEvent::MailboxSkip { object: o });
                    continue;
                }
            }
            self.counters.n_i += 1;
            let t = isect(&self.ray, k, o, self.t_best);
            if S::RECORDS {
                self.sink.event(TraceEvent::Test {
                    object: o,
                    t: t.map(|t| t + self.shift),
                });
            }
            if let Some(t) = t {
                self.offer(o, t);
                if S::MODE == TraceMode::AnyHit {
                    // Found: nothing closer is needed. Every scheme stops at a leaf, a
                    // node or an entry beyond `t_best`, so no further leaf is visited.
                    self.t_best = f32::MIN;
                    return;
                }
            }
        }
    }

    /// Keeps a hit of object `o` at `t` if it is the closest so far. Ties keep the
    /// lower object index so that every scheme agrees.
    #[inline(always)]
    fn offer(&mut self, o: u32, t: f32) {
        let better = match self.hit {
            Some(h) => t < h.t || (t == h.t && o < h.object),
            None => true,
        };
        if better {
            // Through a leaf the search keeps its full length; only the record moves.
            if S::MODE != TraceMode::Through {
                self.t_best = t;
            }
            self.hit = Some(Hit { object: o, t });
        }
    }

    /// The outcome.
    pub fn finish(self) -> (TraceOutcome, S) {
        let shift = self.shift;
        (
            TraceOutcome {
                hit: self.hit.map(|h| Hit {
                    t: h.t + shift,
                    ..h
                }),
                counters: self.counters,
            },
            self.sink,
        )
    }
}

/// What a trace returns.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceOutcome {
    /// The closest hit.
    pub hit: Option<Hit>,
    /// Its counters.
    pub counters: RayCounters,
}

/// A full trace: the outcome plus every event in order. The view draws this and
/// only this.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceRecord {
    /// The ray's origin.
    pub origin: glam::Vec3,
    /// The ray's unit direction.
    pub dir: glam::Vec3,
    /// The outcome.
    pub outcome: TraceOutcome,
    /// Events in traversal order.
    pub events: Vec<TraceEvent>,
}
