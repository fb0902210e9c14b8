//! Choosing a kd-tree node's split: the SAH over sorted events (exact, small nodes)
//! or bins (large nodes), and the §4.3 extrema planes.

use super::build::{Builder, Item, EXACT_MAX};
use super::*;

/// An object count as f32, as `n as f32` rounds it, through u32: x86-64 converts a
/// u32 (zero-extended) in one instruction and a usize in several.
#[inline]
fn count_f32(n: usize) -> f32 {
    debug_assert!(n <= u32::MAX as usize);
    n as u32 as f32
}

/// One coordinate of `v`, read as an array element: `Vec3`'s indexing matches on the
/// index, a branch that the builder's loops over the axes would take at every item.
#[inline]
pub(super) fn coord(v: Vec3, axis: usize) -> f32 {
    AsRef::<[f32; 3]>::as_ref(&v)[axis]
}

/// Bins on the longest axis for the binned SAH.
pub(super) const BINS: usize = 32;

// Event kinds, in their order at equal positions: End < Planar < Start.
pub(super) const END: u64 = 0;
pub(super) const PLANAR: u64 = 1;
pub(super) const START: u64 = 2;

/// An event as one sortable integer: the position's bits in total order, then the kind.
#[inline]
pub(super) fn ev_key(pos: f32, kind: u64) -> u64 {
    let b = pos.to_bits();
    let s = if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    };
    (u64::from(s) << 2) | kind
}

/// The position of an event key.
#[inline]
pub(super) fn ev_pos(k: u64) -> f32 {
    let s = (k >> 2) as u32;
    f32::from_bits(if s & 0x8000_0000 != 0 {
        s & 0x7fff_ffff
    } else {
        !s
    })
}

/// Bits of a sort key below its event key: the object's place among the items of the
/// subtree the events were made for.
const EV_KIND: u32 = 4;
/// Bits of a sort key below its position.
const EV_POS: u32 = EV_KIND + 2;
const _: () = assert!(EXACT_MAX <= 1 << EV_KIND && EXACT_MAX <= 16);

/// The events of a small subtree's objects (at most [`EXACT_MAX`]) strictly inside
/// its root, per axis, sorted once there by position, then kind, then item: each
/// node below names the ones it keeps by their bits ([`Events`]), so no node below
/// sorts or copies events (Wald & Havran 2006's O(N log N) scheme).
pub(super) struct EventTable {
    /// Each event's position as the upper bits of [`ev_key`], ascending: positions
    /// compare as these do, in the sweep's total order with -0 as +0.
    at: [[u32; 2 * EXACT_MAX]; 3],
    /// Each event's kind ([`END`], [`PLANAR`] or [`START`]).
    kind: [[u8; 2 * EXACT_MAX]; 3],
    /// Each event's object, as its place among the items the table was made from.
    item: [[u8; 2 * EXACT_MAX]; 3],
    /// Each item's events, as bits per axis.
    of_item: [[u32; 3]; EXACT_MAX],
}

/// A small node's events on each axis: the bits of those of its subtree's
/// [`EventTable`] that lie strictly inside it and belong to the objects it holds;
/// and, as bit sets of items, the starts and the ends on or below the node's lower
/// face, which the sweep counts before its first candidate. Events on or above the
/// upper face change nothing before the sweep's last candidate and are dropped. A
/// child's events are its parent's of the objects it keeps, cut at the plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Events {
    live: [u32; 3],
    /// Items whose box starts (or lies) on or below the lower face, per axis.
    below_start: [u16; 3],
    /// Items whose box ends (or lies) on or below the lower face, per axis.
    below_end: [u16; 3],
}

impl Events {
    /// The events of `items` (their positions with -0 as +0) in node box `nb`, and
    /// the table that the events of the nodes below refer to.
    pub(super) fn of(items: &[Item], nb: &Aabb) -> (EventTable, Self) {
        debug_assert!(items.len() <= EXACT_MAX);
        let mut t = EventTable {
            at: [[0; 2 * EXACT_MAX]; 3],
            kind: [[0; 2 * EXACT_MAX]; 3],
            item: [[0; 2 * EXACT_MAX]; 3],
            of_item: [[0; 3]; EXACT_MAX],
        };
        let mut ev = Events {
            live: [0; 3],
            below_start: [0; 3],
            below_end: [0; 3],
        };
        for axis in 0..3 {
            let (lo, hi) = (coord(nb.min, axis), coord(nb.max, axis));
            let mut keys = [0u64; 2 * EXACT_MAX];
            let mut m = 0;
            for (i, it) in items.iter().enumerate() {
                // -0 and +0 are one position (`+ 0.0` turns -0 into +0).
                let (a, z) = (coord(it.lo, axis) + 0.0, coord(it.hi, axis) + 0.0);
                let kinds: &[(f32, u64)] = if a == z {
                    &[(a, PLANAR)]
                } else {
                    &[(a, START), (z, END)]
                };
                for &(p, kind) in kinds {
                    if p <= lo {
                        ev.below_start[axis] |= u16::from(kind != END) << i;
                        ev.below_end[axis] |= u16::from(kind != START) << i;
                    } else if p < hi || p.is_nan() {
                        keys[m] = ev_key(p, kind) << EV_KIND | i as u64;
                        m += 1;
                    }
                }
            }
            keys[..m].sort_unstable();
            for (j, &k) in keys[..m].iter().enumerate() {
                let item = (k & 15) as usize;
                t.at[axis][j] = (k >> EV_POS) as u32;
                t.kind[axis][j] = ((k >> EV_KIND) & 3) as u8;
                t.item[axis][j] = item as u8;
                t.of_item[item][axis] |= 1 << j;
            }
            ev.live[axis] = ((1u64 << m) - 1) as u32;
        }
        (t, ev)
    }

