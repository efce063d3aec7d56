//! The grid reference of Fig. 1 (Fujisawa et al. §3.2): the particle velocities projected onto
//! a background grid (SPH interpolation, Eq. 3) and the continuous wavelet transform of Eq. 5
//! discretised there, the costlier route the particle transform of Eq. 6 replaces.
//!
//! - Projection: u(x_c) = sum_j V_j u_j W(x_c - x_j) / sum_j V_j W(x_c - x_j), V_j = m / rho_j:
//!   Eq. 3 divided by its value for phi = 1 (the Shepard sum S), so that the projected
//!   velocity does not fall off where a free surface cuts the kernel. Nodes with S < 1/2 lie
//!   outside the fluid and take no part.
//! - Transform: at each fluid node, Eq. 5 as a sum over the fluid nodes within h, with the
//!   same wavelet, scale, cut-off, normalisation and velocity differences as the particles
//!   ([`super::wavelet`]), so that the two differ only in what they sum over: projected values
//!   on a grid finer than the wavelet (a node every half spacing by default, 0.75 s at
//!   s = h / 3) against the particles themselves, one every 1.5 s.
//! - At a particle the grid energy is the trilinear interpolation of the surrounding fluid
//!   nodes' energies.

use crate::params::{SimParams, TurbulenceParams};
use crate::particles::FluidParticles;
use crate::sph::{grid, kernel};
use crate::turbulence::wavelet::WaveletSum;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

/// A regular lattice of nodes, node (i, j, k) at `origin + cell (i, j, k)`, x fastest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// Position of node (0, 0, 0) (m).
    pub origin: Vec3,
    /// Node spacing (m).
    pub cell: f32,
    /// Nodes along x, y and z.
    pub dims: [usize; 3],
}

impl Lattice {
    /// The lattice of spacing `cell` over the particles' bounding box widened by h, within the
    /// domain widened by h (particles that left the domain are not covered).
    pub fn around(fluid: &FluidParticles, params: &SimParams, cell: f32) -> Self {
        let margin = Vec3::splat(params.h);
        let domain_min = Vec3::from_slice(&params.domain_min[..3]) - margin;
        let domain_max = Vec3::from_slice(&params.domain_max[..3]) + margin;
        let (lo, hi) = fluid.position.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), &x| (lo.min(x), hi.max(x)),
        );
        let lo = (lo - margin).clamp(domain_min, domain_max);
        let hi = (hi + margin).clamp(lo, domain_max);
        let n = ((hi - lo) / cell).ceil() + Vec3::ONE;
        Self {
            origin: lo,
            cell,
            dims: [n.x as usize, n.y as usize, n.z as usize],
        }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The linear index of node (i, j, k).
    pub fn index(&self, [i, j, k]: [usize; 3]) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// The coordinates (i, j, k) of a linear index.
    pub fn coords(&self, index: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [index % nx, (index / nx) % ny, index / (nx * ny)]
    }

    /// The position of a node.
    pub fn node(&self, index: usize) -> Vec3 {
        let [i, j, k] = self.coords(index);
        self.origin + self.cell * Vec3::new(i as f32, j as f32, k as f32)
    }
}

/// The fluid particles sorted into the neighbour grid, for sums over the particles near any
/// point.
struct Particles {
    spec: grid::GridSpec,
    index: grid::CellIndex,
    sorted: Vec<Vec3A>,
    volume: Vec<f32>,
    h: f32,
}

impl Particles {
    fn new(fluid: &FluidParticles, params: &SimParams) -> Self {
        let pos: Vec<Vec3A> = fluid.position.iter().map(|&x| x.into()).collect();
        let spec = params.grid();
        let index = grid::counting_sort(&spec, &pos);
        let sorted = index.order.iter().map(|&i| pos[i as usize]).collect();
        let volume = fluid.density.iter().map(|rho| params.mass / rho).collect();
        Self {
            spec,
            index,
            sorted,
            volume,
            h: params.h,
        }
    }

