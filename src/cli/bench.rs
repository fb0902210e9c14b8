//! `accelscope bench`: every scheme against obvhs's own traversals and, in a build
//! with the `embree` feature, Intel Embree, in one process, on the same scenes and rays.

use super::args::BenchSchemeArg;
use super::Format;
#[cfg(feature = "app")]
use accelscope::app::worker::live_update_secs;
use accelscope::engine::batch::median;
use accelscope::engine::geom::Ray;
use accelscope::engine::perf::{
    bench_scheme, interleaved_matrix, mailbox_cost, optimal_grid_d, trace_each, BenchRow,
    MailboxCost, PeerTracer, TimedLoop,
};
use accelscope::engine::rays::{check_ray_count, random_rays, BYTES_PER_RAY};
use accelscope::engine::scene::{Scene, SceneSpec};
use accelscope::engine::schemes::{
    Accel, BuildOptions, BvhConfig, BvhKind, GridConfig, GridResolution, KdConfig, OctreeConfig,
    SchemeConfig,
};
use accelscope::engine::trace::TraceError;
use anyhow::{bail, Result};
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Serialize)]
struct BenchJson<'a> {
    scene: &'a str,
    rays: usize,
    threads: usize,
    /// The scene seeds the interleaved ratios were measured on; the rows are the
    /// first's. Empty for scenes read from files.
    scene_seeds: &'a [u64],
    /// The CPU and the SIMD level each peer used.
    machine: Machine,
    results: &'a [BenchRow],
    #[serde(skip_serializing_if = "Option::is_none")]
    optimal_grid_d: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    live_update_ms: LiveUpdateMs,
    /// Each reported scheme's ratio to obvhs CWBVH, timed in alternating rounds (a
    /// number with one scene seed, `{median, min, max}` over several).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    ratio_vs_obvhs_cwbvh_interleaved: BTreeMap<&'static str, Ratio>,
    /// The same against Embree.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    ratio_vs_embree_interleaved: BTreeMap<&'static str, Ratio>,
    /// The interleaved ratios of each scene seed, and Embree's hits checked on it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    interleaved_by_seed: Vec<SeedRatios>,
    /// Every grid row's time per ray as the reported grid's cost model predicts it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    grid_model_across_d: Vec<AcrossD>,
    /// Each reported scheme with and without a mailbox.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    mailbox: BTreeMap<&'static str, MailboxCost>,
}

/// What `accelscope bench` measures and how.
pub struct BenchRequest<'a> {
    /// The scene spec.
    pub scene_spec: &'a str,
    /// Random rays per scene.
    pub n_rays: usize,
    /// The rays' seed.
    pub seed: u64,
    /// Grid refinement levels to try.
    pub grid_ds: &'a [f64],
    /// kd-tree intersection costs to try.
    pub kd_cis: &'a [f32],
    /// The schemes and peers asked for; empty for all.
    pub schemes: &'a [BenchSchemeArg],
    /// Scene seeds; empty for the spec's seed and the next two.
    pub scene_seeds: &'a [u64],
    /// Output format.
    pub format: Format,
}

/// A ratio over one scene seed, or its median and range over several.
#[derive(Clone, Copy, Debug, Serialize)]
#[serde(untagged)]
enum Ratio {
    One(f64),
    Spread { median: f64, min: f64, max: f64 },
}

impl Ratio {
    /// The ratio of one seed's value, or the median and range of several.
    fn of(values: &[f64]) -> Self {
        let mut v = values.to_vec();
        match v.len() {
            0 | 1 => Self::One(v.first().copied().unwrap_or(f64::NAN)),
            n => Self::Spread {
                median: median(&mut v),
                min: v[0],
                max: v[n - 1],
            },
        }
    }
}

impl std::fmt::Display for Ratio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::One(v) => write!(f, "{v:.2}"),
            Self::Spread { median, min, max } => write!(f, "{median:.2} ({min:.2}–{max:.2})"),
        }
    }
}

