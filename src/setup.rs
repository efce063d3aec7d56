//! From a validated scene to the initial state: particle mass, the equation of state, fluid
//! blocks on a lattice, boundary particles on every surface (Akinci et al. 2012), kinematic
//! bodies and inflow emitters.

use crate::params::SimParams;
use crate::particles::{BoundaryParticles, FluidParticles};
use crate::scene::{Boundary, DensityModel, Scene, Wall};
use crate::sph::{eos, grid, kernel};
use glam::{Vec3, Vec3A};
use std::path::Path;

/// Fluid particles per axis in `[min, max)` on a lattice of spacing `dp`.
fn lattice_counts(min: [f32; 3], max: [f32; 3], dp: f32) -> [usize; 3] {
    let n = |k: usize| ((max[k] - min[k]) / dp + 1e-3).floor().max(0.0) as usize;
    [n(0), n(1), n(2)]
}

/// An upper bound on the fluid particles the scene's blocks hold at t = 0 (before particles
/// inside solids are removed); cheap, so validation can check memory before sampling.
pub fn initial_fluid_count(scene: &Scene) -> usize {
    scene
        .fluid
        .iter()
        .map(|b| {
            lattice_counts(b.min, b.max, scene.particles.spacing)
                .iter()
                .fold(1usize, |n, &k| n.saturating_mul(k))
        })
        .fold(0, usize::saturating_add)
}

/// The particle capacity of a run: `solver.max_particles`, or the initial count plus
/// everything the emitters may add.
pub fn capacity(scene: &Scene, initial: usize) -> usize {
    if scene.solver.max_particles > 0 {
        scene.solver.max_particles
    } else {
        scene
            .emitter
            .iter()
            .map(|e| e.max_count)
            .fold(initial, usize::saturating_add)
    }
}

/// A terrain height field y = f(x, z).
pub enum HeightField {
    /// An evalexpr expression in x and z.
    Expression(evalexpr::Node),
    /// A greyscale image mapped onto `[min, max]`, bilinearly interpolated.
    Image {
        /// Heights, row-major, rows along z.
        heights: Vec<f32>,
        /// Image width and height in pixels.
        size: [usize; 2],
        /// Lower (x, z) corner.
        min: [f32; 2],
        /// Upper (x, z) corner.
        max: [f32; 2],
    },
}

