//! Wavefront OBJ meshes (text; Blender, ParaView and most renderers read it): `v x y z` and
//! `vn nx ny nz` lines, one each per vertex, then `f a//a b//b c//c` per triangle, with
//! 1-based indices, each vertex using the normal of the same index.

use crate::mesh::Mesh;
use std::io::{self, Write};
use std::path::Path;

/// Writes a mesh to `path` (atomically).
pub fn write_mesh(path: &Path, mesh: &Mesh) -> anyhow::Result<()> {
    super::write_atomically(path, |w| write_mesh_to(w, mesh))
}

/// Writes a mesh as OBJ text; a mesh with no normals is written without `vn` lines and with
/// faces `f a b c`. Coordinates are written in full `f32` precision.
pub fn write_mesh_to(w: &mut dyn Write, mesh: &Mesh) -> io::Result<()> {
    let with_normals = super::has_normals(mesh)?;
    writeln!(
        w,
        "# wavesph liquid surface: {} vertices, {} triangles",
        mesh.vertices.len(),
        mesh.triangles.len()
    )?;
    for v in &mesh.vertices {
        writeln!(w, "v {} {} {}", v.x, v.y, v.z)?;
    }
    for n in &mesh.normals {
        writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|k| u64::from(k) + 1);
        if with_normals {
            writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
        } else {
            writeln!(w, "f {a} {b} {c}")?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// The tetrahedron as an OBJ file parses back to the same vertices, normals and
    /// (1-based) faces.
    #[test]
    fn obj_lists_vertices_normals_and_one_based_faces_that_parse_back() {
        let vertices = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(0.1, 0.2, 1.0e-7)];
        let mesh = Mesh {
            normals: vertices
                .iter()
                .map(|v| (*v - Vec3::splat(0.25)).normalize())
                .collect(),
            vertices,
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let mut bytes = Vec::new();
        write_mesh_to(&mut bytes, &mesh).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        let mut back = Mesh::default();
        for line in text.lines() {
            let words: Vec<&str> = line.split_whitespace().collect();
            let vec3 = |w: &[&str]| {
                Vec3::new(
                    w[0].parse().unwrap(),
                    w[1].parse().unwrap(),
                    w[2].parse().unwrap(),
                )
            };
            match words[0] {
                "#" => {}
                "v" => back.vertices.push(vec3(&words[1..])),
                "vn" => back.normals.push(vec3(&words[1..])),
                "f" => {
                    let corner = |w: &str| {
                        let (v, n) = w.split_once("//").unwrap();
                        assert_eq!(v, n, "vertex and normal index differ");
                        v.parse::<u32>().unwrap() - 1
                    };
                    back.triangles
                        .push([corner(words[1]), corner(words[2]), corner(words[3])]);
                }
                other => panic!("unexpected line kind {other}"),
            }
        }
        assert_eq!(back, mesh);
        assert!(text.contains("\nf 1//1 3//3 2//2\n"), "{text}");
    }

    #[test]
    fn obj_without_normals_has_plain_faces_and_a_normal_count_mismatch_is_refused() {
        let mut mesh = Mesh {
            vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            normals: vec![],
            triangles: vec![[0, 1, 2]],
        };
        let mut bytes = Vec::new();
        write_mesh_to(&mut bytes, &mesh).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(
            text.ends_with("\nf 1 2 3\n") && !text.contains("vn"),
            "{text}"
        );
        mesh.normals = vec![Vec3::Z];
        assert!(write_mesh_to(&mut Vec::new(), &mesh).is_err());
    }
}
