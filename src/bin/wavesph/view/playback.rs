//! A finished run played back by `wavesph view DIR`: the frames `wavesph run` wrote to DIR,
//! read as `wavesph render` reads them ([`Source`]), their meshes where present, at a frame
//! rate, with the keys scrubbing through them.

use super::state::{Draw, Move};
use super::{per_drawn_frame, Feed};
use std::path::Path;
use std::time::{Duration, Instant};
use wavesph::render::input::{Frame, Source, What};
use wavesph::render::point_radius;
use wavesph::render::Options;

/// A run folder's frames and the one on screen.
pub struct Playback {
    source: Source,
    name: String,
    frames: Vec<u64>,
    /// The index of the frame on screen in `frames`.
    at: usize,
    /// The frame on screen, as last read, with what of it was read.
    loaded: Option<(usize, What, Frame)>,
    /// The time between frames while playing; `None`: a frame per drawn frame.
    interval: Option<Duration>,
    shown_at: Instant,
    /// The particles' radius, from the first frame's spacing.
    radius: Option<f32>,
}

impl Playback {
    /// The frames of the run folder `dir`, played at `fps` frames a second (`None`: as fast
    /// as they are drawn); fails where `dir` is not a run folder with frames.
    pub fn open(dir: &Path, fps: Option<u32>) -> anyhow::Result<Playback> {
        let source = Source::open(dir)?;
        if !matches!(source, Source::Run { .. }) {
            anyhow::bail!(
                "{} is a file; `wavesph view` plays a run folder (`wavesph run --out DIR`) or runs a scene file (.toml)",
                dir.display()
            );
        }
        let frames = source.frames()?;
        let mut playback = Playback {
            source,
            name: dir.display().to_string(),
            frames,
            at: 0,
            loaded: None,
            interval: fps.map(|f| Duration::from_secs_f64(1.0 / f as f64)),
            shown_at: Instant::now(),
            radius: None,
        };
        let first = playback.frame(Draw::Particles, true)?;
        playback.radius = Some(point_radius(&first, &Options::default()));
        Ok(playback)
    }

    /// Whether frame `frame` of the run has a surface mesh.
    fn has_mesh(&self, frame: u64) -> bool {
        match &self.source {
            Source::Run { run, .. } => run.mesh_ply(frame).is_file(),
            Source::File(_) => false,
        }
    }

    /// Whether the run has meshes (its first frame has one): they are drawn by default.
    pub fn has_meshes(&self) -> bool {
        self.has_mesh(self.frames[0])
    }
}

/// What of a frame is read to draw `draw`: the particles where it has no mesh.
fn what(draw: Draw, has_mesh: bool) -> What {
    match (draw, has_mesh) {
        (Draw::Particles, _) | (_, false) => What::Particles,
        (Draw::Mesh, true) => What::Mesh,
        (Draw::Both, true) => What::Both,
    }
}

/// The index `to` moves to among `count` frames from `at`.
fn moved(at: usize, count: usize, to: Move) -> usize {
    let last = count - 1;
    match to {
        Move::Forward(n) => (at + n as usize).min(last),
        Move::Back(n) => at.saturating_sub(n as usize),
        Move::First => 0,
        Move::Last => last,
    }
}

impl Feed for Playback {
    fn apply(&mut self, to: Move) -> anyhow::Result<()> {
        self.at = moved(self.at, self.frames.len(), to);
        self.shown_at = Instant::now();
        Ok(())
    }

    fn due(&mut self) -> bool {
        self.interval.is_none_or(|i| self.shown_at.elapsed() >= i)
    }

    fn at_end(&self) -> bool {
        self.at + 1 == self.frames.len()
    }

    fn frame(&mut self, draw: Draw, _: bool) -> anyhow::Result<Frame> {
        let frame = self.frames[self.at];
        let what = what(draw, self.has_mesh(frame));
        match &self.loaded {
            Some((at, w, f)) if *at == self.at && *w == what => Ok(f.clone()),
            _ => {
                let f = self.source.load(frame, what)?;
                self.loaded = Some((self.at, what, f.clone()));
                Ok(f)
            }
        }
    }

    fn point_radius(&self) -> Option<f32> {
        self.radius
    }

    fn overlay(&self, draw: Draw, per_frame: u32, paused: bool) -> Vec<String> {
        let frame = self.frames[self.at];
        let time = match &self.loaded {
            Some((_, _, f)) => f.time.map_or(String::new(), |t| format!(", t = {t:.4} s")),
            None => String::new(),
        };
        let mut lines = vec![
            format!(
                "frame {frame} ({} of {}) of {}{time}",
                self.at + 1,
                self.frames.len(),
                self.name
            ),
            format!(
                "{}, {}",
                if paused { "paused" } else { "playing" },
                per_drawn_frame(per_frame, "frame")
            ),
        ];
        if draw.mesh() && !self.has_mesh(frame) {
            lines.push("no mesh in this frame (run with --mesh for meshes)".into());
        }
        lines
    }

    fn title(&self) -> String {
        format!(
            "wavesph view {}: frame {} of {}",
            self.name,
            self.frames[self.at],
            self.frames.len()
        )
    }

    fn summary(&self, drawn: u64) -> String {
        let frame = self.frames[self.at];
        let time = match &self.loaded {
            Some((_, _, f)) => f.time.map_or(String::new(), |t| format!(" (t = {t:.6} s)")),
            None => String::new(),
        };
        format!(
            "{drawn} frames drawn, at frame {frame}{time}, {} of {} in {}",
            self.at + 1,
            self.frames.len(),
            self.name
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_stay_among_the_frames() {
        assert_eq!(moved(0, 5, Move::Forward(2)), 2);
        assert_eq!(moved(3, 5, Move::Forward(8)), 4);
        assert_eq!(moved(1, 5, Move::Back(3)), 0);
        assert_eq!(moved(3, 5, Move::First), 0);
        assert_eq!(moved(0, 5, Move::Last), 4);
        assert_eq!(moved(0, 1, Move::Forward(1)), 0);
    }

    #[test]
    fn frames_without_a_mesh_show_their_particles() {
        assert_eq!(what(Draw::Mesh, true), What::Mesh);
        assert_eq!(what(Draw::Both, true), What::Both);
        assert_eq!(what(Draw::Mesh, false), What::Particles);
        assert_eq!(what(Draw::Both, false), What::Particles);
        assert_eq!(what(Draw::Particles, true), What::Particles);
    }
}
