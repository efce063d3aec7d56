//! Pictures of a run (`wavesph render`): a frame's surface mesh, lit and see-through, its
//! particles as sprites coloured by a field of theirs, and the scene's solids where they are
//! at the frame's time, drawn offscreen with wgpu and read back as an image, so that it runs
//! headless (Mesa lavapipe in CI); then the colour bar and a note of the time and scale.
//!
//! ```text
//! DIR/mesh, DIR/particles, DIR/scene.toml or FILE.ply --input::Source::load--> Frame
//!   --solids::Solids::of (the scene at the frame's time)--> Solids
//!   --frame_camera (--eye/--target, the scene's [camera], or auto framing)--> Camera
//!   --pipeline::Renderer::render--> RgbImage --annotate--> colour bar, notes
//!   (--window::WindowSurface::present--> a window, for `wavesph view`)
//! ```

pub mod annotate;
pub mod colour;
pub mod field;
pub mod input;
#[cfg(feature = "wgpu")]
pub mod pipeline;
pub mod solids;
#[cfg(feature = "wgpu")]
pub mod window;

use anyhow::bail;
use field::{Field, Scale};
use glam::{Mat4, Vec3};
use input::Frame;
use solids::Solids;

/// The default direction from the target to the eye, a three-quarter view: 35 degrees round
/// from +z towards +x and 25 degrees above the horizon (y is up: the scenes' gravity is -y).
const AZIMUTH_DEG: f32 = 35.0;
const ELEVATION_DEG: f32 = 25.0;

/// How much room the automatic framing leaves around the bounds: corners are fitted as if
/// 5% further from the target.
const MARGIN: f32 = 1.05;

/// The default vertical field of view (degrees).
pub const DEFAULT_FOV_DEG: f32 = 35.0;

/// How a frame is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Width and height of the picture (pixels).
    pub size: [u32; 2],
    /// The background (sRGB).
    pub background: [u8; 3],
    /// Where the camera is; `None` is the scene's `[camera]` eye, else the bounds framed
    /// from the default view.
    pub eye: Option<Vec3>,
    /// What the camera looks at; `None` is the scene's `[camera]` target, else the centre of
    /// the bounds.
    pub target: Option<Vec3>,
    /// Vertical field of view (degrees); `None` is the scene's, else [`DEFAULT_FOV_DEG`].
    pub fov_deg: Option<f32>,
    /// Radius of a particle's sprite (m); `None` is half the particles' spacing.
    pub point_radius: Option<f32>,
    /// What the particles are coloured by; `None` is [`input::Particles::default_field`].
    pub colour: Option<Field>,
    /// The values at the two ends of the colour map; `None` is each frame's own range
    /// ([`Scale::of`]).
    pub range: Option<[f32; 2]>,
    /// Colours on a log scale of the field.
    pub log: bool,
    /// Draws the solids of the frame's scene.
    pub solids: bool,
    /// Draws the colour bar and the note of the time and the floor's tiles.
    pub annotate: bool,
    /// Lines of text in the top left corner, under the colour bar where they reach it (the
    /// overlay of `wavesph view`), drawn where `annotate` is.
    pub notes: Vec<String>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            size: [1280, 720],
            background: [255, 255, 255],
            eye: None,
            target: None,
            fov_deg: None,
            point_radius: None,
            colour: None,
            range: None,
            log: false,
            solids: true,
            annotate: true,
            notes: Vec::new(),
        }
    }
}

/// What the particles of `frame` are coloured by and the scale of it: `None` without
/// particles (or without any field); fails where the field asked for is not in the frame.
pub fn colouring(frame: &Frame, options: &Options) -> anyhow::Result<Option<(Field, Scale)>> {
    let Some(p) = &frame.particles else {
        return Ok(None);
    };
    let Some(field) = options.colour.or_else(|| p.default_field()) else {
        return Ok(None);
    };
    let Some(values) = p.field(field) else {
        let has: Vec<&str> = p.fields.iter().map(|(f, _)| f.name()).collect();
        bail!(
            "the frame has no {} to colour by (it has: {}){}",
            field.name(),
            if has.is_empty() {
                "none".into()
            } else {
                has.join(", ")
            },
            match field {
                Field::SubEnergy => "; sub_energy comes from a scene with [subparticles]",
                Field::Energy => "; energy comes from a scene with [turbulence]",
                _ => "",
            }
        );
    };
    Ok(Some((field, Scale::of(values, options.range, options.log))))
}

