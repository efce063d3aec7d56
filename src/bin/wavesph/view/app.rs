//! The window of `wavesph view`: winit's event loop, the keys and the mouse handed to the
//! controls and the orbit camera, and a frame drawn whenever the run moves or the view
//! changes: a move of the feed, its frame drawn by the [`Renderer`] of `wavesph render`
//! with the overlay in its top left corner, shown through the window's surface.
//!
//! Where the feed's backend has a device (wgpu), the renderer opens on it, the window's
//! surface made by the backend's instance, and the particles are drawn from the
//! simulation's buffers. A download now and then gives what needs the particles on the
//! host: the colour scale (the 1st to 99th percentile of `wavesph render`), the colour bar,
//! the fields `c` cycles through and the bounds the camera frames. It comes after 1, 2, 4,
//! ... drawn frames, up to every [`REFERENCE_EVERY`], the count starting again when the
//! field changes or the run restarts: often while a run leaves its state of rest, whose
//! field (a speed of zero) has no range. Where the backend's adapter cannot present to the
//! window, the particles are downloaded for every frame, as on the other backends.

use super::controls::{action, drag, scroll_lines, Action, Drag, Orbit};
use super::state::Move;
use super::{Feed, Setup};
use anyhow::{bail, Context};
use image::RgbImage;
use std::sync::Arc;
use std::time::{Duration, Instant};
use wavesph::backend::wgpu::GpuHandles;
use wavesph::render::field::Field;
use wavesph::render::input::{Frame, Particles};
use wavesph::render::pipeline::{colours_on_device, Renderer};
use wavesph::render::window::{instance, Presented, WindowSurface};
use wavesph::render::{frame_camera, frame_solids};
use winit::application::ApplicationHandler;
use winit::dpi::{PhysicalPosition, PhysicalSize};
use winit::event::{ElementState, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Window, WindowId};

/// How often a run folder playing between its frames checks whether the next is due.
const PLAY_CHECK: Duration = Duration::from_millis(5);

/// The shortest time between two changes of the window's title.
const TITLE_EVERY: Duration = Duration::from_millis(250);

/// The most drawn frames between two downloads of the particles where they are drawn from
/// the backend's buffers: the colour scale is at most this many frames old.
const REFERENCE_EVERY: u32 = 30;