impl HeightField {
    /// Compiles an expression and checks that it evaluates to a finite number over the
    /// rectangle.
    pub fn from_expression(expr: &str, min: [f32; 2], max: [f32; 2]) -> Result<Self, String> {
        let node = evalexpr::build_operator_tree::<evalexpr::DefaultNumericTypes>(expr)
            .map_err(|e| format!("cannot parse `{expr}`: {e}"))?;
        let field = HeightField::Expression(node);
        for (u, v) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)] {
            let x = min[0] + u * (max[0] - min[0]);
            let z = min[1] + v * (max[1] - min[1]);
            let y = field.try_height(x, z)?;
            if !y.is_finite() {
                return Err(format!("`{expr}` is {y} at x = {x}, z = {z}"));
            }
        }
        Ok(field)
    }

    /// Reads a greyscale PNG (any bit depth; colour is converted to luma).
    pub fn from_image(
        path: &Path,
        range: [f32; 2],
        min: [f32; 2],
        max: [f32; 2],
    ) -> Result<Self, String> {
        let img = image::open(path)
            .map_err(|e| format!("cannot read terrain image {}: {e}", path.display()))?
            .into_luma16();
        let (w, h) = img.dimensions();
        if w < 2 || h < 2 {
            return Err(format!(
                "terrain image {} is {w}x{h}: it needs at least 2x2 pixels",
                path.display()
            ));
        }
        let heights = img
            .pixels()
            .map(|p| range[0] + (range[1] - range[0]) * p.0[0] as f32 / 65535.0)
            .collect();
        Ok(HeightField::Image {
            heights,
            size: [w as usize, h as usize],
            min,
            max,
        })
    }

    fn try_height(&self, x: f32, z: f32) -> Result<f32, String> {
        match self {
            HeightField::Expression(node) => {
                use evalexpr::ContextWithMutableVariables;
                let mut ctx = evalexpr::HashMapContext::<evalexpr::DefaultNumericTypes>::new();
                ctx.set_value("x".into(), evalexpr::Value::Float(x as f64))
                    .map_err(|e| e.to_string())?;
                ctx.set_value("z".into(), evalexpr::Value::Float(z as f64))
                    .map_err(|e| e.to_string())?;
                node.eval_number_with_context(&ctx)
                    .map(|y| y as f32)
                    .map_err(|e| format!("cannot evaluate at x = {x}, z = {z}: {e}"))
            }
            HeightField::Image {
                heights,
                size,
                min,
                max,
            } => {
                let u = ((x - min[0]) / (max[0] - min[0])).clamp(0.0, 1.0) * (size[0] - 1) as f32;
                let v = ((z - min[1]) / (max[1] - min[1])).clamp(0.0, 1.0) * (size[1] - 1) as f32;
                let (i, j) = ((u as usize).min(size[0] - 2), (v as usize).min(size[1] - 2));
                let (fu, fv) = (u - i as f32, v - j as f32);
                let at = |i: usize, j: usize| heights[i + size[0] * j];
                Ok((1.0 - fv) * ((1.0 - fu) * at(i, j) + fu * at(i + 1, j))
                    + fv * ((1.0 - fu) * at(i, j + 1) + fu * at(i + 1, j + 1)))
            }
        }
    }

    /// The height at (x, z); expressions were checked when built, so failures read as NaN
    /// and are caught by the sampler.
    pub fn height(&self, x: f32, z: f32) -> f32 {
        self.try_height(x, z).unwrap_or(f32::NAN)
    }
}

/// How a kinematic body moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// x(t) = centre + velocity t.
    Linear {
        /// Centre at t = 0.
        center: Vec3,
        /// Velocity.
        velocity: Vec3,
    },
    /// Piecewise-linear through keyframes (t, x), held at the ends.
    Path(Vec<(f32, Vec3)>),
}

impl Motion {
    /// Centre and velocity at time t.
    pub fn pose(&self, t: f64) -> (Vec3, Vec3) {
        match self {
            Motion::Linear { center, velocity } => (*center + *velocity * t as f32, *velocity),
            Motion::Path(keys) => {
                let t = t as f32;
                if t <= keys[0].0 {
                    return (keys[0].1, Vec3::ZERO);
                }
                for w in keys.windows(2) {
                    let ((t0, x0), (t1, x1)) = (w[0], w[1]);
                    if t < t1 {
                        let u = (x1 - x0) / (t1 - t0);
                        return (x0 + u * (t - t0), u);
                    }
                }
                (keys[keys.len() - 1].1, Vec3::ZERO)
            }
        }
    }

    /// The largest speed along the motion.
    pub fn max_speed(&self) -> f32 {
        match self {
            Motion::Linear { velocity, .. } => velocity.length(),
            Motion::Path(keys) => keys
                .windows(2)
                .map(|w| (w[1].1 - w[0].1).length() / (w[1].0 - w[0].0))
                .fold(0.0, f32::max),
        }
    }
}

/// A rectangular inflow and how far it has got.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EmitterState {
    /// Distance the inflow has travelled since its last layer (m).
    pub travelled: f32,
    /// Particles emitted so far.
    pub emitted: usize,
}

/// The initial state and constants of a run.
pub struct Setup {
    /// Stage parameters.
    pub params: SimParams,
    /// Fluid particles at t = 0.
    pub fluid: FluidParticles,
    /// Boundary particles at t = 0.
    pub boundary: BoundaryParticles,
    /// Motions of the moving bodies (body k + 1 of the boundary particles).
    pub bodies: Vec<Motion>,
    /// Particle capacity.
    pub capacity: usize,
    /// A particle faster than this means the run exploded (m/s).
    pub speed_limit: f32,
}

