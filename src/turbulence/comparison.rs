//! The comparison of Fig. 1 (Fujisawa et al. §3.2): the wavelet energy the particles compute
//! (Eq. 6) against the grid reference's (Eq. 3 and 5, [`super::grid_reference`]), at the
//! particles (Pearson's r and where each peaks) and on a plane of the grid's nodes (the two
//! pictures of Fig. 1). `wavesph spectrum` prints it and `wavesph figure fig1` draws it.

use crate::params::{SimParams, TurbulenceParams};
use crate::particles::FluidParticles;
use crate::turbulence::grid_reference::{interpolate_particles, pearson, EnergyGrid, VelocityGrid};
use glam::Vec3;

/// The particle energies of a frame against the grid reference's.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The grid reference's energy at its nodes.
    pub grid: EnergyGrid,
    /// The grid energy at each particle (trilinear); `None` outside the grid's fluid.
    pub grid_at_particles: Vec<Option<f32>>,
    /// Pearson's r of the particle energies against the grid's, over the particles inside the
    /// grid's fluid.
    pub r: f64,
    /// How many particles lie inside the grid's fluid.
    pub inside: usize,
    /// The mean particle energy over those particles (m^2/s^2).
    pub mean_particles: f64,
    /// The mean grid energy at those particles (m^2/s^2).
    pub mean_grid: f64,
    /// The particle of the largest particle energy, and that energy.
    pub peak_particles: Option<(usize, f32)>,
    /// The particle of the largest grid energy at the particles, and that energy.
    pub peak_grid: Option<(usize, f32)>,
}

/// One plane of nodes (constant z) of both energies, on one colour scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Slice {
    /// Nodes along x and y; the values run x fastest, rows along y.
    pub dims: [usize; 2],
    /// Position of the node (0, 0) (m).
    pub origin: Vec3,
    /// Node spacing (m).
    pub cell: f32,
    /// The grid reference's energy at each node; `None` outside the fluid.
    pub grid: Vec<Option<f32>>,
    /// The particle energy interpolated at each node (Eq. 3, normalised); `None` where the grid
    /// has none, so that both pictures show the same fluid.
    pub particles: Vec<Option<f32>>,
    /// The larger of the two slices' maxima: the top of their common colour scale (m^2/s^2).
    pub top: f32,
}

fn argmax(values: impl Iterator<Item = (usize, f32)>) -> Option<(usize, f32)> {
    values.fold(None, |best, (i, v)| match best {
        Some((_, b)) if b >= v => best,
        _ => Some((i, v)),
    })
}

impl Comparison {
    /// Compares the wavelet energies of `fluid` (densities and energies current) with the grid
    /// reference on nodes `cell` apart (m).
    pub fn new(
        fluid: &FluidParticles,
        params: &SimParams,
        turbulence: &TurbulenceParams,
        cell: f32,
    ) -> Self {
        let grid = VelocityGrid::project(fluid, params, cell).energy(params, turbulence);
        let grid_at_particles: Vec<Option<f32>> =
            fluid.position.iter().map(|&x| grid.at(x)).collect();
        let (a, b): (Vec<f64>, Vec<f64>) = fluid
            .wavelet_energy
            .iter()
            .zip(&grid_at_particles)
            .filter_map(|(&e, g)| g.map(|g| (e as f64, g as f64)))
            .unzip();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        Self {
            r: pearson(&a, &b),
            inside: a.len(),
            mean_particles: mean(&a),
            mean_grid: mean(&b),
            peak_particles: argmax(fluid.wavelet_energy.iter().copied().enumerate()),
            peak_grid: argmax(
                grid_at_particles
                    .iter()
                    .enumerate()
                    .filter_map(|(i, g)| g.map(|g| (i, g))),
            ),
            grid,
            grid_at_particles,
        }
    }

    /// The distance between the two peaks (m), where both exist.
    pub fn peaks_apart(&self, fluid: &FluidParticles) -> Option<f32> {
        let ((i, _), (j, _)) = (self.peak_particles?, self.peak_grid?);
        Some(fluid.position[i].distance(fluid.position[j]))
    }

    /// The plane of nodes halfway up the grid's z range.
    pub fn mid_slice(&self, fluid: &FluidParticles, params: &SimParams) -> Slice {
        let lat = self.grid.lattice;
        let k = lat.dims[2] / 2;
        let grid = self.grid.slice(k);
        let nodes: Vec<Vec3> = (0..lat.dims[0] * lat.dims[1])
            .map(|c| lat.node(lat.index([c % lat.dims[0], c / lat.dims[0], k])))
            .collect();
        let particles: Vec<Option<f32>> =
            interpolate_particles(fluid, params, &fluid.wavelet_energy, &nodes)
                .into_iter()
                .zip(&grid)
                .map(|(p, g)| g.and(p))
                .collect();
        let top = grid
            .iter()
            .chain(&particles)
            .flatten()
            .fold(0.0f32, |m, &e| m.max(e));
        Slice {
            dims: [lat.dims[0], lat.dims[1]],
            origin: lat.node(lat.index([0, 0, k])),
            cell: lat.cell,
            grid,
            particles,
            top,
        }
    }
}
