//! The set-ups that the paper leaves open for its Tables 1–5, and the fit that picks
//! for each table the one that reproduces its printed rows best.
//!
//! §6.1 fixes bounding-box inclusion and the scenes; it does not say where rays start,
//! whether objects are mailboxed, whether Tables 4–5 count interior nodes, how the
//! octree's leaves stop, or how the kd-tree is built. A [`Setup`] fixes each of those.
//! [`fit`] measures every candidate on the printed rows (n = 1000, 10 000, 100 000) and
//! ranks them by the median |relative deviation| from the paper, Spearman's rank
//! correlation breaking ties. The withheld rows are never used.

use crate::batch::median;
use crate::schemes::KdSplit;
use crate::tables::{
    group_by_options, measure_cell, table_meta, Quantity, TableOptions, TableRays, TableScheme,
    TablesError, PRINTED_NS, RHOS,
};
use serde::Serialize;

/// Where a set-up's rays come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SetupRays {
    /// Origins uniform in the scene box (possibly inside spheres), directions uniform.
    Random,
    /// Eye rays from outside the box through a pixel grid.
    Camera,
    /// Rays leaving random sphere surfaces, cosine-weighted.
    Surface,
    /// The paper's regime ([`crate::regime`]): deep origins outside every sphere,
    /// exact inclusion, a mailbox, refined octree leaves and §4.3's kd-tree.
    Regime,
}

/// One choice of everything the paper leaves open.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Setup {
    /// The rays.
    pub rays: SetupRays,
    /// Each object tested at most once per ray.
    pub mailbox: bool,
    /// Tables 4–5 count interior nodes too (traversal steps) instead of leaves only.
    pub all_steps: bool,
    /// The octree refines every non-empty leaf to the minimum cell (§4.2) instead of
    /// stopping at one object (MO = 1).
    pub octree_refined: bool,
    /// The kd-tree's construction.
    pub kd_split: KdSplit,
}

/// A set-up with only some choices named, as `tables --setup` takes it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PartialSetup {
    /// The rays, if named.
    pub rays: Option<SetupRays>,
    /// Mailboxing, if named.
    pub mailbox: Option<bool>,
    /// Interior nodes counted, if named.
    pub all_steps: Option<bool>,
    /// The octree's leaf rule, if named.
    pub octree_refined: Option<bool>,
    /// The kd-tree's construction, if named.
    pub kd_split: Option<KdSplit>,
}

impl SetupRays {
    /// Every ray distribution, in the fit's order.
    pub const ALL: [SetupRays; 4] = [
        SetupRays::Random,
        SetupRays::Camera,
        SetupRays::Surface,
        SetupRays::Regime,
    ];

    /// Its word in set-up names.
    pub fn word(self) -> &'static str {
        match self {
            SetupRays::Random => "random",
            SetupRays::Camera => "camera",
            SetupRays::Surface => "surface",
            SetupRays::Regime => "regime",
        }
    }
}

/// The words of the on/off choices, off first: the mailbox, traversal steps for
/// Tables 4–5, the refined octree.
const MAILBOX: [&str; 2] = ["no-mailbox", "mailbox"];
const STEPS: [&str; 2] = ["leaves", "steps"];
const LEAF_RULE: [&str; 2] = ["mo1", "refined"];
/// The kd-tree constructions and their words.
const SPLITS: [(KdSplit, &str); 2] = [(KdSplit::Sah, "sah"), (KdSplit::Extrema, "extrema")];

/// The word of an on/off choice.
fn flag_word(words: [&'static str; 2], on: bool) -> &'static str {
    words[usize::from(on)]
}

/// The kd-tree construction's word.
fn split_word(split: KdSplit) -> &'static str {
    SPLITS.iter().find(|s| s.0 == split).map_or("sah", |s| s.1)
}

/// The words of set-up names.
pub fn tokens() -> Vec<&'static str> {
    let mut out: Vec<&str> = SetupRays::ALL.iter().map(|r| r.word()).collect();
    out.extend(MAILBOX.into_iter().chain(STEPS).chain(LEAF_RULE));
    out.extend(SPLITS.iter().map(|s| s.1));
    out
}

impl PartialSetup {
    /// Parses `random+no-mailbox+sah`-style names: words of [`tokens`] joined by `+`,
    /// in any order, each choice at most once.
    pub fn parse(s: &str) -> Result<Self, String> {
        /// Sets a choice not named before.
        fn set<T>(slot: &mut Option<T>, v: T, s: &str, word: &str) -> Result<(), String> {
            if slot.is_some() {
                return Err(format!(
                    "set-up '{s}': '{word}' sets a choice named already"
                ));
            }
            *slot = Some(v);
            Ok(())
        }
        let mut p = PartialSetup::default();
        for word in s.split('+').map(str::trim) {
            let flag = |words: [&str; 2]| words.iter().position(|&w| w == word).map(|k| k == 1);
            if let Some(&r) = SetupRays::ALL.iter().find(|r| r.word() == word) {
                set(&mut p.rays, r, s, word)?;
            } else if let Some(on) = flag(MAILBOX) {
                set(&mut p.mailbox, on, s, word)?;
            } else if let Some(on) = flag(STEPS) {
                set(&mut p.all_steps, on, s, word)?;
            } else if let Some(on) = flag(LEAF_RULE) {
                set(&mut p.octree_refined, on, s, word)?;
            } else if let Some(&(split, _)) = SPLITS.iter().find(|x| x.1 == word) {
                set(&mut p.kd_split, split, s, word)?;
            } else {
                return Err(format!(
                    "set-up '{s}': unknown word '{word}'; the words are {}",
                    tokens().join(", ")
                ));
            }
        }
        Ok(p)
    }