/// The particle mass that makes a lattice of spacing `dp` sit exactly at rest density:
/// m = rho_0 / sum_j W(x_i - x_j, h) over the lattice.
pub fn lattice_mass(rest_density: f32, dp: f32, h: f32) -> f32 {
    let reach = (h / dp).ceil() as i32;
    let mut sum = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            for k in -reach..=reach {
                sum += kernel::w(Vec3::new(i as f32, j as f32, k as f32).length() * dp, h);
            }
        }
    }
    rest_density / sum
}

/// Builds the initial state of a validated scene.
pub fn build(scene: &Scene) -> anyhow::Result<Setup> {
    let dp = scene.particles.spacing;
    let h = scene.support_radius();
    let rho0 = scene.particles.rest_density;
    let g = Vec3::from(scene.solver.gravity);

    let mut boundary = BoundaryParticles::default();
    let mut bodies = Vec::new();
    let mut solids: Vec<Solid> = Vec::new();
    for (i, b) in scene.boundary.iter().enumerate() {
        let whole = |points: Vec<Vec3>| {
            let no_slip = vec![b.wall() == Wall::NoSlip; points.len()];
            (points, no_slip)
        };
        let (points, no_slip) = match b {
            Boundary::Box {
                min,
                max,
                open_top,
                wall,
                faces,
            } => {
                let behind = Vec3::splat(0.5 * dp);
                let (lo, hi) = (Vec3::from(*min) - behind, Vec3::from(*max) + behind);
                let faces = faces.in_order().map(|f| f.unwrap_or(*wall) == Wall::NoSlip);
                sample_box(lo, hi, dp, *open_top)
                    .into_iter()
                    .map(|(x, on)| (x, (0..6).any(|f| on & (1 << f) != 0 && faces[f])))
                    .unzip()
            }
            Boundary::Plane {
                point,
                normal,
                size,
                ..
            } => {
                let n = Vec3::from(*normal).normalize();
                whole(sample_rectangle(
                    Vec3::from(*point) - 0.5 * dp * n,
                    n,
                    *size,
                    dp,
                ))
            }
            Boundary::Sphere { center, radius, .. } => {
                solids.push(Solid::Sphere((*center).into(), *radius));
                whole(sample_sphere((*center).into(), *radius - 0.5 * dp, dp))
            }
            Boundary::Terrain {
                min,
                max,
                height,
                image,
                height_range,
                ..
            } => {
                let field = match (height, image) {
                    (Some(e), _) => HeightField::from_expression(e, *min, *max),
                    (None, Some(path)) => HeightField::from_image(
                        &scene.base_dir.join(path),
                        height_range.unwrap_or([0.0, 1.0]),
                        *min,
                        *max,
                    ),
                    (None, None) => Err("no height".into()),
                }
                .map_err(|e| anyhow::anyhow!("boundary[{i}]: {e}"))?;
                let pts = sample_terrain(&field, *min, *max, dp);
                if let Some(bad) = pts.iter().find(|p| !p.is_finite()) {
                    anyhow::bail!(
                        "boundary[{i}]: the terrain height is not finite near x = {}, z = {}",
                        bad.x,
                        bad.z
                    );
                }
                solids.push(Solid::Terrain(field));
                whole(pts)
            }
            Boundary::MovingSphere {
                center,
                radius,
                velocity,
                path,
                ..
            } => {
                let motion = match (center, velocity, path) {
                    (Some(c), Some(u), _) => Motion::Linear {
                        center: (*c).into(),
                        velocity: (*u).into(),
                    },
                    (_, _, Some(p)) => Motion::Path(
                        p.iter()
                            .map(|k| (k[0], Vec3::new(k[1], k[2], k[3])))
                            .collect(),
                    ),
                    _ => anyhow::bail!(
                        "boundary[{i}]: a moving sphere needs center and velocity, or a path"
                    ),
                };
                let (c, u) = motion.pose(0.0);
                solids.push(Solid::Sphere(c, *radius));
                bodies.push(motion);
                let local = sample_sphere(Vec3::ZERO, *radius - 0.5 * dp, dp);
                let body = bodies.len() as u32;
                boundary.local.extend_from_slice(&local);
                boundary
                    .no_slip
                    .extend(std::iter::repeat_n(b.wall() == Wall::NoSlip, local.len()));
                boundary
                    .velocity
                    .extend(std::iter::repeat_n(u, local.len()));
                boundary.body.extend(std::iter::repeat_n(body, local.len()));
                boundary.position.extend(local.iter().map(|&l| c + l));
                continue;
            }
        };
        boundary.no_slip.extend(no_slip);
        boundary
            .velocity
            .extend(std::iter::repeat_n(Vec3::ZERO, points.len()));
        boundary.body.extend(std::iter::repeat_n(0, points.len()));
        boundary
            .local
            .extend(std::iter::repeat_n(Vec3::ZERO, points.len()));
        boundary.position.extend(points);
    }

    let mut position = Vec::new();
    let mut velocity = Vec::new();
    for b in &scene.fluid {
        let n = lattice_counts(b.min, b.max, dp);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let p =
                        Vec3::from(b.min) + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * dp;
                    if !solids.iter().any(|s| s.contains(p, 0.5 * dp)) {
                        position.push(p);
                        velocity.push(Vec3::from(b.velocity));
                    }
                }
            }
        }
    }
    let fluid = FluidParticles::at_rest(position, velocity, rho0);
    let capacity = capacity(scene, fluid.len());
    if capacity < fluid.len() {
        anyhow::bail!(
            "solver.max_particles: {capacity} is below the {} particles of the fluid blocks",
            fluid.len()
        );
    }

    let domain_min = Vec3::from(scene.domain.min);
    let domain_max = Vec3::from(scene.domain.max);
    let spec = grid::GridSpec::covering(domain_min, domain_max, h);
    boundary.psi = boundary_psi(&spec, &boundary, dp, h, rho0);

    let expected_speed = expected_speed(scene, &fluid, &bodies);
    let c0 = if scene.solver.sound_speed > 0.0 {
        scene.solver.sound_speed
    } else {
        10.0 * expected_speed.max(0.1)
    };
    let gamma = scene.solver.gamma;
    let params = SimParams {
        grid_origin: [domain_min.x, domain_min.y, domain_min.z, 0.0],
        grid_dims: [
            spec.dims[0],
            spec.dims[1],
            spec.dims[2],
            spec.cell_count() as u32,
        ],
        gravity: [g.x, g.y, g.z, 0.0],
        domain_min: [domain_min.x, domain_min.y, domain_min.z, 0.0],
        domain_max: [domain_max.x, domain_max.y, domain_max.z, 0.0],
        h,
        mass: lattice_mass(rho0, dp, h),
        rest_density: rho0,
        stiffness: eos::stiffness(rho0, c0, gamma),
        gamma,
        sound_speed: c0,
        viscosity: scene.solver.viscosity,
        boundary_viscosity: scene.solver.boundary_viscosity,
        n_fluid: fluid.len() as u32,
        n_boundary: boundary.len() as u32,
        pad: [0; 2],
        kinematic_viscosity: scene.solver.kinematic_viscosity,
        density_diffusion: scene.solver.density_diffusion * 0.5 * h * c0,
        continuity: (scene.solver.density == DensityModel::Continuity) as u32,
        pad2: 0,
    };
    let speed_limit = if scene.solver.max_speed > 0.0 {
        scene.solver.max_speed
    } else {
        c0
    };
    Ok(Setup {
        params,
        capacity,
        fluid,
        boundary,
        bodies,
        speed_limit,
    })
}