/// The interleaved ratios measured on one scene seed.
#[derive(Serialize)]
struct SeedRatios {
    /// The scene seed (`None` for a scene from a file).
    scene_seed: Option<u64>,
    ratio_vs_obvhs_cwbvh: BTreeMap<&'static str, f64>,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    ratio_vs_embree: BTreeMap<&'static str, f64>,
    /// Embree's first hits against the engine's CWBVH on every ray.
    #[serde(skip_serializing_if = "Option::is_none")]
    embree_hits: Option<embree_peer::HitAgreement>,
}

/// The machine, and the SIMD level of each peer.
#[derive(Serialize)]
struct Machine {
    cpu_model: Option<String>,
    /// The CPU's flags among SSE2 … AVX-512.
    cpu_simd_flags: Vec<&'static str>,
    /// The target features our schemes were compiled with.
    engine_simd: Vec<&'static str>,
    /// The same for obvhs, compiled in the same build.
    obvhs_simd: Vec<&'static str>,
    /// The instruction set the engine's sphere screen picked when it ran (`avx512f`
    /// or `sse2`), whatever the build was compiled for.
    engine_screen_simd: &'static str,
    /// How many spheres that screen tests at once.
    engine_screen_width: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    embree: Option<embree_peer::Info>,
}

impl Machine {
    fn of(embree: Option<&embree_peer::Device>) -> Self {
        use accelscope::engine::machine;
        Self {
            cpu_model: machine::cpu_model(),
            cpu_simd_flags: machine::cpu_simd_flags(),
            engine_simd: machine::build_simd_features(),
            obvhs_simd: machine::build_simd_features(),
            engine_screen_simd: accelscope::engine::simd::screen_isa(),
            engine_screen_width: accelscope::engine::simd::screen_width(),
            embree: embree.map(embree_peer::info),
        }
    }

    fn describe(&self) -> String {
        let mut s = format!(
            "machine: {}; CPU SIMD {}; engine and obvhs compiled for {}, the engine's \
             sphere screen {} ({} spheres at once, picked at run time)",
            self.cpu_model.as_deref().unwrap_or("unknown CPU"),
            self.cpu_simd_flags.join(" "),
            self.engine_simd.join(" "),
            self.engine_screen_simd,
            self.engine_screen_width,
        );
        if let Some(e) = &self.embree {
            s += &embree_peer::describe(e);
        }
        s
    }
}

/// Embree as a peer when the `embree` feature is on.
#[cfg(feature = "embree")]
mod embree_peer {
    use accelscope::engine::embree::{check_objects, EmbreeScene, ONE_THREAD};
    pub use accelscope::engine::embree::{Device, HitAgreement};
    use accelscope::engine::geom::Ray;
    use accelscope::engine::object::Object;
    use accelscope::engine::perf::{embree_rows, BenchRow};
    use accelscope::engine::scene::Scene;
    use accelscope::engine::trace::Hit;
    use serde::Serialize;

    /// The peer built over one scene.
    pub type Peer = EmbreeScene;

    /// The device's version, configuration and SIMD level.
    #[derive(Serialize)]
    pub struct Info {
        /// Embree's version, as `3.13.5`.
        pub version: String,
        /// The device configuration string.
        pub config: String,
        /// The widest ray packet it traces natively.
        pub native_packet_width: u32,
        /// Its instruction set, inferred ([`Device::inferred_isa`]).
        pub inferred_isa: &'static str,
        /// Whether flush-to-zero and denormals-are-zero are set while it builds and
        /// traces (as Embree's guide asks; `FlushDenormals`).
        pub ftz_daz: bool,
    }

    /// The one-thread device.
    pub fn device() -> anyhow::Result<Device> {
        Ok(Device::new(ONE_THREAD)?)
    }

    /// The device, for the table's machine line.
    pub fn describe(e: &Info) -> String {
        format!(
            "; Embree {} ({}{}), {} by inference (native packets of {}; Embree 3 does not report its ISA)",
            e.version,
            e.config,
            if e.ftz_daz { ", flush-to-zero and denormals-are-zero" } else { "" },
            e.inferred_isa,
            e.native_packet_width
        )
    }

