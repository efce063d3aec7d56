//! The keys and the mouse of `wavesph view`: which key does what ([`action`]), which button
//! drags what ([`drag`]), and the orbit camera that dragging turns and pans and the wheel
//! zooms ([`Orbit`]).

use glam::Vec3;
use wavesph::render::field::Field;
use winit::event::{MouseButton, MouseScrollDelta};
use winit::keyboard::{Key, NamedKey};

/// What a key asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Space: pause, or go on.
    Pause,
    /// `.` or the right arrow: one step (one frame of a run folder), and pause.
    Step,
    /// The left arrow: a frame back (a run folder), and pause.
    Back,
    /// `r` or Home: back to t = 0 (the first frame).
    Restart,
    /// End: the last frame (a run folder).
    Last,
    /// `m`: the particles, the surface mesh, both, in turn.
    Mesh,
    /// `c`: the next field the particles are coloured by.
    Colour,
    /// `+`: twice the steps (frames) per drawn frame.
    Faster,
    /// `-`: half the steps (frames) per drawn frame.
    Slower,
    /// Escape or `q`: close the window.
    Quit,
}

/// The action of a key, `None` for a key that does nothing.
pub fn action(key: &Key) -> Option<Action> {
    match key {
        Key::Named(named) => match named {
            NamedKey::Space => Some(Action::Pause),
            NamedKey::ArrowRight => Some(Action::Step),
            NamedKey::ArrowLeft => Some(Action::Back),
            NamedKey::Home => Some(Action::Restart),
            NamedKey::End => Some(Action::Last),
            NamedKey::Escape => Some(Action::Quit),
            _ => None,
        },
        Key::Character(c) => match c.as_str() {
            "." => Some(Action::Step),
            "r" | "R" => Some(Action::Restart),
            "m" | "M" => Some(Action::Mesh),
            "c" | "C" => Some(Action::Colour),
            // `=` is `+` without shift on most layouts.
            "+" | "=" => Some(Action::Faster),
            "-" | "_" => Some(Action::Slower),
            "q" | "Q" => Some(Action::Quit),
            _ => None,
        },
        _ => None,
    }
}

/// What dragging with a button held does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drag {
    /// The left button: the camera turns round its target.
    Turn,
    /// The right or the middle button: the camera and its target move sideways.
    Pan,
}

/// What dragging with `button` does, `None` for the buttons that do nothing.
pub fn drag(button: MouseButton) -> Option<Drag> {
    match button {
        MouseButton::Left => Some(Drag::Turn),
        MouseButton::Right | MouseButton::Middle => Some(Drag::Pan),
        _ => None,
    }
}

/// Pixels of a touchpad's scroll taken as one line of a wheel.
const PIXELS_PER_LINE: f64 = 40.0;

/// The lines a scroll turned the wheel by, positive away from the user (zooming in).
pub fn scroll_lines(delta: MouseScrollDelta) -> f32 {
    match delta {
        MouseScrollDelta::LineDelta(_, y) => y,
        MouseScrollDelta::PixelDelta(p) => (p.y / PIXELS_PER_LINE) as f32,
    }
}

/// The field after `shown` among `fields` (the particles' fields in the command line's
/// order), round to the first after the last; the first where `shown` is none of them.
pub fn next_field(fields: &[Field], shown: Option<Field>) -> Option<Field> {
    let at = shown.and_then(|s| fields.iter().position(|f| *f == s));
    match at {
        Some(k) => fields.get((k + 1) % fields.len()).copied(),
        None => fields.first().copied(),
    }
}

/// Radians the camera turns per pixel dragged.
const TURN_PER_PIXEL: f32 = 0.005;

/// The share of the distance to the target the camera moves in by per line scrolled.
const ZOOM_PER_LINE: f32 = 0.1;

/// The steepest the camera looks down or up (radians), short of straight down, where the
/// view's up vector would flip.
const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

/// The nearest the camera comes to its target, as a share of the distance it started at.
const MIN_DISTANCE_SHARE: f32 = 1e-3;