/// The speed the flow can reach: free fall from the highest fluid to the lowest point of the
/// domain along gravity, or the fastest inflow, initial velocity or body.
fn expected_speed(scene: &Scene, fluid: &FluidParticles, bodies: &[Motion]) -> f32 {
    let g = Vec3::from(scene.solver.gravity);
    let up = -g.normalize_or_zero();
    let lo = (0..8)
        .map(|c| {
            let corner = Vec3::new(
                if c & 1 == 0 {
                    scene.domain.min[0]
                } else {
                    scene.domain.max[0]
                },
                if c & 2 == 0 {
                    scene.domain.min[1]
                } else {
                    scene.domain.max[1]
                },
                if c & 4 == 0 {
                    scene.domain.min[2]
                } else {
                    scene.domain.max[2]
                },
            );
            corner.dot(up)
        })
        .fold(f32::INFINITY, f32::min);
    let top = fluid
        .position
        .iter()
        .copied()
        .chain(scene.emitter.iter().map(|e| Vec3::from(e.center)))
        .map(|p| p.dot(up))
        .fold(lo, f32::max);
    let fall = (2.0 * g.length() * (top - lo)).sqrt();
    let inflow = scene
        .emitter
        .iter()
        .map(|e| Vec3::from(e.velocity).length())
        .fold(0.0, f32::max);
    let initial = fluid.max_speed();
    let body = bodies.iter().map(Motion::max_speed).fold(0.0, f32::max);
    fall.max(inflow).max(initial).max(body)
}

