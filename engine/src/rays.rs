//! Ray sets: random, camera (pixel corners of a view), and CSV files. Directions are
//! unit vectors, so every `t` is a distance.

use crate::geom::{Ray, RayError};
use crate::mem::{check_alloc, TooLarge};
use crate::rng::Pcg32;
use crate::scene::{Scene, View};
use glam::Vec3;
use std::path::Path;

/// Why a ray set could not be read or made.
#[derive(Debug, thiserror::Error)]
pub enum RaysError {
    /// A malformed line of a rays file.
    #[error("{file}:{line}: {msg}")]
    Line {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// What was wrong.
        msg: String,
    },
    /// The file could not be read.
    #[error("{file}: {msg}")]
    File {
        /// The file.
        file: String,
        /// What was wrong.
        msg: String,
    },
    /// A ray set with no rays: every mean would be 0 ± 0 of nothing.
    #[error("{what}: no rays; expected at least 1")]
    Empty {
        /// What asked for the rays, as the user named it.
        what: String,
    },
    /// A ray set larger than this process can hold.
    #[error(transparent)]
    TooLarge(#[from] TooLarge),
}

/// Bytes a traced ray takes: the ray and its outcome.
pub const BYTES_PER_RAY: u64 =
    (std::mem::size_of::<Ray>() + std::mem::size_of::<crate::trace::TraceOutcome>()) as u64;

/// Checks a ray count from the user or a file before anything is allocated for it: at
/// least one ray, and `n` rays of `bytes_each` bytes within the memory guard
/// ([`crate::mem::check_alloc`]). `what` names the option or file, for the message.
pub fn check_ray_count(what: &str, n: u64, bytes_each: u64) -> Result<(), RaysError> {
    if n == 0 {
        return Err(RaysError::Empty {
            what: what.to_string(),
        });
    }
    Ok(check_alloc(what, n, bytes_each)?)
}

/// `n` random rays: origins uniform in the scene box, directions uniform on the sphere.
pub fn random_rays(scene: &Scene, n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = Pcg32::new(seed, 0x5eed);
    let b = scene.bounds;
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        if let Ok(r) = Ray::new(rng.in_box(b.min, b.max), rng.on_sphere()) {
            out.push(r);
        }
    }
    out
}

/// A view that frames the scene box from the +z side, slightly above.
pub fn default_view(scene: &Scene, resolution: [u32; 2]) -> View {
    let b = scene.bounds;
    let c = b.center();
    let radius = (b.extent().length() * 0.5).max(1e-3);
    let dir = Vec3::new(0.35, 0.3, 1.0).normalize();
    let angle_deg = 45.0f32;
    let dist = radius / (angle_deg.to_radians() * 0.5).sin();
    View {
        from: c + dir * dist,
        at: c,
        up: Vec3::Y,
        angle_deg,
        hither: 0.0,
        resolution,
    }
}

/// Eye rays through the (W+1)×(H+1) pixel corners of `view`, as the SPD testing
/// procedure shoots them: the corner rays span the full view angle. A resolution whose
/// corners do not fit the memory guard is an error.
pub fn camera_rays(view: &View) -> Result<Vec<Ray>, RaysError> {
    let [w, h] = view.resolution;
    let (w, h) = (w.max(1), h.max(1));
    let corners = (u64::from(w) + 1).saturating_mul(u64::from(h) + 1);
    let count = if corners == u64::MAX {
        "more than 2^64".to_string()
    } else {
        corners.to_string()
    };
    check_ray_count(
        &format!("view resolution {w} × {h} ({count} corner rays)"),
        corners,
        BYTES_PER_RAY,
    )?;
    let fwd = (view.at - view.from).normalize_or(-Vec3::Z);
    let right = fwd.cross(view.up).normalize_or(Vec3::X);
    let up = right.cross(fwd);
    let half = (view.angle_deg.to_radians() * 0.5).tan();
    let aspect = w as f32 / h as f32;
    let mut out = Vec::with_capacity(usize::try_from(corners).unwrap_or(0));
    for j in 0..=h {
        for i in 0..=w {
            let u = (2.0 * i as f32 / w as f32 - 1.0) * half * aspect.max(1.0);
            let v = (1.0 - 2.0 * j as f32 / h as f32) * half / aspect.min(1.0);
            if let Ok(r) = Ray::new(view.from, fwd + right * u + up * v) {
                out.push(r);
            }
        }
    }
    Ok(out)
}