    /// The events of the child that `split` makes below it (`above` false) or above
    /// it, which leaves out the objects of `gone` (bit `i` for item `i` of `t`);
    /// `cut` is where the sweep found the plane among this node's events.
    pub(super) fn child(
        &self,
        t: &EventTable,
        gone: u16,
        split: Split,
        cut: Cut,
        above: bool,
    ) -> Self {
        // Across the plane's axis the events are cut where the plane lies: above it
        // those on or below it join the lower face's, below it those on or above it
        // are dropped.
        let a = split.axis;
        let mut ev = *self;
        if above {
            let mut rest = ev.live[a] & !cut.after;
            while rest != 0 {
                let j = rest.trailing_zeros() as usize;
                let bit = 1u16 << t.item[a][j];
                let kind = u64::from(t.kind[a][j]);
                ev.below_start[a] |= bit * u16::from(kind != END);
                ev.below_end[a] |= bit * u16::from(kind != START);
                rest &= rest - 1;
            }
            ev.live[a] = cut.after;
        } else {
            ev.live[a] &= !cut.from;
        }
        let mut rest = gone;
        while rest != 0 {
            let of = &t.of_item[rest.trailing_zeros() as usize];
            for (live, of) in ev.live.iter_mut().zip(of) {
                *live &= !of;
            }
            rest &= rest - 1;
        }
        for b in ev.below_start.iter_mut().chain(&mut ev.below_end) {
            *b &= !gone;
        }
        ev
    }
}

/// Where a plane found by [`Builder::sweep_cut`] cuts a node's events on its axis:
/// the bits of the events at or after its position, and of those after it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Cut {
    from: u32,
    after: u32,
}

#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    Left,
    Right,
    Both,
}

#[derive(Clone, Copy)]
pub(super) struct Split {
    pub(super) axis: usize,
    pub(super) pos: f32,
    pub(super) planar_left: bool,
}

impl Split {
    /// The boxes of the two children of a node with box `nb`, below and above.
    pub(super) fn children(self, nb: &Aabb) -> (Aabb, Aabb) {
        let (mut lb, mut rb) = (*nb, *nb);
        AsMut::<[f32; 3]>::as_mut(&mut lb.max)[self.axis] = self.pos;
        AsMut::<[f32; 3]>::as_mut(&mut rb.min)[self.axis] = self.pos;
        (lb, rb)
    }

    /// Which side of the plane an object clipped to `it` goes to: an object that
    /// ends on the plane goes left, one that starts on it goes right, and one lying
    /// in it goes to the side the SAH chose.
    #[inline]
    pub(super) fn side(self, it: &Item) -> Side {
        let (lo, hi) = (coord(it.lo, self.axis), coord(it.hi, self.axis));
        if lo == hi {
            if lo < self.pos || (lo == self.pos && self.planar_left) {
                Side::Left
            } else {
                Side::Right
            }
        } else if hi <= self.pos {
            Side::Left
        } else if lo >= self.pos {
            Side::Right
        } else {
            Side::Both
        }
    }
}

/// The children's surface areas for planes across one axis of a node's box: each is
/// linear in the plane's position, `2·(e1·e2 + l·(e1 + e2))` for a child of length `l`.
pub(super) struct AxisArea {
    pub(super) lo: f32,
    pub(super) hi: f32,
    pub(super) cap: f32,
    pub(super) side: f32,
    pub(super) inv_sa: f32,
}

impl AxisArea {
    pub(super) fn new(nb: &Aabb, axis: usize, sa: f32) -> Self {
        let e = nb.extent();
        let (e1, e2) = (coord(e, (axis + 1) % 3), coord(e, (axis + 2) % 3));
        Self {
            lo: coord(nb.min, axis),
            hi: coord(nb.max, axis),
            cap: 2.0 * e1 * e2,
            side: 2.0 * (e1 + e2),
            inv_sa: 1.0 / sa,
        }
    }

