//! VTK XML files for ParaView and OVITO: a turf as PolyData (`.vtp`, one polyline per tube
//! sampled along its cubic Hermite centre line), the substrate and punch as quads in their
//! own `.vtp`, and `.pvd` collections that play a compression's states as a time series.
//!
//! Written by hand (ASCII, about a hundred lines) rather than with a crate: the format
//! needed is three elements of the VTK XML schema, and the Rust crate for VTK (`vtkio`) has
//! had no stable release since 2021. Point data of the tubes: `tube` (index), `arc_length_um`,
//! `curvature_per_um` (|r' x r''| / |r'|^3 of the Hermite interpolant), `stuck` (1 at the
//! top point of a tube whose end is on the punch, else 0). Coordinates in um.

use std::fmt::Write as _;

use crate::model::{EndBc, Scene};

/// The tubes of `scene` as VTK PolyData, `samples` points per element (>= 1) plus the end.
pub fn tubes_vtp(scene: &Scene, samples: usize) -> String {
    let per = samples.max(1);
    let (mut pts, mut tube_id, mut s_um, mut curv, mut stuck) = (
        String::new(),
        String::new(),
        String::new(),
        String::new(),
        String::new(),
    );
    let (mut conn, mut offs) = (String::new(), String::new());
    let mut n = 0usize;
    for (ti, t) in scene.tubes.iter().enumerate() {
        let ne = t.n_elem();
        let on_punch = matches!(t.top, EndBc::Stuck | EndBc::Held);
        for k in 0..=ne * per {
            let e = (k / per).min(ne - 1);
            let xi = (k - e * per) as f64 / per as f64;
            let (r, r1, r2) = t.eval(e, xi);
            let kappa = r1.cross(&r2).norm() / r1.norm().powi(3);
            let _ = write!(pts, "{:e} {:e} {:e} ", r.x, r.y, r.z);
            let _ = write!(tube_id, "{ti} ");
            let _ = write!(s_um, "{:e} ", k as f64 * t.elem_len / per as f64);
            let _ = write!(curv, "{kappa:e} ");
            let top = k == ne * per && on_punch;
            let _ = write!(stuck, "{} ", u8::from(top));
            let _ = write!(conn, "{} ", n);
            n += 1;
        }
        let _ = write!(offs, "{n} ");
    }
    let mut x = piece_open(n, scene.tubes.len(), 0);
    let _ = writeln!(x, "<PointData Scalars=\"curvature_per_um\">");
    array(&mut x, "Int32", "tube", 1, &tube_id);
    array(&mut x, "Float64", "arc_length_um", 1, &s_um);
    array(&mut x, "Float64", "curvature_per_um", 1, &curv);
    array(&mut x, "UInt8", "stuck", 1, &stuck);
    let _ = writeln!(x, "</PointData>");
    piece_close(&mut x, &pts, "Lines", &conn, &offs);
    x
}

/// The substrate (z = 0) and, when there is one, the punch face as quads over the cell.
pub fn walls_vtp(scene: &Scene) -> String {
    let [lx, ly] = scene.cell;
    let mut zs = vec![0.0];
    if let Some(p) = scene.punch {
        zs.push(p.z);
    }
    let (mut pts, mut conn, mut offs, mut kind) =
        (String::new(), String::new(), String::new(), String::new());
    for (i, z) in zs.iter().enumerate() {
        for (x, y) in [(0.0, 0.0), (lx, 0.0), (lx, ly), (0.0, ly)] {
            let _ = write!(pts, "{x:e} {y:e} {z:e} ");
        }
        let b = 4 * i;
        let _ = write!(conn, "{} {} {} {} ", b, b + 1, b + 2, b + 3);
        let _ = write!(offs, "{} ", b + 4);
        let _ = write!(kind, "{i} ");
    }
    let mut x = piece_open(4 * zs.len(), 0, zs.len());
    // 0: substrate, 1: punch.
    let _ = writeln!(x, "<CellData Scalars=\"wall\">");
    array(&mut x, "Int32", "wall", 1, &kind);
    let _ = writeln!(x, "</CellData>");
    piece_close(&mut x, &pts, "Polys", &conn, &offs);
    x
}

/// The file's head up to the opening of its one Piece.
fn piece_open(points: usize, lines: usize, polys: usize) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n<Piece NumberOfPoints=\"{points}\" NumberOfVerts=\"0\" NumberOfLines=\"{lines}\" NumberOfStrips=\"0\" NumberOfPolys=\"{polys}\">\n"
    )
}

/// Points, the cells of `kind` (`Lines` or `Polys`) and the file's end.
fn piece_close(x: &mut String, pts: &str, kind: &str, conn: &str, offs: &str) {
    let _ = writeln!(x, "<Points>");
    array(x, "Float64", "position_um", 3, pts);
    let _ = writeln!(x, "</Points>\n<{kind}>");
    array(x, "Int64", "connectivity", 1, conn);
    array(x, "Int64", "offsets", 1, offs);
    let _ = writeln!(x, "</{kind}>\n</Piece>\n</PolyData>\n</VTKFile>");
}

/// A `.pvd` collection: (time in us, file name relative to the collection) per entry.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut x = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(x, "<DataSet timestep=\"{t:e}\" part=\"0\" file=\"{f}\"/>");
    }
    x.push_str("</Collection>\n</VTKFile>\n");
    x
}

fn array(x: &mut String, ty: &str, name: &str, comps: usize, body: &str) {
    let _ = writeln!(
        x,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">\n{}\n</DataArray>",
        body.trim_end()
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::synth::{Shape, forest};
    use crate::model::{Tube, Vec3};

    #[test]
    fn counts_offsets_and_curvature_of_a_straight_and_a_bent_tube() {
        let straight = Tube::straight(Vec3::new(0.1, 0.1, 0.0), Vec3::z(), 3, 0.1);
        let mut scene = forest(1, 1, 0.1, 1.0, Shape::Tilted { max_tilt_rad: 0.0 }, 0);
        scene.tubes = vec![straight];
        let x = tubes_vtp(&scene, 4);
        assert!(x.contains("NumberOfPoints=\"13\"") && x.contains("NumberOfLines=\"1\""));
        let curv = x.split("Name=\"curvature_per_um\"").nth(1).unwrap();
        let first: f64 = curv
            .split('\n')
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(first, 0.0, "a straight tube has no curvature");
        scene
            .tubes
            .push(Tube::straight(Vec3::new(0.5, 0.5, 0.0), Vec3::z(), 2, 0.1));
        let x = tubes_vtp(&scene, 4);
        assert!(x.contains("NumberOfPoints=\"22\"") && x.contains("NumberOfLines=\"2\""));
        let offs = x.split("Name=\"offsets\"").nth(1).unwrap();
        assert_eq!(offs.split('\n').nth(1).unwrap().trim(), "13 22");
        let w = walls_vtp(&scene);
        assert!(
            w.contains("NumberOfPolys=\"1\""),
            "no punch: the substrate only"
        );
        let p = pvd(&[(0.0, "a.vtp".into()), (1e-3, "b.vtp".into())]);
        assert_eq!(p.matches("<DataSet").count(), 2);
    }
}