/// Camera rays for a scene: its NFF view if it has one, else [`default_view`] with
/// about `n` rays.
pub fn scene_camera_rays(scene: &Scene, n: usize) -> Result<Vec<Ray>, RaysError> {
    let view = scene.view.unwrap_or_else(|| {
        let side = ((n as f64).sqrt().round() as u32).saturating_sub(1).max(1);
        default_view(scene, [side, side])
    });
    camera_rays(&view)
}

/// Reads a rays CSV with the header `ox,oy,oz,dx,dy,dz`. A line with a zero or
/// non-finite direction, or the wrong number of fields, is an error naming the line.
pub fn read_rays_csv(path: &Path) -> Result<Vec<Ray>, RaysError> {
    let file = path.display().to_string();
    let fail = |msg: String| RaysError::File {
        file: file.clone(),
        msg,
    };
    let bytes = crate::input::read_regular_file(path).map_err(|e| match e {
        crate::input::ReadError::Directory => fail("is a directory, expected a CSV file".into()),
        e => fail(e.to_string()),
    })?;
    // Text never holds NUL; finding one means binary data, whatever the name.
    if let Some(at) = bytes.iter().position(|&b| b == 0) {
        return Err(fail(format!(
            "binary data (a NUL byte at offset {at}), expected a text CSV file {EXPECTED_HEADER}"
        )));
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        fail(format!(
            "not UTF-8 text (invalid byte at offset {}), expected a text CSV file {EXPECTED_HEADER}",
            e.utf8_error().valid_up_to()
        ))
    })?;
    parse_rays_csv(&text, &file)
}

/// What a rays file must start with, for error messages.
const EXPECTED_HEADER: &str = "with the header ox,oy,oz,dx,dy,dz";

