//! Host copies of the particle state: what backends upload from and download to, what
//! checkpoints hold and what output writers read. Structure of arrays.

use crate::subparticles::SubParticles;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The fluid particles' fields, each once: `name: element => FluidField variant`. From this
/// list come the [`FluidParticles`] struct (its members in this order, which is the
/// checkpoints' byte order: postcard is positional), the [`FluidField`] enum, the accessors
/// [`FluidParticles::field`] and [`FluidParticles::field_mut`], and the per-field work
/// of [`FluidParticles::resize`] and [`FluidParticles::extend`]; the backends' create,
/// append, download and sort loop over [`FluidField::ALL`].
macro_rules! fluid_fields {
    ($($(#[$doc:meta])* $name:ident: $element:ident => $variant:ident,)+) => {
        /// Fluid particles (SPH particles, level 0 of the paper).
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct FluidParticles {
            $($(#[$doc])* pub $name: Vec<$element>,)+
            /// The vortex sub-particles of each particle (paper §3.4): empty when the scene
            /// has no `[subparticles]` table.
            pub subparticles: SubParticles,
        }

        /// One field of [`FluidParticles`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum FluidField {
            $($(#[$doc])* $variant,)+
        }

        impl FluidField {
            /// How many fields there are.
            pub const COUNT: usize = [$(stringify!($name)),+].len();

            /// Every field, in the order of the struct's members.
            pub const ALL: [FluidField; Self::COUNT] = [$(FluidField::$variant),+];

            /// The member's name.
            pub fn name(self) -> &'static str {
                match self {
                    $(FluidField::$variant => stringify!($name),)+
                }
            }

            /// What one particle's value is.
            pub fn kind(self) -> FieldKind {
                match self {
                    $(FluidField::$variant => <$element as Element>::KIND,)+
                }
            }
        }

        impl FluidParticles {
            /// The values of field `f`.
            pub fn field(&self, f: FluidField) -> FieldRef<'_> {
                match f {
                    $(FluidField::$variant => Element::field(&self.$name),)+
                }
            }

            /// The values of field `f`, to change or grow.
            pub fn field_mut(&mut self, f: FluidField) -> FieldMut<'_> {
                match f {
                    $(FluidField::$variant => Element::field_mut(&mut self.$name),)+
                }
            }

            /// Makes every field `n` long, new entries zero; the sub-particles stay as they are.
            pub fn resize(&mut self, n: usize) {
                $(self.$name.resize(n, Default::default());)+
            }

            /// Appends all of `other`.
            pub fn extend(&mut self, other: &FluidParticles) {
                $(self.$name.extend_from_slice(&other.$name);)+
                self.subparticles.extend(&other.subparticles);
            }
        }
    };
}

fluid_fields! {
    /// Positions (m).
    position: Vec3 => Position,
    /// Velocities (m/s).
    velocity: Vec3 => Velocity,
    /// Accelerations of the last force evaluation (m/s^2), needed by the leapfrog's first kick.
    acceleration: Vec3 => Acceleration,
    /// SPH densities (kg/m^3).
    density: f32 => Density,
    /// Pressures (Pa).
    pressure: f32 => Pressure,
    /// Wavelet energies e_i = 1/2 |u_hat_i|^2 at the scene's wavelet scale (Eq. 4, 6)
    /// (m^2/s^2); zero when the scene has no `[turbulence]` table.
    wavelet_energy: f32 => WaveletEnergy,
    /// The velocity d_i the synthesis model of the turbulence gives each particle beside its
    /// SPH velocity, which it drifts with (m/s; [`crate::turbulence::force`]); zero otherwise.
    synthesis_velocity: Vec3 => SynthesisVelocity,
}

/// What one particle's value of a [`FluidField`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// A 3-vector ([`Vec3`]), stored as a vec4 on the GPUs (WGSL's array stride of vec3 is 16).
    Vec3,
    /// One f32.
    Scalar,
}

impl FieldKind {
    /// Bytes per particle in a GPU buffer.
    pub const fn device_bytes(self) -> u64 {
        match self {
            FieldKind::Vec3 => 16,
            FieldKind::Scalar => 4,
        }
    }
}

/// The values of one field ([`FluidParticles::field`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FieldRef<'a> {
    /// A [`FieldKind::Vec3`] field.
    Vec3(&'a [Vec3]),
    /// A [`FieldKind::Scalar`] field.
    Scalar(&'a [f32]),
}

/// The values of one field, to change or grow ([`FluidParticles::field_mut`]).
#[derive(Debug, PartialEq)]
pub enum FieldMut<'a> {
    /// A [`FieldKind::Vec3`] field.
    Vec3(&'a mut Vec<Vec3>),
    /// A [`FieldKind::Scalar`] field.
    Scalar(&'a mut Vec<f32>),
}

impl FieldRef<'_> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        match self {
            FieldRef::Vec3(v) => v.len(),
            FieldRef::Scalar(v) => v.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as a GPU buffer holds them ([`FieldKind::device_bytes`] per particle):
    /// vec3s as vec4s with w = 0.
    pub fn device_bytes(&self) -> Vec<u8> {
        match self {
            FieldRef::Vec3(v) => {
                let vec4s: Vec<[f32; 4]> = v.iter().map(|x| [x.x, x.y, x.z, 0.0]).collect();
                bytemuck::cast_slice(&vec4s).to_vec()
            }
            FieldRef::Scalar(v) => bytemuck::cast_slice(v).to_vec(),
        }
    }
}

impl FieldMut<'_> {
    /// Appends the values of a GPU buffer's `bytes`, laid out as [`FieldRef::device_bytes`].
    pub fn extend_from_device_bytes(&mut self, bytes: &[u8]) {
        match self {
            FieldMut::Vec3(v) => v.extend(
                bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(bytes)
                    .iter()
                    .map(|x| Vec3::new(x[0], x[1], x[2])),
            ),
            FieldMut::Scalar(v) => v.extend(bytemuck::pod_collect_to_vec::<u8, f32>(bytes)),
        }
    }
}

/// The element types of the fields, with their [`FieldKind`].
trait Element: Sized {
    const KIND: FieldKind;
    fn field(v: &[Self]) -> FieldRef<'_>;
    fn field_mut(v: &mut Vec<Self>) -> FieldMut<'_>;
}

impl Element for Vec3 {
    const KIND: FieldKind = FieldKind::Vec3;
    fn field(v: &[Self]) -> FieldRef<'_> {
        FieldRef::Vec3(v)
    }
    fn field_mut(v: &mut Vec<Self>) -> FieldMut<'_> {
        FieldMut::Vec3(v)
    }
}

