//! The exported files that make every counter checkable from outside: `rays.csv`
//! (per-ray counters and hits), `cells.csv` (every leaf with its objects) and
//! `objects.csv` (every object's geometry). Floats are written in Rust's shortest
//! round-trip form, so re-reading them gives the same bits.

use crate::geom::Ray;
use crate::scene::Scene;
use crate::schemes::LeafCell;
use crate::trace::TraceOutcome;
use std::io::Write;

/// `rays.csv`: `ray,ox,oy,oz,dx,dy,dz,hit,object,t,n_i,n_s,n_empty,n_inner`.
pub fn write_rays_csv(
    w: &mut dyn Write,
    rays: &[Ray],
    res: &[TraceOutcome],
) -> std::io::Result<()> {
    writeln!(
        w,
        "ray,ox,oy,oz,dx,dy,dz,hit,object,t,n_i,n_s,n_empty,n_inner"
    )?;
    for (i, (r, o)) in rays.iter().zip(res).enumerate() {
        let (hit, obj, t) = match o.hit {
            Some(h) => (1, h.object as i64, h.t.to_string()),
            None => (0, -1, String::new()),
        };
        let c = o.counters;
        writeln!(
            w,
            "{i},{},{},{},{},{},{},{hit},{obj},{t},{},{},{},{}",
            r.origin.x,
            r.origin.y,
            r.origin.z,
            r.dir.x,
            r.dir.y,
            r.dir.z,
            c.n_i,
            c.n_s,
            c.n_empty,
            c.n_inner
        )?;
    }
    Ok(())
}

/// `cells.csv`: `cell,min_x,min_y,min_z,max_x,max_y,max_z,objects`.
pub fn write_cells_csv(w: &mut dyn Write, leaves: &[LeafCell]) -> std::io::Result<()> {
    writeln!(w, "cell,min_x,min_y,min_z,max_x,max_y,max_z,objects")?;
    for (i, l) in leaves.iter().enumerate() {
        let (a, b) = (l.bounds.min, l.bounds.max);
        let objs: Vec<String> = l.objects.iter().map(u32::to_string).collect();
        writeln!(
            w,
            "{i},{},{},{},{},{},{},{}",
            a.x,
            a.y,
            a.z,
            b.x,
            b.y,
            b.z,
            objs.join(" ")
        )?;
    }
    Ok(())
}

/// `objects.csv`: `object,kind,data` with `cx cy cz r` or `x y z` per vertex.
pub fn write_objects_csv(w: &mut dyn Write, scene: &Scene) -> std::io::Result<()> {
    writeln!(w, "object,kind,data")?;
    for (i, o) in scene.objects.iter().enumerate() {
        let d: Vec<String> = o.data().iter().map(f32::to_string).collect();
        writeln!(w, "{i},{},{}", o.kind_name(), d.join(" "))?;
    }
    Ok(())
}
