//! `wavesph render`: PNG pictures of a run's frames or of one PLY file, drawn offscreen with
//! wgpu (`wavesph::render`).

use anyhow::{bail, Context};
use glam::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};
use wavesph::backend::wgpu::NoAdapter;
use wavesph::render::input::{Source, What};
use wavesph::render::pipeline::Renderer;
use wavesph::render::{Options, DEFAULT_FOV_DEG};

/// Arguments of `wavesph render`.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// A run folder (its mesh/ and particles/ frames) or one PLY file (particles or a mesh).
    input: PathBuf,
    /// The frame to draw; the last by default.
    #[arg(long, conflicts_with = "all")]
    frame: Option<u64>,
    /// Every frame, each to OUT/NNNNNN.png.
    #[arg(long)]
    all: bool,
    /// The PNG, or the folder with --all; by default DIR/render/NNNNNN.png, or the PLY file's
    /// name with .png.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Width and height of the picture in pixels.
    #[arg(long, value_name = "WxH", default_value = "1280x720", value_parser = parse_size)]
    size: Size,
    /// What is drawn; auto: the mesh where the frame has one, else the particles.
    #[arg(long, value_enum, default_value_t = WhatArg::Auto)]
    what: WhatArg,
    /// Where the camera is (m); by default the bounds are framed from a three-quarter view.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    eye: Option<Vec3>,
    /// What the camera looks at (m); by default the centre of the bounds.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    target: Option<Vec3>,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = DEFAULT_FOV_DEG, value_parser = parse_fov)]
    fov: f32,
    /// Radius of a particle (m); by default half the particles' spacing.
    #[arg(long, value_name = "R", value_parser = parse_positive)]
    point_size: Option<f32>,
    /// The energy drawn red (m^2/s^2); by default each frame's largest.
    #[arg(long, value_name = "E", value_parser = parse_positive)]
    energy_max: Option<f32>,
    /// The background colour, sRGB bytes.
    #[arg(long, value_name = "R,G,B", default_value = "255,255,255", value_parser = parse_rgb)]
    background: Rgb,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum WhatArg {
    Auto,
    Mesh,
    Particles,
    Both,
}

#[derive(Clone, Copy)]
struct Size([u32; 2]);

#[derive(Clone, Copy)]
struct Rgb([u8; 3]);

fn parse_size(s: &str) -> Result<Size, String> {
    let parsed = s
        .split_once('x')
        .and_then(|(w, h)| Some([w.parse().ok()?, h.parse().ok()?]));
    match parsed {
        Some([w, h]) if w > 0 && h > 0 => Ok(Size([w, h])),
        _ => Err("expected WIDTHxHEIGHT in pixels, e.g. 1280x720".into()),
    }
}

fn parse_vec3(s: &str) -> Result<Vec3, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("expected X,Y,Z: {e}"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vec3::new(x, y, z)),
        _ => Err("expected three finite numbers X,Y,Z".into()),
    }
}

fn parse_rgb(s: &str) -> Result<Rgb, String> {
    let v: Vec<u8> = s
        .split(',')
        .map(|x| x.trim().parse::<u8>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("expected R,G,B from 0 to 255: {e}"))?;
    match v[..] {
        [r, g, b] => Ok(Rgb([r, g, b])),
        _ => Err("expected three numbers R,G,B from 0 to 255".into()),
    }
}

fn parse_positive(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err("expected a positive number".into()),
    }
}

fn parse_fov(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(x) if x > 0.0 && x < 180.0 => Ok(x),
        _ => Err("expected degrees between 0 and 180".into()),
    }
}

/// Draws the frames asked for and prints each PNG written.
pub fn render(args: RenderArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let source = Source::open(&args.input)?;
    let frames = source.frames()?;
    let (frames, single) = match (&source, args.all, args.frame) {
        (Source::File(_), true, _) => bail!("--all takes a run folder, not a single file"),
        (_, true, _) => (frames, false),
        (_, false, Some(f)) if !frames.contains(&f) => bail!(
            "{} has no frame {f} (it has {} to {})",
            args.input.display(),
            frames[0],
            frames[frames.len() - 1]
        ),
        (_, false, f) => (vec![f.unwrap_or(frames[frames.len() - 1])], true),
    };
    let what = match args.what {
        WhatArg::Auto => What::Auto,
        WhatArg::Mesh => What::Mesh,
        WhatArg::Particles => What::Particles,
        WhatArg::Both => What::Both,
    };
    let options = Options {
        size: args.size.0,
        background: args.background.0,
        eye: args.eye,
        target: args.target,
        fov_deg: args.fov,
        point_radius: args.point_size,
        energy_max: args.energy_max,
    };
    let renderer = Renderer::new().map_err(|e| match e.downcast::<NoAdapter>() {
        Ok(none) => anyhow::Error::new(none).context(
            "`wavesph render` needs a wgpu adapter; none was found (install Mesa lavapipe: \
             apt install mesa-vulkan-drivers, and run with WGPU_BACKEND=vulkan)",
        ),
        Err(e) => e,
    })?;
    writeln!(out, "adapter: {}", renderer.adapter())?;
    for frame in frames {
        let path = png_path(&source, &args, frame, single);
        let picture = renderer
            .render(&source.load(frame, what)?, &options)
            .with_context(|| format!("rendering frame {frame}"))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        picture
            .save(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        writeln!(out, "frame {frame}: {}", path.display())?;
    }
    Ok(())
}

/// Where a frame's PNG goes: --out itself for one frame, OUT/NNNNNN.png with --all, else
/// DIR/render/NNNNNN.png or the PLY file with .png.
fn png_path(source: &Source, args: &RenderArgs, frame: u64, single: bool) -> PathBuf {
    let name = format!("{frame:06}.png");
    match (source, &args.out, single) {
        (_, Some(out), true) => out.clone(),
        (_, Some(out), false) => out.join(name),
        (Source::Run(run), None, _) => run.root().join("render").join(name),
        (Source::File(file), None, _) => Path::new(file).with_extension("png"),
    }
}