    /// `base` with the choices named here put in.
    pub fn over(self, base: Setup) -> Setup {
        Setup {
            rays: self.rays.unwrap_or(base.rays),
            mailbox: self.mailbox.unwrap_or(base.mailbox),
            all_steps: self.all_steps.unwrap_or(base.all_steps),
            octree_refined: self.octree_refined.unwrap_or(base.octree_refined),
            kd_split: self.kd_split.unwrap_or(base.kd_split),
        }
    }
}

impl Setup {
    /// The name of the choices that matter for table `t`, e.g. `random+no-mailbox+sah`.
    /// In the regime, which fixes the mailbox, the leaf rule and the construction, only
    /// `regime` (and for Tables 4–5 `leaves` or `steps`).
    pub fn name(&self, t: u32) -> String {
        let Some(m) = Matters::of(t, self.rays) else {
            return String::new();
        };
        let mut words = vec![self.rays.word()];
        if m.mailbox {
            words.push(flag_word(MAILBOX, self.mailbox));
        }
        if m.steps {
            words.push(flag_word(STEPS, self.all_steps));
        }
        if m.leaf_rule {
            words.push(flag_word(LEAF_RULE, self.octree_refined));
        }
        if m.split {
            words.push(split_word(self.kd_split));
        }
        words.join("+")
    }

    /// The table options of this set-up.
    pub fn options(&self, rays: usize, seed: u64) -> TableOptions {
        TableOptions {
            rays,
            seed,
            kind: match self.rays {
                SetupRays::Camera => TableRays::Camera,
                SetupRays::Surface => TableRays::Surface,
                SetupRays::Random | SetupRays::Regime => TableRays::Random,
            },
            mailbox: self.mailbox,
            kd_split: self.kd_split,
            regime: self.rays == SetupRays::Regime,
            octree_refined: self.octree_refined,
            predict: true,
        }
    }

    /// The candidates for table `t`: every combination of the choices that matter
    /// for it, and the regime.
    pub fn candidates(t: u32) -> Vec<Setup> {
        let mut out = Vec::new();
        for rays in SetupRays::ALL {
            let Some(m) = Matters::of(t, rays) else {
                return Vec::new();
            };
            let both = |on: bool| -> &[bool] {
                if on {
                    &[false, true]
                } else {
                    &[false]
                }
            };
            let (mailboxes, steps, leaf_rules) =
                (both(m.mailbox), both(m.steps), both(m.leaf_rule));
            let splits: &[(KdSplit, &str)] = if m.split { &SPLITS } else { &SPLITS[..1] };
            for &mailbox in mailboxes {
                for &all_steps in steps {
                    for &octree_refined in leaf_rules {
                        for &(kd_split, _) in splits {
                            out.push(Setup {
                                rays,
                                mailbox,
                                all_steps,
                                octree_refined,
                                kd_split,
                            });
                        }
                    }
                }
            }
        }
        out
    }
}

/// Which choices matter for a table with a set-up's rays: the mailbox for N_I, leaves
/// or steps for N_S, the octree's leaf rule and the kd-tree's construction, the regime
/// fixing all but leaves or steps.
struct Matters {
    mailbox: bool,
    steps: bool,
    leaf_rule: bool,
    split: bool,
}

impl Matters {
    fn of(t: u32, rays: SetupRays) -> Option<Self> {
        let (q, scheme) = table_meta(t)?;
        let free = rays != SetupRays::Regime;
        Some(Self {
            mailbox: q == Quantity::NI && free,
            steps: q == Quantity::NS,
            leaf_rule: scheme == TableScheme::Octree && free,
            split: scheme == TableScheme::Kdtree && free,
        })
    }
}

/// Each table's default set-up: the best fit to its printed rows ([`fit`], rerun with
/// `accelscope tables --fit`; docs/REPRODUCTION.md has its output).
pub const DEFAULT_SETUPS: [&str; 5] = [
    "random+no-mailbox",
    "surface+mailbox+mo1",
    "camera+no-mailbox+sah",
    "random+steps+refined",
    "camera+steps+sah",
];