/// The solids drawn with `frame`: its scene's at its time (at t = 0 where it has none), where
/// `options` draws solids and the frame has a scene.
pub fn frame_solids(frame: &Frame, options: &Options) -> anyhow::Result<Option<Solids>> {
    match (&frame.scene, options.solids) {
        (Some(scene), true) => Ok(Some(Solids::of(scene, frame.time.unwrap_or(0.0))?)),
        _ => Ok(None),
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Bounds {
    /// The bounds of `points`, `None` when there are none.
    pub fn of(points: impl IntoIterator<Item = Vec3>) -> Option<Bounds> {
        points.into_iter().fold(None, |b, p| {
            Some(b.map_or(Bounds { min: p, max: p }, |b: Bounds| Bounds {
                min: b.min.min(p),
                max: b.max.max(p),
            }))
        })
    }

    fn union(self, other: Bounds) -> Bounds {
        Bounds {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    fn centre(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    fn corners(&self) -> impl Iterator<Item = Vec3> + '_ {
        (0..8).map(|k| {
            Vec3::select(
                glam::BVec3::new(k & 1 != 0, k & 2 != 0, k & 4 != 0),
                self.max,
                self.min,
            )
        })
    }
}

/// A perspective camera: right-handed, y up, depth 0 to 1 (wgpu's clip space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    /// Vertical field of view (radians).
    pub fov_y: f32,
    /// Width over height of the picture.
    pub aspect: f32,
    pub near: f32,
    pub far: f32,
}

impl Camera {
    /// A camera that sees `bounds`: from `eye` at `target` where given; without `eye`, from
    /// the default three-quarter view at the nearest distance where every corner of the
    /// bounds lies in the picture. Near and far planes enclose the bounds.
    pub fn framing(
        bounds: Bounds,
        aspect: f32,
        fov_y: f32,
        eye: Option<Vec3>,
        target: Option<Vec3>,
    ) -> Camera {
        let centre = bounds.centre();
        let radius = (0.5 * (bounds.max - bounds.min).length()).max(1e-6);
        let target = target.unwrap_or(centre);
        let eye = eye.unwrap_or_else(|| {
            let (az, el) = (AZIMUTH_DEG.to_radians(), ELEVATION_DEG.to_radians());
            let back = Vec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
            let right = Vec3::Y.cross(back).normalize();
            let up = back.cross(right);
            let (tan_y, tan_x) = ((0.5 * fov_y).tan(), aspect * (0.5 * fov_y).tan());
            let distance = bounds
                .corners()
                .map(|c| {
                    let o = MARGIN * (c - target);
                    o.dot(back) + (o.dot(right).abs() / tan_x).max(o.dot(up).abs() / tan_y)
                })
                .fold(0.0f32, f32::max);
            target + back * distance.max(radius)
        });
        let forward = (target - eye).normalize_or(Vec3::NEG_Z);
        let depths = bounds.corners().map(|c| (c - eye).dot(forward));
        let (nearest, farthest) =
            depths.fold((f32::MAX, f32::MIN), |(a, b), d| (a.min(d), b.max(d)));
        let far = 1.05 * farthest.max(radius);
        Camera {
            eye,
            target,
            fov_y,
            aspect,
            near: (0.95 * nearest).max(1e-3 * far),
            far,
        }
    }

    /// World to view space; the up vector is +y unless the camera looks along it.
    pub fn view(&self) -> Mat4 {
        let forward = (self.target - self.eye).normalize_or(Vec3::NEG_Z);
        let up = if forward.cross(Vec3::Y).length() < 1e-3 {
            Vec3::NEG_Z
        } else {
            Vec3::Y
        };
        Mat4::look_at_rh(self.eye, self.target, up)
    }

    /// View to clip space.
    pub fn projection(&self) -> Mat4 {
        Mat4::perspective_rh(self.fov_y, self.aspect, self.near, self.far)
    }

    /// Where `point` lands in a picture `width` pixels wide (x right, y down, in pixels), or
    /// `None` behind the camera.
    pub fn pixel(&self, point: Vec3, width: u32) -> Option<[f32; 2]> {
        let clip = self.projection() * self.view() * point.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let height = width as f32 / self.aspect;
        let ndc = clip.truncate() / clip.w;
        Some([
            0.5 * (ndc.x + 1.0) * width as f32,
            0.5 * (1.0 - ndc.y) * height,
        ])
    }
}

/// The spacing taken for a lone particle, which has no neighbour to measure it by: the 1 cm
/// of the scenes' small cases.
const LONE_SPACING: f32 = 0.01;

/// The radius of the frame's particle sprites: the option's, else half their spacing.
pub fn point_radius(frame: &Frame, options: &Options) -> f32 {
    options.point_radius.unwrap_or_else(|| {
        0.5 * frame
            .particles
            .as_ref()
            .and_then(|p| p.spacing())
            .unwrap_or(LONE_SPACING)
    })
}

/// The camera of a frame: [`Camera::framing`] of everything drawn (the mesh's vertices, the
/// particles with their sprites' radius, the solids), a unit box at the origin when nothing
/// is; the eye, target and field of view of `options`, else of the scene's `[camera]`.
pub fn frame_camera(frame: &Frame, options: &Options, solids: Option<&Solids>) -> Camera {
    let radius = point_radius(frame, options);
    let mesh = frame
        .mesh
        .as_ref()
        .and_then(|m| Bounds::of(m.vertices.iter().copied()));
    let particles = frame.particles.as_ref().and_then(|p| {
        Bounds::of(p.position.iter().copied()).map(|b| Bounds {
            min: b.min - radius,
            max: b.max + radius,
        })
    });
    let bounds = [mesh, particles, solids.and_then(Solids::bounds)]
        .into_iter()
        .flatten()
        .reduce(Bounds::union)
        .unwrap_or(Bounds {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        });
    let preset = frame.scene.as_ref().and_then(|s| s.camera.as_ref());
    let [w, h] = options.size;
    Camera::framing(
        bounds,
        w as f32 / h.max(1) as f32,
        options
            .fov_deg
            .or(preset.map(|c| c.fov))
            .unwrap_or(DEFAULT_FOV_DEG)
            .to_radians(),
        options.eye.or(preset.map(|c| c.eye.into())),
        options.target.or(preset.map(|c| c.target.into())),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_framed_box_lies_inside_the_picture_and_between_the_planes() {
        let bounds = Bounds {
            min: Vec3::new(0.0, 0.0, 0.0),
            max: Vec3::new(0.4, 0.3, 0.06),
        };
        let camera = Camera::framing(bounds, 16.0 / 9.0, 0.6, None, None);
        for c in bounds.corners() {
            let [x, y] = camera.pixel(c, 1600).unwrap();
            assert!(
                (0.0..1600.0).contains(&x) && (0.0..900.0).contains(&y),
                "{c}"
            );
            let depth = (c - camera.eye).dot((camera.target - camera.eye).normalize());
            assert!(camera.near < depth && depth < camera.far, "{c}");
        }
        let [x, y] = camera.pixel(bounds.centre(), 1600).unwrap();
        assert!((x - 800.0).abs() < 1e-2 && (y - 450.0).abs() < 1e-2);
    }

    #[test]
    fn a_camera_looking_straight_down_has_a_view() {
        let camera = Camera::framing(
            Bounds {
                min: Vec3::ZERO,
                max: Vec3::ONE,
            },
            1.0,
            0.6,
            Some(Vec3::new(0.5, 5.0, 0.5)),
            None,
        );
        assert!(camera.view().is_finite());
        assert!(camera.pixel(Vec3::splat(0.5), 100).is_some());
    }
}