/// Psi_b = gamma rho_0 / sum_k W(x_b - x_k, h) over the particles of the same body (Akinci
/// et al. 2012, Eq. 4-5), so that a rigid body keeps its values as it moves. Akinci's plain
/// Psi (gamma = 1) makes a flat single-layer wall at the particle spacing weigh as much as a
/// half space, but with a compact kernel one fluid layer is all that is missing, so fluid
/// resting on the wall would start 2-3% overdense. gamma = [`wall_gamma`] scales a flat wall to
/// exactly one missing lattice layer, and the fluid at a wall starts at rest density.
fn boundary_psi(
    spec: &grid::GridSpec,
    b: &BoundaryParticles,
    dp: f32,
    h: f32,
    rho0: f32,
) -> Vec<f32> {
    use rayon::prelude::*;
    let gamma = wall_gamma(dp, h);
    let pos: Vec<Vec3A> = b.position.iter().map(|&p| p.into()).collect();
    let index = grid::counting_sort(spec, &pos);
    let sorted: Vec<Vec3A> = index.order.iter().map(|&i| pos[i as usize]).collect();
    (0..b.len())
        .into_par_iter()
        .map(|i| {
            let mut sum = 0.0;
            grid::for_each_neighbour(spec, &index, &sorted, pos[i], h, |j, _, r| {
                if b.body[index.order[j] as usize] == b.body[i] {
                    sum += kernel::w(r, h);
                }
            });
            gamma * rho0 / sum
        })
        .collect()
}

/// The ratio of the kernel sums over a square lattice plane and over a cubic lattice, both of
/// spacing `dp`: with it, a flat wall's Psi_b equals the lattice particle mass.
pub fn wall_gamma(dp: f32, h: f32) -> f32 {
    let reach = (h / dp).ceil() as i32;
    let (mut plane, mut space) = (0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            plane += kernel::w(Vec3::new(i as f32, j as f32, 0.0).length() * dp, h);
            for k in -reach..=reach {
                space += kernel::w(Vec3::new(i as f32, j as f32, k as f32).length() * dp, h);
            }
        }
    }
    plane / space
}

/// Solids that fluid blocks must not fill.
enum Solid {
    Sphere(Vec3, f32),
    Terrain(HeightField),
}

impl Solid {
    fn contains(&self, p: Vec3, margin: f32) -> bool {
        match self {
            Solid::Sphere(c, r) => (p - *c).length() < r + margin,
            Solid::Terrain(f) => p.y < f.height(p.x, p.z) + margin,
        }
    }
}

