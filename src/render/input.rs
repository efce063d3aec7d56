//! What `wavesph render` draws of one frame, read from a run folder (`DIR/mesh/NNNNNN.ply`,
//! `DIR/particles/NNNNNN.ply`) or from a single PLY file, a mesh when it has faces.

use crate::io::frames::OutputDir;
use crate::io::ply;
use crate::mesh::Mesh;
use anyhow::{bail, Context};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Particles at most this many are compared with every other particle to find their spacing.
const SPACING_SAMPLE: usize = 256;

/// Particle positions and their wavelet energy.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub position: Vec<Vec3>,
    /// Wavelet turbulence energy (m^2/s^2), the `energy` property of a frame.
    pub energy: Vec<f32>,
}

impl Particles {
    /// The median distance from a particle to its nearest neighbour, over an evenly spaced
    /// sample: the lattice spacing of a run's particles, which the PLY frames do not store.
    /// `None` with fewer than two particles at distinct places.
    pub fn spacing(&self) -> Option<f32> {
        let p = &self.position;
        let stride = p.len().div_ceil(SPACING_SAMPLE).max(1);
        let mut nearest: Vec<f32> = (0..p.len())
            .step_by(stride)
            .filter_map(|i| {
                p.iter()
                    .enumerate()
                    .filter(|&(j, q)| j != i && *q != p[i])
                    .map(|(_, q)| q.distance_squared(p[i]))
                    .min_by(f32::total_cmp)
            })
            .collect();
        if nearest.is_empty() {
            return None;
        }
        let mid = nearest.len() / 2;
        Some(nearest.select_nth_unstable_by(mid, f32::total_cmp).1.sqrt())
    }
}

/// What of a frame is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum What {
    /// The mesh where the frame has one, else the particles.
    Auto,
    Mesh,
    Particles,
    Both,
}

/// One frame's mesh and particles, as far as drawn.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub mesh: Option<Mesh>,
    pub particles: Option<Particles>,
}

/// Where frames are read from.
#[derive(Clone, Debug)]
pub enum Source {
    /// The output folder of `wavesph run`.
    Run(OutputDir),
    /// One PLY file: particles, or a mesh when it has a `face` element.
    File(PathBuf),
}

impl Source {
    /// A run folder or a PLY file; fails when `path` is neither.
    pub fn open(path: &Path) -> anyhow::Result<Source> {
        let meta =
            std::fs::metadata(path).with_context(|| format!("cannot open {}", path.display()))?;
        if !meta.is_dir() {
            return Ok(Source::File(path.to_path_buf()));
        }
        let run = OutputDir::new(path, false);
        if run.frames()?.is_empty() {
            bail!(
                "{} is not a run folder with frames: it has no particles/NNNNNN.ply",
                path.display()
            );
        }
        Ok(Source::Run(run))
    }

    /// The frame numbers, ascending; a single file is frame 0.
    pub fn frames(&self) -> anyhow::Result<Vec<u64>> {
        match self {
            Source::Run(run) => run.frames(),
            Source::File(_) => Ok(vec![0]),
        }
    }

    /// Reads `what` of frame `frame`, failing where a part asked for is missing.
    pub fn load(&self, frame: u64, what: What) -> anyhow::Result<Frame> {
        let (mesh, particles) = match self {
            Source::Run(run) => {
                let (mesh, particles) = (run.mesh_ply(frame), run.ply(frame));
                (
                    mesh.is_file().then_some(mesh),
                    particles.is_file().then_some(particles),
                )
            }
            Source::File(path) => {
                if has_faces(path)? {
                    (Some(path.clone()), None)
                } else {
                    (None, Some(path.clone()))
                }
            }
        };
        let (want_mesh, want_particles) = match what {
            What::Auto => (mesh.is_some(), mesh.is_none()),
            What::Mesh => (true, false),
            What::Particles => (false, true),
            What::Both => (true, true),
        };
        let missing = |part: &str| match self {
            Source::Run(run) => anyhow::anyhow!(
                "frame {frame} of {} has no {part} (run it with --mesh for meshes)",
                run.root().display()
            ),
            Source::File(path) => anyhow::anyhow!("{} holds no {part}", path.display()),
        };
        Ok(Frame {
            mesh: match (want_mesh, mesh) {
                (false, _) => None,
                (true, None) => return Err(missing("mesh")),
                (true, Some(path)) => Some(ply::read_mesh(&path)?),
            },
            particles: match (want_particles, particles) {
                (false, _) => None,
                (true, None) => return Err(missing("particles")),
                (true, Some(path)) => Some(read_particles(&path)?),
            },
        })
    }
}

/// Whether the PLY header at `path` declares a `face` element.
fn has_faces(path: &Path) -> anyhow::Result<bool> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let end = bytes
        .windows(10)
        .position(|w| w == b"end_header")
        .with_context(|| format!("{} is not a PLY file: no `end_header`", path.display()))?;
    Ok(String::from_utf8_lossy(&bytes[..end])
        .lines()
        .any(|l| l.split_whitespace().take(2).eq(["element", "face"])))
}

/// The positions and energies of a particle PLY file.
fn read_particles(path: &Path) -> anyhow::Result<Particles> {
    let points = ply::read_points(path)?;
    let column = |name: &str| {
        points.column(name).with_context(|| {
            format!(
                "{} has no `{name}` property; rendering particles needs x, y, z and energy",
                path.display()
            )
        })
    };
    let (x, y, z, energy) = (column("x")?, column("y")?, column("z")?, column("energy")?);
    Ok(Particles {
        position: (0..points.len())
            .map(|i| Vec3::new(x[i], y[i], z[i]))
            .collect(),
        energy: energy.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spacing_of_a_lattice_is_its_step() {
        let position = (0..1000)
            .map(|i| 0.02 * Vec3::new((i % 10) as f32, (i / 10 % 10) as f32, (i / 100) as f32))
            .collect();
        let p = Particles {
            position,
            energy: vec![0.0; 1000],
        };
        assert!((p.spacing().unwrap() - 0.02).abs() < 1e-6);
        assert_eq!(Particles::default().spacing(), None);
    }
}
