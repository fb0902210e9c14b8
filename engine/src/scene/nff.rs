//! NFF, the Neutral File Format of Eric Haines' Standard Procedural Databases (SPD).
//!
//! Supported: the `v` view block, `l` lights, `b` background, `f` materials, `s`
//! spheres, `p` polygons and `pp` polygonal patches (normals ignored). Every `p` or
//! `pp` becomes one [`Object::Polygon`], however many vertices it has, so object counts
//! match those of Havran's statistics. Anything else, `c` (cylinder/cone) included, is
//! an error naming the line: a scene that silently lost objects would give wrong
//! counts.

use super::{Light, Material, Scene, SceneError, View};
use crate::object::{Object, Polygon};
use glam::Vec3;
use std::path::Path;

/// The keywords this reader understands, for error messages.
const SUPPORTED: &str = "v, l, b, f, s, p, pp";

/// The lines of a `v` block, in the order the NFF definition gives them.
const VIEW_KEYS: [&str; 6] = ["from", "at", "up", "angle", "hither", "resolution"];

pub use crate::geom::MAX_COORDINATE;

/// Vertices reserved up front for one polygon: a header may promise any count, and
/// memory must only grow with vertices actually read.
const MAX_PREALLOCATED_VERTICES: usize = 1024;

/// Reads an NFF file. Errors name the file, and the 1-based line where there is one.
pub fn load_nff(path: &Path) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let text = read_text_file(path, "NFF")?;
    parse_nff(&text, &file)
}

/// Parses NFF text; `file` names it in errors and gives the scene its name.
pub fn parse_nff(text: &str, file: &str) -> Result<Scene, SceneError> {
    if text.trim().is_empty() {
        return Err(SceneError::File {
            file: file.to_string(),
            msg: "empty file, expected an NFF scene".into(),
        });
    }
    let mut p = Parser {
        file,
        lines: text.lines().collect(),
        next: 0,
    };
    let mut scene = Scene {
        name: Path::new(file)
            .file_name()
            .map_or_else(|| file.to_string(), |n| n.to_string_lossy().into_owned()),
        ..Default::default()
    };
    // The material of the objects that follow: set by `f`, created lazily as the
    // default for objects before the first `f`.
    let mut current: Option<u32> = None;
    let mut seen_material = false;
    while let Some((line, fields)) = p.next_significant() {
        let kw = fields[0];
        let object = match kw {
            "v" => {
                p.expect_fields(line, &fields, 1, "'v' on its own line")?;
                if scene.view.is_some() {
                    return Err(p.err(line, "a second view block; expected one 'v' per file"));
                }
                scene.view = Some(p.view_block(line)?);
                None
            }
            "l" => {
                if fields.len() != 4 && fields.len() != 7 {
                    return Err(p.err(
                        line,
                        format!(
                            "expected 'l x y z' or 'l x y z r g b', found {} fields",
                            fields.len()
                        ),
                    ));
                }
                let position = p.vec3(line, &fields[1..4], "light position")?;
                let color = if fields.len() == 7 {
                    Some(p.vec3(line, &fields[4..7], "light colour")?)
                } else {
                    None
                };
                scene.lights.push(Light { position, color });
                None
            }
            "b" => {
                p.expect_fields(line, &fields, 4, "'b r g b'")?;
                scene.background = Some(p.vec3(line, &fields[1..4], "background colour")?);
                None
            }
            "f" => {
                p.expect_fields(
                    line,
                    &fields,
                    9,
                    "'f r g b Kd Ks Shine T index_of_refraction'",
                )?;
                let m = Material {
                    color: p.vec3(line, &fields[1..4], "material colour")?,
                    kd: p.num(line, fields[4], "Kd")?,
                    ks: p.num(line, fields[5], "Ks")?,
                    shine: p.num(line, fields[6], "Shine")?,
                    t: p.num(line, fields[7], "T")?,
                    ior: p.num(line, fields[8], "index_of_refraction")?,
                };
                current = Some(push_material(&mut scene.materials, m, file, line)?);
                seen_material = true;
                None
            }
            "s" => {
                p.expect_fields(line, &fields, 5, "'s cx cy cz r'")?;
                let center = p.vec3(line, &fields[1..4], "sphere centre")?;
                let radius = p.num(line, fields[4], "sphere radius")?;
                if radius < 0.0 {
                    return Err(p.err(
                        line,
                        format!("sphere radius {radius} is negative; expected r ≥ 0"),
                    ));
                }
                let reach = center.abs().max_element() + radius;
                if reach > MAX_COORDINATE {
                    return Err(p.err(
                        line,
                        format!(
                            "the sphere reaches {reach:e}; expected centre ± radius within \
                             ±{MAX_COORDINATE:e}"
                        ),
                    ));
                }
                Some(Object::Sphere { center, radius })
            }
            "p" | "pp" => Some(p.polygon(line, &fields)?),
            "c" => {
                return Err(p.err(
                    line,
                    format!(
                        "unsupported NFF primitive 'c' (cylinder/cone); accelscope \
                         supports {SUPPORTED}"
                    ),
                ))
            }
            k if VIEW_KEYS.contains(&k) => {
                return Err(p.err(
                    line,
                    format!("'{k}' outside a view block; expected it after a 'v' line"),
                ))
            }
            k => {
                return Err(p.err(
                    line,
                    format!("unsupported NFF keyword '{k}'; accelscope supports {SUPPORTED}"),
                ))
            }
        };
        if let Some(o) = object {
            let m = match current {
                Some(m) => m,
                None => {
                    let m = push_material(&mut scene.materials, Material::default(), file, line)?;
                    current = Some(m);
                    m
                }
            };
            scene.objects.push(o);
            scene.object_material.push(m);
        }
    }
    if scene.objects.is_empty() {
        return Err(SceneError::File {
            file: file.to_string(),
            msg: "no objects; expected at least one s, p or pp line".into(),
        });
    }
    if !seen_material {
        // "Empty when the scene has no materials": the lazily made default says nothing.
        scene.materials.clear();
        scene.object_material.clear();
    }
    scene.recompute_bounds();
    Ok(scene)
}

