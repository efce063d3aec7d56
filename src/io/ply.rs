//! Binary little-endian PLY (Turk 1994; the format ParaView, Blender and MeshLab read):
//! particles as a `vertex` element of `float` properties, one per [`Points`] column, and
//! triangle meshes as `vertex` (x y z nx ny nz) plus `face` (`list uchar uint
//! vertex_indices`). The reader takes any binary little-endian file of scalar and list
//! properties, so it also reads PLY files written by other tools.

use super::points::Points;
use crate::mesh::Mesh;
use anyhow::{bail, Context};
use glam::Vec3;
use std::io::{self, Write};
use std::path::Path;

/// Writes particles to `path` (atomically).
pub fn write_points(path: &Path, points: &Points) -> anyhow::Result<()> {
    super::write_atomically(path, |w| write_points_to(w, points))
}

/// Writes particles as a PLY vertex element with one `float` property per column.
pub fn write_points_to(w: &mut dyn Write, points: &Points) -> io::Result<()> {
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\n",
        points.len()
    );
    for (name, _) in points.columns() {
        header.push_str(&format!("property float {name}\n"));
    }
    header.push_str("end_header\n");
    w.write_all(header.as_bytes())?;
    let columns: Vec<&[f32]> = points.columns().map(|(_, v)| v).collect();
    let mut row = Vec::with_capacity(4 * columns.len());
    for i in 0..points.len() {
        row.clear();
        for c in &columns {
            row.extend_from_slice(&c[i].to_le_bytes());
        }
        w.write_all(&row)?;
    }
    Ok(())
}

/// Writes a mesh to `path` (atomically).
pub fn write_mesh(path: &Path, mesh: &Mesh) -> anyhow::Result<()> {
    super::write_atomically(path, |w| write_mesh_to(w, mesh))
}

/// Writes a mesh: vertices with normals, triangles as `list uchar uint vertex_indices`.
/// A mesh with no normals is written without the `nx ny nz` properties.
pub fn write_mesh_to(w: &mut dyn Write, mesh: &Mesh) -> io::Result<()> {
    let with_normals = super::has_normals(mesh)?;
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n",
        mesh.vertices.len()
    );
    if with_normals {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    header.push_str(&format!(
        "element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.triangles.len()
    ));
    w.write_all(header.as_bytes())?;
    let mut row = Vec::with_capacity(24);
    for (i, v) in mesh.vertices.iter().enumerate() {
        row.clear();
        for x in v.to_array() {
            row.extend_from_slice(&x.to_le_bytes());
        }
        if with_normals {
            for x in mesh.normals[i].to_array() {
                row.extend_from_slice(&x.to_le_bytes());
            }
        }
        w.write_all(&row)?;
    }
    for t in &mesh.triangles {
        row.clear();
        row.push(3u8);
        for &k in t {
            row.extend_from_slice(&k.to_le_bytes());
        }
        w.write_all(&row)?;
    }
    Ok(())
}

/// Reads the `vertex` element of a PLY file as columns, whatever their stored type.
pub fn read_points(path: &Path) -> anyhow::Result<Points> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    points_from_bytes(&bytes)
        .with_context(|| format!("{} is not a readable PLY file", path.display()))
}

/// Reads a mesh: `vertex` x y z (and nx ny nz if present) and triangular faces.
pub fn read_mesh(path: &Path) -> anyhow::Result<Mesh> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    mesh_from_bytes(&bytes)
        .with_context(|| format!("{} is not a readable PLY mesh", path.display()))
}

/// Parses the `vertex` element of PLY bytes as columns.
pub fn points_from_bytes(bytes: &[u8]) -> anyhow::Result<Points> {
    let ply = Ply::parse(bytes)?;
    let vertex = ply.element("vertex")?;
    let mut points = Points::new();
    for (name, values) in &vertex.scalars {
        points.push(name, values.iter().map(|&x| x as f32).collect());
    }
    Ok(points)
}