/// Opens the window and runs `feed` in it until it is closed (or `--frames` are drawn);
/// returns the lines to print: the adapter and the surface, the summary, the screenshot.
pub fn run<F: Feed>(
    event_loop: EventLoop<()>,
    setup: Setup,
    feed: F,
) -> anyhow::Result<Vec<String>> {
    let mut app = App {
        instance: instance(event_loop.owned_display_handle()),
        feed,
        setup,
        window: None,
        camera: None,
        held: None,
        cursor: None,
        fields: Vec::new(),
        reference: None,
        from_device: 0,
        drawn: 0,
        last: None,
        titled: None,
        lines: Vec::new(),
        error: None,
    };
    event_loop
        .run_app(&mut app)
        .context("the window's event loop failed")?;
    if let Some(e) = app.error {
        return Err(e);
    }
    app.lines.push(app.feed.summary(app.drawn));
    if app.window.as_ref().is_some_and(|s| s.on_device) {
        app.lines.push(format!(
            "particles drawn from the backend's buffers in {} of {} frames (the colour scale from a download at most {REFERENCE_EVERY} frames old)",
            app.from_device, app.drawn
        ));
    }
    if let (Some(path), Some(picture)) = (&app.setup.screenshot, &app.last) {
        picture
            .save(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        app.lines.push(format!("screenshot: {}", path.display()));
    }
    Ok(app.lines)
}

/// The window, its surface and the device that draws into it.
struct Shown {
    window: Arc<Window>,
    renderer: Renderer,
    surface: WindowSurface,
    /// The renderer is on the backend's device, whose buffers it can draw.
    on_device: bool,
}

/// The particles last downloaded where they are drawn from the backend's buffers, for what
/// needs them on the host.
struct Reference {
    particles: Particles,
    /// The field they were downloaded to colour by.
    field: Option<Field>,
    /// Frames drawn since.
    age: u32,
    /// The age at which they are downloaded again.
    every: u32,
}

/// The orbit camera and the field of view, set from the first frame's camera.
#[derive(Clone, Copy)]
struct View {
    orbit: Orbit,
    fov_y: f32,
}

struct App<F: Feed> {
    instance: wgpu::Instance,
    feed: F,
    setup: Setup,
    window: Option<Shown>,
    camera: Option<View>,
    /// What dragging does while a button is held.
    held: Option<Drag>,
    cursor: Option<PhysicalPosition<f64>>,
    /// The fields of the particles on screen, which `c` cycles through.
    fields: Vec<Field>,
    reference: Option<Reference>,
    /// Frames whose particles were drawn from the backend's buffers.
    from_device: u64,
    drawn: u64,
    /// The last picture drawn, for `--screenshot`.
    last: Option<RgbImage>,
    titled: Option<Instant>,
    lines: Vec<String>,
    error: Option<anyhow::Error>,
}

impl<F: Feed> App<F> {
    /// Opens the window, its surface and a renderer on an adapter that presents to it.
    fn open(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let [w, h] = self.setup.size;
        let attributes = Window::default_attributes()
            .with_title(self.feed.title())
            .with_inner_size(PhysicalSize::new(w, h));
        let window = Arc::new(event_loop.create_window(attributes).map_err(|e| {
            anyhow::anyhow!(
                "cannot open a window: {e}; without a display, draw frames offscreen with `wavesph render`"
            )
        })?);
        let size = window.inner_size();
        let size = [size.width, size.height];
        let on_backend = self
            .feed
            .gpu()
            .map(|gpu| on_backend_device(&gpu, &window, size));
        let (renderer, surface, on_device) = match on_backend {
            Some(Ok((renderer, surface))) => (renderer, surface, true),
            Some(Err(e)) => {
                self.lines.push(format!(
                    "particles downloaded for every frame, not drawn from the backend's buffers: {e:#}"
                ));
                let (renderer, surface) = on_own_device(&self.instance, &window, size)?;
                (renderer, surface, false)
            }
            None => {
                let (renderer, surface) = on_own_device(&self.instance, &window, size)?;
                (renderer, surface, false)
            }
        };
        self.lines.push(format!("adapter: {}", renderer.adapter()));
        self.lines.push(format!(
            "window: {}x{} pixels, surface {:?}",
            surface.size()[0],
            surface.size()[1],
            surface.format()
        ));
        self.window = Some(Shown {
            window,
            renderer,
            surface,
            on_device,
        });
        Ok(())
    }

    /// Makes the controls' move (none before the first frame, which shows where the run
    /// starts), draws the frame with its overlay and shows it; closes the window after
    /// `--frames` frames.
    fn tick(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let Some(shown) = &mut self.window else {
            return Ok(());
        };
        let due = self.feed.due();
        let controls = &mut self.setup.controls;
        let to = match self.drawn {
            0 => None,
            _ => controls.next_move(due),
        };
        if let Some(to) = to {
            self.feed.apply(to)?;
            if self.feed.at_end() {
                controls.paused = true;
            }
            if to == Move::First {
                self.reference = None;
            }
        }
        let on_device = shown.on_device
            && match self.feed.fluid_on_device()? {
                Some(fluid) => controls
                    .colour
                    .is_some_and(|f| colours_on_device(&fluid, f)),
                None => false,
            };
        let due = next_download(self.reference.as_ref(), controls.colour);
        let mut frame = self
            .feed
            .frame(controls.draw, !on_device || due.is_some())?;
        let from_device = on_device && (controls.draw.particles() || frame.mesh.is_none());
        if from_device {
            if let (Some(particles), Some(every)) = (frame.particles.take(), due) {
                self.reference = Some(Reference {
                    particles,
                    field: controls.colour,
                    age: 0,
                    every,
                });
            }
            frame.particles = self
                .reference
                .as_mut()
                .map(|r| std::mem::take(&mut r.particles));
        }
        let mut options = self.setup.options.clone();
        options.size = shown.surface.size();
        options.point_radius = self.feed.point_radius();
        self.fields = fields(&frame);
        if controls.colour.is_none() {
            controls.colour = frame.particles.as_ref().and_then(|p| p.default_field());
        }
        // A field the particles lack (a --colour of sub_energy without sub-particles, say)
        // fails as in `wavesph render`.
        options.colour = controls.colour;
        let view = match self.camera {
            Some(v) => v,
            None => {
                let solids = frame_solids(&frame, &options)?;
                let c = frame_camera(&frame, &options, solids.as_ref());
                View {
                    orbit: Orbit::new(c.eye, c.target),
                    fov_y: c.fov_y,
                }
            }
        };
        self.camera = Some(view);
        options.eye = Some(view.orbit.eye());
        options.target = Some(view.orbit.target);
        options.fov_deg = Some(view.fov_y.to_degrees());
        options.notes = self
            .feed
            .overlay(controls.draw, controls.per_frame, controls.paused);
        let picture = match (from_device, self.feed.fluid_on_device()?) {
            (true, Some(fluid)) => {
                let picture = shown
                    .renderer
                    .render_from_device(&frame, &options, &fluid)?;
                if let (Some(r), Some(particles)) = (&mut self.reference, frame.particles) {
                    r.particles = particles;
                    r.age += 1;
                }
                self.from_device += 1;
                picture
            }
            _ => shown.renderer.render(&frame, &options)?,
        };
        if shown.surface.present(&shown.renderer, &picture)? == Presented::Again {
            // Drawn again even while paused, so that the window does not stay empty.
            shown.window.request_redraw();
        }
        self.drawn += 1;
        self.last = Some(picture);
        if self.titled.is_none_or(|t| t.elapsed() >= TITLE_EVERY) {
            shown.window.set_title(&self.feed.title());
            self.titled = Some(Instant::now());
        }
        if self.setup.frames.is_some_and(|n| self.drawn >= n) {
            event_loop.exit();
        }
        Ok(())
    }

    /// Takes in a key, a button, the cursor or the wheel; whether the view changed.
    fn input(&mut self, event: &WindowEvent) -> bool {
        match event {
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                let Some(a) = action(&event.logical_key) else {
                    return false;
                };
                self.setup.controls.apply(a, &self.fields);
                a != Action::Quit
            }
            WindowEvent::MouseInput { state, button, .. } => {
                self.held = (*state == ElementState::Pressed)
                    .then(|| drag(*button))
                    .flatten();
                false
            }
            WindowEvent::CursorMoved { position, .. } => {
                let from = self.cursor.replace(*position);
                let (Some(from), Some(held), Some(view)) = (from, self.held, &mut self.camera)
                else {
                    return false;
                };
                let d = [(position.x - from.x) as f32, (position.y - from.y) as f32];
                match held {
                    Drag::Turn => view.orbit.turn(d),
                    Drag::Pan => {
                        let height = self
                            .window
                            .as_ref()
                            .map_or(self.setup.size[1], |s| s.surface.size()[1]);
                        view.orbit.pan(d, view.fov_y, height)
                    }
                }
                true
            }
            WindowEvent::MouseWheel { delta, .. } => match &mut self.camera {
                Some(view) => {
                    view.orbit.zoom(scroll_lines(*delta));
                    true
                }
                None => false,
            },
            _ => false,
        }
    }

    fn fail(&mut self, event_loop: &ActiveEventLoop, e: anyhow::Error) {
        self.error.get_or_insert(e);
        event_loop.exit();
    }
}

