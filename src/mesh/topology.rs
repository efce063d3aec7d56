//! Topological and integral checks of triangle meshes, used by the surface-extraction tests across
//! the project (docs/validation.md "Surface": closed, consistently oriented, enclosed volume).

use glam::{DVec3, Vec3};

use super::Mesh;

/// How often the undirected edge `edge` (`edge[0] < edge[1]`, or equal for a triangle that
/// repeats a vertex) is used by the triangles of a mesh, by direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeUse {
    /// The edge's vertex indices, smaller first.
    pub edge: [u32; 2],
    /// Number of triangle sides running `edge[0] -> edge[1]`.
    pub forward: u32,
    /// Number of triangle sides running `edge[1] -> edge[0]`.
    pub backward: u32,
}

impl EdgeUse {
    /// Number of triangles using the edge, in either direction.
    pub fn total(&self) -> u32 {
        self.forward + self.backward
    }
}

/// Uses of every undirected edge of `mesh`, sorted by edge.
pub fn edge_use_counts(mesh: &Mesh) -> Vec<EdgeUse> {
    let mut sides: Vec<(u32, u32, bool)> = mesh
        .triangles
        .iter()
        .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
        .map(|(from, to)| (from.min(to), from.max(to), from <= to))
        .collect();
    sides.sort_unstable();
    sides
        .chunk_by(|a, b| (a.0, a.1) == (b.0, b.1))
        .map(|run| {
            let forward = run.iter().filter(|side| side.2).count() as u32;
            EdgeUse {
                edge: [run[0].0, run[0].1],
                forward,
                backward: run.len() as u32 - forward,
            }
        })
        .collect()
}

/// Whether every undirected edge of `mesh` belongs to exactly two triangles (a watertight
/// surface without boundary; vacuously true for an empty mesh).
pub fn is_closed(mesh: &Mesh) -> bool {
    edge_use_counts(mesh).iter().all(|u| u.total() == 2)
}

/// Whether no directed edge is used by more than one triangle, so neighbouring triangles agree
/// on orientation. For a closed mesh this means each edge is used once in each direction.
pub fn is_consistently_oriented(mesh: &Mesh) -> bool {
    edge_use_counts(mesh)
        .iter()
        .all(|u| u.forward <= 1 && u.backward <= 1)
}

/// Edges used by exactly one triangle, each in the direction that triangle runs it, sorted by
/// undirected edge.
pub fn boundary_edges(mesh: &Mesh) -> Vec<[u32; 2]> {
    edge_use_counts(mesh)
        .into_iter()
        .filter(|u| u.total() == 1)
        .map(|u| {
            if u.forward == 1 {
                u.edge
            } else {
                [u.edge[1], u.edge[0]]
            }
        })
        .collect()
}

fn corners(mesh: &Mesh, triangle: [u32; 3]) -> [DVec3; 3] {
    triangle.map(|v| mesh.vertices[v as usize].as_dvec3())
}

fn triangle_area(p: [DVec3; 3]) -> f64 {
    0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
}

/// Number of degenerate triangles: those repeating a vertex index or with area at most `eps`
/// (an absolute area, in squared mesh units).
pub fn degenerate_triangles(mesh: &Mesh, eps: f32) -> usize {
    mesh.triangles
        .iter()
        .filter(|&&[a, b, c]| {
            a == b || b == c || c == a || triangle_area(corners(mesh, [a, b, c])) <= f64::from(eps)
        })
        .count()
}

/// Signed volume enclosed by `mesh`, by the divergence theorem: the sum over triangles of
/// `p0 . (p1 x p2) / 6`, accumulated in `f64`. Positive when triangles are counter-clockwise seen
/// from outside; independent of the coordinate origin only for a closed mesh.
pub fn enclosed_volume(mesh: &Mesh) -> f32 {
    let volume: f64 = mesh
        .triangles
        .iter()
        .map(|&t| {
            let p = corners(mesh, t);
            p[0].dot(p[1].cross(p[2])) / 6.0
        })
        .sum();
    volume as f32
}

/// Total area of the triangles of `mesh`, accumulated in `f64`.
pub fn area(mesh: &Mesh) -> f32 {
    let total: f64 = mesh
        .triangles
        .iter()
        .map(|&t| triangle_area(corners(mesh, t)))
        .sum();
    total as f32
}

/// Unit normal of triangle `triangle` of `mesh` by the right-hand rule (counter-clockwise
/// corners give the side they are seen from); zero for a degenerate triangle.
pub fn face_normal(mesh: &Mesh, triangle: [u32; 3]) -> Vec3 {
    let [a, b, c] = triangle.map(|v| mesh.vertices[v as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube as 12 triangles, counter-clockwise seen from outside.
    fn unit_cube() -> Mesh {
        let vertices: Vec<Vec3> = (0..8)
            .map(|c| Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, (c >> 2) as f32))
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
            .collect();
        Mesh {
            normals: vec![Vec3::ZERO; vertices.len()],
            vertices,
            triangles,
        }
    }

    #[test]
    fn unit_cube_is_closed_oriented_with_volume_one_and_area_six() {
        let cube = unit_cube();
        assert!(is_closed(&cube));
        assert!(is_consistently_oriented(&cube));
        assert!(boundary_edges(&cube).is_empty());
        assert_eq!(degenerate_triangles(&cube, 1e-6), 0);
        assert!((enclosed_volume(&cube) - 1.0).abs() < 1e-6);
        assert!((area(&cube) - 6.0).abs() < 1e-6);
        assert_eq!(edge_use_counts(&cube).len(), 18);
        assert_eq!(face_normal(&cube, cube.triangles[0]), Vec3::NEG_Z);
    }

    #[test]
    fn volume_is_translation_invariant_for_a_closed_mesh() {
        let mut cube = unit_cube();
        for v in &mut cube.vertices {
            *v += Vec3::new(3.0, -7.0, 11.0);
        }
        assert!((enclosed_volume(&cube) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn flipping_one_triangle_breaks_orientation_but_not_closedness() {
        let mut cube = unit_cube();
        cube.triangles[3].swap(1, 2);
        assert!(is_closed(&cube));
        assert!(!is_consistently_oriented(&cube));
        let mut inside_out = unit_cube();
        inside_out.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        assert!(is_consistently_oriented(&inside_out));
        assert!((enclosed_volume(&inside_out) + 1.0).abs() < 1e-6);
    }

    #[test]
    fn removing_a_triangle_leaves_its_three_sides_as_directed_boundary() {
        let mut cube = unit_cube();
        let removed = cube.triangles.remove(0);
        assert!(!is_closed(&cube));
        assert!(is_consistently_oriented(&cube));
        let mut boundary = boundary_edges(&cube);
        boundary.sort_unstable();
        let [a, b, c] = removed;
        let mut expected = vec![[b, a], [c, b], [a, c]];
        expected.sort_unstable();
        assert_eq!(boundary, expected);
    }

    #[test]
    fn degenerate_triangles_counts_repeated_indices_and_zero_area() {
        let mut mesh = unit_cube();
        mesh.vertices.push(Vec3::new(0.5, 0.0, 0.0));
        mesh.triangles.push([0, 0, 1]);
        mesh.triangles.push([0, 8, 1]);
        assert_eq!(degenerate_triangles(&mesh, 1e-9), 2);
    }
}
