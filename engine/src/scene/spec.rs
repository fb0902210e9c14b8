//! Scene specs: the one-line strings that name a scene on the command line and in
//! saved settings.
//!
//! ```text
//! poisson:n=10000,rho=0.05,r=1,seed=7        keys n, rho, r, seed (any subset)
//! triangles:n=10000,rho=2e-4,size=15..30,seed=1   size=20 for a single size
//! scenes/spd/balls.nff   models/bunny.OBJ   a path ending in .nff or .obj
//! ```
//!
//! Missing keys take the defaults of [`PoissonParams::default`] and
//! [`TriangleParams::default`].

use super::poisson::PoissonParams;
use super::triangles::TriangleParams;
use super::{Scene, SceneError};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The keys of a `poisson:` spec.
const POISSON_KEYS: &[&str] = &["n", "rho", "r", "seed"];

/// The keys of a `triangles:` spec.
const TRIANGLE_KEYS: &[&str] = &["n", "rho", "size", "seed"];

/// What a spec may be, for error messages.
const EXPECTED_SPEC: &str =
    "expected poisson:key=value,…, triangles:key=value,…, or a path ending in .obj or .nff";

/// A scene, named by the spec string it parses from.
///
/// `Display` writes the spec back; for every value `FromStr` returns, parsing the
/// written string gives the same value.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneSpec {
    /// Poisson spheres: `poisson:n=…,rho=…,r=…,seed=…`.
    Poisson(PoissonParams),
    /// Random triangles (§6.1): `triangles:n=…,rho=…,size=min..max,seed=…`.
    Triangles(TriangleParams),
    /// A Wavefront OBJ file (a path ending in `.obj`, any case).
    Obj(PathBuf),
    /// An NFF file (a path ending in `.nff`, any case).
    Nff(PathBuf),
}

impl FromStr for SceneSpec {
    type Err = SceneError;

    /// Parses a spec. Generator parameters are validated here too, so a spec that
    /// parses also generates (memory permitting).
    fn from_str(s: &str) -> Result<Self, SceneError> {
        let spec = s.trim();
        if spec.is_empty() {
            return Err(SceneError::Spec(format!(
                "empty scene spec; {EXPECTED_SPEC}"
            )));
        }
        let (kind, body) = match spec.split_once(':') {
            Some((k, b)) => (k, Some(b)),
            None => (spec, None),
        };
        match kind {
            "poisson" => return parse_poisson(body.unwrap_or(""), spec).map(Self::Poisson),
            "triangles" => return parse_triangles(body.unwrap_or(""), spec).map(Self::Triangles),
            _ => {}
        }
        let path = PathBuf::from(spec);
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("obj") => Ok(Self::Obj(path)),
            Some("nff") => Ok(Self::Nff(path)),
            Some(other) => Err(SceneError::Spec(format!(
                "unsupported scene file '{spec}' (extension .{other}); expected a path \
                 ending in .obj or .nff"
            ))),
            None if body.is_some() => Err(SceneError::Spec(format!(
                "unknown scene kind '{kind}' in '{spec}'; expected poisson, triangles, or a \
                 path ending in .obj or .nff"
            ))),
            None => Err(SceneError::Spec(format!(
                "unknown scene '{spec}'; {EXPECTED_SPEC}"
            ))),
        }
    }
}

impl SceneSpec {
    /// The generator's seed; `None` for a scene read from a file.
    pub fn seed(&self) -> Option<u64> {
        match self {
            Self::Poisson(p) => Some(p.seed),
            Self::Triangles(p) => Some(p.seed),
            Self::Obj(_) | Self::Nff(_) => None,
        }
    }

    /// The same generator with another seed (a file's spec unchanged).
    pub fn with_seed(&self, seed: u64) -> Self {
        match self {
            Self::Poisson(p) => Self::Poisson(super::poisson::PoissonParams { seed, ..*p }),
            Self::Triangles(p) => Self::Triangles(super::triangles::TriangleParams { seed, ..*p }),
            Self::Obj(_) | Self::Nff(_) => self.clone(),
        }
    }
}

impl fmt::Display for SceneSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Poisson(p) => p.fmt(f),
            Self::Triangles(p) => p.fmt(f),
            Self::Obj(path) | Self::Nff(path) => path.display().fmt(f),
        }
    }
}

/// Makes or loads the scene a spec names.
pub fn load_scene(spec: &SceneSpec) -> Result<Scene, SceneError> {
    match spec {
        SceneSpec::Poisson(p) => super::poisson::generate(p),
        SceneSpec::Triangles(p) => super::triangles::generate(p),
        SceneSpec::Obj(path) => super::obj::load_obj(path),
        SceneSpec::Nff(path) => super::nff::load_nff(path),
    }
}

