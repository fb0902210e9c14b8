//! Wavefront OBJ meshes, read with `tobj`: every face becomes [`Object::Triangle`]s
//! (faces of more than three vertices are split into a fan, as `tobj` does).
//!
//! The file is checked line by line before `tobj` sees it, for two reasons: `tobj`
//! reports errors without a line, and some malformed inputs (a `0` face index, a
//! relative index before the first vertex, a short `Kd` line in the MTL file) overflow
//! or unwrap inside it and would panic. The check rejects all of them with a message
//! naming the file and line.

use super::nff::{read_text_file, MAX_COORDINATE};
use super::poisson::{available_memory_bytes, check_memory};
use super::{Material, Scene, SceneError};
use crate::object::Object;
use glam::Vec3;
use std::cell::RefCell;
use std::path::Path;

/// Reads an OBJ file (and the MTL files it names) into a scene of triangles.
///
/// A missing or unreadable MTL file is a warning in [`Scene::warnings`], not an
/// error: the geometry is still good. Materials carry the MTL diffuse colour (`Kd`)
/// and shininess (`Ns`); OBJ's `Ks` and `d` are Phong and alpha terms, not the mirror
/// and transmission of [`Material::ks`] and [`Material::t`], so those stay 0.
pub fn load_obj(path: &Path) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let text = read_text_file(path, "OBJ")?;
    let checked = precheck(&text, &file)?;
    if checked.triangles == 0 {
        return Err(SceneError::File {
            file,
            msg: "no faces; expected at least one 'f' line with 3 or more vertices".into(),
        });
    }
    check_memory(&file, checked.triangles, available_memory_bytes())?;

    let mut warnings = Vec::new();
    if checked.polylines > 0 {
        warnings.push(format!(
            "{file}: ignored {} polyline ('l') elements: lines are not surfaces",
            checked.polylines
        ));
    }
    // tobj would make zero-area triangles of `l` lines, and refuses a file where only
    // some vertices have colours; neither lines nor colours are used, so drop them.
    let text = if checked.polylines > 0 || checked.coloured_vertices > 0 {
        drop_polylines_and_colours(&text)
    } else {
        text
    };

    let mtl_warnings = RefCell::new(Vec::new());
    let dir = path.parent().unwrap_or(Path::new(""));
    let material_loader = |mtl: &Path| -> tobj::MTLLoadResult {
        let full = dir.join(mtl);
        match read_mtl(&full) {
            Ok(mtl_text) => tobj::load_mtl_buf(&mut mtl_text.as_bytes()).inspect_err(|e| {
                mtl_warnings.borrow_mut().push(format!(
                    "{file}: material library {}: {e}; its materials are not used",
                    full.display()
                ));
            }),
            Err(msg) => {
                mtl_warnings.borrow_mut().push(format!(
                    "{file}: material library '{}' not used: {msg}; objects get the \
                     default material",
                    mtl.display()
                ));
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let options = tobj::LoadOptions {
        triangulate: true,
        // Positions stay shared between faces; only they are needed.
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    // The precheck removes every panic we know of in tobj 4; this turns one we do not
    // know of into an error instead of taking the program down.
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        tobj::load_obj_buf(&mut text.as_bytes(), &options, material_loader)
    }));
    let (models, materials) = match loaded {
        Ok(Ok(m)) => m,
        Ok(Err(e)) => {
            return Err(SceneError::File {
                file,
                msg: format!("the OBJ reader (tobj) failed: {e}"),
            })
        }
        Err(_) => {
            return Err(SceneError::File {
                file,
                msg: "the OBJ reader (tobj) panicked on this file; it is malformed in a \
                      way accelscope does not check"
                    .into(),
            })
        }
    };
    warnings.extend(mtl_warnings.into_inner());

    // MTL errors were turned into warnings by the loader above.
    let obj_materials = materials.unwrap_or_default();
    let mut scene_materials: Vec<Material> = obj_materials
        .iter()
        .map(|m| Material {
            color: m.diffuse.map_or(Material::default().color, Vec3::from),
            shine: m.shininess.unwrap_or(0.0),
            ..Material::default()
        })
        .collect();
    let mut default_material: Option<u32> = None;

    let mut objects = Vec::with_capacity(checked.triangles);
    let mut object_material = Vec::new();
    let mut degenerate = 0usize;
    for model in &models {
        let mesh = &model.mesh;
        let vertex = |i: u32| -> Result<Vec3, SceneError> {
            let i = i as usize;
            mesh.positions
                .get(3 * i..3 * i + 3)
                .map(Vec3::from_slice)
                .ok_or_else(|| SceneError::File {
                    file: file.clone(),
                    msg: format!(
                        "object '{}': the OBJ reader returned vertex index {i} of {}",
                        model.name,
                        mesh.positions.len() / 3
                    ),
                })
        };
        let material = if obj_materials.is_empty() {
            None
        } else {
            Some(match mesh.material_id {
                Some(m) if m < scene_materials.len() => m as u32,
                // No `usemtl`, or one naming a material no library defines.
                _ => *default_material.get_or_insert_with(|| {
                    scene_materials.push(Material::default());
                    (scene_materials.len() - 1) as u32
                }),
            })
        };
        for tri in mesh.indices.chunks_exact(3) {
            let v = [vertex(tri[0])?, vertex(tri[1])?, vertex(tri[2])?];
            if (v[1] - v[0]).cross(v[2] - v[0]) == Vec3::ZERO {
                degenerate += 1;
            }
            objects.push(Object::Triangle(v));
            if let Some(m) = material {
                object_material.push(m);
            }
        }
    }
    if degenerate > 0 {
        warnings.push(format!(
            "{file}: {degenerate} zero-area triangles kept (no ray hits them)"
        ));
    }
    let mut scene = Scene::from_objects(
        path.file_name()
            .map_or_else(|| file.clone(), |n| n.to_string_lossy().into_owned()),
        objects,
    );
    if !object_material.is_empty() {
        scene.materials = scene_materials;
        scene.object_material = object_material;
    }
    scene.warnings = warnings;
    Ok(scene)
}

