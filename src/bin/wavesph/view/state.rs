//! What `wavesph view` does between two drawn frames, as the keys have left it: play or
//! pause, a step or a frame asked for, a restart, how many steps (frames of a run folder) go
//! by per drawn frame, what is drawn and what the particles are coloured by. Written without
//! a window, so that it is tested as it is.

use super::controls::{next_field, Action};
use wavesph::render::field::Field;

/// The most steps (frames of a run folder) per drawn frame.
pub const MAX_PER_FRAME: u32 = 1024;

/// What is drawn of the fluid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Draw {
    /// The particles, coloured by a field.
    Particles,
    /// The liquid surface's mesh.
    Mesh,
    /// Both, the see-through surface over the particles.
    Both,
}

impl Draw {
    /// The next in the turn of `m`: particles, mesh, both.
    pub fn next(self) -> Draw {
        match self {
            Draw::Particles => Draw::Mesh,
            Draw::Mesh => Draw::Both,
            Draw::Both => Draw::Particles,
        }
    }

    pub fn mesh(self) -> bool {
        self != Draw::Particles
    }

    pub fn particles(self) -> bool {
        self != Draw::Mesh
    }
}

/// A move through the run, made before a frame is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Move {
    /// This many steps (frames) on.
    Forward(u32),
    /// This many frames back (a run folder; a live run cannot go back).
    Back(u32),
    /// To t = 0: a live run starts again, a run folder goes to its first frame.
    First,
    /// To the last frame (a run folder).
    Last,
}

/// The viewer's state as the keys leave it.
#[derive(Clone, Debug, PartialEq)]
pub struct Controls {
    pub paused: bool,
    /// Steps (frames) per drawn frame while playing, 1 to [`MAX_PER_FRAME`].
    pub per_frame: u32,
    pub draw: Draw,
    /// What the particles are coloured by; `None` until the first frame tells the default.
    pub colour: Option<Field>,
    /// A key's move, made before the next frame whether playing or not.
    asked: Option<Move>,
    pub quit: bool,
}

impl Controls {
    /// Playing (or paused), `per_frame` steps per drawn frame, drawing `draw`.
    pub fn new(paused: bool, per_frame: u32, draw: Draw, colour: Option<Field>) -> Controls {
        Controls {
            paused,
            per_frame: per_frame.clamp(1, MAX_PER_FRAME),
            draw,
            colour,
            asked: None,
            quit: false,
        }
    }

    /// Takes in a key's action; `fields` are those the particles on screen have, which `c`
    /// cycles through.
    pub fn apply(&mut self, action: Action, fields: &[Field]) {
        match action {
            Action::Pause => self.paused = !self.paused,
            Action::Step => self.ask(Move::Forward(1)),
            Action::Back => self.ask(Move::Back(1)),
            Action::Restart => self.asked = Some(Move::First),
            Action::Last => self.asked = Some(Move::Last),
            Action::Mesh => self.draw = self.draw.next(),
            Action::Colour => self.colour = next_field(fields, self.colour).or(self.colour),
            Action::Faster => self.per_frame = (self.per_frame * 2).min(MAX_PER_FRAME),
            Action::Slower => self.per_frame = (self.per_frame / 2).max(1),
            Action::Quit => self.quit = true,
        }
    }

    /// A single step or frame: it pauses, so that it is seen.
    fn ask(&mut self, one: Move) {
        self.paused = true;
        self.asked = Some(one);
    }

    /// The move to make before the next frame: the one a key asked for, else, while playing
    /// and where `due` (a run folder's frame rate allows the next frame), `per_frame` on.
    pub fn next_move(&mut self, due: bool) -> Option<Move> {
        self.asked
            .take()
            .or((!self.paused && due).then_some(Move::Forward(self.per_frame)))
    }

    /// Whether the next frame differs from the one on screen without a key: a move asked
    /// for, or playing where the next move is `due`.
    pub fn busy(&self, due: bool) -> bool {
        self.asked.is_some() || (!self.paused && due)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn playing() -> Controls {
        Controls::new(false, 4, Draw::Particles, None)
    }

    #[test]
    fn playing_goes_on_by_the_steps_per_frame_and_pausing_stops_it() {
        let mut c = playing();
        assert_eq!(c.next_move(true), Some(Move::Forward(4)));
        assert_eq!(c.next_move(false), None, "not due yet");
        assert!(c.busy(true) && !c.busy(false));
        c.apply(Action::Pause, &[]);
        assert!(!c.busy(true));
        assert_eq!(c.next_move(true), None);
        c.apply(Action::Pause, &[]);
        assert_eq!(c.next_move(true), Some(Move::Forward(4)));
    }

    #[test]
    fn a_step_is_one_step_once_and_pauses() {
        let mut c = playing();
        c.apply(Action::Step, &[]);
        assert!(c.paused && c.busy(false));
        assert_eq!(c.next_move(false), Some(Move::Forward(1)));
        assert_eq!(c.next_move(true), None);
        c.apply(Action::Back, &[]);
        assert_eq!(c.next_move(true), Some(Move::Back(1)));
    }

    #[test]
    fn restart_and_end_go_while_paused_and_keep_playing_as_it_was() {
        let mut c = Controls::new(true, 1, Draw::Particles, None);
        c.apply(Action::Restart, &[]);
        assert_eq!(c.next_move(false), Some(Move::First));
        assert!(c.paused);
        let mut c = playing();
        c.apply(Action::Last, &[]);
        assert_eq!(c.next_move(false), Some(Move::Last));
        assert!(!c.paused);
    }

    #[test]
    fn plus_and_minus_double_and_halve_the_steps_within_bounds() {
        let mut c = playing();
        c.apply(Action::Faster, &[]);
        assert_eq!(c.per_frame, 8);
        for _ in 0..20 {
            c.apply(Action::Faster, &[]);
        }
        assert_eq!(c.per_frame, MAX_PER_FRAME);
        for _ in 0..20 {
            c.apply(Action::Slower, &[]);
        }
        assert_eq!(c.per_frame, 1);
        assert_eq!(Controls::new(false, 0, Draw::Mesh, None).per_frame, 1);
    }

    #[test]
    fn m_turns_from_particles_to_mesh_to_both_and_c_to_the_next_field() {
        let mut c = playing();
        let fields = [Field::Speed, Field::Density];
        c.apply(Action::Mesh, &fields);
        assert_eq!(c.draw, Draw::Mesh);
        assert!(c.draw.mesh() && !c.draw.particles());
        c.apply(Action::Mesh, &fields);
        assert_eq!(c.draw, Draw::Both);
        assert!(c.draw.mesh() && c.draw.particles());
        c.apply(Action::Mesh, &fields);
        assert_eq!(c.draw, Draw::Particles);
        c.colour = Some(Field::Speed);
        c.apply(Action::Colour, &fields);
        assert_eq!(c.colour, Some(Field::Density));
        c.apply(Action::Colour, &[]);
        assert_eq!(c.colour, Some(Field::Density), "nothing to cycle through");
        c.apply(Action::Quit, &fields);
        assert!(c.quit);
    }
}