    /// The left and right children's surface areas over the node's.
    #[inline]
    pub(super) fn ratios(&self, p: f32) -> (f32, f32) {
        (
            (self.cap + (p - self.lo) * self.side) * self.inv_sa,
            (self.cap + (self.hi - p) * self.side) * self.inv_sa,
        )
    }
}

/// Box starts and ends counted into [`BINS`] bins on one axis of a node: at candidate
/// plane `planes[j]` (0 < j < BINS), the objects left of it are those counted in
/// `starts[..j]` and those right of it all but the ones in `ends[..j]`.
pub(super) struct Bins {
    pub(super) planes: [f32; BINS],
    pub(super) starts: [u32; BINS],
    pub(super) ends: [u32; BINS],
}

impl Bins {
    pub(super) fn count(nb: &Aabb, axis: usize, items: &[Item]) -> Self {
        let (lo, ext) = (coord(nb.min, axis), coord(nb.extent(), axis));
        let k = BINS as f32 / ext;
        // Computed once; `sah_binned` splits at exactly these values.
        let planes: [f32; BINS] = std::array::from_fn(|j| lo + ext * (j as f32 / BINS as f32));
        // The bin b with planes[b] <= x < planes[b + 1] (`upper`: planes[b] < x <=
        // planes[b + 1]), settled against the exact planes, so that the counts at every
        // candidate agree with how `Split::side` will send the objects: a box that
        // starts on a plane goes right, one that ends on it or lies in it goes left.
        let bin = |x: f32, upper: bool| -> usize {
            // `as` saturates: below the box is bin 0 (through i32, which converts in
            // one instruction, where usize takes several).
            let mut b = (((x - lo) * k) as i32).clamp(0, BINS as i32 - 1) as usize;
            let below = |b: usize| if upper { x <= planes[b] } else { x < planes[b] };
            while b > 0 && below(b) {
                b -= 1;
            }
            while b + 1 < BINS && !below(b + 1) {
                b += 1;
            }
            b
        };
        let mut starts = [0u32; BINS];
        let mut ends = [0u32; BINS];
        for it in items {
            let (a, z) = (coord(it.lo, axis), coord(it.hi, axis));
            // A planar object at a plane goes left (`planar_left`), like an end.
            starts[bin(a, a == z)] += 1;
            ends[bin(z, true)] += 1;
        }
        Self {
            planes,
            starts,
            ends,
        }
    }
}

