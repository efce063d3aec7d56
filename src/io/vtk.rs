//! Legacy VTK (`# vtk DataFile Version 3.0`, BINARY) polydata of particles, for ParaView's
//! older readers and tools that take no PLY. Binary legacy VTK is big-endian. Columns `x y z`
//! are the points, `vx vy vz` the `velocity` vector, every other column a scalar.

use super::points::Points;
use std::io::{self, Write};
use std::path::Path;

/// Writes particles to `path` (atomically).
pub fn write_points(path: &Path, points: &Points) -> anyhow::Result<()> {
    super::write_atomically(path, |w| write_points_to(w, points))
}

fn write_be(w: &mut dyn Write, values: impl Iterator<Item = [u8; 4]>) -> io::Result<()> {
    let mut buf = Vec::with_capacity(1 << 16);
    for v in values {
        buf.extend_from_slice(&v);
        if buf.len() >= 1 << 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)?;
    w.write_all(b"\n")
}

fn interleaved<'a>(columns: [&'a [f32]; 3]) -> impl Iterator<Item = [u8; 4]> + 'a {
    (0..columns[0].len()).flat_map(move |i| columns.map(|c| c[i].to_be_bytes()))
}

/// Writes particles as POLYDATA: POINTS, one vertex cell per point (so that ParaView draws
/// them), and POINT_DATA.
pub fn write_points_to(w: &mut dyn Write, points: &Points) -> io::Result<()> {
    let xyz = |names: [&str; 3]| -> Option<[&[f32]; 3]> {
        let [a, b, c] = names.map(|n| points.column(n));
        Some([a?, b?, c?])
    };
    let Some(position) = xyz(["x", "y", "z"]) else {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "VTK points need columns x, y and z",
        ));
    };
    let velocity = xyz(["vx", "vy", "vz"]);
    let n = points.len();
    writeln!(
        w,
        "# vtk DataFile Version 3.0\nwavesph particles\nBINARY\nDATASET POLYDATA\nPOINTS {n} float"
    )?;
    write_be(w, interleaved(position))?;
    writeln!(w, "VERTICES {n} {}", 2 * n)?;
    write_be(
        w,
        (0..n as u32).flat_map(|i| [1u32.to_be_bytes(), i.to_be_bytes()]),
    )?;
    writeln!(w, "POINT_DATA {n}")?;
    if let Some(v) = velocity {
        w.write_all(b"VECTORS velocity float\n")?;
        write_be(w, interleaved(v))?;
    }
    let taken = |name: &str| {
        ["x", "y", "z"].contains(&name)
            || (velocity.is_some() && ["vx", "vy", "vz"].contains(&name))
    };
    for (name, values) in points.columns().filter(|(name, _)| !taken(name)) {
        writeln!(w, "SCALARS {name} float 1\nLOOKUP_TABLE default")?;
        write_be(w, values.iter().map(|x| x.to_be_bytes()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_particles() -> Points {
        let mut p = Points::new();
        for (name, v) in [
            ("x", [1.0, 4.0]),
            ("y", [2.0, 5.0]),
            ("z", [3.0, 6.0]),
            ("vx", [0.5, 0.0]),
            ("vy", [0.0, 0.0]),
            ("vz", [0.0, -0.5]),
            ("density", [1000.0, 1001.0]),
            ("pressure", [0.0, 10.0]),
        ] {
            p.push(name, v.to_vec());
        }
        p
    }

    fn be(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|x| x.to_be_bytes()).collect()
    }

    #[test]
    fn particles_are_big_endian_points_with_vertex_cells_velocity_and_scalars() {
        let mut bytes = Vec::new();
        write_points_to(&mut bytes, &two_particles()).unwrap();
        let mut expected = b"# vtk DataFile Version 3.0\nwavesph particles\nBINARY\n\
                             DATASET POLYDATA\nPOINTS 2 float\n"
            .to_vec();
        expected.extend(be(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        expected.extend(b"\nVERTICES 2 4\n");
        for k in [1u32, 0, 1, 1] {
            expected.extend(k.to_be_bytes());
        }
        expected.extend(b"\nPOINT_DATA 2\nVECTORS velocity float\n");
        expected.extend(be(&[0.5, 0.0, 0.0, 0.0, 0.0, -0.5]));
        expected.extend(b"\nSCALARS density float 1\nLOOKUP_TABLE default\n");
        expected.extend(be(&[1000.0, 1001.0]));
        expected.extend(b"\nSCALARS pressure float 1\nLOOKUP_TABLE default\n");
        expected.extend(be(&[0.0, 10.0]));
        expected.extend(b"\n");
        assert_eq!(bytes, expected);
    }

    #[test]
    fn points_without_positions_are_refused() {
        let mut p = Points::new();
        p.push("density", vec![1.0]);
        let e = write_points_to(&mut Vec::new(), &p).unwrap_err();
        assert!(e.to_string().contains("x, y and z"), "{e}");
    }
}