impl Element for f32 {
    const KIND: FieldKind = FieldKind::Scalar;
    fn field(v: &[Self]) -> FieldRef<'_> {
        FieldRef::Scalar(v)
    }
    fn field_mut(v: &mut Vec<Self>) -> FieldMut<'_> {
        FieldMut::Scalar(v)
    }
}

impl FluidParticles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Particles at `position` with `velocity`, at rest density, no force, no wavelet energy and
    /// no sub-particles yet.
    pub fn at_rest(position: Vec<Vec3>, velocity: Vec<Vec3>, rest_density: f32) -> Self {
        let n = position.len();
        let mut fluid = Self {
            position,
            velocity,
            ..Self::default()
        };
        fluid.resize(n);
        fluid.density.fill(rest_density);
        fluid
    }

    /// The same particles with the velocity they move with, u + d: the SPH velocity and the
    /// synthesised velocity of the turbulence beside it ([`crate::turbulence::force`]).
    pub fn moving(&self) -> FluidParticles {
        FluidParticles {
            velocity: self
                .velocity
                .iter()
                .zip(&self.synthesis_velocity)
                .map(|(&u, &d)| u + d)
                .collect(),
            ..self.clone()
        }
    }

    /// Total kinetic energy for particles of mass `m` (J).
    pub fn kinetic_energy(&self, m: f32) -> f64 {
        self.velocity
            .iter()
            .map(|v| 0.5 * m as f64 * v.length_squared() as f64)
            .sum()
    }

    /// Largest speed (m/s).
    pub fn max_speed(&self) -> f32 {
        self.velocity.iter().map(|v| v.length()).fold(0.0, f32::max)
    }
}