/// Parses PLY bytes as a triangle mesh.
pub fn mesh_from_bytes(bytes: &[u8]) -> anyhow::Result<Mesh> {
    let ply = Ply::parse(bytes)?;
    let vertex = ply.element("vertex")?;
    let vec3s = |names: [&str; 3]| -> Option<Vec<Vec3>> {
        let [x, y, z] = names.map(|n| vertex.scalar(n));
        let (x, y, z) = (x?, y?, z?);
        Some(
            (0..vertex.count)
                .map(|i| Vec3::new(x[i] as f32, y[i] as f32, z[i] as f32))
                .collect(),
        )
    };
    let Some(vertices) = vec3s(["x", "y", "z"]) else {
        bail!("the vertex element lacks x, y or z");
    };
    let normals = vec3s(["nx", "ny", "nz"]).unwrap_or_default();
    let face = ply.element("face")?;
    let Some(lists) = face
        .lists
        .iter()
        .find(|(n, _)| n == "vertex_indices" || n == "vertex_index")
        .map(|(_, l)| l)
    else {
        bail!("the face element has no vertex_indices list");
    };
    let mut triangles = Vec::with_capacity(face.count);
    for (f, l) in lists.iter().enumerate() {
        let [a, b, c] = l[..] else {
            bail!("face {f} has {} vertices; only triangles are read", l.len());
        };
        let t = [a, b, c];
        if let Some(k) = t.iter().find(|&&k| k as usize >= vertices.len()) {
            bail!("face {f} refers to vertex {k} of {}", vertices.len());
        }
        triangles.push(t);
    }
    Ok(Mesh {
        vertices,
        normals,
        triangles,
    })
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> anyhow::Result<Scalar> {
        Ok(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => bail!("unknown property type `{name}`"),
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn decode(self, b: &[u8]) -> f64 {
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

/// A property as declared in the header.
enum Property {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

/// One element's declaration and, once read, its values.
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
    scalars: Vec<(String, Vec<f64>)>,
    lists: Vec<(String, Vec<Vec<u32>>)>,
}

impl Element {
    fn scalar(&self, name: &str) -> Option<&[f64]> {
        self.scalars
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// A whole parsed file.
struct Ply {
    elements: Vec<Element>,
}

/// Reads fixed-size values off the body, failing on truncation.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take(&mut self, ty: Scalar) -> anyhow::Result<f64> {
        let end = self.at + ty.size();
        let Some(b) = self.bytes.get(self.at..end) else {
            bail!(
                "the data ends early, at byte {} of {}",
                self.at,
                self.bytes.len()
            );
        };
        self.at = end;
        Ok(ty.decode(b))
    }
}

impl Ply {
    fn parse(bytes: &[u8]) -> anyhow::Result<Ply> {
        const END: &[u8] = b"end_header";
        let Some(end) = bytes.windows(END.len()).position(|w| w == END) else {
            bail!("no `end_header` line");
        };
        let Some(nl) = bytes[end..].iter().position(|&b| b == b'\n') else {
            bail!("nothing after `end_header`");
        };
        let body = end + nl + 1;
        let header = std::str::from_utf8(&bytes[..end]).context("the header is not text")?;
        let mut lines = header.lines().map(|l| l.trim_end_matches('\r'));
        if lines.next() != Some("ply") {
            bail!("the file does not start with `ply`");
        }
        let mut elements: Vec<Element> = Vec::new();
        let mut format = None;
        for line in lines {
            let words: Vec<&str> = line.split_whitespace().collect();
            match words.as_slice() {
                [] | ["comment", ..] | ["obj_info", ..] => {}
                ["format", f, "1.0"] => format = Some(f.to_string()),
                ["element", name, n] => elements.push(Element {
                    name: name.to_string(),
                    count: n
                        .parse()
                        .with_context(|| format!("bad element count in `{line}`"))?,
                    properties: Vec::new(),
                    scalars: Vec::new(),
                    lists: Vec::new(),
                }),
                ["property", rest @ ..] => {
                    let Some(e) = elements.last_mut() else {
                        bail!("`{line}` comes before any element");
                    };
                    e.properties.push(match rest {
                        ["list", count, item, name] => Property::List(
                            name.to_string(),
                            Scalar::parse(count)?,
                            Scalar::parse(item)?,
                        ),
                        [ty, name] => Property::Scalar(name.to_string(), Scalar::parse(ty)?),
                        _ => bail!("cannot read `{line}`"),
                    });
                }
                _ => bail!("cannot read header line `{line}`"),
            }
        }
        match format.as_deref() {
            Some("binary_little_endian") => {}
            Some(f) => bail!("format {f} is not read; only binary_little_endian"),
            None => bail!("no `format` line"),
        }
        let mut cursor = Cursor { bytes, at: body };
        for e in &mut elements {
            for p in &e.properties {
                let room = e.count.min(1 << 24);
                match p {
                    Property::Scalar(name, _) => {
                        e.scalars.push((name.clone(), Vec::with_capacity(room)))
                    }
                    Property::List(name, ..) => {
                        e.lists.push((name.clone(), Vec::with_capacity(room)))
                    }
                }
            }
            for _ in 0..e.count {
                let (mut s, mut l) = (0, 0);
                for p in &e.properties {
                    match p {
                        Property::Scalar(_, ty) => {
                            e.scalars[s].1.push(cursor.take(*ty)?);
                            s += 1;
                        }
                        Property::List(name, count, item) => {
                            let n = cursor.take(*count)?;
                            let mut list = Vec::with_capacity((n as usize).min(16));
                            for _ in 0..n as usize {
                                let k = cursor.take(*item)?;
                                if k < 0.0 || k > u32::MAX as f64 || k.fract() != 0.0 {
                                    bail!("list {name} holds {k}, not an index");
                                }
                                list.push(k as u32);
                            }
                            e.lists[l].1.push(list);
                            l += 1;
                        }
                    }
                }
            }
        }
        if cursor.at != bytes.len() {
            bail!("{} bytes follow the last element", bytes.len() - cursor.at);
        }
        Ok(Ply { elements })
    }

    fn element(&self, name: &str) -> anyhow::Result<&Element> {
        self.elements
            .iter()
            .find(|e| e.name == name)
            .with_context(|| format!("no `{name}` element"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_points() -> Points {
        let mut p = Points::new();
        p.push("x", vec![0.0, 1.5, -2.25]);
        p.push("y", vec![1.0, 2.0, 3.0]);
        p.push("z", vec![f32::MIN_POSITIVE, f32::MAX, -0.0]);
        p.push("energy", vec![0.1, 0.2, 0.3]);
        p
    }

    #[test]
    fn particle_header_follows_the_ply_spec_word_for_word() {
        let mut bytes = Vec::new();
        write_points_to(&mut bytes, &sample_points()).unwrap();
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
                      property float x\nproperty float y\nproperty float z\n\
                      property float energy\nend_header\n";
        assert_eq!(&bytes[..header.len()], header.as_bytes());
        assert_eq!(
            bytes.len(),
            header.len() + 3 * 4 * 4,
            "3 vertices of 4 floats"
        );
        assert_eq!(
            &bytes[header.len() + 4..header.len() + 8],
            &1.0f32.to_le_bytes()
        );
    }

    #[test]
    fn particles_read_back_bit_for_bit() {
        let p = sample_points();
        let mut bytes = Vec::new();
        write_points_to(&mut bytes, &p).unwrap();
        let back = points_from_bytes(&bytes).unwrap();
        assert_eq!(back.len(), 3);
        for ((n, a), (m, b)) in p.columns().zip(back.columns()) {
            assert_eq!(n, m);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "column {n}");
        }
    }

    #[test]
    fn zero_particles_make_a_valid_file() {
        let mut p = Points::new();
        p.push("x", vec![]);
        let mut bytes = Vec::new();
        write_points_to(&mut bytes, &p).unwrap();
        assert_eq!(points_from_bytes(&bytes).unwrap().len(), 0);
    }

    fn tetrahedron() -> Mesh {
        let vertices = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        Mesh {
            normals: vertices
                .iter()
                .map(|v| (*v - Vec3::splat(0.25)).normalize())
                .collect(),
            vertices,
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn mesh_header_declares_normals_and_a_uchar_uint_face_list() {
        let mut bytes = Vec::new();
        write_mesh_to(&mut bytes, &tetrahedron()).unwrap();
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 4\n\
                      property float x\nproperty float y\nproperty float z\n\
                      property float nx\nproperty float ny\nproperty float nz\n\
                      element face 4\nproperty list uchar uint vertex_indices\nend_header\n";
        assert_eq!(&bytes[..header.len()], header.as_bytes());
        assert_eq!(bytes.len(), header.len() + 4 * 24 + 4 * 13);
    }

    #[test]
    fn mesh_reads_back_equal() {
        let m = tetrahedron();
        let mut bytes = Vec::new();
        write_mesh_to(&mut bytes, &m).unwrap();
        assert_eq!(mesh_from_bytes(&bytes).unwrap(), m);
    }

    #[test]
    fn mesh_without_normals_reads_back_without_normals() {
        let m = Mesh {
            normals: vec![],
            ..tetrahedron()
        };
        let mut bytes = Vec::new();
        write_mesh_to(&mut bytes, &m).unwrap();
        assert_eq!(mesh_from_bytes(&bytes).unwrap(), m);
    }

    #[test]
    fn reader_takes_other_tools_types_and_comments() {
        let mut bytes = b"ply\r\nformat binary_little_endian 1.0\r\ncomment from elsewhere\r\n\
                          element vertex 1\r\nproperty double x\r\nproperty short flags\r\n\
                          end_header\r\n"
            .to_vec();
        bytes.extend_from_slice(&2.5f64.to_le_bytes());
        bytes.extend_from_slice(&(-3i16).to_le_bytes());
        let p = points_from_bytes(&bytes).unwrap();
        assert_eq!(p.column("x"), Some(&[2.5][..]));
        assert_eq!(p.column("flags"), Some(&[-3.0][..]));
    }

    #[test]
    fn truncated_ascii_and_out_of_range_files_are_refused_with_the_reason() {
        let mut bytes = Vec::new();
        write_points_to(&mut bytes, &sample_points()).unwrap();
        let e = points_from_bytes(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(e.to_string().contains("ends early"), "{e}");
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 0\nend_header\n";
        let e = points_from_bytes(ascii).unwrap_err();
        assert!(e.to_string().contains("ascii"), "{e}");
        let mut m = tetrahedron();
        m.triangles.push([0, 1, 4]);
        let mut bytes = Vec::new();
        write_mesh_to(&mut bytes, &m).unwrap();
        let e = mesh_from_bytes(&bytes).unwrap_err();
        assert!(e.to_string().contains("vertex 4 of 4"), "{e}");
    }
}