/// Parses the text of a rays CSV (see [`read_rays_csv`]). A file with a header but
/// no rays is an error: an empty batch would report means of nothing.
pub fn parse_rays_csv(text: &str, file: &str) -> Result<Vec<Ray>, RaysError> {
    let err = |line: usize, msg: String| RaysError::Line {
        file: file.to_string(),
        line,
        msg,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate();
    let header = loop {
        match lines.next() {
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((i, l)) => break (i, l),
            None => {
                return Err(RaysError::File {
                    file: file.into(),
                    msg: "is empty; expected the header ox,oy,oz,dx,dy,dz".into(),
                })
            }
        }
    };
    let cols: Vec<&str> = header.1.split(',').map(str::trim).collect();
    // The six columns by name: a rays file has exactly them; `trace --out` writes them
    // among its per-ray counters, so its output reads back as the same rays.
    let at: Option<Vec<usize>> = COLUMNS
        .iter()
        .map(|c| cols.iter().position(|h| h == c))
        .collect();
    let Some(at) = at.filter(|_| cols == COLUMNS || cols.first() == Some(&"ray")) else {
        return Err(err(
            header.0 + 1,
            format!(
                "header '{}': expected ox,oy,oz,dx,dy,dz (or the header `trace --out` writes)",
                header.1.trim().escape_debug()
            ),
        ));
    };
    let width = cols.len();
    let mut out = Vec::new();
    for (i, l) in lines {
        let l = l.trim();
        if l.is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != width {
            let want = if width == 6 {
                "6 numbers ox,oy,oz,dx,dy,dz".to_string()
            } else {
                format!("{width}, as in the header")
            };
            return Err(err(
                i + 1,
                format!(
                    "found {} comma-separated field{}; expected {want}",
                    f.len(),
                    if f.len() == 1 { "" } else { "s" }
                ),
            ));
        }
        let mut v = [0f32; 6];
        for (k, &col) in at.iter().enumerate() {
            let s = f[col];
            let x = s.parse::<f32>().map_err(|_| {
                err(
                    i + 1,
                    format!(
                        "'{}' in column {}: expected a number",
                        s.escape_debug(),
                        COLUMNS[k]
                    ),
                )
            })?;
            // Also catches numbers beyond the f32 range, which parse to ±inf.
            if !x.is_finite() {
                return Err(err(
                    i + 1,
                    format!("'{s}' in column {}: expected a finite number", COLUMNS[k]),
                ));
            }
            v[k] = x;
        }
        let o = Vec3::new(v[0], v[1], v[2]);
        let d = Vec3::new(v[3], v[4], v[5]);
        let ray = Ray::new(o, d).map_err(|e| {
            err(
                i + 1,
                match e {
                    RayError::ZeroDirection(_) => {
                        "zero direction: expected a non-zero vector dx,dy,dz".to_string()
                    }
                    e @ RayError::OriginOutOfRange(_) => e.to_string(),
                    e => format!("{e}: expected finite numbers"),
                },
            )
        })?;
        out.push(ray);
    }
    if out.is_empty() {
        return Err(RaysError::File {
            file: file.into(),
            msg: "no rays after the header; expected at least one line ox,oy,oz,dx,dy,dz".into(),
        });
    }
    Ok(out)
}

/// The columns of a rays file, in order.
const COLUMNS: [&str; 6] = ["ox", "oy", "oz", "dx", "dy", "dz"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_errors_name_the_line() {
        let e =
            parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,0,0,1,0,0\n0,0,0,0,0,0\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:3: zero direction: expected a non-zero vector dx,dy,dz"
        );
        let e = parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,0,0,nan,0,1\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: 'nan' in column dx: expected a finite number"
        );
        let e = parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,1e39,0,1,0,0\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: '1e39' in column oy: expected a finite number"
        );
        // A subnormal component is a valid direction: it is normalised in f64.
        let ok = parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,0,0,0,1e-45,0\n", "r.csv");
        assert_eq!(ok.expect("a subnormal direction")[0].dir, Vec3::Y);
        let e = parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,0\r1,0,1,0,0\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: '0\\r1' in column oy: expected a number"
        );
        let e = parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,0,x,1,0,0\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: 'x' in column oz: expected a number"
        );
        let e = parse_rays_csv("ox,oy,oz,dx,dy,dz\n0,0,1,0\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv:2: found 4 comma-separated fields; expected 6 numbers ox,oy,oz,dx,dy,dz"
        );
        assert!(parse_rays_csv("a,b\n", "r.csv").is_err());
        let e = parse_rays_csv("ox,oy,oz,dx,dy,dz\n\n", "r.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "r.csv: no rays after the header; expected at least one line ox,oy,oz,dx,dy,dz"
        );
        let ok = parse_rays_csv("\u{feff}ox,oy,oz,dx,dy,dz\n0,0,0,1,0,0\n", "r.csv");
        assert_eq!(ok.expect("a BOM is skipped").len(), 1);
        let ok = parse_rays_csv("ox,oy,oz,dx,dy,dz\n1,2,3,0,0,2\n", "r.csv").expect("valid");
        assert_eq!(ok[0].dir, Vec3::Z);
        // What `trace --out` writes reads back as its rays.
        let traced = "ray,ox,oy,oz,dx,dy,dz,hit,object,t,n_i,n_s,n_empty,n_inner\n\
                      0,1,2,3,0,0,1,1,7,2.5,3,2,0,0\n";
        let ok = parse_rays_csv(traced, "t.csv").expect("trace output");
        assert_eq!(
            (ok[0].origin, ok[0].dir),
            (Vec3::new(1.0, 2.0, 3.0), Vec3::Z)
        );
        let e = parse_rays_csv(
            "ray,ox,oy,oz,dx,dy,dz,hit,object,t,n_i,n_s,n_empty,n_inner\n0,1,2\n",
            "t.csv",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.csv:2: found 3 comma-separated fields; expected 14, as in the header"
        );
    }

    #[test]
    fn camera_rays_cover_pixel_corners() {
        let v = View {
            from: Vec3::ZERO,
            at: -Vec3::Z,
            up: Vec3::Y,
            angle_deg: 90.0,
            hither: 0.0,
            resolution: [4, 4],
        };
        let rays = camera_rays(&v).expect("rays");
        assert_eq!(rays.len(), 25);
        // The corner ray of a 90° view points at (-1, 1, -1) normalised.
        let c = Vec3::new(-1.0, 1.0, -1.0).normalize();
        assert!((rays[0].dir - c).length() < 1e-6);
        assert!((rays[12].dir - -Vec3::Z).length() < 1e-6);
    }
}