    /// Eq. 3 over the particles near `x` for the per-particle `value`, divided by the Shepard
    /// sum S; returns (value, S), the value `T::default()` where S = 0.
    fn interpolate<T>(&self, x: Vec3, value: impl Fn(usize) -> T) -> (T, f32)
    where
        T: Copy + Default + std::ops::Add<Output = T> + std::ops::Mul<f32, Output = T>,
    {
        let (mut sum, mut shepard) = (T::default(), 0.0);
        grid::for_each_neighbour(
            &self.spec,
            &self.index,
            &self.sorted,
            x.into(),
            self.h,
            |k, _, r| {
                let j = self.index.order[k] as usize;
                let w = self.volume[j] * kernel::w(r, self.h);
                sum = sum + value(j) * w;
                shepard += w;
            },
        );
        if shepard > 0.0 {
            (sum * (1.0 / shepard), shepard)
        } else {
            (T::default(), 0.0)
        }
    }
}

/// Bytes of memory one node of the grid reference needs: its projected velocity and its
/// energy.
pub const BYTES_PER_NODE: u64 =
    (std::mem::size_of::<Option<Vec3>>() + std::mem::size_of::<Option<f32>>()) as u64;

/// The Shepard sum below which a node lies outside the fluid.
const INSIDE: f32 = 0.5;

/// The particle velocities projected onto a lattice (Eq. 3, normalised).
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityGrid {
    /// The nodes.
    pub lattice: Lattice,
    /// The projected velocity at each node; `None` outside the fluid.
    pub velocity: Vec<Option<Vec3>>,
}

impl VelocityGrid {
    /// Projects the velocities of `fluid` (densities current) onto nodes `cell` apart over
    /// its bounding box widened by h ([`Lattice::around`]).
    pub fn project(fluid: &FluidParticles, params: &SimParams, cell: f32) -> Self {
        let lattice = Lattice::around(fluid, params, cell);
        let particles = Particles::new(fluid, params);
        let velocity = (0..lattice.len())
            .into_par_iter()
            .map(|c| {
                let (u, shepard) = particles.interpolate(lattice.node(c), |j| fluid.velocity[j]);
                (shepard >= INSIDE).then_some(u)
            })
            .collect();
        Self { lattice, velocity }
    }

    /// The wavelet energy of Eq. 4-5 at every fluid node, summed over the fluid nodes within h
    /// as [`super::wavelet::WaveletSum`] sums over particles.
    pub fn energy(&self, params: &SimParams, t: &TurbulenceParams) -> EnergyGrid {
        let lat = self.lattice;
        let reach = (params.h / lat.cell).ceil() as i64;
        let mut stencil = Vec::new();
        for k in -reach..=reach {
            for j in -reach..=reach {
                for i in -reach..=reach {
                    let r = lat.cell * ((i * i + j * j + k * k) as f32).sqrt();
                    if r < params.h {
                        stencil.push(([i, j, k], r));
                    }
                }
            }
        }
        let inv_scale = 1.0 / t.scale;
        let energy = (0..lat.len())
            .into_par_iter()
            .map(|c| {
                let u_c = Vec3A::from(self.velocity[c]?);
                let at = lat.coords(c).map(|x| x as i64);
                let mut sum = WaveletSum::default();
                for ([i, j, k], r) in &stencil {
                    let n = [at[0] + i, at[1] + j, at[2] + k];
                    if (0..3).all(|a| (0..lat.dims[a] as i64).contains(&n[a])) {
                        let n = lat.index(n.map(|x| x as usize));
                        if let Some(u_n) = self.velocity[n] {
                            sum.add(Vec3A::from(u_n) - u_c, *r, inv_scale);
                        }
                    }
                }
                Some(sum.energy(t.norm))
            })
            .collect();
        EnergyGrid {
            lattice: lat,
            energy,
        }
    }
}

/// The wavelet energy of the grid reference at the nodes of a lattice.
#[derive(Debug, Clone, PartialEq)]
pub struct EnergyGrid {
    /// The nodes.
    pub lattice: Lattice,
    /// The energy at each node (m^2/s^2); `None` outside the fluid.
    pub energy: Vec<Option<f32>>,
}