/// What the line-by-line check found.
struct Checked {
    /// Triangles the faces will give (a face of k vertices gives k − 2).
    triangles: usize,
    /// `l` lines, which are dropped.
    polylines: usize,
    /// `v x y z r g b` lines, whose colours are dropped.
    coloured_vertices: usize,
}

/// One kind of indexed element (`v`, `vt`, `vn`): how many so far, and the largest
/// forward reference to check once the whole file is read.
#[derive(Default)]
struct IndexKind {
    count: usize,
    /// The largest positive (1-based) index used, and its line.
    max_ref: Option<(usize, usize)>,
    /// The same since tobj last closed a model (at `o`, `g` or `usemtl`): tobj
    /// resolves a model's faces when it closes it, so a face there may refer forward
    /// only to elements defined before the closing line.
    open_ref: Option<(usize, usize)>,
}

/// Checks vertices and faces, mirroring how tobj reads them.
fn precheck(text: &str, file: &str) -> Result<Checked, SceneError> {
    let err = |line: usize, msg: String| SceneError::Parse {
        file: file.to_string(),
        line,
        msg,
    };
    let mut kinds: [IndexKind; 3] = Default::default();
    const NAMES: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    let mut checked = Checked {
        triangles: 0,
        polylines: 0,
        coloured_vertices: 0,
    };
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let mut words = raw.split_whitespace();
        match words.next() {
            Some("v") => {
                let index = kinds[0].count + 1;
                let nums: Vec<&str> = words.collect();
                if !matches!(nums.len(), 3 | 4 | 6) {
                    return Err(err(
                        line,
                        format!(
                            "vertex {index}: expected 'v x y z', 'v x y z w' or \
                             'v x y z r g b', found {} values",
                            nums.len()
                        ),
                    ));
                }
                let mut values = [0f32; 6];
                for (k, tok) in nums.iter().enumerate() {
                    values[k] = tok.parse().map_err(|_| {
                        err(
                            line,
                            format!("vertex {index}: expected a number, found '{tok}'"),
                        )
                    })?;
                    if !values[k].is_finite() {
                        return Err(err(
                            line,
                            format!(
                                "vertex {index} has the non-finite value '{tok}'; expected \
                                 finite coordinates"
                            ),
                        ));
                    }
                }
                if let Some(big) = values[..3].iter().find(|x| x.abs() > MAX_COORDINATE) {
                    return Err(err(
                        line,
                        format!(
                            "vertex {index} has the coordinate {big:e}; expected coordinates \
                             within ±{MAX_COORDINATE:e}"
                        ),
                    ));
                }
                if nums.len() == 4 {
                    // tobj divides x, y, z by w.
                    let w = values[3];
                    let scaled = Vec3::from_slice(&values[..3]) / w;
                    if w == 0.0
                        || !scaled.is_finite()
                        || scaled.abs().max_element() > MAX_COORDINATE
                    {
                        return Err(err(
                            line,
                            format!(
                                "vertex {index}: the weight w = {w} gives no point within \
                                 ±{MAX_COORDINATE:e}; expected w ≠ 0 and x/w, y/w, z/w \
                                 within that range"
                            ),
                        ));
                    }
                }
                if nums.len() == 6 {
                    checked.coloured_vertices += 1;
                }
                kinds[0].count += 1;
            }
            Some(kw @ ("vt" | "vn")) => {
                let (k, n) = if kw == "vt" { (1, 2) } else { (2, 3) };
                let index = kinds[k].count + 1;
                let nums: Vec<&str> = words.take(n).collect();
                if nums.len() < n || nums.iter().any(|t| t.parse::<f32>().is_err()) {
                    return Err(err(
                        line,
                        format!("{} {index}: expected {n} numbers after '{kw}'", NAMES[k]),
                    ));
                }
                kinds[k].count += 1;
            }
            Some("f") => {
                let mut corners = 0usize;
                for corner in words {
                    corners += 1;
                    let parts: Vec<&str> = corner.split('/').collect();
                    if parts.len() > 3 || parts[0].is_empty() {
                        return Err(err(
                            line,
                            format!("face corner '{corner}': expected v, v/vt, v//vn or v/vt/vn"),
                        ));
                    }
                    for (k, part) in parts.iter().enumerate() {
                        if part.is_empty() {
                            continue;
                        }
                        let x: isize = part.parse().map_err(|_| {
                            err(
                                line,
                                format!(
                                    "face corner '{corner}': expected an integer {} index, \
                                     found '{part}'",
                                    NAMES[k]
                                ),
                            )
                        })?;
                        let kind = &mut kinds[k];
                        if x == 0 {
                            return Err(err(
                                line,
                                format!(
                                    "face corner '{corner}': {} index 0; OBJ indices start \
                                     at 1 (or count back from -1)",
                                    NAMES[k]
                                ),
                            ));
                        } else if x < 0 {
                            if x.unsigned_abs() > kind.count {
                                return Err(err(
                                    line,
                                    format!(
                                        "face corner '{corner}': relative {} index {x} \
                                         reaches before the first one ({} defined so far)",
                                        NAMES[k], kind.count
                                    ),
                                ));
                            }
                        } else {
                            if kind.max_ref.is_none_or(|(m, _)| x as usize > m) {
                                kind.max_ref = Some((x as usize, line));
                            }
                            if kind.open_ref.is_none_or(|(m, _)| x as usize > m) {
                                kind.open_ref = Some((x as usize, line));
                            }
                        }
                    }
                }
                if corners < 3 {
                    return Err(err(
                        line,
                        format!("a face needs at least 3 vertices, found {corners}"),
                    ));
                }
                checked.triangles += corners - 2;
            }
            Some(kw @ ("o" | "g" | "usemtl")) => {
                for (k, kind) in kinds.iter_mut().enumerate() {
                    match kind.open_ref.take() {
                        Some((max, at)) if max > kind.count && (k == 0 || kind.count > 0) => {
                            return Err(err(
                                at,
                                format!(
                                    "{} index {max} refers forward past the '{kw}' line \
                                     {line}, before which only {} are defined; a face may \
                                     refer only to elements defined before the next 'o', \
                                     'g' or 'usemtl' line",
                                    NAMES[k], kind.count
                                ),
                            ));
                        }
                        _ => {}
                    }
                }
                if kw == "usemtl" && words.next().is_none() {
                    return Err(err(line, "expected a material name after 'usemtl'".into()));
                }
            }
            Some("l") => checked.polylines += 1,
            _ => {}
        }
    }
    for (k, kind) in kinds.iter().enumerate() {
        if let Some((max, line)) = kind.max_ref {
            // tobj ignores texture and normal indices when the file has none of them.
            if max > kind.count && (k == 0 || kind.count > 0) {
                return Err(err(
                    line,
                    format!(
                        "{} index {max} is out of range; the file defines {}",
                        NAMES[k], kind.count
                    ),
                ));
            }
        }
    }
    Ok(checked)
}