/// The project's shared folder (papers, scenes): `$ACCELSCOPE_SHARED` if set, else
/// `../shared` beside the project. `None` when that folder does not exist, so tests
/// that need it can say they are skipping.
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("ACCELSCOPE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    dir.is_dir().then_some(dir)
}

fn parse_poisson(body: &str, spec: &str) -> Result<PoissonParams, SceneError> {
    let mut p = PoissonParams::default();
    for (key, value) in key_values(body, spec, POISSON_KEYS)? {
        match key {
            "n" => p.n = parse_count(key, value, spec)?,
            "rho" => p.rho = parse_float(key, value, spec)?,
            "r" => p.radius = parse_float(key, value, spec)?,
            _ => p.seed = parse_seed(key, value, spec)?,
        }
    }
    p.validate().map_err(|e| in_spec(e, spec))?;
    Ok(p)
}

fn parse_triangles(body: &str, spec: &str) -> Result<TriangleParams, SceneError> {
    let mut p = TriangleParams::default();
    for (key, value) in key_values(body, spec, TRIANGLE_KEYS)? {
        match key {
            "n" => p.n = parse_count(key, value, spec)?,
            "rho" => p.rho = parse_float(key, value, spec)?,
            "size" => {
                (p.size_min, p.size_max) = match value.split_once("..") {
                    // `1...2` would read as 1 to .2.
                    Some((_, hi)) if hi.starts_with('.') => {
                        return Err(SceneError::Spec(format!(
                            "size = '{value}' in '{spec}': expected a number or a range min..max (two dots)"
                        )));
                    }
                    Some((lo, hi)) => (
                        parse_float(key, lo.trim(), spec)?,
                        parse_float(key, hi.trim(), spec)?,
                    ),
                    None => {
                        let s = parse_float(key, value, spec)?;
                        (s, s)
                    }
                }
            }
            _ => p.seed = parse_seed(key, value, spec)?,
        }
    }
    p.validate().map_err(|e| in_spec(e, spec))?;
    Ok(p)
}

/// Adds the spec to a parameter error, so the user sees which string was wrong.
fn in_spec(e: SceneError, spec: &str) -> SceneError {
    match e {
        SceneError::Spec(m) => SceneError::Spec(format!("{m} (in '{spec}')")),
        other => other,
    }
}

/// Splits `k=v,k=v`; each key must be one of `keys` and appear at most once.
fn key_values<'a>(
    body: &'a str,
    spec: &str,
    keys: &[&'static str],
) -> Result<Vec<(&'static str, &'a str)>, SceneError> {
    let expected = keys.join(", ");
    let mut out: Vec<(&'static str, &'a str)> = Vec::new();
    if body.trim().is_empty() {
        return Ok(out);
    }
    for item in body.split(',') {
        let item = item.trim();
        if item.is_empty() {
            return Err(SceneError::Spec(format!(
                "empty item in '{spec}'; expected key=value pairs separated by commas, \
                 keys {expected}"
            )));
        }
        let Some((key, value)) = item.split_once('=') else {
            return Err(SceneError::Spec(format!(
                "'{item}' in '{spec}' is not key=value; expected keys {expected}"
            )));
        };
        let (key, value) = (key.trim(), value.trim());
        let Some(&key) = keys.iter().find(|&&k| k == key) else {
            return Err(SceneError::Spec(format!(
                "unknown key '{key}' in '{spec}'; expected {expected}"
            )));
        };
        if out.iter().any(|(k, _)| *k == key) {
            return Err(SceneError::Spec(format!(
                "duplicate key '{key}' in '{spec}'; expected each of {expected} at most once"
            )));
        }
        if value.is_empty() {
            return Err(SceneError::Spec(format!(
                "empty value for '{key}' in '{spec}'"
            )));
        }
        out.push((key, value));
    }
    Ok(out)
}

/// A count: a plain integer, or an exact integer in float notation such as `1e6`.
fn parse_count(key: &str, value: &str, spec: &str) -> Result<usize, SceneError> {
    if let Ok(n) = value.parse::<usize>() {
        return Ok(n);
    }
    // Only integers that f64 holds exactly, so that `1e6` means exactly a million.
    const MAX_EXACT: f64 = (1u64 << 53) as f64;
    match value.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= MAX_EXACT => Ok(x as usize),
        _ => Err(SceneError::Spec(format!(
            "{key} = '{value}' in '{spec}': expected an integer ≥ 1"
        ))),
    }
}

fn parse_seed(key: &str, value: &str, spec: &str) -> Result<u64, SceneError> {
    value.parse::<u64>().map_err(|_| {
        SceneError::Spec(format!(
            "{key} = '{value}' in '{spec}': expected an integer in 0..={}",
            u64::MAX
        ))
    })
}

