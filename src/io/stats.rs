//! `DIR/stats.jsonl`: one JSON object per written frame, so that a run can be plotted (energy,
//! speed, time step) and profiled (milliseconds per stage) while it goes.

use crate::backend::Backend;
use crate::particles::FluidParticles;
use crate::sim::{Simulation, Stage, StageTimes};
use anyhow::Context;
use serde::ser::{Serialize, SerializeMap, Serializer};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Sums the stage times of the steps since the last frame.
#[derive(Debug, Clone, Default)]
pub struct StageClock {
    sum: [f64; Stage::ALL.len()],
    steps: u64,
}

impl StageClock {
    /// Adds one step's times.
    pub fn add(&mut self, t: &StageTimes) {
        self.add_steps(t, 1);
    }

    /// Adds `steps` steps of mean times `t` ([`crate::sim::Simulation::advance`]).
    pub fn add_steps(&mut self, t: &StageTimes, steps: u64) {
        for (s, x) in self.sum.iter_mut().zip(t.0) {
            *s += x * steps as f64;
        }
        self.steps += steps;
    }

    /// The mean per step since the last call (zeros if no step was taken), and restarts.
    pub fn take(&mut self) -> StageMs {
        let n = self.steps.max(1) as f64;
        let mean = self.sum.map(|s| s / n);
        *self = Self::default();
        StageMs(mean)
    }
}

/// Milliseconds per stage, written as `{"kick_drift": .., "bodies": .., ...}` in step order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageMs(pub [f64; Stage::ALL.len()]);

impl Serialize for StageMs {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(Stage::ALL.len()))?;
        for stage in Stage::ALL {
            m.serialize_entry(stage.name(), &self.0[stage as usize])?;
        }
        m.end()
    }
}

/// One line of `stats.jsonl`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FrameStats {
    /// Frame number (0 = the initial state).
    pub frame: u64,
    /// Steps taken.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// The time step the next step takes (s).
    pub dt: f32,
    /// Fluid particles.
    pub particles: usize,
    /// Fluid particles removed since t = 0, having left the domain.
    pub removed: u64,
    /// Kinetic energy of the fluid (J).
    pub kinetic_energy: f64,
    /// Largest fluid speed (m/s).
    pub max_speed: f32,
    /// Wall-clock seconds since this invocation of the run started.
    pub wall_s: f64,
    /// Mean milliseconds per stage over the steps since the previous frame.
    pub stage_ms: StageMs,
    /// Milliseconds to extract this frame's surface mesh (surface field and marching cubes),
    /// with `--mesh`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_ms: Option<f64>,
    /// Triangles of this frame's surface mesh, with `--mesh`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_triangles: Option<usize>,
}

impl FrameStats {
    /// The statistics of `sim` now, whose fluid (already downloaded) is `fluid`.
    pub fn of<B: Backend>(
        sim: &Simulation<B>,
        fluid: &FluidParticles,
        frame: u64,
        wall_s: f64,
        stage_ms: StageMs,
    ) -> Self {
        Self {
            frame,
            step: sim.steps(),
            time: sim.time(),
            dt: sim.dt(),
            particles: fluid.len(),
            removed: sim.removed(),
            kinetic_energy: fluid.kinetic_energy(sim.params().mass),
            max_speed: fluid.max_speed(),
            wall_s,
            stage_ms,
            mesh_ms: None,
            mesh_triangles: None,
        }
    }
}

/// The statistics file, appended one line per frame.
pub struct StatsLog {
    path: PathBuf,
    file: std::fs::File,
}

impl StatsLog {
    /// Opens `path` for appending, creating it if needed.
    pub fn append(path: &Path) -> anyhow::Result<Self> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends one line.
    pub fn write(&mut self, stats: &FrameStats) -> anyhow::Result<()> {
        let mut line = serde_json::to_string(stats)?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Drops the lines of frames after `frame` (and any line that is not a whole JSON object,
    /// as a run killed mid-write leaves), so that a resumed run continues the file.
    pub fn keep_frames_up_to(path: &Path, frame: u64) -> anyhow::Result<()> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        };
        let kept: String = text
            .lines()
            .filter(|l| {
                serde_json::from_str::<serde_json::Value>(l)
                    .ok()
                    .and_then(|v| v["frame"].as_u64())
                    .is_some_and(|f| f <= frame)
            })
            .flat_map(|l| [l, "\n"])
            .collect();
        super::write_atomically(path, |w| w.write_all(kept.as_bytes()))
    }

    /// The simulated time (s) of each frame in the file at `path`, by frame number; lines
    /// that are not whole objects with a frame and a time (a torn last line) are passed over.
    /// Empty when there is no file.
    pub fn frame_times(path: &Path) -> anyhow::Result<std::collections::HashMap<u64, f64>> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Default::default()),
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        };
        Ok(text
            .lines()
            .filter_map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).ok()?;
                Some((v["frame"].as_u64()?, v["time"].as_f64()?))
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_clock_averages_the_steps_since_the_last_frame() {
        let mut c = StageClock::default();
        assert_eq!(c.take(), StageMs::default(), "frame 0 has no steps");
        let mut t = StageTimes::default();
        t.0[Stage::Sort as usize] = 1.0;
        c.add(&t);
        t.0[Stage::Sort as usize] = 3.0;
        c.add(&t);
        assert_eq!(c.take().0[Stage::Sort as usize], 2.0);
        assert_eq!(c.take(), StageMs::default(), "restarted");
    }

    #[test]
    fn stage_ms_is_an_object_keyed_by_stage_name_in_step_order() {
        let mut ms = StageMs::default();
        ms.0[Stage::Forces as usize] = 1.5;
        let json = serde_json::to_string(&ms).unwrap();
        assert!(json.starts_with(r#"{"kick_drift":0.0,"bodies":0.0,"emit":0.0,"sort":0.0,"#));
        assert!(json.contains(r#""forces":1.5"#), "{json}");
    }

    #[test]
    fn resuming_keeps_the_lines_up_to_the_checkpoint_frame_and_drops_a_torn_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stats.jsonl");
        std::fs::write(
            &path,
            "{\"frame\":0}\n{\"frame\":1}\n{\"frame\":2}\n{\"frame\":3}\n{\"fra",
        )
        .unwrap();
        StatsLog::keep_frames_up_to(&path, 1).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "{\"frame\":0}\n{\"frame\":1}\n"
        );
    }

    #[test]
    fn frame_times_map_each_whole_line_to_its_time() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stats.jsonl");
        assert!(StatsLog::frame_times(&path).unwrap().is_empty(), "no file");
        std::fs::write(
            &path,
            "{\"frame\":0,\"time\":0.0}\n{\"frame\":1,\"time\":0.25}\n{\"frame\":2,\"ti",
        )
        .unwrap();
        let times = StatsLog::frame_times(&path).unwrap();
        assert_eq!(times.len(), 2);
        assert_eq!(times[&1], 0.25);
    }
}