/// Whether the particles drawn from the backend's buffers are downloaded for this frame:
/// `None` while `reference`, downloaded for `field`, is young enough; else the age at which
/// the download now due is followed by the next: 1 for a first one (at the start, after a
/// restart, for a new field), then twice the last, up to [`REFERENCE_EVERY`].
fn next_download(reference: Option<&Reference>, field: Option<Field>) -> Option<u32> {
    match reference.filter(|r| r.field == field) {
        Some(r) if r.age < r.every => None,
        Some(r) => Some((2 * r.every).min(REFERENCE_EVERY)),
        None => Some(1),
    }
}

/// A renderer on the backend's device of `gpu` and the window's surface made by its
/// instance, at `size`; fails where its adapter cannot present to the window.
fn on_backend_device(
    gpu: &GpuHandles,
    window: &Arc<Window>,
    size: [u32; 2],
) -> anyhow::Result<(Renderer, WindowSurface)> {
    let surface = gpu
        .instance
        .create_surface(window.clone())
        .context("cannot make a surface of the window with the backend's instance")?;
    if !gpu.adapter.is_surface_supported(&surface) {
        bail!("the backend's adapter cannot present to the window");
    }
    let renderer = Renderer::on_device(gpu)?;
    let surface = WindowSurface::new(&renderer, surface, size)?;
    Ok((renderer, surface))
}

