//! Particles as named `f32` columns, the shape the PLY and VTK writers take: a new per-particle
//! quantity (the wavelet energy) is one more column, with no change to the writers.

use crate::particles::FluidParticles;

/// Per-vertex `f32` columns, all of one length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Points {
    columns: Vec<(String, Vec<f32>)>,
}

impl Points {
    /// No columns.
    pub fn new() -> Self {
        Self::default()
    }

    /// The fluid particles as columns `x y z vx vy vz density pressure energy`, and
    /// `sub_energy` (sum_L E_L, [`crate::subparticles::SubParticles::scale_energy`]) when they
    /// have vortex sub-particles.
    pub fn from_fluid(f: &FluidParticles) -> Self {
        let mut p = Points::new();
        for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
            p.push(axis, f.position.iter().map(|v| v[k]).collect());
        }
        for (k, axis) in ["vx", "vy", "vz"].into_iter().enumerate() {
            p.push(axis, f.velocity.iter().map(|v| v[k]).collect());
        }
        p.push("density", f.density.clone());
        p.push("pressure", f.pressure.clone());
        p.push("energy", f.wavelet_energy.clone());
        let sub = &f.subparticles;
        if !sub.is_empty() {
            p.push(
                "sub_energy",
                (0..sub.len()).map(|i| sub.scale_energy(i)).collect(),
            );
        }
        p
    }

    /// Appends a column.
    ///
    /// # Panics
    /// If `values` differs in length from the columns already there, or `name` is empty, has
    /// white space or is already taken: all of them mistakes of the caller, not of its input.
    pub fn push(&mut self, name: &str, values: Vec<f32>) {
        assert!(
            !name.is_empty() && !name.contains(char::is_whitespace),
            "column name {name:?} must be one word"
        );
        assert!(self.column(name).is_none(), "column {name} twice");
        if let Some((first, v)) = self.columns.first() {
            assert_eq!(
                v.len(),
                values.len(),
                "column {name} has {} values, column {first} {}",
                values.len(),
                v.len()
            );
        }
        self.columns.push((name.to_string(), values));
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, |(_, v)| v.len())
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&[f32]> {
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// The columns in order, as (name, values).
    pub fn columns(&self) -> impl Iterator<Item = (&str, &[f32])> {
        self.columns.iter().map(|(n, v)| (n.as_str(), v.as_slice()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn fluid_particles_become_position_velocity_density_pressure_energy_columns() {
        let mut f = FluidParticles::at_rest(
            vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)],
            vec![Vec3::new(-1.0, -2.0, -3.0), Vec3::ZERO],
            1000.0,
        );
        f.pressure = vec![7.0, 8.0];
        f.wavelet_energy = vec![0.5, 0.25];
        let p = Points::from_fluid(&f);
        let names: Vec<_> = p.columns().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            ["x", "y", "z", "vx", "vy", "vz", "density", "pressure", "energy"]
        );
        assert_eq!(p.column("energy"), Some(&[0.5, 0.25][..]));
        assert_eq!(p.len(), 2);
        assert_eq!(p.column("y"), Some(&[2.0, 5.0][..]));
        assert_eq!(p.column("vz"), Some(&[-3.0, 0.0][..]));
        assert_eq!(p.column("pressure"), Some(&[7.0, 8.0][..]));
    }

    /// Particles with sub-particles gain a column of their sub-particle-scale energy.
    #[test]
    fn sub_particles_add_their_scale_energy_column() {
        let mut f = FluidParticles::at_rest(vec![Vec3::ZERO; 2], vec![Vec3::ZERO; 2], 1000.0);
        f.subparticles = crate::subparticles::SubParticles::new(2, 2, 0, 0);
        f.subparticles.energy = vec![0.5, 0.25, 0.0, 1.0];
        let p = Points::from_fluid(&f);
        assert_eq!(p.columns().last().map(|(n, _)| n), Some("sub_energy"));
        assert_eq!(p.column("sub_energy"), Some(&[0.75, 1.0][..]));
    }

    #[test]
    #[should_panic(expected = "column energy has 1 values")]
    fn a_column_of_another_length_is_refused() {
        let mut p = Points::new();
        p.push("x", vec![0.0, 1.0]);
        p.push("energy", vec![0.0]);
    }
}