/// A camera on a sphere round its target (y up): its distance from the target and its
/// direction from it, `yaw` round y from +z towards +x and `pitch` above the horizon, the
/// angles of the default view of `wavesph render` (`wavesph::render`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub target: Vec3,
    pub distance: f32,
    pub yaw: f32,
    pub pitch: f32,
    /// The nearest zooming in comes (m).
    min_distance: f32,
}

impl Orbit {
    /// The orbit whose camera is at `eye` looking at `target`.
    pub fn new(eye: Vec3, target: Vec3) -> Orbit {
        let offset = eye - target;
        let distance = offset.length().max(f32::EPSILON);
        Orbit {
            target,
            distance,
            yaw: offset.x.atan2(offset.z),
            pitch: (offset.y / distance).clamp(-1.0, 1.0).asin(),
            min_distance: MIN_DISTANCE_SHARE * distance,
        }
    }

    /// Where the camera is.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * sy, sp, cp * cy)
    }

    /// Turns the camera round its target by a drag of `[dx, dy]` pixels (x right, y down): the
    /// scene turns with the mouse, and dragging down looks from higher up, to at most
    /// [`MAX_PITCH`].
    pub fn turn(&mut self, [dx, dy]: [f32; 2]) {
        self.yaw -= dx * TURN_PER_PIXEL;
        self.pitch = (self.pitch + dy * TURN_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Moves the camera and its target sideways by a drag of `[dx, dy]` pixels in a picture
    /// `height` pixels high with a vertical field of view `fov_y` (radians): what lies at
    /// the target's depth moves with the mouse.
    pub fn pan(&mut self, [dx, dy]: [f32; 2], fov_y: f32, height: u32) {
        let metres_per_pixel = 2.0 * self.distance * (0.5 * fov_y).tan() / height.max(1) as f32;
        let forward = (self.target - self.eye()).normalize();
        let right = forward.cross(Vec3::Y).normalize();
        let up = right.cross(forward);
        self.target += metres_per_pixel * (up * dy - right * dx);
    }

    /// Moves the camera towards its target by `lines` turns of the wheel (away from it for
    /// negative ones), by [`ZOOM_PER_LINE`] of the distance each.
    pub fn zoom(&mut self, lines: f32) {
        self.distance = (self.distance * (1.0 - ZOOM_PER_LINE).powf(lines)).max(self.min_distance);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wavesph::render::Camera;
    use winit::keyboard::SmolStr;

    fn ch(c: &str) -> Key {
        Key::Character(SmolStr::new(c))
    }

    #[test]
    fn the_keys_of_the_readme_do_what_it_says() {
        let named = |k| action(&Key::Named(k));
        assert_eq!(named(NamedKey::Space), Some(Action::Pause));
        assert_eq!(action(&ch(".")), Some(Action::Step));
        assert_eq!(action(&ch("r")), Some(Action::Restart));
        assert_eq!(action(&ch("m")), Some(Action::Mesh));
        assert_eq!(action(&ch("c")), Some(Action::Colour));
        assert_eq!(action(&ch("+")), Some(Action::Faster));
        assert_eq!(action(&ch("=")), Some(Action::Faster));
        assert_eq!(action(&ch("-")), Some(Action::Slower));
        assert_eq!(named(NamedKey::ArrowRight), Some(Action::Step));
        assert_eq!(named(NamedKey::ArrowLeft), Some(Action::Back));
        assert_eq!(named(NamedKey::Home), Some(Action::Restart));
        assert_eq!(named(NamedKey::End), Some(Action::Last));
        assert_eq!(named(NamedKey::Escape), Some(Action::Quit));
        assert_eq!(action(&ch("q")), Some(Action::Quit));
        assert_eq!(action(&ch("x")), None);
        assert_eq!(named(NamedKey::Tab), None);
    }

    #[test]
    fn left_drags_turn_and_right_or_middle_drags_pan() {
        assert_eq!(drag(MouseButton::Left), Some(Drag::Turn));
        assert_eq!(drag(MouseButton::Right), Some(Drag::Pan));
        assert_eq!(drag(MouseButton::Middle), Some(Drag::Pan));
        assert_eq!(drag(MouseButton::Back), None);
        assert_eq!(scroll_lines(MouseScrollDelta::LineDelta(0.0, 2.0)), 2.0);
        let pixels = winit::dpi::PhysicalPosition::new(0.0, -80.0);
        assert_eq!(scroll_lines(MouseScrollDelta::PixelDelta(pixels)), -2.0);
    }

    #[test]
    fn colours_cycle_through_the_fields_the_particles_have() {
        let fields = [Field::Speed, Field::Density, Field::Pressure];
        assert_eq!(
            next_field(&fields, Some(Field::Speed)),
            Some(Field::Density)
        );
        assert_eq!(
            next_field(&fields, Some(Field::Pressure)),
            Some(Field::Speed)
        );
        assert_eq!(next_field(&fields, Some(Field::Energy)), Some(Field::Speed));
        assert_eq!(next_field(&fields, None), Some(Field::Speed));
        assert_eq!(next_field(&[], Some(Field::Speed)), None);
    }

    #[test]
    fn an_orbit_puts_the_camera_back_where_it_was() {
        let (eye, target) = (Vec3::new(0.9, 0.6, 1.4), Vec3::new(0.2, 0.1, 0.03));
        let orbit = Orbit::new(eye, target);
        assert!(orbit.eye().distance(eye) < 1e-5, "{}", orbit.eye());
        assert!((orbit.distance - eye.distance(target)).abs() < 1e-6);
    }

    #[test]
    fn turning_keeps_the_target_and_the_distance_and_stops_short_of_the_pole() {
        let target = Vec3::new(0.2, 0.1, 0.0);
        let mut orbit = Orbit::new(Vec3::new(0.2, 0.1, 1.0), target);
        orbit.turn([100.0, -40.0]);
        assert_eq!(orbit.target, target);
        assert!((orbit.eye().distance(target) - 1.0).abs() < 1e-5);
        // Dragging right swings the camera towards -x: the scene turns with the mouse.
        assert!(orbit.eye().x < target.x);
        // Dragging up looks from below.
        assert!(orbit.eye().y < target.y);
        orbit.turn([0.0, 1e6]);
        assert_eq!(orbit.pitch, MAX_PITCH);
        let camera = |o: &Orbit| Camera {
            eye: o.eye(),
            target: o.target,
            fov_y: 0.6,
            aspect: 1.0,
            near: 0.01,
            far: 10.0,
        };
        assert!(camera(&orbit).view().is_finite());
    }

    #[test]
    fn panning_moves_the_target_with_the_mouse() {
        let (eye, target) = (Vec3::new(1.0, 0.8, 1.5), Vec3::new(0.2, 0.1, 0.03));
        let mut orbit = Orbit::new(eye, target);
        let (fov_y, width, height) = (0.6, 400, 300);
        orbit.pan([30.0, -20.0], fov_y, height);
        let camera = Camera {
            eye: orbit.eye(),
            target: orbit.target,
            fov_y,
            aspect: width as f32 / height as f32,
            near: 0.01,
            far: 10.0,
        };
        let [x, y] = camera.pixel(target, width).unwrap();
        // The point that was in the middle is now 30 pixels right of it and 20 up.
        assert!(
            (x - 230.0).abs() < 0.05 && (y - 130.0).abs() < 0.05,
            "{x}, {y}"
        );
        assert!((orbit.distance - eye.distance(target)).abs() < 1e-6);
    }

    #[test]
    fn zooming_in_and_out_again_comes_back_and_never_reaches_the_target() {
        let mut orbit = Orbit::new(Vec3::new(0.0, 0.0, 2.0), Vec3::ZERO);
        orbit.zoom(3.0);
        assert!((orbit.distance - 2.0 * 0.9f32.powi(3)).abs() < 1e-6);
        orbit.zoom(-3.0);
        assert!((orbit.distance - 2.0).abs() < 1e-5);
        orbit.zoom(1e4);
        assert!(orbit.distance >= 2.0 * MIN_DISTANCE_SHARE * 0.999);
        assert!(orbit.eye().z > 0.0);
    }
}