fn parse_float(key: &str, value: &str, spec: &str) -> Result<f64, SceneError> {
    match value.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(SceneError::Spec(format!(
            "{key} = '{value}' in '{spec}': expected a finite number"
        ))),
        Err(_) => Err(SceneError::Spec(format!(
            "{key} = '{value}' in '{spec}': expected a number{}",
            if key == "size" {
                " or a range min..max"
            } else {
                ""
            }
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> SceneSpec {
        s.parse()
            .unwrap_or_else(|e| panic!("'{s}' should parse: {e}"))
    }

    fn spec_err(s: &str) -> String {
        match s.parse::<SceneSpec>() {
            Err(SceneError::Spec(m)) => m,
            other => panic!("'{s}' should be a spec error, got {other:?}"),
        }
    }

    #[test]
    fn poisson_specs_and_defaults() {
        assert_eq!(
            parse("poisson:n=1000,rho=0.05,r=1,seed=7"),
            SceneSpec::Poisson(PoissonParams {
                n: 1000,
                rho: 0.05,
                radius: 1.0,
                seed: 7
            })
        );
        let d = SceneSpec::Poisson(PoissonParams {
            n: 10_000,
            rho: 0.05,
            radius: 1.0,
            seed: 1,
        });
        assert_eq!(parse("poisson"), d);
        assert_eq!(parse("poisson:"), d);
        assert_eq!(
            parse(" poisson: seed = 3 , n=1e6 "),
            SceneSpec::Poisson(PoissonParams {
                n: 1_000_000,
                seed: 3,
                ..PoissonParams::default()
            })
        );
        assert_eq!(
            parse("poisson:r=0"),
            SceneSpec::Poisson(PoissonParams {
                radius: 0.0,
                ..PoissonParams::default()
            })
        );
    }

    #[test]
    fn triangle_specs_and_defaults() {
        let d = TriangleParams {
            n: 10_000,
            rho: 2e-4,
            size_min: 15.0,
            size_max: 30.0,
            seed: 1,
        };
        assert_eq!(parse("triangles"), SceneSpec::Triangles(d));
        assert_eq!(
            parse("triangles:n=500,rho=1e-4,size=20,seed=9"),
            SceneSpec::Triangles(TriangleParams {
                n: 500,
                rho: 1e-4,
                size_min: 20.0,
                size_max: 20.0,
                seed: 9
            })
        );
        assert_eq!(
            parse("triangles:size=10..12.5"),
            SceneSpec::Triangles(TriangleParams {
                size_min: 10.0,
                size_max: 12.5,
                ..d
            })
        );
    }

    #[test]
    fn seeds_of_generators_and_files() {
        let p = parse("poisson:n=50,rho=0.1,r=1,seed=4");
        assert_eq!(p.seed(), Some(4));
        let q = p.with_seed(9);
        assert_eq!(q.seed(), Some(9));
        assert_eq!(
            q.to_string(),
            parse("poisson:n=50,rho=0.1,r=1,seed=9").to_string()
        );
        let t = parse("triangles:n=20,rho=0.1,seed=2").with_seed(3);
        assert_eq!(t.seed(), Some(3));
        let f = parse("scene.obj");
        assert_eq!(f.seed(), None);
        assert_eq!(f.with_seed(5), f);
    }

    #[test]
    fn paths_by_extension_any_case() {
        assert_eq!(parse("a/b.nff"), SceneSpec::Nff("a/b.nff".into()));
        assert_eq!(parse("B.NFF"), SceneSpec::Nff("B.NFF".into()));
        assert_eq!(parse("/x/bunny.obj"), SceneSpec::Obj("/x/bunny.obj".into()));
        assert_eq!(parse("m.Obj"), SceneSpec::Obj("m.Obj".into()));
        // A name that merely starts like a kind is still a path.
        assert_eq!(parse("poisson.obj"), SceneSpec::Obj("poisson.obj".into()));
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "poisson:n=1000,rho=0.05,r=1,seed=7",
            "poisson:n=1,rho=0.0000001,r=0,seed=18446744073709551615",
            "poisson:n=10000,rho=0.123456789,r=2.5,seed=0",
            "triangles:n=10000,rho=0.0002,size=15..30,seed=1",
            "triangles:n=3,rho=1,size=20,seed=4",
            "scenes/spd/balls.nff",
            "Model.OBJ",
        ] {
            let spec = parse(s);
            assert_eq!(spec.to_string(), s);
            assert_eq!(parse(&spec.to_string()), spec);
        }
        // Defaults are written out in full, and parse back to the same value.
        for s in [
            "poisson",
            "triangles",
            "poisson:rho=3e-3",
            "triangles:size=7",
        ] {
            let spec = parse(s);
            assert_eq!(parse(&spec.to_string()), spec, "{s} -> {spec}");
        }
        assert_eq!(
            parse("poisson").to_string(),
            "poisson:n=10000,rho=0.05,r=1,seed=1"
        );
        assert_eq!(
            parse("triangles").to_string(),
            "triangles:n=10000,rho=0.0002,size=15..30,seed=1"
        );
    }

    #[test]
    fn every_error_names_the_key_and_what_was_expected() {
        assert_eq!(
            spec_err("poisson:foo=1"),
            "unknown key 'foo' in 'poisson:foo=1'; expected n, rho, r, seed"
        );
        assert_eq!(
            spec_err("triangles:r=1"),
            "unknown key 'r' in 'triangles:r=1'; expected n, rho, size, seed"
        );
        assert!(spec_err("poisson:n=5,n=6").starts_with("duplicate key 'n' in 'poisson:n=5,n=6'"));
        assert_eq!(
            spec_err("spheres:n=5"),
            "unknown scene kind 'spheres' in 'spheres:n=5'; expected poisson, triangles, or a path ending in .obj or .nff"
        );
        assert!(spec_err("bunny").starts_with("unknown scene 'bunny'"));
        assert!(spec_err("").starts_with("empty scene spec"));
        assert_eq!(
            spec_err("scene.ply"),
            "unsupported scene file 'scene.ply' (extension .ply); expected a path ending in .obj or .nff"
        );
        assert_eq!(
            spec_err("poisson:n=ten"),
            "n = 'ten' in 'poisson:n=ten': expected an integer ≥ 1"
        );
        assert!(spec_err("poisson:n=1.5").contains("expected an integer ≥ 1"));
        assert!(spec_err("poisson:n=-3").contains("expected an integer ≥ 1"));
        assert_eq!(
            spec_err("poisson:rho=abc"),
            "rho = 'abc' in 'poisson:rho=abc': expected a number"
        );
        assert_eq!(
            spec_err("poisson:rho=NaN"),
            "rho = 'NaN' in 'poisson:rho=NaN': expected a finite number"
        );
        assert_eq!(
            spec_err("poisson:r=inf"),
            "r = 'inf' in 'poisson:r=inf': expected a finite number"
        );
        assert!(spec_err("poisson:seed=-1").contains("seed = '-1'"));
        assert!(spec_err("poisson:seed=1.5").contains("expected an integer in 0..="));
        assert!(spec_err("poisson:n=5,,rho=1").starts_with("empty item"));
        assert!(spec_err("poisson:n=5,").starts_with("empty item"));
        assert!(spec_err("poisson:n").contains("is not key=value"));
        assert!(spec_err("poisson:n=").starts_with("empty value for 'n'"));
        // Range checks come from the generator's validation, with the spec added.
        assert_eq!(
            spec_err("poisson:rho=-1"),
            "rho = -1: expected a finite number > 0 (in 'poisson:rho=-1')"
        );
        assert!(spec_err("poisson:n=0").starts_with("n = 0: expected an integer ≥ 1"));
        assert!(spec_err("poisson:r=-1").starts_with("r = -1: expected a finite number ≥ 0"));
        assert!(spec_err("triangles:size=30..15").contains("expected size_min ≤ size_max"));
        assert!(spec_err("triangles:size=15-30").contains("expected a number or a range min..max"));
        assert!(spec_err("triangles:size=1..nan").contains("expected a finite number"));
    }

    #[test]
    fn load_scene_dispatches() {
        let s = load_scene(&parse("poisson:n=100,seed=2")).expect("generates");
        assert_eq!(s.objects.len(), 100);
        assert_eq!(s.name, "poisson:n=100,rho=0.05,r=1,seed=2");
        let s = load_scene(&parse("triangles:n=50")).expect("generates");
        assert_eq!(s.objects.len(), 50);
        assert!(matches!(
            load_scene(&parse("/nonexistent/x.nff")),
            Err(SceneError::File { .. })
        ));
        assert!(matches!(
            load_scene(&parse("/nonexistent/x.obj")),
            Err(SceneError::File { .. })
        ));
        let Some(shared) = shared_dir() else {
            eprintln!("skipping: ../shared not found (set ACCELSCOPE_SHARED)");
            return;
        };
        let tetra = shared.join("scenes/spd/tetra.nff");
        let spec = parse(&tetra.display().to_string());
        assert_eq!(load_scene(&spec).expect("tetra.nff").objects.len(), 4096);
        let cornell = shared.join("scenes/obj/cornell_box.obj");
        let spec = parse(&cornell.display().to_string());
        assert!(!load_scene(&spec)
            .expect("cornell_box.obj")
            .objects
            .is_empty());
    }
}