    pub fn info(d: &Device) -> Info {
        Info {
            version: d.version(),
            config: d.config().to_string(),
            native_packet_width: d.native_packet_width(),
            inferred_isa: d.inferred_isa(),
            ftz_daz: accelscope::engine::embree::FlushDenormals::ACTIVE,
        }
    }

    /// Whether Embree takes the scene's objects; prints why not when it does not.
    pub fn supports(_: &Device, scene: &Scene) -> bool {
        match check_objects(&scene.objects) {
            Ok(()) => true,
            Err(e) => {
                eprintln!("embree: {e}");
                false
            }
        }
    }

    pub fn build(d: &Device, scene: &Scene) -> anyhow::Result<Peer> {
        Ok(EmbreeScene::new(d, &scene.objects)?)
    }

    /// Checks Embree's hits on every ray against `reference`'s, one ray at a time and
    /// in packets of eight.
    pub fn check(
        e: &Peer,
        objects: &[Object],
        rays: &[Ray],
        reference: impl Fn(&Ray) -> Option<Hit>,
    ) -> anyhow::Result<HitAgreement> {
        Ok(e.check_hits(objects, rays, reference)?)
    }

    pub fn rows(d: &Device, scene: &Scene, rays: &[Ray]) -> anyhow::Result<Vec<BenchRow>> {
        Ok(embree_rows(scene, d, rays)?)
    }

    /// One line on the hit checks of every scene seed.
    pub fn describe_checks(checks: &[&HitAgreement]) -> String {
        let sum = |f: fn(&HitAgreement) -> usize| checks.iter().map(|c| f(c)).sum::<usize>();
        let max = checks.iter().map(|c| c.max_rel_dt).fold(0.0, f64::max);
        format!(
            "embree hits: the engine's on every one of {} rays over {} scene(s), one ray at a time and in packets of 8 ({} hits, {} of them ties, another object at the same distance; largest relative difference in t {max:.1e}, tolerance {:.0e})",
            sum(|c| c.rays),
            checks.len(),
            sum(|c| c.hits),
            sum(|c| c.ties),
            HitAgreement::REL_T,
        )
    }
}

/// Without the `embree` feature there is no Embree: these types have no values, so the
/// code that uses them compiles and never runs.
#[cfg(not(feature = "embree"))]
mod embree_peer {
    use accelscope::engine::geom::Ray;
    use accelscope::engine::object::Object;
    use accelscope::engine::scene::Scene;
    use accelscope::engine::trace::Hit;
    use serde::Serialize;

    pub enum Device {}
    pub enum Peer {}
    #[derive(Serialize)]
    pub enum HitAgreement {}
    #[derive(Serialize)]
    pub enum Info {}

    pub fn device() -> anyhow::Result<Device> {
        anyhow::bail!("this accelscope was built without Embree: rebuild with `cargo build --release --features embree` (it links the system's libembree3; Debian: `apt-get install libembree-dev`)")
    }

    pub fn info(d: &Device) -> Info {
        match *d {}
    }

    pub fn describe(e: &Info) -> String {
        match *e {}
    }

    pub fn supports(d: &Device, _: &Scene) -> bool {
        match *d {}
    }

    pub fn build(d: &Device, _: &Scene) -> anyhow::Result<Peer> {
        match *d {}
    }

    impl Peer {
        pub fn trace_each(&self, _: &[Ray]) {
            match *self {}
        }

        pub fn trace_each_packet8(&self, _: &[Ray]) {
            match *self {}
        }
    }

    pub fn check(
        e: &Peer,
        _: &[Object],
        _: &[Ray],
        _: impl Fn(&Ray) -> Option<Hit>,
    ) -> anyhow::Result<HitAgreement> {
        match *e {}
    }

    pub fn rows(d: &Device, _: &Scene, _: &[Ray]) -> anyhow::Result<Vec<super::BenchRow>> {
        match *d {}
    }