fn push_material(
    materials: &mut Vec<Material>,
    m: Material,
    file: &str,
    line: usize,
) -> Result<u32, SceneError> {
    let i = u32::try_from(materials.len()).map_err(|_| SceneError::Parse {
        file: file.to_string(),
        line,
        msg: format!("more than {} materials", u32::MAX),
    })?;
    materials.push(m);
    Ok(i)
}

/// Reads a whole text file, turning every way it can fail into a [`SceneError::File`]
/// that says what the file should have been (`kind`, e.g. "NFF").
pub(crate) fn read_text_file(path: &Path, kind: &str) -> Result<String, SceneError> {
    let file = path.display().to_string();
    let fail = |msg: String| SceneError::File {
        file: file.clone(),
        msg,
    };
    let bytes = crate::input::read_regular_file(path).map_err(|e| match e {
        crate::input::ReadError::Directory => {
            fail(format!("is a directory, expected an {kind} file"))
        }
        e => fail(e.to_string()),
    })?;
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(fail(format!("empty file, expected an {kind} scene")));
    }
    // Text formats never hold NUL; finding one means binary data, whatever the name.
    if let Some(at) = bytes.iter().position(|&b| b == 0) {
        return Err(fail(format!(
            "binary data (a NUL byte at offset {at}), expected a text {kind} file"
        )));
    }
    let mut text = String::from_utf8(bytes).map_err(|e| {
        fail(format!(
            "not UTF-8 text (invalid byte at offset {}): binary data or another encoding, \
             expected a text {kind} file",
            e.utf8_error().valid_up_to()
        ))
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    // Lines end in LF, CRLF or a lone CR (classic Mac OS): all three count as one line
    // break, so line numbers in messages are the editor's.
    if text.contains('\r') {
        text = text.replace("\r\n", "\n").replace('\r', "\n");
    }
    Ok(text)
}

/// A cursor over the lines, with the error helpers that know the file name.
struct Parser<'a> {
    file: &'a str,
    lines: Vec<&'a str>,
    /// 0-based index of the next unread line.
    next: usize,
}