/// Boundary particles (Akinci et al. 2012): one layer sampling every solid surface.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundaryParticles {
    /// Positions (m).
    pub position: Vec<Vec3>,
    /// Velocities of the surface they sample (m/s).
    pub velocity: Vec<Vec3>,
    /// Psi_b = rho_0 V_b, with V_b = 1 / sum_k W(x_b - x_k) over the same body's particles
    /// (Akinci et al. 2012, Eq. 4-5) (kg).
    pub psi: Vec<f32>,
    /// The body each belongs to: 0 for static geometry, k >= 1 for moving body k - 1.
    pub body: Vec<u32>,
    /// Offset from the body's centre (m), for moving bodies.
    pub local: Vec<Vec3>,
    /// Whether the wall it samples is no-slip ([`crate::scene::Wall`]); free-slip otherwise.
    pub no_slip: Vec<bool>,
}

impl BoundaryParticles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two particles whose every field holds values of its own: field k's entries are
    /// 10 k + 1 and 10 k + 2 (in each component of a vec3).
    fn distinct() -> FluidParticles {
        let mut fluid = FluidParticles::default();
        for (k, f) in FluidField::ALL.into_iter().enumerate() {
            let value = |i: usize| (10 * k + i) as f32;
            match fluid.field_mut(f) {
                FieldMut::Vec3(v) => v.extend([1, 2].map(|i| Vec3::splat(value(i)))),
                FieldMut::Scalar(v) => v.extend([1, 2].map(value)),
            }
        }
        fluid
    }

    #[test]
    fn all_lists_every_member_once_and_field_mut_writes_what_field_reads() {
        let fluid = distinct();
        // A member ALL missed would still be empty (FluidParticles::default), and one listed
        // twice, or two variants reaching one member, would hold four values.
        let expected = FluidParticles {
            position: vec![Vec3::splat(1.0), Vec3::splat(2.0)],
            velocity: vec![Vec3::splat(11.0), Vec3::splat(12.0)],
            acceleration: vec![Vec3::splat(21.0), Vec3::splat(22.0)],
            density: vec![31.0, 32.0],
            pressure: vec![41.0, 42.0],
            wavelet_energy: vec![51.0, 52.0],
            synthesis_velocity: vec![Vec3::splat(61.0), Vec3::splat(62.0)],
            subparticles: SubParticles::default(),
        };
        assert_eq!(fluid, expected);
        assert_eq!(FluidField::COUNT, 7);
        for f in FluidField::ALL {
            assert_eq!(fluid.field(f).len(), 2, "{}", f.name());
        }
    }

    #[test]
    fn fields_round_trip_through_their_device_bytes() {
        let fluid = distinct();
        let mut back = FluidParticles::default();
        for f in FluidField::ALL {
            let bytes = fluid.field(f).device_bytes();
            assert_eq!(
                bytes.len() as u64,
                2 * f.kind().device_bytes(),
                "{}",
                f.name()
            );
            back.field_mut(f).extend_from_device_bytes(&bytes);
        }
        assert_eq!(back, fluid);
    }

    #[test]
    fn names_and_kinds_are_the_members() {
        let names = FluidField::ALL.map(FluidField::name);
        assert_eq!(
            names,
            [
                "position",
                "velocity",
                "acceleration",
                "density",
                "pressure",
                "wavelet_energy",
                "synthesis_velocity"
            ]
        );
        let fluid = distinct();
        for f in FluidField::ALL {
            let kind = match fluid.field(f) {
                FieldRef::Vec3(_) => FieldKind::Vec3,
                FieldRef::Scalar(_) => FieldKind::Scalar,
            };
            assert_eq!(f.kind(), kind, "{}", f.name());
        }
    }

    #[test]
    fn at_rest_and_extend_fill_every_field() {
        let a = FluidParticles::at_rest(vec![Vec3::X; 2], vec![Vec3::Y; 2], 1000.0);
        for f in FluidField::ALL {
            assert_eq!(a.field(f).len(), 2, "{}", f.name());
        }
        assert_eq!(a.density, [1000.0; 2]);
        assert_eq!(a.synthesis_velocity, [Vec3::ZERO; 2]);
        let mut b = distinct();
        b.extend(&a);
        for f in FluidField::ALL {
            assert_eq!(b.field(f).len(), 4, "{}", f.name());
        }
        assert_eq!(b.density[2..], a.density[..]);
    }
}