/// A renderer on an adapter of `instance` that presents to the window, and the window's
/// surface, at `size`.
fn on_own_device(
    instance: &wgpu::Instance,
    window: &Arc<Window>,
    size: [u32; 2],
) -> anyhow::Result<(Renderer, WindowSurface)> {
    let surface = instance
        .create_surface(window.clone())
        .context("cannot make a wgpu surface of the window")?;
    let renderer = Renderer::open(instance, Some(&surface))
        .context("`wavesph view` needs a wgpu adapter that can present to the window")?;
    let surface = WindowSurface::new(&renderer, surface, size)?;
    Ok((renderer, surface))
}

/// The fields a frame's particles can be coloured by, in the command line's order: those not
/// all zero (a scene without turbulence has an energy of zero everywhere).
fn fields(frame: &Frame) -> Vec<Field> {
    frame.particles.as_ref().map_or(Vec::new(), |p| {
        p.fields
            .iter()
            .filter(|(_, v)| v.iter().any(|&x| x != 0.0))
            .map(|(f, _)| *f)
            .collect()
    })
}

impl<F: Feed> ApplicationHandler for App<F> {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_none() {
            if let Err(e) = self.open(event_loop) {
                self.fail(event_loop, e);
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match &event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some(shown) = &mut self.window {
                    let resized = shown
                        .surface
                        .resize(&shown.renderer, [size.width, size.height]);
                    match resized {
                        Ok(()) => shown.window.request_redraw(),
                        Err(e) => self.fail(event_loop, e),
                    }
                }
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.tick(event_loop) {
                    self.fail(event_loop, e);
                }
            }
            _ => {
                if self.input(&event) {
                    if let Some(shown) = &self.window {
                        shown.window.request_redraw();
                    }
                }
                if self.setup.controls.quit {
                    event_loop.exit();
                }
            }
        }
    }

    /// Draws the next frame at once where it will differ (or `--frames` are counted), checks
    /// again shortly while a run folder plays between its frames, else waits for input.
    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let controls = &self.setup.controls;
        if controls.busy(self.feed.due()) || self.setup.frames.is_some() {
            event_loop.set_control_flow(ControlFlow::Poll);
            if let Some(shown) = &self.window {
                shown.window.request_redraw();
            }
        } else if !controls.paused {
            event_loop.set_control_flow(ControlFlow::WaitUntil(Instant::now() + PLAY_CHECK));
        } else {
            event_loop.set_control_flow(ControlFlow::Wait);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downloads_come_after_one_two_four_frames_up_to_thirty_and_anew_for_a_new_field() {
        let mut reference: Option<Reference> = None;
        let mut downloads = Vec::new();
        for frame in 0..100 {
            if let Some(every) = next_download(reference.as_ref(), Some(Field::Speed)) {
                downloads.push(frame);
                reference = Some(Reference {
                    particles: Particles::default(),
                    field: Some(Field::Speed),
                    age: 0,
                    every,
                });
            }
            reference.as_mut().unwrap().age += 1;
        }
        assert_eq!(downloads, [0, 1, 3, 7, 15, 31, 61, 91]);
        assert_eq!(
            next_download(reference.as_ref(), Some(Field::Density)),
            Some(1)
        );
        assert_eq!(next_download(None, Some(Field::Speed)), Some(1));
    }
}