/// Points on the surface of the box `[min, max]` at spacing about `dp`, the top face (largest
/// y) left out when `open_top`; each with the faces it lies on as bits 0 to 5: x_min, x_max,
/// y_min, y_max, z_min, z_max (several on edges and corners; an open top is no face).
pub fn sample_box(min: Vec3, max: Vec3, dp: f32, open_top: bool) -> Vec<(Vec3, u8)> {
    let n = ((max - min) / dp).round().max(Vec3::ONE);
    let (nx, ny, nz) = (n.x as i32, n.y as i32, n.z as i32);
    let step = (max - min) / n;
    let mut out = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let faces = [
                    i == 0,
                    i == nx,
                    j == 0,
                    j == ny && !open_top,
                    k == 0,
                    k == nz,
                ]
                .iter()
                .enumerate()
                .fold(0u8, |bits, (f, &on)| bits | ((on as u8) << f));
                if faces != 0 {
                    out.push((min + Vec3::new(i as f32, j as f32, k as f32) * step, faces));
                }
            }
        }
    }
    out
}

/// Points on a rectangle of `size` centred at `point` with normal `normal`.
pub fn sample_rectangle(point: Vec3, normal: Vec3, size: [f32; 2], dp: f32) -> Vec<Vec3> {
    let (u, w) = normal.any_orthonormal_pair();
    let nu = (size[0] / dp).round().max(1.0) as i32;
    let nw = (size[1] / dp).round().max(1.0) as i32;
    let mut out = Vec::new();
    for j in 0..=nw {
        for i in 0..=nu {
            let a = (i as f32 / nu as f32 - 0.5) * size[0];
            let b = (j as f32 / nw as f32 - 0.5) * size[1];
            out.push(point + u * a + w * b);
        }
    }
    out
}

/// Points on a sphere of radius `r` about `c` at spacing about `dp` (a Fibonacci lattice).
pub fn sample_sphere(c: Vec3, r: f32, dp: f32) -> Vec<Vec3> {
    let n = ((4.0 * std::f32::consts::PI * r * r) / (dp * dp))
        .ceil()
        .max(12.0) as usize;
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let ring = (1.0 - y * y).sqrt();
            let phi = golden * i as f32;
            c + r * Vec3::new(ring * phi.cos(), y, ring * phi.sin())
        })
        .collect()
}

/// Points on a height field over `[min, max]` at spacing `dp`, with each column filled down to
/// one spacing below its lowest neighbour, so that steep slopes have no holes and the surface
/// is at least two layers thick (fast flows leak through a single layer of Akinci particles).
pub fn sample_terrain(field: &HeightField, min: [f32; 2], max: [f32; 2], dp: f32) -> Vec<Vec3> {
    let nx = ((max[0] - min[0]) / dp).round().max(1.0) as usize;
    let nz = ((max[1] - min[1]) / dp).round().max(1.0) as usize;
    let sx = (max[0] - min[0]) / nx as f32;
    let sz = (max[1] - min[1]) / nz as f32;
    let y: Vec<f32> = (0..=nz)
        .flat_map(|k| (0..=nx).map(move |i| (i, k)))
        .map(|(i, k)| field.height(min[0] + i as f32 * sx, min[1] + k as f32 * sz))
        .collect();
    let at = |i: usize, k: usize| y[i + (nx + 1) * k];
    let mut out = Vec::new();
    for k in 0..=nz {
        for i in 0..=nx {
            let top = at(i, k);
            let mut low = top;
            if i > 0 {
                low = low.min(at(i - 1, k));
            }
            if i < nx {
                low = low.min(at(i + 1, k));
            }
            if k > 0 {
                low = low.min(at(i, k - 1));
            }
            if k < nz {
                low = low.min(at(i, k + 1));
            }
            let (x, z) = (min[0] + i as f32 * sx, min[1] + k as f32 * sz);
            out.push(Vec3::new(x, top - 0.5 * dp, z));
            let mut yy = top - 1.5 * dp;
            while yy > low - dp {
                out.push(Vec3::new(x, yy, z));
                yy -= dp;
            }
        }
    }
    out
}

impl EmitterState {
    /// A new, idle emitter.
    pub fn new() -> Self {
        Self {
            travelled: 0.0,
            emitted: 0,
        }
    }