/// The text with every `l` line emptied and every `v x y z r g b` cut to `v x y z`;
/// the line numbering is kept.
fn drop_polylines_and_colours(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for raw in text.lines() {
        let mut words = raw.split_whitespace();
        match words.next() {
            Some("l") => {}
            Some("v") if raw.split_whitespace().count() == 7 => {
                out.push('v');
                for w in words.take(3) {
                    out.push(' ');
                    out.push_str(w);
                }
            }
            _ => out.push_str(raw),
        }
        out.push('\n');
    }
    out
}

/// Reads an MTL file and refuses the lines tobj 4 would panic on (a colour with fewer
/// than three values); the message becomes a warning.
fn read_mtl(path: &Path) -> Result<String, String> {
    let text = read_text_file(path, "MTL").map_err(|e| e.to_string())?;
    for (i, raw) in text.lines().enumerate() {
        let mut words = raw.split_whitespace();
        if let Some(kw @ ("Ka" | "Kd" | "Ks" | "Ke")) = words.next() {
            if words.count() < 3 {
                return Err(format!(
                    "{}:{}: expected 3 numbers after '{kw}'",
                    path.display(),
                    i + 1
                ));
            }
        }
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::spec::shared_dir;
    use std::path::PathBuf;

    /// A fresh folder for the files of one test.
    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("accelscope-obj-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).expect("write");
        p
    }

    fn parse_err(text: &str) -> (usize, String) {
        let dir = temp_dir("parse-err");
        let p = write(&dir, "t.obj", text);
        let r = load_obj(&p);
        let _ = std::fs::remove_dir_all(&dir);
        match r {
            Err(SceneError::Parse { file, line, msg }) => {
                assert!(file.ends_with("t.obj"), "{file}");
                (line, msg)
            }
            other => panic!("expected a parse error for {text:?}, got {other:?}"),
        }
    }

    fn file_err(text: &str) -> String {
        let dir = temp_dir("file-err");
        let p = write(&dir, "t.obj", text);
        let r = load_obj(&p);
        let _ = std::fs::remove_dir_all(&dir);
        match r {
            Err(SceneError::File { msg, .. }) => msg,
            other => panic!("expected a file error for {text:?}, got {other:?}"),
        }
    }

    const QUAD: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";

    #[test]
    fn faces_become_triangles() {
        let dir = temp_dir("faces");
        // A quad, a triangle by relative indices, and a pentagon: 2 + 1 + 3.
        let text = format!(
            "{QUAD}f 1 2 3 4\nv 0 0 1\nf -1 -2 -3\nv 2 0.5 0\nf 1/1 2/1 6/1 3/1 4/1\nvt 0 0\n"
        );
        let p = write(&dir, "m.obj", &text);
        let s = load_obj(&p).expect("valid OBJ");
        assert_eq!(s.name, "m.obj");
        assert_eq!(s.objects.len(), 6);
        assert!(s.objects.iter().all(|o| matches!(o, Object::Triangle(_))));
        assert_eq!(
            s.objects[0],
            Object::Triangle([Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)])
        );
        assert_eq!(
            s.objects[2],
            Object::Triangle([Vec3::Z, Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 0.0)])
        );
        assert_eq!(s.bounds.max, Vec3::new(2.0, 1.0, 1.0));
        assert!(s.materials.is_empty() && s.object_material.is_empty());
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        // The homogeneous weight divides.
        let p = write(&dir, "w.obj", "v 2 0 0 2\nv 0 2 0 2\nv 0 0 2 2\nf 1 2 3\n");
        assert_eq!(
            load_obj(&p).expect("valid").objects[0],
            Object::Triangle([Vec3::X, Vec3::Y, Vec3::Z])
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn polylines_and_degenerate_faces_are_warnings() {
        let dir = temp_dir("warn");
        let text = format!("v 9 9 9 1 0 0\n{QUAD}l 1 2 3 4 1\nf 2 3 4\nf 2 2 3\n");
        let s = load_obj(&write(&dir, "m.obj", &text)).expect("valid");
        // Colours on some vertices only: dropped, not refused as tobj would.
        assert_eq!(s.objects.len(), 2);
        assert_eq!(
            s.objects[0],
            Object::Triangle([Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)])
        );
        assert!(
            s.warnings.iter().any(|w| w.contains("ignored 1 polyline")),
            "{:?}",
            s.warnings
        );
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("1 zero-area triangles")),
            "{:?}",
            s.warnings
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn materials_and_missing_or_broken_mtl_files() {
        let dir = temp_dir("mtl");
        write(&dir, "good.mtl", "newmtl red\nKd 1 0 0\nNs 10\n");
        let text = format!(
            "mtllib good.mtl\nmtllib absent.mtl\n{QUAD}f 1 2 3\nusemtl red\nf 1 3 4\nusemtl nothing\nf 2 3 4\n"
        );
        let s = load_obj(&write(&dir, "m.obj", &text)).expect("a missing MTL is not an error");
        assert_eq!(s.objects.len(), 3);
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(s.warnings[0].contains("absent.mtl"), "{}", s.warnings[0]);
        assert_eq!(s.material_of(1).color, Vec3::X);
        assert_eq!(s.material_of(1).shine, 10.0);
        assert_eq!(s.material_of(0), Material::default());
        assert_eq!(s.material_of(2), Material::default());
        assert_eq!(s.object_material.len(), 3);
        // A short Kd line would panic inside tobj: a warning instead.
        write(&dir, "bad.mtl", "newmtl red\nKd 1 0\n");
        let text = format!("mtllib bad.mtl\n{QUAD}usemtl red\nf 1 2 3\n");
        let s = load_obj(&write(&dir, "b.obj", &text)).expect("a broken MTL is not an error");
        assert_eq!(s.objects.len(), 1);
        assert!(
            s.warnings[0].contains("bad.mtl:2: expected 3 numbers after 'Kd'"),
            "{:?}",
            s.warnings
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_vertices_and_indices_name_the_line() {
        let (line, msg) = parse_err("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
        assert_eq!(line, 2);
        assert_eq!(
            msg,
            "vertex 2 has the non-finite value 'nan'; expected finite coordinates"
        );
        assert_eq!(parse_err("v 0 0 0\n\nv inf 0 0\n").0, 3);
        assert!(parse_err("v 0 0 1e39\n")
            .1
            .contains("vertex 1 has the non-finite value '1e39'"));
        assert!(parse_err("v 0 0\n").1.contains("found 2 values"));
        assert!(parse_err("v 0 0 0 1 1\n").1.contains("found 5 values"));
        assert!(parse_err("v 0 0 x\n")
            .1
            .contains("expected a number, found 'x'"));
        assert!(parse_err("v 1 0 0 0\n").1.contains("w = 0"));
        assert!(parse_err("v 0 3e38 0\n")
            .1
            .contains("vertex 1 has the coordinate 3e38; expected coordinates within ±1e12"));
        assert!(parse_err("v 1 1 1 1e-30\n")
            .1
            .contains("the weight w = 0.000"));
        // Indices: out of range, zero, before the first, not a number.
        let (line, msg) = parse_err(&format!("{QUAD}f 1 2 3\nf 1 2 9\n"));
        assert_eq!(line, 6);
        assert_eq!(msg, "vertex index 9 is out of range; the file defines 4");
        // tobj resolves a model's faces at the next 'o', so a reference forward past
        // it failed with tobj's "face vertex index out of bounds" and no line.
        let (line, msg) = parse_err("o a\nv 0 0 0\nv 1 0 0\nf 1 2 3\no b\nv 0 1 0\n");
        assert_eq!(line, 4);
        assert!(
            msg.starts_with(
                "vertex index 3 refers forward past the 'o' line 5, before which only 2"
            ),
            "{msg}"
        );
        let (line, msg) = parse_err(&format!("{QUAD}f 0 1 2\n"));
        assert_eq!(line, 5);
        assert!(
            msg.contains("vertex index 0; OBJ indices start at 1"),
            "{msg}"
        );
        let (line, msg) = parse_err(&format!("{QUAD}f -1 -2 -5\n"));
        assert_eq!(line, 5);
        assert!(
            msg.contains(
                "relative vertex index -5 reaches before the first one (4 defined so far)"
            ),
            "{msg}"
        );
        assert!(parse_err(&format!("{QUAD}f 1 2 x\n"))
            .1
            .contains("found 'x'"));
        assert!(parse_err(&format!("{QUAD}f 1/1/1/1 2 3\n"))
            .1
            .contains("expected v, v/vt"));
        // Texture indices that tobj would overflow on (vt exists, index 0 or too far back).
        assert!(parse_err(&format!("vt 0 0\n{QUAD}f 1/0 2/1 3/1\n"))
            .1
            .contains("texture coordinate index 0"));
        assert!(parse_err(&format!("vt 0 0\n{QUAD}f 1/-3 2/1 3/1\n"))
            .1
            .contains("relative texture coordinate index -3"));
        assert_eq!(
            parse_err(&format!("vn 0 0 1\n{QUAD}f 1//1 2//1 3//7\n")).1,
            "normal index 7 is out of range; the file defines 1"
        );
        // Faces with fewer than three vertices.
        let (line, msg) = parse_err(&format!("{QUAD}f 1 2\n"));
        assert_eq!(
            (line, msg.as_str()),
            (5, "a face needs at least 3 vertices, found 2")
        );
        assert!(parse_err(&format!("{QUAD}f\n")).1.contains("found 0"));
        assert!(parse_err(&format!("{QUAD}usemtl\nf 1 2 3\n"))
            .1
            .contains("material name"));
        assert!(parse_err("vt 0\n")
            .1
            .contains("expected 2 numbers after 'vt'"));
    }

    #[test]
    fn file_level_errors() {
        assert!(file_err("").contains("empty file"));
        assert!(file_err("# just a comment\n").contains("no faces"));
        assert!(file_err(QUAD).contains("no faces"));
        let dir = temp_dir("files");
        let err = |p: &Path| match load_obj(p) {
            Err(SceneError::File { msg, .. }) => msg,
            other => panic!("expected a file error for {}, got {other:?}", p.display()),
        };
        assert!(err(&dir).contains("is a directory"));
        assert!(err(&dir.join("absent.obj")).contains("cannot read"));
        let bin = dir.join("garbage.obj");
        let garbage: Vec<u8> = (0..=255u8).cycle().take(4096).collect();
        std::fs::write(&bin, &garbage).expect("write");
        assert!(err(&bin).contains("binary data"));
        std::fs::write(&bin, [b'v', b' ', 0xc3, 0x28, b'\n']).expect("write");
        assert!(err(&bin).contains("not UTF-8"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn shared_meshes() {
        let Some(shared) = shared_dir() else {
            eprintln!("skipping: ../shared not found (set ACCELSCOPE_SHARED)");
            return;
        };
        let obj = shared.join("scenes/obj");
        let cornell = load_obj(&obj.join("cornell_box.obj")).expect("cornell_box.obj");
        // 18 faces, all quads: 2 triangles each.
        assert_eq!(cornell.objects.len(), 36);
        assert!(
            cornell
                .warnings
                .iter()
                .any(|w| w.contains("cornell_box2.mtl")),
            "{:?}",
            cornell.warnings
        );
        assert_eq!(cornell.object_material.len(), 36);
        assert!(
            cornell.materials.iter().any(|m| m.color == Vec3::X),
            "the red wall"
        );
        let bunny = load_obj(&obj.join("stanford-bunny.obj")).expect("stanford-bunny.obj");
        assert_eq!(bunny.objects.len(), 69_451);
        assert!(bunny.materials.is_empty());
    }
}
