//! Liquid surface extraction (paper §3.5): the surface field phi of Eq. 12 summed on a grid,
//! and its level set polygonised by marching cubes (Lorensen & Cline 1987).
//!
//! ```text
//! particles --particle_splats--> [Splat] --surface_field--> ScalarGrid --marching_cubes--> Mesh
//!             (Eq. 14, L_i <= 0)    ^      (Eq. 12, z-planes)             (level iso)
//! sub-particles --splats------------+
//!             (subparticles::surface, Eq. 13-14)
//! ```
//!
//! The field takes a list of splats (centre, kernel support, weight), so the higher levels of
//! Eq. 14, whose vortex sub-particles carry smaller kernels, add their terms to the same list
//! ([`crate::subparticles::surface`]).

pub mod device;
pub mod grid_field;
pub mod marching_cubes;
pub mod surface_field;
pub mod tables;
pub mod topology;

use glam::Vec3;
use marching_cubes::MeshTooLarge;

/// An indexed triangle mesh with one normal per vertex: what the surface extraction produces
/// and the PLY and OBJ writers take.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions (m).
    pub vertices: Vec<Vec3>,
    /// Unit normal of each vertex, pointing out of the liquid.
    pub normals: Vec<Vec3>,
    /// Vertex indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Bytes of memory one node of the surface grid needs: phi, the node's class and its two scan
/// offsets, as the GPU backends hold them (the host's field and marching cubes take less).
pub const BYTES_PER_NODE: u64 = 16;

/// The default node spacing of the surface grid, in particle spacings.
pub const DEFAULT_CELL: f32 = 0.5;

/// The default level of the surface, phi = 1/2: halfway between the bulk fluid (phi = 1) and
/// air (phi = 0). For a flat free surface of lattice particles this is where the particles'
/// volumes end, half a spacing outside the outermost centres, so that the mesh encloses the
/// fluid volume N V; over a ball of radius R the kernel's curvature shifts it inwards by
/// O(h^2 / R), so that the mesh of a ball of lattice particles encloses less than N dp^3 by a
/// share that falls as 1 / R^2 (tests/surface.rs).
pub const DEFAULT_ISO: f32 = 0.5;

/// How the liquid surface of a frame of plain SPH particles is extracted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSpec {
    /// The kernel support h of each particle's splat (m).
    pub support: f32,
    /// The rest volume m / rho_0 of a particle, each splat's weight (m^3).
    pub volume: f32,
    /// Where phi is sampled.
    pub grid: surface_field::FieldGrid,
    /// The level phi = iso of the surface.
    pub iso: f32,
}

impl SurfaceSpec {
    /// The surface of a run with parameters `params`: the SPH kernel and particle volume, a
    /// grid of spacing `cell` (m) clipped to the domain, whose faces are walls, at level `iso`.
    pub fn for_run(params: &crate::params::SimParams, cell: f32, iso: f32) -> Self {
        Self {
            support: params.h,
            volume: params.mass / params.rest_density,
            grid: surface_field::FieldGrid {
                cell,
                walls: Some(surface_field::WallBox {
                    min: Vec3::from_slice(&params.domain_min[..3]),
                    max: Vec3::from_slice(&params.domain_max[..3]),
                }),
            },
            iso,
        }
    }

    /// The surface mesh of particles at `positions`: phi of Eq. 12 from their splats (Eq. 14,
    /// `L_i <= 0`), polygonised at `iso`; an error where the mesh outgrows its `u32` indices.
    pub fn fluid_surface(&self, positions: &[Vec3]) -> Result<Mesh, MeshTooLarge> {
        self.mesh(&surface_field::particle_splats(
            positions,
            self.support,
            self.volume,
        ))
    }

    /// The surface mesh of any splats (those of vortex sub-particles,
    /// [`crate::subparticles::surface::splats`], too): phi of Eq. 12 on the grid, polygonised
    /// at `iso`; an error where the mesh outgrows its `u32` indices.
    pub fn mesh(&self, splats: &[surface_field::Splat]) -> Result<Mesh, MeshTooLarge> {
        let field = surface_field::surface_field(splats, &self.grid);
        marching_cubes::marching_cubes(&field, self.iso)
    }
}