    /// Advances the inflow over `[t, t + dt)`; returns the layers that crossed the inflow
    /// rectangle in that time, at most `room` particles.
    pub fn emit(
        &mut self,
        e: &crate::scene::Emitter,
        t: f64,
        dt: f32,
        dp: f32,
        rest_density: f32,
        room: usize,
    ) -> FluidParticles {
        let mut out = FluidParticles::default();
        let active = t >= e.start as f64 && e.stop.is_none_or(|s| t < s as f64);
        if !active || self.emitted >= e.max_count {
            return out;
        }
        let v = Vec3::from(e.velocity);
        let dir = v.normalize();
        let (u, w) = dir.any_orthonormal_pair();
        let nu = (e.size[0] / dp).floor().max(1.0) as i32;
        let nw = (e.size[1] / dp).floor().max(1.0) as i32;
        self.travelled += v.length() * dt;
        let mut position = Vec::new();
        while self.travelled >= dp {
            self.travelled -= dp;
            let ahead = self.travelled;
            for j in 0..nw {
                for i in 0..nu {
                    if self.emitted + position.len() >= e.max_count || position.len() >= room {
                        break;
                    }
                    let a = (i as f32 + 0.5 - nu as f32 * 0.5) * dp;
                    let b = (j as f32 + 0.5 - nw as f32 * 0.5) * dp;
                    position.push(Vec3::from(e.center) + u * a + w * b + dir * ahead);
                }
            }
        }
        self.emitted += position.len();
        let n = position.len();
        out.extend(&FluidParticles::at_rest(position, vec![v; n], rest_density));
        out
    }
}

impl Default for EmitterState {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fluid on a lattice resting against a flat wall one spacing away sits at rest density
    /// (within 0.5%), and the wall's Psi_b equals the fluid particle mass.
    #[test]
    fn fluid_resting_on_a_flat_wall_is_at_rest_density() {
        let dp = 0.02;
        let h = 2.0 * dp;
        let wall = sample_rectangle(Vec3::ZERO, Vec3::Y, [0.6, 0.6], dp);
        let b = BoundaryParticles {
            no_slip: vec![true; wall.len()],
            velocity: vec![Vec3::ZERO; wall.len()],
            body: vec![0; wall.len()],
            local: vec![Vec3::ZERO; wall.len()],
            psi: vec![],
            position: wall,
        };
        let spec = grid::GridSpec::covering(Vec3::splat(-0.4), Vec3::splat(0.4), h);
        let psi = boundary_psi(&spec, &b, dp, h, 1000.0);
        let m = lattice_mass(1000.0, dp, h);
        let centre = b
            .position
            .iter()
            .zip(&psi)
            .find(|(p, _)| p.length() < 1e-4)
            .unwrap()
            .1;
        assert!((centre / m - 1.0).abs() < 1e-3, "Psi {centre} vs m {m}");
        let x = Vec3::new(0.0, dp, 0.0);
        let wall_part: f32 = b
            .position
            .iter()
            .zip(&psi)
            .map(|(p, s)| s * kernel::w((x - *p).length(), h))
            .sum();
        let mut fluid_part = 0.0;
        for i in -3..=3 {
            for j in 1..=4 {
                for k in -3..=3 {
                    fluid_part += m * kernel::w(
                        (x - Vec3::new(i as f32, j as f32, k as f32) * dp).length(),
                        h,
                    );
                }
            }
        }
        let rho = wall_part + fluid_part;
        assert!(
            (rho / 1000.0 - 1.0).abs() < 5e-3,
            "density at the wall {rho}"
        );
    }

    /// The lattice mass puts a resting lattice exactly at rest density.
    #[test]
    fn lattice_mass_gives_rest_density() {
        let (dp, h) = (0.01, 0.02);
        let m = lattice_mass(1000.0, dp, h);
        let mut rho = 0.0;
        for i in -3..=3 {
            for j in -3..=3 {
                for k in -3..=3 {
                    rho += m * kernel::w(Vec3::new(i as f32, j as f32, k as f32).length() * dp, h);
                }
            }
        }
        assert!((rho - 1000.0).abs() < 1e-2, "{rho}");
        assert!(
            (m / (1000.0 * dp * dp * dp) - 1.0).abs() < 0.05,
            "m = {m} vs rho dp^3"
        );
    }

