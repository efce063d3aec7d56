//! Marching-cubes meshes compared as sets: the GPU backends' sparse surface path emits the
//! triangles of the host's mesh in another order (brick by brick), so meshes are compared by
//! what each vertex is, the grid edge it lies on, rather than by its index.

use glam::Vec3;
use std::collections::BTreeMap;
use wavesph::mesh::Mesh;

/// A vertex of a marching-cubes mesh named by the grid edge it lies on: the edge's lower node
/// on the lattice `anchor + cell * (i, j, k)` and its axis.
pub type EdgeKey = ([i64; 3], usize);

/// A mesh as a set: its triangles as their corners' edges, each rotated to start at its least
/// edge (which keeps its orientation), in sorted order; and each edge's vertex and normal.
#[derive(Debug)]
pub struct MeshSet {
    pub triangles: Vec<[EdgeKey; 3]>,
    pub vertices: BTreeMap<EdgeKey, (Vec3, Vec3)>,
}

/// The edge of the lattice `anchor + cell * (i, j, k)` that vertex `x` lies on: every
/// coordinate but one on a node (within rounding), the other strictly between two, at least
/// the marching cubes' 1e-3 of a cell from either.
pub fn edge_key(x: Vec3, anchor: Vec3, cell: f32) -> EdgeKey {
    let u = (x - anchor) / cell;
    let mut node = [0i64; 3];
    let mut axis = None;
    for a in 0..3 {
        let r = u[a].round();
        if (u[a] - r).abs() < 5e-4 {
            node[a] = r as i64;
        } else {
            assert!(axis.is_none(), "vertex {x} lies on no edge of the grid");
            axis = Some(a);
            node[a] = u[a].floor() as i64;
        }
    }
    let axis = axis.unwrap_or_else(|| panic!("vertex {x} lies on a node of the grid"));
    (node, axis)
}

impl MeshSet {
    /// `mesh` as a set on the lattice `anchor + cell * (i, j, k)`; no two of its vertices may
    /// lie on one edge.
    pub fn of(mesh: &Mesh, anchor: Vec3, cell: f32) -> Self {
        let keys: Vec<EdgeKey> = mesh
            .vertices
            .iter()
            .map(|&x| edge_key(x, anchor, cell))
            .collect();
        let mut vertices = BTreeMap::new();
        for ((&key, &x), &n) in keys.iter().zip(&mesh.vertices).zip(&mesh.normals) {
            assert!(
                vertices.insert(key, (x, n)).is_none(),
                "two vertices on the edge {key:?}"
            );
        }
        let mut triangles: Vec<[EdgeKey; 3]> = mesh
            .triangles
            .iter()
            .map(|t| {
                let k = t.map(|i| keys[i as usize]);
                let first = (0..3).min_by_key(|&i| k[i]).unwrap();
                [k[first], k[(first + 1) % 3], k[(first + 2) % 3]]
            })
            .collect();
        triangles.sort_unstable();
        Self {
            triangles,
            vertices,
        }
    }

    /// The largest distance between the vertices, and between the normals, of the edges both
    /// sets have.
    pub fn apart(&self, other: &Self) -> (f32, f32) {
        let mut worst = (0.0f32, 0.0f32);
        for (key, (x, n)) in &self.vertices {
            if let Some((y, m)) = other.vertices.get(key) {
                worst.0 = worst.0.max((*x - *y).length());
                worst.1 = worst.1.max((*n - *m).length());
            }
        }
        worst
    }
}