impl<'a> Parser<'a> {
    fn err(&self, line: usize, msg: impl Into<String>) -> SceneError {
        SceneError::Parse {
            file: self.file.to_string(),
            line,
            msg: msg.into(),
        }
    }

    /// The next line with content, as its 1-based number and fields; `#` starts a
    /// comment that runs to the end of the line.
    fn next_significant(&mut self) -> Option<(usize, Vec<&'a str>)> {
        while self.next < self.lines.len() {
            let raw = self.lines[self.next];
            self.next += 1;
            let content = raw.split_once('#').map_or(raw, |(before, _)| before);
            let fields: Vec<&str> = content.split_whitespace().collect();
            if !fields.is_empty() {
                return Some((self.next, fields));
            }
        }
        None
    }

    fn expect_fields(
        &self,
        line: usize,
        fields: &[&str],
        n: usize,
        form: &str,
    ) -> Result<(), SceneError> {
        if fields.len() != n {
            return Err(self.err(
                line,
                format!(
                    "expected {form} ({n} fields), found {} fields",
                    fields.len()
                ),
            ));
        }
        Ok(())
    }

    fn num(&self, line: usize, tok: &str, what: &str) -> Result<f32, SceneError> {
        let x: f32 = tok.parse().map_err(|_| {
            self.err(
                line,
                format!("expected a number for the {what}, found '{tok}'"),
            )
        })?;
        if !x.is_finite() {
            // Also catches numbers beyond the f32 range, which parse to ±inf.
            return Err(self.err(
                line,
                format!("the {what} is '{tok}'; expected a finite number"),
            ));
        }
        Ok(x)
    }

    fn vec3(&self, line: usize, toks: &[&str], what: &str) -> Result<Vec3, SceneError> {
        Ok(Vec3::new(
            self.num(line, toks[0], what)?,
            self.num(line, toks[1], what)?,
            self.num(line, toks[2], what)?,
        ))
    }