    pub fn describe_checks(_: &[&HitAgreement]) -> String {
        String::new()
    }
}

/// [`mailbox_cost`] of each of the reported structures, by scheme name.
fn mailbox(
    scene: &Scene,
    rays: &[accelscope::engine::geom::Ray],
    accels: &[Accel],
) -> Result<std::collections::BTreeMap<&'static str, MailboxCost>> {
    accels
        .iter()
        .map(|a| Ok((a.name(), mailbox_cost(scene, a, rays)?)))
        .collect()
}

/// One grid setting's time per ray, predicted by another setting's cost model.
#[derive(Serialize)]
struct AcrossD {
    setting: String,
    predicted_ns: f64,
    measured_ns: f64,
}

/// Each grid row's time per ray as the fastest grid's cost model predicts it from the
/// N_I and N_S of the rays the row's own fit timed, against that fit's measured mean
/// time per ray (the same rays): a check of the paper's assumption, behind the optimal
/// a/r, that T_o, T_I and T_S do not depend on d.
fn grid_across_d(rows: &[BenchRow]) -> Vec<AcrossD> {
    // The grid rows, fastest first (`fastest_first`).
    let grids = rows.iter().filter_map(|r| Some((r.grid_d()?, r)));
    let Some(fit) = grids.clone().next().and_then(|(_, r)| r.cost_model) else {
        return Vec::new();
    };
    let mut out: Vec<(f64, AcrossD)> = grids
        .filter_map(|(d, r)| {
            let own = r.cost_model?;
            Some((
                d,
                AcrossD {
                    setting: r.setting.clone(),
                    predicted_ns: fit.t_o_ns + own.n_i * fit.t_i_ns + own.n_s * fit.t_s_ns,
                    measured_ns: own.measured_ns,
                },
            ))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.into_iter().map(|(_, a)| a).collect()
}

/// Benchmarks one scheme at each of `cfgs` (config and setting label) and appends
/// the rows fastest first; the slower ones are named `<scheme> (other)`. Returns the
/// fastest config.
fn fastest_first(
    scene: &Scene,
    rays: &[accelscope::engine::geom::Ray],
    cost_rays: usize,
    cfgs: impl Iterator<Item = (SchemeConfig, String)>,
    rows: &mut Vec<BenchRow>,
) -> Result<Option<SchemeConfig>> {
    let mut found = Vec::new();
    for (cfg, setting) in cfgs {
        let (mut r, _) = bench_scheme(scene, &cfg, rays, cost_rays)?;
        r.setting = setting;
        found.push((r, cfg));
    }
    found.sort_by(|a, b| b.0.rays_per_sec_1t.total_cmp(&a.0.rays_per_sec_1t));
    let best = found.first().map(|f| f.1.clone());
    for (k, (r, _)) in found.into_iter().enumerate() {
        let scheme = if k == 0 {
            r.scheme.clone()
        } else {
            format!("{} (other)", r.scheme)
        };
        rows.push(BenchRow { scheme, ..r });
    }
    Ok(best)
}

/// Rounds of the interleaved ratio measurement.
const ROUNDS: usize = 5;

/// The reported structures against the obvhs CWBVH peer and Embree on one scene,
/// timed in alternation ([`interleaved_matrix`]); Embree's hits are first checked
/// against the engine's CWBVH on every ray.
fn interleaved(
    scene: &Scene,
    scene_seed: Option<u64>,
    rays: &[Ray],
    accels: &[Accel],
    embree: Option<&embree_peer::Device>,
) -> Result<SeedRatios> {
    let cw = Accel::build(
        scene,
        &SchemeConfig::Bvh(BvhConfig::default()),
        &BuildOptions::default(),
    )?;
    let Accel::Bvh(b) = &cw else {
        bail!("the default BVH config built no BVH");
    };
    let peer = PeerTracer::new(scene, b);
    let cw_loop = |rs: &[Ray]| -> Result<(), TraceError> {
        peer.trace_each(rs, &mut 0);
        Ok(())
    };
    let em = embree.map(|d| embree_peer::build(d, scene)).transpose()?;
    let embree_hits = em
        .as_ref()
        .map(|e| {
            embree_peer::check(e, &scene.objects, rays, |r| {
                cw.trace(&scene.objects, r, None).ok().and_then(|o| o.hit)
            })
        })
        .transpose()?;
    let em_loop = |rs: &[Ray]| -> Result<(), TraceError> {
        if let Some(e) = &em {
            e.trace_each(rs);
        }
        Ok(())
    };
    let em_packet_loop = |rs: &[Ray]| -> Result<(), TraceError> {
        if let Some(e) = &em {
            e.trace_each_packet8(rs);
        }
        Ok(())
    };
    let scheme_loops: Vec<_> = accels
        .iter()
        .map(|a| move |rs: &[Ray]| trace_each(scene, a, rs))
        .collect();
    // The references first: obvhs CWBVH, then Embree if it runs.
    let mut loops: Vec<TimedLoop> = vec![&cw_loop];
    let mut names: Vec<&'static str> = vec!["obvhs-cwbvh"];
    if em.is_some() {
        loops.push(&em_loop);
        names.push("embree");
    }
    let references = loops.len();
    loops.extend(scheme_loops.iter().map(|l| l as TimedLoop));
    names.extend(accels.iter().map(Accel::name));
    if em.is_some() {
        loops.push(&em_packet_loop);
        names.push("embree-packet8");
    }
    let m = interleaved_matrix(rays, &loops, references, ROUNDS)?;
    let against = |p: usize| -> BTreeMap<&'static str, f64> {
        names
            .iter()
            .zip(&m[p])
            .enumerate()
            .filter(|&(k, _)| k != p)
            .map(|(_, (n, v))| (*n, *v))
            .collect()
    };
    Ok(SeedRatios {
        scene_seed,
        ratio_vs_obvhs_cwbvh: against(0),
        ratio_vs_embree: if references > 1 {
            against(1)
        } else {
            BTreeMap::new()
        },
        embree_hits,
    })
}

/// The scene specs of each scene seed (the spec's own seed and the next two when
/// `seeds` is empty), with their seeds; a scene from a file is one spec with no seed.
fn seeded_specs(spec: &str, seeds: &[u64]) -> Result<Vec<(Option<u64>, String)>> {
    let parsed: SceneSpec = spec.parse()?;
    let Some(own) = parsed.seed() else {
        if !seeds.is_empty() {
            eprintln!(
                "note: --scene-seeds applies to generated scenes only; {spec} is measured as it is"
            );
        }
        return Ok(vec![(None, spec.to_string())]);
    };
    let seeds: Vec<u64> = if seeds.is_empty() {
        (0..3).map(|k| own.wrapping_add(k)).collect()
    } else {
        seeds.to_vec()
    };
    Ok(seeds
        .into_iter()
        .map(|s| {
            let text = if s == own {
                spec.to_string()
            } else {
                parsed.with_seed(s).to_string()
            };
            (Some(s), text)
        })
        .collect())
}

/// Runs the benchmark table.
pub fn bench(req: &BenchRequest) -> Result<()> {
    let &BenchRequest {
        n_rays,
        seed,
        grid_ds,
        kd_cis,
        schemes,
        format,
        ..
    } = req;
    let want = |s: &str| schemes.is_empty() || schemes.iter().any(|x| x.name() == s);
    // Embree runs when asked for, or by default in a build that has it.
    let embree_asked = schemes.contains(&BenchSchemeArg::Embree);
    let embree_device = if embree_asked || (schemes.is_empty() && cfg!(feature = "embree")) {
        Some(embree_peer::device()?)
    } else {
        None
    };
    let specs = seeded_specs(req.scene_spec, req.scene_seeds)?;
    let scene_spec = specs[0].1.as_str();
    let scene = super::scene_from(scene_spec)?;
    // Embree takes spheres and triangles; for other scenes it is skipped, with a note.
    let embree = embree_device
        .as_ref()
        .filter(|d| embree_peer::supports(d, &scene));
    check_ray_count(&format!("--rays {n_rays}"), n_rays as u64, BYTES_PER_RAY)?;
    let rays = random_rays(&scene, n_rays, seed);
    let cost_rays = n_rays.min(50_000);
    let mut rows: Vec<BenchRow> = Vec::new();
    // The config reported under each scheme's name, for the interleaved ratios.
    let mut best: Vec<SchemeConfig> = Vec::new();
    // The grid at each refinement level and the kd-tree at each intersection cost
    // asked for; the fastest of each is reported under the scheme's name.
    if want("grid") {
        let cfgs = grid_ds.iter().map(|&d| {
            let cfg = SchemeConfig::Grid(GridConfig {
                resolution: GridResolution::Refinement(d),
            });
            (cfg, format!("d = {d}"))
        });
        best.extend(fastest_first(&scene, &rays, cost_rays, cfgs, &mut rows)?);
    }
    if want("octree") {
        best.push(SchemeConfig::Octree(OctreeConfig::default()));
        rows.push(
            bench_scheme(
                &scene,
                &SchemeConfig::Octree(OctreeConfig::default()),
                &rays,
                cost_rays,
            )?
            .0,
        );
    }
    if want("kdtree") {
        let cfgs = kd_cis.iter().map(|&ci| {
            let cfg = SchemeConfig::KdTree(KdConfig {
                intersection_cost: ci,
                ..KdConfig::default()
            });
            (cfg, format!("ci = {ci}"))
        });
        best.extend(fastest_first(&scene, &rays, cost_rays, cfgs, &mut rows)?);
    }
    for kind in [BvhKind::CwBvh, BvhKind::Bvh2]
        .into_iter()
        .filter(|_| want("bvh"))
    {
        let (r, peer) = bench_scheme(
            &scene,
            &SchemeConfig::Bvh(BvhConfig { kind }),
            &rays,
            cost_rays,
        )?;
        rows.push(r);
        rows.extend(peer);
    }
    if let Some(d) = embree {
        rows.extend(embree_peer::rows(d, &scene, &rays)?);
    }
    let rate = |name: &str| {
        rows.iter()
            .find(|r| r.scheme == name)
            .map(|r| r.rays_per_sec_1t)
            .unwrap_or(f64::NAN)
    };
    let (cw, em) = (rate("obvhs-cwbvh"), rate("embree"));
    for r in &mut rows {
        r.ratio_vs_obvhs_cwbvh = r.rays_per_sec_1t / cw;
        r.ratio_vs_embree = r.rays_per_sec_1t / em;
    }
    if want("bvh") {
        best.push(SchemeConfig::Bvh(BvhConfig::default()));
    }
    // The reported settings are built once more for the interleaved ratios and the
    // mailbox, rather than kept from the rows above, so that the bench holds these few
    // structures, not every one it measured (at 10⁶, several GiB). Each further scene
    // seed gets the same settings, built and timed on its own scene and rays.
    let mut by_seed = Vec::with_capacity(specs.len());
    let mut mailboxed = BTreeMap::new();
    for (k, (scene_seed, spec)) in specs.iter().enumerate() {
        let other;
        let (sc, rs) = if k == 0 {
            (&scene, &rays)
        } else {
            let s = super::scene_from(spec)?;
            let r = random_rays(&s, n_rays, seed);
            other = (s, r);
            (&other.0, &other.1)
        };
        let reported = best
            .iter()
            .map(|c| Accel::build(sc, c, &BuildOptions::default()))
            .collect::<Result<Vec<_>, _>>()?;
        by_seed.push(interleaved(sc, *scene_seed, rs, &reported, embree)?);
        if k == 0 {
            mailboxed = mailbox(sc, rs, &reported)?;
        }
    }
    let spread = |pick: fn(&SeedRatios) -> &BTreeMap<&'static str, f64>| {
        let mut all: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
        for s in &by_seed {
            for (k, v) in pick(s) {
                all.entry(k).or_default().push(*v);
            }
        }
        all.into_iter()
            .map(|(k, v)| (k, Ratio::of(&v)))
            .collect::<BTreeMap<_, _>>()
    };
    let vs_cw = spread(|s| &s.ratio_vs_obvhs_cwbvh);
    let vs_embree = spread(|s| &s.ratio_vs_embree);
    let seeds: Vec<u64> = specs.iter().filter_map(|s| s.0).collect();
    let machine = Machine::of(embree);
    let across_d = grid_across_d(&rows);
    let optimal = scene.model.and_then(|m| {
        rows.iter()
            .find(|r| r.scheme == "grid")
            .and_then(|r| r.cost_model)
            .and_then(|fit| optimal_grid_d(&fit, m.rho, m.radius))
    });
    // The app's live update (rebuild, then leaves and draw data while 10k batch rays
    // are traced, on all threads) for each scheme at its default settings.
    let live = live_update(&scene, seed)?;
    match format {
        Format::Json => {
            let j = BenchJson {
                scene: scene_spec,
                rays: n_rays,
                threads: rayon::current_num_threads(),
                scene_seeds: &seeds,
                machine,
                results: &rows,
                optimal_grid_d: optimal,
                live_update_ms: live,
                ratio_vs_obvhs_cwbvh_interleaved: vs_cw,
                ratio_vs_embree_interleaved: vs_embree,
                interleaved_by_seed: by_seed,
                grid_model_across_d: across_d,
                mailbox: mailboxed,
            };
            // NaN ratios (no CWBVH row) and Embree's n_i serialise as null.
            println!("{}", serde_json::to_string_pretty(&j)?);
        }
        Format::Table => {
            println!(
                "scene {scene_spec} ({} objects), {n_rays} random rays, {} threads",
                scene.objects.len(),
                rayon::current_num_threads()
            );
            let with_embree = em.is_finite();
            println!(
                "{:<16} {:<14} {:>9} {:>11} {:>11} {:>7} {:>7} {:>8} {:>7}{}  T_o/T_I/T_S ns (held-out pred/meas, fit rms)",
                "scheme",
                "setting",
                "build 1t",
                "rays/s 1t",
                "rays/s mt",
                "n_i",
                "n_s",
                "B/object",
                "vs cw",
                if with_embree { "   vs em" } else { "" },
            );
            for r in &rows {
                let cm = r
                    .cost_model
                    .map(|c| {
                        format!(
                            "{:.0}/{:.1}/{:.1} ({:.0}/{:.0}, {:.1}%)",
                            c.t_o_ns,
                            c.t_i_ns,
                            c.t_s_ns,
                            c.predicted_ns,
                            c.heldout_measured_ns,
                            c.rms_error * 100.0
                        ) + &c
                            .distrust()
                            .map(|why| format!(" untrusted: {why}"))
                            .unwrap_or_default()
                    })
                    .unwrap_or_default();
                let dash = |v: Option<f64>| {
                    v.filter(|v| v.is_finite())
                        .map(|v| format!("{v:.2}"))
                        .unwrap_or_else(|| "-".into())
                };
                println!(
                    "{:<16} {:<14} {:>9.2} {:>11.0} {:>11.0} {:>7} {:>7} {:>8.1} {:>7}{}  {cm}",
                    r.scheme,
                    r.setting,
                    r.build_secs * 1e3,
                    r.rays_per_sec_1t,
                    r.rays_per_sec_mt,
                    dash(Some(r.n_i)),
                    dash(r.n_s),
                    r.bytes_per_object,
                    // Without the peer in `--schemes`, there is no ratio to it.
                    dash(Some(r.ratio_vs_obvhs_cwbvh)),
                    if with_embree {
                        format!(" {:>7}", dash(Some(r.ratio_vs_embree)))
                    } else {
                        String::new()
                    },
                );
            }
            let over =
                if seeds.len() > 1 {
                    format!(
                    "median (min–max) over scene seeds {} of each seed's median of {ROUNDS} rounds",
                    seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
                )
                } else {
                    format!("median of {ROUNDS} rounds")
                };
            for (name, m) in [("obvhs-cwbvh", &vs_cw), ("embree", &vs_embree)] {
                if m.is_empty() {
                    continue;
                }
                let each: Vec<String> = m.iter().map(|(k, v)| format!("{k} {v}")).collect();
                let short = if name == "embree" { "embree" } else { "cw" };
                println!(
                    "vs {short}, interleaved ({over} timing the peers then each scheme, one thread): {}",
                    each.join(", ")
                );
            }
            let checks: Vec<&embree_peer::HitAgreement> = by_seed
                .iter()
                .filter_map(|s| s.embree_hits.as_ref())
                .collect();
            if !checks.is_empty() {
                println!("{}", embree_peer::describe_checks(&checks));
            }
            if let (Some(g), false) = (
                rows.iter().find(|r| r.scheme == "grid"),
                across_d.is_empty(),
            ) {
                let each: Vec<String> = across_d
                    .iter()
                    .map(|a| format!("{} {:.0}/{:.0}", a.setting, a.predicted_ns, a.measured_ns))
                    .collect();
                println!(
                    "grid model across d (T_o, T_I, T_S of {}; pred/meas ns per ray): {}",
                    g.setting,
                    each.join(", ")
                );
            }
            if !mailboxed.is_empty() {
                let each: Vec<String> = mailboxed
                    .iter()
                    .map(|(k, m)| {
                        format!(
                            "{k} {:.2} -> {:.2} M rays/s, n_i {:.2} -> {:.2}",
                            m.rays_per_sec_1t * 1e-6,
                            m.rays_per_sec_1t_mailbox * 1e-6,
                            m.n_i,
                            m.n_i_mailbox
                        )
                    })
                    .collect();
                println!(
                    "mailbox (one thread, the reported settings, without -> with): {}",
                    each.join("; ")
                );
            }
            match optimal {
                Some(d) => println!("optimal grid a/r ≈ {d:.2} (the cost model with the grid's measured T_o, T_I, T_S and the §4.1/§5.1 theory)"),
                None if scene.model.is_some() && want("grid") => println!("optimal grid a/r: none recommended (the grid's cost fit is missing or untrusted)"),
                None => {}
            }
            if let Some(m) = &live {
                let each: Vec<String> = m.iter().map(|(k, v)| format!("{k} {v:.1}")).collect();
                println!(
                    "live update (the app's rebuild + 10k batch rays, all threads, best of 3), ms: {}",
                    each.join(", ")
                );
            }
            println!("{}", machine.describe());
        }
    }
    Ok(())
}