impl Builder<'_> {
    /// The SAH cost of a split with `l` objects below and `r` above, where `pl` and
    /// `pr` are the children's surface-area ratios. The bonus discounts the
    /// intersection term only (as pbrt does), so cutting off a sliver of empty space
    /// is never free.
    #[inline]
    pub(super) fn cost(&self, pl: f32, pr: f32, l: usize, r: usize) -> f32 {
        let lambda = if l == 0 || r == 0 {
            1.0 - self.cfg.empty_bonus
        } else {
            1.0
        };
        self.cfg.traversal_cost
            + lambda * self.cfg.intersection_cost * (pl * count_f32(l) + pr * count_f32(r))
    }

    /// The exact SAH over the objects `buf[s..]`: their events sorted, then swept (the
    /// builder sweeps events carried down from a small subtree's root instead; this is
    /// the tests' reference).
    pub(super) fn sah_exact(&self, nb: &Aabb, s: usize) -> Option<(Split, f32)> {
        let items = &self.buf[s..];
        let (t, ev) = Events::of(items, nb);
        self.sweep(nb, &t, &ev, items.len())
    }

    /// The exact SAH of a node of `n` objects from their events `ev` in table `t`: a
    /// sweep over each axis's sorted events (Wald & Havran 2006, §4.2).
    pub(super) fn sweep(
        &self,
        nb: &Aabb,
        t: &EventTable,
        ev: &Events,
        n: usize,
    ) -> Option<(Split, f32)> {
        self.sweep_cut(nb, t, ev, n).map(|(sp, c, _)| (sp, c))
    }

    /// [`Self::sweep`], with where the chosen plane cuts the node's events on its
    /// axis, for [`Events::child`]: the bits of those at or after the plane's
    /// position, and of those after it.
    pub(super) fn sweep_cut(
        &self,
        nb: &Aabb,
        t: &EventTable,
        ev: &Events,
        n: usize,
    ) -> Option<(Split, f32, Cut)> {
        let sa = nb.surface_area();
        if sa.is_nan() || sa <= 0.0 {
            return None;
        }
        let mut best: Option<(Split, f32, Cut)> = None;
        for axis in 0..3 {
            let (lo, hi) = (coord(nb.min, axis), coord(nb.max, axis));
            if hi <= lo {
                continue;
            }
            let area = AxisArea::new(nb, axis, sa);
            let mut nl = ev.below_start[axis].count_ones() as usize;
            let mut nr = n - ev.below_end[axis].count_ones() as usize;
            // The plane at `p`, with `nl` objects below it and `nr` above it besides
            // the `pp` that lie in it: the best so far if cheaper than it (the first
            // of equal costs wins).
            let mut candidate = |p: f32, pp: usize, nl: usize, nr: usize, cut: Cut| {
                if p > lo && p < hi {
                    let (pl, pr) = area.ratios(p);
                    let cl = self.cost(pl, pr, nl + pp, nr);
                    // Planar objects go to the cheaper side; without any, both are one.
                    let cr = if pp == 0 {
                        cl
                    } else {
                        self.cost(pl, pr, nl, nr + pp)
                    };
                    let (c, planar_left) = if cl <= cr { (cl, true) } else { (cr, false) };
                    if best.as_ref().is_none_or(|b| c < b.1) {
                        let split = Split {
                            axis,
                            pos: p,
                            planar_left,
                        };
                        best = Some((split, c, cut));
                    }
                }
            };
            let (ats, kinds) = (&t.at[axis], &t.kind[axis]);
            let mut live = ev.live[axis];
            while live != 0 {
                let from = live;
                let mut j = live.trailing_zeros() as usize;
                let at = ats[j];
                // The events at this position, counted by kind without a store.
                let (mut pe, mut pp, mut ps) = (0usize, 0usize, 0usize);
                loop {
                    let kind = u64::from(kinds[j]);
                    pe += usize::from(kind == END);
                    pp += usize::from(kind == PLANAR);
                    ps += usize::from(kind == START);
                    live &= live - 1;
                    if live == 0 {
                        break;
                    }
                    j = live.trailing_zeros() as usize;
                    if ats[j] != at {
                        break;
                    }
                }
                nr -= pp + pe;
                let cut = Cut { from, after: live };
                candidate(ev_pos(u64::from(at) << 2), pp, nl, nr, cut);
                nl += ps + pp;
            }
        }
        best
    }

    /// The binned SAH: counts of box starts and ends in [`BINS`] equal bins per axis,
    /// from one pass over the objects, and the cost at each bin boundary.
    pub(super) fn sah_binned(&self, nb: &Aabb, s: usize, axis: usize) -> Option<(Split, f32)> {
        let sa = nb.surface_area();
        if sa.is_nan() || sa <= 0.0 {
            return None;
        }
        let items = &self.buf[s..];
        if nb.max[axis] <= nb.min[axis] {
            return None;
        }
        let Bins {
            planes,
            starts,
            ends,
        } = Bins::count(nb, axis, items);
        let mut best: Option<(Split, f32)> = None;
        let area = AxisArea::new(nb, axis, sa);
        let (mut nl, mut nr) = (0usize, items.len());
        for j in 1..BINS {
            nl += starts[j - 1] as usize;
            nr -= ends[j - 1] as usize;
            let p = planes[j];
            if !(p > nb.min[axis] && p < nb.max[axis]) {
                continue;
            }
            let (pl, pr) = area.ratios(p);
            let c = self.cost(pl, pr, nl, nr);
            if best.as_ref().is_none_or(|b| c < b.1) {
                best = Some((
                    Split {
                        axis,
                        pos: p,
                        planar_left: true,
                    },
                    c,
                ));
            }
        }
        best
    }

    /// The §4.3 rule: cut the largest empty slab off, else split at the extremum
    /// nearest the spatial median of the longest axis.
    pub(super) fn extrema(&self, nb: &Aabb, s: usize) -> Option<Split> {
        let items = &self.buf[s..];
        let ext = nb.extent();
        let mut best: Option<(f32, Split)> = None;
        for axis in 0..3 {
            if ext[axis] <= 0.0 || items.is_empty() {
                continue;
            }
            let lo = items
                .iter()
                .map(|it| it.lo[axis])
                .fold(f32::INFINITY, f32::min);
            let hi = items
                .iter()
                .map(|it| it.hi[axis])
                .fold(f32::NEG_INFINITY, f32::max);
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
        if items.len() <= (self.cfg.leaf_size as usize).max(1) {
            return None;
        }
        let axis = ext.max_position();
        let median = nb.center()[axis];
        // The extremum nearest the median; the lower one on a tie.
        items
            .iter()
            .flat_map(|it| [it.lo[axis], it.hi[axis]])
            .filter(|&p| p > nb.min[axis] && p < nb.max[axis])
            .min_by(|x, y| {
                (x - median)
                    .abs()
                    .total_cmp(&(y - median).abs())
                    .then(x.total_cmp(y))
            })
            .map(|pos| Split {
                axis,
                pos,
                planar_left: true,
            })
    }
}