    /// The six lines after `v` (at `v_line`), accepted in any order, each once.
    fn view_block(&mut self, v_line: usize) -> Result<View, SceneError> {
        let mut from = None;
        let mut at = None;
        let mut up = None;
        let mut angle = None;
        let mut hither = None;
        let mut resolution = None;
        let missing = |seen: [bool; 6]| -> String {
            VIEW_KEYS
                .iter()
                .zip(seen)
                .filter(|(_, s)| !s)
                .map(|(k, _)| *k)
                .collect::<Vec<_>>()
                .join(", ")
        };
        loop {
            let seen = [
                from.is_some(),
                at.is_some(),
                up.is_some(),
                angle.is_some(),
                hither.is_some(),
                resolution.is_some(),
            ];
            if seen.iter().all(|&s| s) {
                break;
            }
            let Some((line, fields)) = self.next_significant() else {
                return Err(self.err(
                    v_line,
                    format!(
                        "the view block ends with the file; missing {}",
                        missing(seen)
                    ),
                ));
            };
            let kw = fields[0];
            let Some(k) = VIEW_KEYS.iter().position(|&v| v == kw) else {
                return Err(self.err(
                    line,
                    format!(
                        "expected {} in the view block started at line {v_line}, found '{kw}'",
                        missing(seen)
                    ),
                ));
            };
            if seen[k] {
                return Err(self.err(
                    line,
                    format!("a second '{kw}' in the view block started at line {v_line}"),
                ));
            }
            match kw {
                "from" | "at" | "up" => {
                    self.expect_fields(line, &fields, 4, &format!("'{kw} x y z'"))?;
                    let v = Some(self.vec3(line, &fields[1..4], kw)?);
                    match kw {
                        "from" => from = v,
                        "at" => at = v,
                        _ => up = v,
                    }
                }
                "angle" => {
                    self.expect_fields(line, &fields, 2, "'angle degrees'")?;
                    let a = self.num(line, fields[1], "view angle")?;
                    if !(a > 0.0 && a < 180.0) {
                        return Err(self.err(
                            line,
                            format!("view angle {a}: expected degrees in (0, 180)"),
                        ));
                    }
                    angle = Some(a);
                }
                "hither" => {
                    self.expect_fields(line, &fields, 2, "'hither distance'")?;
                    let h = self.num(line, fields[1], "hither distance")?;
                    if h < 0.0 {
                        return Err(
                            self.err(line, format!("hither distance {h}: expected a number ≥ 0"))
                        );
                    }
                    hither = Some(h);
                }
                _ => {
                    self.expect_fields(line, &fields, 3, "'resolution width height'")?;
                    let dim = |tok: &str| -> Result<u32, SceneError> {
                        match tok.parse::<u32>() {
                            Ok(x) if x >= 1 => Ok(x),
                            _ => Err(self.err(
                                line,
                                format!(
                                    "expected a resolution in pixels (an integer ≥ 1), \
                                     found '{tok}'"
                                ),
                            )),
                        }
                    };
                    resolution = Some([dim(fields[1])?, dim(fields[2])?]);
                }
            }
        }
        match (from, at, up, angle, hither, resolution) {
            (Some(from), Some(at), Some(up), Some(angle_deg), Some(hither), Some(resolution)) => {
                Ok(View {
                    from,
                    at,
                    up,
                    angle_deg,
                    hither,
                    resolution,
                })
            }
            // The loop above only ends when all six are set.
            _ => Err(self.err(v_line, "incomplete view block")),
        }
    }