/// The app's live update time in ms by scheme name.
type LiveUpdateMs = Option<std::collections::BTreeMap<&'static str, f64>>;

/// The app's live update in ms for each scheme at its default settings, as the app
/// runs it; `None` above 10⁵ objects.
#[cfg(feature = "app")]
fn live_update(scene: &Scene, seed: u64) -> Result<LiveUpdateMs> {
    Ok(if scene.objects.len() <= 100_000 {
        let shared = std::sync::Arc::new(scene.clone());
        let mut m = std::collections::BTreeMap::new();
        for cfg in [
            SchemeConfig::Grid(GridConfig::default()),
            SchemeConfig::Octree(OctreeConfig::default()),
            SchemeConfig::KdTree(KdConfig::default()),
            SchemeConfig::Bvh(BvhConfig::default()),
        ] {
            // Best of three, as for the traversal timings.
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let secs = live_update_secs(shared.clone(), &cfg, 10_000, seed)?;
                best = best.min(secs);
            }
            m.insert(cfg.name(), best * 1e3);
        }
        Some(m)
    } else {
        None
    })
}

/// Without the app there is no live update to time.
#[cfg(not(feature = "app"))]
fn live_update(_scene: &Scene, _seed: u64) -> Result<LiveUpdateMs> {
    Ok(None)
}