/// Table `t`'s default set-up (the random, unmailboxed, leaves-only, MO = 1, SAH one
/// for a table out of range).
pub fn default_setup(t: u32) -> Setup {
    let base = Setup {
        rays: SetupRays::Random,
        mailbox: false,
        all_steps: false,
        octree_refined: false,
        kd_split: KdSplit::Sah,
    };
    DEFAULT_SETUPS
        .get((t as usize).wrapping_sub(1))
        .map_or(base, |n| {
            PartialSetup::parse(n)
                .expect("DEFAULT_SETUPS names parse")
                .over(base)
        })
}

/// One candidate's agreement with a table's printed rows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitRow {
    /// The set-up's name.
    pub setup: String,
    /// Median over the printed cells of |measured / paper − 1|.
    pub median_abs_dev: f64,
    /// Spearman's rank correlation of measured and paper values over the cells.
    pub spearman: f64,
    /// (n, ρ, measured, paper) per printed cell.
    pub cells: Vec<(usize, f64, f64, f64)>,
}

/// Measures every candidate set-up of table `t` on the printed rows among `ns` with
/// `rays` rays per cell; best first (lowest median |relative deviation|, then highest
/// Spearman correlation). Candidates that differ only in counting leaves or steps
/// share their scenes and traces; `progress` is called once per candidate.
pub fn fit(
    t: u32,
    rays: usize,
    seed: u64,
    ns: &[usize],
    mut progress: impl FnMut(),
) -> Result<Vec<FitRow>, TablesError> {
    let candidates = Setup::candidates(t);
    let groups = group_by_options(candidates.iter().enumerate().map(|(i, c)| {
        let o = TableOptions {
            predict: false,
            ..c.options(rays, seed)
        };
        (o, i)
    }));
    let mut cells = vec![Vec::new(); candidates.len()];
    for (o, members) in &groups {
        let wanted: Vec<(u32, bool)> = members
            .iter()
            .map(|&i| (t, candidates[i].all_steps))
            .collect();
        for &n in ns.iter().filter(|n| PRINTED_NS.contains(n)) {
            for &rho in &RHOS {
                for (&i, (_, c)) in members.iter().zip(measure_cell(n, rho, &wanted, o)?) {
                    if let Some(p) = c.paper {
                        cells[i].push((n, rho, c.measured, p));
                    }
                }
            }
        }
        members.iter().for_each(|_| progress());
    }
    let mut rows: Vec<FitRow> = candidates
        .iter()
        .zip(cells)
        .map(|(setup, cells)| {
            let mut devs: Vec<f64> = cells.iter().map(|c| (c.2 / c.3 - 1.0).abs()).collect();
            let measured: Vec<f64> = cells.iter().map(|c| c.2).collect();
            let paper: Vec<f64> = cells.iter().map(|c| c.3).collect();
            FitRow {
                setup: setup.name(t),
                median_abs_dev: median(&mut devs),
                spearman: spearman(&measured, &paper),
                cells,
            }
        })
        .collect();
    // A constant series has no rank correlation (NaN): it ranks last among equals.
    let rho = |r: &FitRow| {
        if r.spearman.is_nan() {
            f64::NEG_INFINITY
        } else {
            r.spearman
        }
    };
    rows.sort_by(|a, b| {
        a.median_abs_dev
            .total_cmp(&b.median_abs_dev)
            .then(rho(b).total_cmp(&rho(a)))
    });
    Ok(rows)
}

/// Ranks from 1, ties sharing their mean rank.
fn ranks(xs: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..xs.len()).collect();
    idx.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut r = vec![0.0; xs.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && xs[idx[j + 1]] == xs[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation: Pearson's correlation of the ranks (NaN for fewer
/// than two values or a constant series).
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() || a.len() < 2 {
        return f64::NAN;
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = ra.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_name_what_matters() {
        for t in 1..=5 {
            let c = Setup::candidates(t);
            assert!(c.len() >= 7, "table {t}: {} candidates", c.len());
            for s in &c {
                let name = s.name(t);
                let back = PartialSetup::parse(&name).expect("parses").over(*s);
                assert_eq!(back.name(t), name);
            }
            let names: std::collections::HashSet<String> = c.iter().map(|s| s.name(t)).collect();
            assert_eq!(names.len(), c.len(), "table {t}: names are distinct");
            // The default is the named one, not the fallback, and one of the candidates.
            let default = default_setup(t).name(t);
            assert_eq!(default, DEFAULT_SETUPS[t as usize - 1], "table {t}");
            assert!(
                names.contains(&default),
                "table {t}'s default is a candidate"
            );
        }
        assert_eq!(Setup::candidates(1).len(), 7);
        assert_eq!(Setup::candidates(2).len(), 13);
        assert_eq!(Setup::candidates(4).len(), 14);
        assert!(PartialSetup::parse("random+camera").is_err());
        assert!(PartialSetup::parse("random+bvh")
            .unwrap_err()
            .contains("extrema"));
    }

    #[test]
    fn spearman_ranks_with_ties() {
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), 1.0);
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), -1.0);
        assert!((spearman(&[1.0, 2.0, 2.0, 4.0], &[1.0, 3.0, 2.0, 4.0]) - 0.9486833).abs() < 1e-6);
    }
}