    /// A `p N` polygon (N lines `x y z`) or a `pp N` patch (N lines `x y z nx ny nz`)
    /// whose header is at `header`.
    fn polygon(&mut self, header: usize, fields: &[&str]) -> Result<Object, SceneError> {
        let kw = fields[0];
        let per_vertex = if kw == "p" { 3 } else { 6 };
        let form = if kw == "p" { "x y z" } else { "x y z nx ny nz" };
        self.expect_fields(header, fields, 2, &format!("'{kw} vertex_count'"))?;
        let count: u64 = fields[1].parse().map_err(|_| {
            self.err(
                header,
                format!(
                    "expected a vertex count (an integer ≥ 3) after '{kw}', found '{}'",
                    fields[1]
                ),
            )
        })?;
        if count < 3 {
            return Err(self.err(
                header,
                format!("a polygon needs at least 3 vertices, got {count}"),
            ));
        }
        // One line per vertex: a count beyond the lines left is a truncated file or a
        // corrupt header, and is refused before anything is allocated for it.
        let remaining = self.lines.len() - self.next;
        if count > remaining as u64 {
            return Err(self.err(
                header,
                format!(
                    "the polygon header promises {count} vertices but only {remaining} \
                     lines follow; the file is truncated or the count is wrong"
                ),
            ));
        }
        let count = count as usize;
        let mut verts = Vec::with_capacity(count.min(MAX_PREALLOCATED_VERTICES));
        while verts.len() < count {
            let found = verts.len();
            let Some((line, vf)) = self.next_significant() else {
                return Err(self.err(
                    header,
                    format!(
                        "the polygon header promises {count} vertices, found {found} \
                         before the end of the file"
                    ),
                ));
            };
            // A line that does not start with a number is the next statement: the
            // header promised more vertices than there are.
            if vf[0].parse::<f32>().is_err() {
                return Err(self.err(
                    header,
                    format!(
                        "the polygon header promises {count} vertices, found {found} \
                         (line {line} starts with '{}')",
                        vf[0]
                    ),
                ));
            }
            let what = format!("vertex {} of the polygon at line {header}", found + 1);
            if vf.len() != per_vertex {
                return Err(self.err(
                    line,
                    format!(
                        "expected {per_vertex} numbers '{form}' for the {what}, found {} \
                         fields",
                        vf.len()
                    ),
                ));
            }
            let v = self.vec3(line, &vf[0..3], &what)?;
            if v.abs().max_element() > MAX_COORDINATE {
                return Err(self.err(
                    line,
                    format!("the {what} is {v}; expected coordinates within ±{MAX_COORDINATE:e}"),
                ));
            }
            if per_vertex == 6 {
                // Patch normals are checked, so a corrupt file is not half-read.
                self.vec3(line, &vf[3..6], &format!("normal of {what}"))?;
            }
            verts.push(v);
        }
        Polygon::new(verts)
            .map(Object::Polygon)
            .map_err(|e| self.err(header, format!("polygon with {count} vertices: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Ray;
    use crate::scene::spec::shared_dir;

    const SMALL: &str = "\
# a comment line
b 0.1 0.2 0.3
v
from 0 -10 2
at 0 0 0
up 0 0 1
angle 45
hither 0.5
resolution 320 240
l 1 2 3
l 4 5 6 0.5 0.5 0.5
s 9 9 9 0.5
f 1 0 0 0.7 0.3 20 0 1
s 0 0 0 1   # an inline comment
p 6
0 0 2
2 0 2
2 1 2
1 1 2
1 2 2
0 2 2

f 0 1 0 1 0 0 0.5 1.5
pp 3
0 0 5 0 0 1
1 0 5 0 0 1
0 1 5 0 0 1
";

    fn parse_err(text: &str) -> (usize, String) {
        match parse_nff(text, "t.nff") {
            Err(SceneError::Parse { file, line, msg }) => {
                assert_eq!(file, "t.nff");
                (line, msg)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn parses_every_supported_statement() {
        let s = parse_nff(SMALL, "dir/small.nff").expect("valid NFF");
        assert_eq!(s.name, "small.nff");
        assert_eq!(s.background, Some(Vec3::new(0.1, 0.2, 0.3)));
        let v = s.view.expect("view block");
        assert_eq!(v.from, Vec3::new(0.0, -10.0, 2.0));
        assert_eq!(v.up, Vec3::Z);
        assert_eq!(
            (v.angle_deg, v.hither, v.resolution),
            (45.0, 0.5, [320, 240])
        );
        assert_eq!(s.lights.len(), 2);
        assert_eq!(s.lights[0].color, None);
        assert_eq!(s.lights[1].color, Some(Vec3::splat(0.5)));
        assert_eq!(s.objects.len(), 4);
        assert_eq!(
            s.objects.iter().map(Object::kind_name).collect::<Vec<_>>(),
            ["sphere", "sphere", "polygon", "polygon"]
        );
        // The first sphere precedes any `f`: it gets the default material, index 0.
        assert_eq!(s.materials.len(), 3);
        assert_eq!(s.object_material, [0, 1, 1, 2]);
        assert_eq!(s.material_of(0), Material::default());
        assert_eq!(s.material_of(1).color, Vec3::X);
        assert_eq!((s.material_of(1).ks, s.material_of(1).shine), (0.3, 20.0));
        assert_eq!((s.material_of(3).t, s.material_of(3).ior), (0.5, 1.5));
        assert_eq!(s.bounds.min, Vec3::splat(-1.0));
        assert_eq!(s.bounds.max, Vec3::splat(9.5));
    }

    #[test]
    fn concave_polygon_is_one_object_and_keeps_its_notch() {
        let s = parse_nff(SMALL, "small.nff").expect("valid NFF");
        let Object::Polygon(l) = &s.objects[2] else {
            panic!("expected the L-shaped polygon");
        };
        assert_eq!(l.verts.len(), 6);
        assert_eq!(l.normal.abs(), Vec3::Z);
        let down = |x: f32, y: f32| Ray::new(Vec3::new(x, y, 10.0), -Vec3::Z).expect("valid");
        assert_eq!(s.objects[2].intersect(&down(0.5, 1.5), 100.0), Some(8.0));
        // (1.5, 1.5) is in the notch: the convex hull would wrongly be hit.
        assert_eq!(s.objects[2].intersect(&down(1.5, 1.5), 100.0), None);
    }

    #[test]
    fn no_f_means_no_materials() {
        let s = parse_nff("s 0 0 0 1\ns 1 1 1 0\n", "t.nff").expect("valid");
        assert_eq!(s.objects.len(), 2);
        assert!(s.materials.is_empty() && s.object_material.is_empty());
        assert_eq!(s.view, None);
    }

    #[test]
    fn crlf_line_endings_parse() {
        let s = parse_nff("s 0 0 0 1\r\np 3\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n", "t.nff")
            .expect("CRLF lines");
        assert_eq!(s.objects.len(), 2);
    }

    #[test]
    fn errors_name_the_line() {
        // Unsupported primitives, never skipped.
        let (line, msg) = parse_err("s 0 0 0 1\n\nc 0 0 0 1 0 0 1 1\n");
        assert_eq!(line, 3);
        assert_eq!(
            msg,
            "unsupported NFF primitive 'c' (cylinder/cone); accelscope supports v, l, b, f, s, p, pp"
        );
        let (line, msg) = parse_err("s 0 0 0 1\nzz 1\n");
        assert_eq!(
            (line, msg.as_str()),
            (
                2,
                "unsupported NFF keyword 'zz'; accelscope supports v, l, b, f, s, p, pp"
            )
        );
        let (line, msg) = parse_err("s 0 0 0 1\nfrom 1 2 3\n");
        assert_eq!(line, 2);
        assert!(msg.contains("outside a view block"), "{msg}");
        // Field counts and values.
        let (line, msg) = parse_err("# c\ns 0 0 1\n");
        assert_eq!(
            (line, msg.as_str()),
            (2, "expected 's cx cy cz r' (5 fields), found 4 fields")
        );
        let (line, msg) = parse_err("s 0 0 0 1\ns 0 x 0 1\n");
        assert_eq!(
            (line, msg.as_str()),
            (2, "expected a number for the sphere centre, found 'x'")
        );
        let (line, msg) = parse_err("s nan 0 0 1\n");
        assert_eq!(
            (line, msg.as_str()),
            (1, "the sphere centre is 'nan'; expected a finite number")
        );
        assert_eq!(parse_err("s 0 0 0 inf\n").0, 1);
        assert!(parse_err("s 0 0 1e39 1\n")
            .1
            .contains("'1e39'; expected a finite number"));
        let (line, msg) = parse_err("s 0 0 0 1\ns 3e38 0 0 1\ns -3e38 0 0 1\n");
        assert_eq!(line, 2);
        assert!(
            msg.contains("expected centre ± radius within ±1e12"),
            "{msg}"
        );
        assert_eq!(parse_err("s 0 0 0 2e18\n").0, 1);
        let (line, msg) = parse_err("s 0 0 0 1\np 3\n0 0 0\n1 0 0\n0 -5e20 0\n");
        assert_eq!(line, 5);
        assert!(msg.contains("expected coordinates within ±1e12"), "{msg}");
        let (line, msg) = parse_err("s 0 0 0 1\n\n\ns 0 0 0 -2\n");
        assert_eq!(
            (line, msg.as_str()),
            (4, "sphere radius -2 is negative; expected r ≥ 0")
        );
        assert_eq!(parse_err("l 1 2\n").0, 1);
        assert_eq!(parse_err("s 0 0 0 1\nb 1 1\n").0, 2);
        assert_eq!(parse_err("f 1 1 1 1 0 0 0\n").0, 1);
        assert!(parse_err("f 1 1 1 1 0 0 0 NaN\n")
            .1
            .contains("index_of_refraction"));
    }

    #[test]
    fn polygon_errors() {
        // Too few vertices.
        let (line, msg) = parse_err("s 0 0 0 1\np 2\n0 0 0\n1 0 0\n");
        assert_eq!(
            (line, msg.as_str()),
            (2, "a polygon needs at least 3 vertices, got 2")
        );
        // A header promising more vertices than lines remain: refused up front.
        let (line, msg) = parse_err("p 4\n0 0 0\n1 0 0\n");
        assert_eq!(line, 1);
        assert!(
            msg.contains("promises 4 vertices but only 2 lines follow"),
            "{msg}"
        );
        // A count that would be a huge allocation: the same check, no allocation.
        let (line, msg) = parse_err("s 0 0 0 1\np 999999999999\n0 0 0\n");
        assert_eq!(line, 2);
        assert!(msg.contains("promises 999999999999 vertices"), "{msg}");
        assert!(parse_err("p 99999999999999999999999\n")
            .1
            .contains("expected a vertex count"));
        assert!(parse_err("p -3\n0 0 0\n")
            .1
            .contains("expected a vertex count"));
        // Truncated: the next statement arrives before the promised vertices.
        let (line, msg) = parse_err("p 4\n0 0 0\n1 0 0\n1 1 0\ns 0 0 0 1\n");
        assert_eq!(line, 1);
        assert_eq!(
            msg,
            "the polygon header promises 4 vertices, found 3 (line 5 starts with 's')"
        );
        // Blank lines count towards the remaining lines but are no vertices.
        let (line, msg) = parse_err("p 3\n0 0 0\n\n1 0 0\n");
        assert_eq!(line, 1);
        assert!(msg.contains("found 2 before the end of the file"), "{msg}");
        // A bad vertex line is reported at its own line.
        let (line, msg) = parse_err("p 3\n0 0 0\n1 0\n0 1 0\n");
        assert_eq!(line, 3);
        assert_eq!(
            msg,
            "expected 3 numbers 'x y z' for the vertex 2 of the polygon at line 1, found 2 fields"
        );
        let (line, msg) = parse_err("pp 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0\n");
        assert_eq!(line, 4);
        assert!(msg.contains("expected 6 numbers 'x y z nx ny nz'"), "{msg}");
        let (line, msg) = parse_err("pp 3\n0 0 0 0 0 1\n1 0 0 0 0 inf\n0 1 0 0 0 1\n");
        assert_eq!(line, 3);
        assert!(msg.contains("normal of vertex 2"), "{msg}");
        // Degenerate: collinear vertices span no plane.
        let (line, msg) = parse_err("s 0 0 0 1\np 3\n0 0 0\n1 1 1\n2 2 2\n");
        assert_eq!(line, 2);
        assert!(
            msg.contains("degenerate") && msg.contains("collinear"),
            "{msg}"
        );
        // A planar bow-tie spans a plane; its two loops cancel.
        let (line, msg) = parse_err("p 4\n0 0 0\n1 1 0\n1 0 0\n0 1 0\n");
        assert_eq!(line, 1);
        assert!(
            msg.contains("bow-tie") && !msg.contains("span no plane"),
            "{msg}"
        );
    }

    #[test]
    fn polygons_up_to_the_accepted_coordinates_have_a_plane() {
        // Newell's normal has components near 1e24 here; its squared length would
        // overflow f32 and call the polygon degenerate.
        let nff = "p 3\n9e11 0 0\n0 9e11 0\n0 0 9e11\n";
        let scene = parse_nff(nff, "t.nff").expect("a large triangle is accepted");
        match &scene.objects[0] {
            Object::Polygon(p) => {
                assert!((p.normal - Vec3::splat(1.0 / 3f32.sqrt())).length() < 1e-6)
            }
            other => panic!("expected a polygon, got {other:?}"),
        }
    }

    #[test]
    fn view_block_errors() {
        let (line, msg) = parse_err("v\nfrom 0 0 0\nat 0 0 1\nup 0 1 0\nangle 45\n");
        assert_eq!(line, 1);
        assert!(msg.contains("missing hither, resolution"), "{msg}");
        let (line, msg) = parse_err("v\nfrom 0 0 0\ns 0 0 0 1\n");
        assert_eq!(line, 3);
        assert!(msg.contains("expected at, up, angle, hither, resolution in the view block started at line 1, found 's'"), "{msg}");
        let (line, msg) = parse_err("v\nfrom 0 0 0\nfrom 0 0 0\n");
        assert_eq!(line, 3);
        assert!(msg.contains("a second 'from'"), "{msg}");
        let view = "v\nfrom 0 0 0\nat 0 0 1\nup 0 1 0\nangle 200\nhither 1\nresolution 4 4\n";
        assert_eq!(parse_err(view).0, 5);
        let view = "v\nfrom 0 0 0\nat 0 0 1\nup 0 1 0\nangle 20\nhither 1\nresolution 4 0\n";
        assert_eq!(parse_err(view).0, 7);
        let view = "v x\n";
        assert_eq!(parse_err(view).0, 1);
    }

    #[test]
    fn file_level_errors() {
        for text in ["", "  \n\n", "# only a comment\n", "b 0 0 0\n"] {
            match parse_nff(text, "t.nff") {
                Err(SceneError::File { file, msg }) => {
                    assert_eq!(file, "t.nff");
                    assert!(msg.contains("empty") || msg.contains("no objects"), "{msg}");
                }
                other => panic!("expected a file error for {text:?}, got {other:?}"),
            }
        }
        let dir = std::env::temp_dir().join(format!("accelscope-nff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let err = |p: &Path| match load_nff(p) {
            Err(SceneError::File { msg, .. }) => msg,
            other => panic!("expected a file error for {}, got {other:?}", p.display()),
        };
        assert!(err(&dir).contains("is a directory"));
        assert!(err(&dir.join("absent.nff")).contains("cannot read"));
        let bin = dir.join("garbage.nff");
        std::fs::write(&bin, [0x80u8, 0xff, 0xfe, 0x41, 0x42]).expect("write");
        assert!(err(&bin).contains("not UTF-8"));
        std::fs::write(&bin, [0x73u8, 0x20, 0x00, 0x01]).expect("write");
        assert!(err(&bin).contains("binary data"));
        std::fs::write(&bin, "").expect("write");
        assert!(err(&bin).contains("empty file"));
        std::fs::write(&bin, "\u{feff}s 0 0 0 1\n").expect("write");
        assert_eq!(load_nff(&bin).expect("BOM is skipped").objects.len(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn spd_scenes_have_havrans_object_counts() {
        let Some(shared) = shared_dir() else {
            eprintln!("skipping: ../shared not found (set ACCELSCOPE_SHARED)");
            return;
        };
        let spd = shared.join("scenes/spd");
        for (name, count, spheres) in [
            ("balls.nff", 7382, 7381),
            ("gears.nff", 9345, 0),
            ("mount.nff", 8196, 4),
            ("tetra.nff", 4096, 0),
        ] {
            let s = load_nff(&spd.join(name)).expect(name);
            assert_eq!(s.objects.len(), count, "{name}");
            let n_spheres = s
                .objects
                .iter()
                .filter(|o| matches!(o, Object::Sphere { .. }))
                .count();
            assert_eq!(n_spheres, spheres, "{name}");
            assert_eq!(s.object_material.len(), count, "{name}");
            assert!(s.view.is_some() && !s.lights.is_empty(), "{name}");
        }
        let gears = load_nff(&spd.join("gears.nff")).expect("gears");
        assert_eq!(gears.materials.len(), 65);
        match load_nff(&spd.join("rings.nff")) {
            Err(SceneError::Parse { line, msg, file }) => {
                assert_eq!(line, 19);
                assert!(file.ends_with("rings.nff"));
                assert!(msg.contains("unsupported NFF primitive 'c' (cylinder/cone)"));
            }
            other => panic!("rings.nff must fail on its first 'c', got {other:?}"),
        }
    }
}