impl EnergyGrid {
    /// The trilinear interpolation at `x` of the energies of the surrounding fluid nodes,
    /// their weights renormalised; `None` where none of the eight is in the fluid.
    pub fn at(&self, x: Vec3) -> Option<f32> {
        let lat = &self.lattice;
        let q = (x - lat.origin) / lat.cell;
        let base = q.floor();
        let t = q - base;
        let (mut sum, mut weight) = (0.0, 0.0);
        for corner in 0..8 {
            let offset = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
            let mut node = [0usize; 3];
            let mut w = 1.0;
            for a in 0..3 {
                let n = base[a] as i64 + offset[a] as i64;
                if n < 0 || n >= lat.dims[a] as i64 {
                    w = 0.0;
                    break;
                }
                node[a] = n as usize;
                w *= if offset[a] == 1 { t[a] } else { 1.0 - t[a] };
            }
            if w > 0.0 {
                if let Some(e) = self.energy[lat.index(node)] {
                    sum += w * e;
                    weight += w;
                }
            }
        }
        (weight > 0.0).then(|| sum / weight)
    }

    /// The energies of the nodes of plane k, x fastest, rows along y.
    pub fn slice(&self, k: usize) -> Vec<Option<f32>> {
        let [nx, ny, _] = self.lattice.dims;
        (0..nx * ny)
            .map(|c| self.energy[self.lattice.index([c % nx, c / nx, k])])
            .collect()
    }
}

/// Per-particle `values` interpolated at `points` (Eq. 3, normalised by the Shepard sum);
/// `None` outside the fluid (Shepard sum below 1/2).
pub fn interpolate_particles(
    fluid: &FluidParticles,
    params: &SimParams,
    values: &[f32],
    points: &[Vec3],
) -> Vec<Option<f32>> {
    let particles = Particles::new(fluid, params);
    points
        .par_iter()
        .map(|&x| {
            let (v, shepard) = particles.interpolate(x, |j| values[j]);
            (shepard >= INSIDE).then_some(v)
        })
        .collect()
}

/// Pearson's correlation coefficient of two equally long samples; 0 if either is constant.
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
    let (ma, mb) = (mean(a), mean(b));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        ab += (x - ma) * (y - mb);
        aa += (x - ma) * (x - ma);
        bb += (y - mb) * (y - mb);
    }
    if aa > 0.0 && bb > 0.0 {
        ab / (aa * bb).sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_is_one_for_a_line_minus_one_reversed_and_zero_for_a_constant() {
        let a = [1.0, 2.0, 4.0, 8.0];
        let b: Vec<f64> = a.iter().map(|x| 3.0 * x - 1.0).collect();
        assert!((pearson(&a, &b) - 1.0).abs() < 1e-12);
        let c: Vec<f64> = a.iter().map(|x| -x).collect();
        assert!((pearson(&a, &c) + 1.0).abs() < 1e-12);
        assert_eq!(pearson(&a, &[5.0; 4]), 0.0);
    }

    /// Trilinear interpolation reproduces a linear field between fluid nodes and leaves out
    /// nodes outside the fluid.
    #[test]
    fn grid_energy_interpolates_linearly_between_fluid_nodes() {
        let lattice = Lattice {
            origin: Vec3::new(1.0, 2.0, 3.0),
            cell: 0.5,
            dims: [4, 3, 2],
        };
        let field = |x: Vec3| 2.0 * x.x - x.y + 0.5 * x.z;
        let mut grid = EnergyGrid {
            lattice,
            energy: (0..lattice.len())
                .map(|c| Some(field(lattice.node(c))))
                .collect(),
        };
        let x = Vec3::new(1.7, 2.6, 3.2);
        assert!((grid.at(x).unwrap() - field(x)).abs() < 1e-5);
        assert_eq!(grid.at(Vec3::new(0.0, 0.0, 0.0)), None);
        grid.energy[lattice.index([1, 1, 0])] = None;
        let between = Vec3::new(1.75, 2.5, 3.0);
        assert_eq!(grid.at(between), Some(field(Vec3::new(2.0, 2.5, 3.0))));
        assert_eq!(grid.slice(1).len(), 12);
    }
}
