//! The two observables of Martin & Moyce (1952) for a column of width a and height n^2 a,
//! n^2 = 2, collapsing onto a dry floor (docs/validation.md "Dam break: surge front and residual
//! column"), and how a run of the CPU backend is measured against them. Shared by
//! `tests/physics.rs` and `examples/dam_break.rs`.

use wavesph::backend::cpu::CpuBackend;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;

/// Martin & Moyce's Fig. 3, n^2 = 2, a = 2.25 in: the surge front Z = z / a (from the wall
/// behind the column) at T = t sqrt(2 g / a), for T <= 3.
pub const FRONT: [(f64, f64); 4] = [
    (0.832, 1.217),
    (1.219, 1.474),
    (1.997, 2.292),
    (2.547, 2.995),
];

/// Martin & Moyce's Table 6, n^2 = 2, a = 2.25 in: the residual height of the column at the
/// back wall, H = eta / (n^2 a), at tau = t sqrt(g / a), for tau <= 2.7.
pub const COLUMN: [(f64, f64); 12] = [
    (0.56, 0.94),
    (0.77, 0.89),
    (0.93, 0.83),
    (1.08, 0.78),
    (1.28, 0.72),
    (1.46, 0.67),
    (1.66, 0.61),
    (1.84, 0.56),
    (2.00, 0.50),
    (2.21, 0.44),
    (2.45, 0.39),
    (2.70, 0.33),
];

/// The run's value of each observable at the experiment's times, beside the experiment's.
#[derive(Debug, Clone, Default)]
pub struct Comparison {
    /// (T, Z of the run, Z of the experiment).
    pub front: Vec<(f64, f64, f64)>,
    /// (tau, H of the run, H of the experiment).
    pub column: Vec<(f64, f64, f64)>,
}

/// The mean of |run / experiment - 1| over a series.
pub fn mean_error(series: &[(f64, f64, f64)]) -> f64 {
    series
        .iter()
        .map(|(_, s, e)| (s / e - 1.0).abs())
        .sum::<f64>()
        / series.len() as f64
}

impl Comparison {
    /// The mean relative error of the front.
    pub fn front_error(&self) -> f64 {
        mean_error(&self.front)
    }

    /// The mean relative error of the column height.
    pub fn column_error(&self) -> f64 {
        mean_error(&self.column)
    }
}

/// Runs a dam-break scene (its first fluid block the column, its back wall at x = 0, the floor
/// at y = 0) on the CPU backend through both series. The front is the leading particle's centre
/// plus half a spacing; the column's height the highest particle centre within one support of
/// the back wall plus half a spacing.
pub fn compare(scene: Scene) -> Comparison {
    let dp = scene.particles.spacing as f64;
    let h = scene.support_radius() as f64;
    let block = &scene.fluid[0];
    let a = (block.max[0] - block.min[0]) as f64;
    let height = (block.max[1] - block.min[1]) as f64;
    let g = (scene.solver.gravity[1] as f64).abs();
    let mut samples: Vec<(f64, bool, f64, f64)> = FRONT
        .iter()
        .map(|&(t, z)| (t / (2.0 * g / a).sqrt(), true, t, z))
        .chain(
            COLUMN
                .iter()
                .map(|&(tau, hh)| (tau / (g / a).sqrt(), false, tau, hh)),
        )
        .collect();
    samples.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut sim = Simulation::new(CpuBackend, scene).unwrap();
    let mut out = Comparison::default();
    for (t, is_front, t_star, expected) in samples {
        while sim.time() < t {
            sim.step().unwrap();
        }
        let f = sim.fluid().unwrap();
        if is_front {
            let front = f.position.iter().map(|x| x.x).fold(f32::MIN, f32::max) as f64;
            out.front.push((t_star, (front + 0.5 * dp) / a, expected));
        } else {
            let top = f
                .position
                .iter()
                .filter(|x| (x.x as f64) < h)
                .map(|x| x.y)
                .fold(f32::MIN, f32::max) as f64;
            out.column
                .push((t_star, (top + 0.5 * dp) / height, expected));
        }
    }
    out
}