    /// An emitter adds one layer each time the inflow has moved one spacing, and stops at its
    /// count.
    #[test]
    fn emitter_adds_layers_at_the_inflow_rate_up_to_its_count() {
        let e = crate::scene::Emitter {
            center: [0.0, 0.0, 0.0],
            velocity: [1.0, 0.0, 0.0],
            size: [0.1, 0.1],
            start: 0.0,
            stop: None,
            max_count: 250,
        };
        let mut s = EmitterState::new();
        let first = s.emit(&e, 0.0, 0.0101, 0.01, 1000.0, usize::MAX);
        assert_eq!(first.len(), 100, "one 10x10 layer");
        let second = s.emit(&e, 0.01, 0.03, 0.01, 1000.0, usize::MAX);
        assert_eq!(second.len(), 150, "capped at max_count");
        assert!(s.emit(&e, 0.04, 1.0, 0.01, 1000.0, usize::MAX).is_empty());
    }

    /// A box's boundary particles take the condition of their face; those on an edge between
    /// a no-slip and a free-slip face are no-slip, and an open top is no face (the free-slip
    /// side walls' top rim stays free-slip); other boundaries take their own `wall`.
    #[test]
    fn box_faces_give_their_particles_their_wall_condition() {
        let text = r#"
            [domain]
            min = [0.0, 0.0, 0.0]
            max = [0.2, 0.2, 0.1]
            [particles]
            spacing = 0.02
            [[fluid]]
            min = [0.0, 0.0, 0.0]
            max = [0.1, 0.1, 0.1]
            [[boundary]]
            type = "box"
            min = [0.0, 0.0, 0.0]
            max = [0.2, 0.2, 0.1]
            faces = { z_min = "free-slip", z_max = "free-slip" }
            [[boundary]]
            type = "sphere"
            center = [0.15, 0.15, 0.05]
            radius = 0.03
            wall = "free-slip"
        "#;
        let scene = Scene::parse(text, "t.toml").unwrap();
        scene.validate("t.toml").unwrap();
        let b = build(&scene).unwrap().boundary;
        assert_eq!(b.no_slip.len(), b.len());
        let (dp, eps) = (0.02, 1e-4);
        let on = |v: f32, plane: f32| (v - plane).abs() < eps;
        let (mut floor, mut side, mut edge, mut ball) = (0, 0, 0, 0);
        for (x, &no_slip) in b.position.iter().zip(&b.no_slip) {
            let on_floor = on(x.y, -0.5 * dp);
            let on_side = on(x.z, -0.5 * dp) || on(x.z, 0.1 + 0.5 * dp);
            let on_end = on(x.x, -0.5 * dp) || on(x.x, 0.2 + 0.5 * dp);
            let in_ball = (*x - Vec3::new(0.15, 0.15, 0.05)).length() < 0.03;
            if in_ball {
                assert!(!no_slip, "the free-slip sphere at {x}");
                ball += 1;
            } else if on_side && !on_floor && !on_end {
                assert!(!no_slip, "a free-slip side wall particle at {x}");
                side += 1;
            } else if on_side {
                assert!(no_slip, "an edge with a no-slip face at {x}");
                edge += 1;
            } else {
                assert!(no_slip, "a no-slip face at {x}");
                floor += on_floor as usize;
            }
        }
        assert!(floor > 0 && side > 0 && edge > 0 && ball > 0);
        let mut rim = b.position.iter().zip(&b.no_slip).filter(|(x, _)| {
            let on_end = on(x.x, -0.5 * dp) || on(x.x, 0.2 + 0.5 * dp);
            on(x.y, 0.2 + 0.5 * dp) && on(x.z, -0.5 * dp) && !on_end
        });
        assert!(
            rim.clone().count() > 0 && rim.all(|(_, &no_slip)| !no_slip),
            "the side walls' top rim is free-slip: the open top is no face"
        );
    }
}
