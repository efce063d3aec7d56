//! How the cost of a step grows with the particles: milliseconds per step against the fluid
//! particles of one scene at six resolutions, for every backend this build has (or the one
//! `--backend` names), on log-log axes with the line of a cost proportional to the particles
//! through each backend's largest scene, and the slope of a least-squares fit in the legend.
//! The paper's method is linear in the particles (a fixed neighbourhood each); a GPU that
//! has idle threads at the smaller scenes shows a flatter curve there.
//!
//! The scene is the moving ball with its wavelet turbulence (paper-scenes/moving-ball.toml),
//! its particle spacing set in memory: 5 cm to 1.25 cm, about 3,000 to 195,000 fluid
//! particles (the paper's 23k and 184k are 2.5 and 1.25 cm). Each point: the median of the
//! unprofiled steps after a warm-up. `--quick`: four spacings of 10 to 5.5 cm, a few steps.
//!
//! Writes `scaling.png` and `scaling.csv` (one row per backend and spacing).

use super::opts::FigureOpts;
use super::plot::{self, csv_text, log_ticks, FONT};
use crate::backends::{with_backend, BackendChoice, OnBackend};
use crate::bench::{speed, warm_up};
use crate::paper_scenes::{with_spacing, MOVING_BALL};
use crate::progress;
use indicatif::ProgressBar;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::time::Instant;
use wavesph::backend::Backend;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;

/// The spacings of the full figure (m).
const SPACINGS: [f32; 6] = [0.05, 0.04, 0.03, 0.025, 0.0175, 0.0125];
/// The spacings of `--quick` (m).
const QUICK_SPACINGS: [f32; 4] = [0.1, 0.085, 0.07, 0.055];

/// One scene timed on one backend.
#[derive(Debug, Clone)]
struct Point {
    spacing: f32,
    fluid: u32,
    boundary: u32,
    median_ms: f64,
    mean_ms: f64,
}

/// The points of one backend.
struct Series {
    backend: &'static str,
    device: String,
    points: Vec<Point>,
}

/// Times the steps of one scene.
struct TimeSteps<'a> {
    scene: Scene,
    warmup: u64,
    steps: u64,
    bar: &'a ProgressBar,
}

impl OnBackend for TimeSteps<'_> {
    type Output = (&'static str, String, Point);

    fn run<B: Backend>(self, backend: B) -> anyhow::Result<Self::Output> {
        let spacing = self.scene.particles.spacing;
        let mut sim = Simulation::new(backend, self.scene)?;
        self.bar.set_message(format!(
            "scaling: {} at {} particles",
            sim.backend().name(),
            sim.params().n_fluid
        ));
        warm_up(&mut sim, self.warmup, self.bar)?;
        let s = speed(&mut sim, self.steps, self.bar)?;
        Ok((
            sim.backend().name(),
            sim.backend().device(),
            Point {
                spacing,
                fluid: sim.params().n_fluid,
                boundary: sim.params().n_boundary,
                median_ms: s.unprofiled_median_step_ms,
                mean_ms: s.unprofiled_step_ms,
            },
        ))
    }
}

/// Times every scene on one backend.
fn series(
    choice: BackendChoice,
    scenes: &[Scene],
    (warmup, steps): (u64, u64),
    bar: &ProgressBar,
) -> anyhow::Result<Series> {
    let mut out: Option<Series> = None;
    for scene in scenes {
        let (backend, device, point) = with_backend(
            choice,
            TimeSteps {
                scene: scene.clone(),
                warmup,
                steps,
                bar,
            },
        )?;
        out.get_or_insert_with(|| Series {
            backend,
            device,
            points: Vec::new(),
        })
        .points
        .push(point);
    }
    out.ok_or_else(|| anyhow::anyhow!("no scenes"))
}

/// The least-squares slope of log(ms) against log(particles).
fn log_slope(points: &[Point]) -> f64 {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| ((p.fluid as f64).ln(), p.median_ms.ln()))
        .collect();
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = xy.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xy.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

/// Draws the log-log plot.
fn draw(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    all: &[Series],
    title: &str,
) -> anyhow::Result<()> {
    let points = all.iter().flat_map(|s| &s.points);
    let (n_lo, n_hi) = points.clone().fold((f64::MAX, 0f64), |(lo, hi), p| {
        (lo.min(p.fluid as f64), hi.max(p.fluid as f64))
    });
    let (ms_lo, ms_hi) = points.fold((f64::MAX, 0f64), |(lo, hi), p| {
        (lo.min(p.median_ms), hi.max(p.median_ms))
    });
    let x_range = (n_lo / 1.5)..(n_hi * 1.5);
    let lines: Vec<(f64, f64)> = all
        .iter()
        .filter_map(|s| s.points.iter().max_by_key(|p| p.fluid))
        .map(|p| (p.fluid as f64, p.median_ms))
        .collect();
    let linear_lo = lines
        .iter()
        .map(|&(n, ms)| ms * x_range.start / n)
        .fold(ms_lo, f64::min);
    let y_range = linear_lo.max(ms_lo / 30.0) / 1.5..ms_hi * 2.0;
    let (x_ticks, y_ticks) = (
        log_ticks(x_range.start, x_range.end),
        log_ticks(y_range.start, y_range.end),
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(
            x_range.clone().log_scale().with_key_points(x_ticks),
            y_range.log_scale().with_key_points(y_ticks),
        )?;
    chart
        .configure_mesh()
        .x_desc("fluid particles")
        .y_desc("ms per step (median)")
        .x_label_formatter(&|n| format!("{n:.0}"))
        .y_label_formatter(&|ms| format!("{ms}"))
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let colours = [
        RGBColor(200, 30, 30),
        RGBColor(30, 90, 200),
        RGBColor(0, 140, 60),
    ];
    for (k, s) in all.iter().enumerate() {
        let colour = colours[k % colours.len()];
        let data: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|p| (p.fluid as f64, p.median_ms))
            .collect();
        chart
            .draw_series(LineSeries::new(data.clone(), colour.stroke_width(3)))?
            .label(format!(
                "{} ({}): slope {:.2}",
                s.backend,
                s.device.split(" (").next().unwrap_or_default(),
                log_slope(&s.points)
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3))
            });
        chart.draw_series(data.iter().map(|&p| Circle::new(p, 5, colour.filled())))?;
        let (n, ms) = lines[k];
        let line = DashedLineSeries::new(
            [x_range.start, x_range.end].map(|x| (x, ms * x / n)),
            8,
            6,
            colour.stroke_width(1),
        );
        let series = chart.draw_series(line)?;
        if k + 1 == all.len() {
            series
                .label("cost proportional to the particles (dashed), through the largest scene")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(1))
                });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Makes the scaling figure.
pub fn scaling(opts: &FigureOpts) -> anyhow::Result<()> {
    let started = Instant::now();
    let (spacings, sizes): (&[f32], _) = if opts.quick {
        (&QUICK_SPACINGS, (2, 5))
    } else {
        (&SPACINGS, (5, 20))
    };
    let base = MOVING_BALL.load()?;
    let scenes = spacings
        .iter()
        .map(|&dp| {
            let mut scene = base.clone();
            with_spacing(&mut scene, dp);
            scene.validate(MOVING_BALL.file)?;
            Ok(scene)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let choices: Vec<BackendChoice> = match opts.backend {
        BackendChoice::Auto => BackendChoice::CONCRETE.to_vec(),
        one => vec![one],
    };
    let per_backend = scenes.len() as u64 * (sizes.0 + sizes.1);
    let bar = progress::bar(per_backend * choices.len() as u64);
    let mut all = Vec::new();
    let mut not_run = Vec::new();
    for &choice in &choices {
        let before = bar.position();
        match series(choice, &scenes, sizes, &bar) {
            Ok(s) => all.push(s),
            Err(e) if opts.backend == BackendChoice::Auto => {
                not_run.push(format!("{}: {e:#}", choice.name()));
                bar.set_position(before + per_backend);
            }
            Err(e) => return Err(e),
        }
    }
    bar.finish_and_clear();
    if all.is_empty() {
        anyhow::bail!("no backend ran: {}", not_run.join("; "));
    }

    let mut csv = String::from(
        "backend,device,spacing_m,fluid_particles,boundary_particles,median_step_ms,mean_step_ms,steps\n",
    );
    for s in &all {
        for p in &s.points {
            writeln!(
                csv,
                "{},{},{},{},{},{:.4},{:.4},{}",
                s.backend,
                csv_text(&s.device),
                p.spacing,
                p.fluid,
                p.boundary,
                p.median_ms,
                p.mean_ms,
                sizes.1
            )?;
        }
    }
    plot::write(&opts.out.join("scaling.csv"), &csv)?;
    let title = format!(
        "Moving ball with wavelet turbulence, spacing {} to {} m: ms per step",
        spacings[0],
        spacings[spacings.len() - 1]
    );
    let png = opts.out.join("scaling.png");
    plot::png(&png, (1200, 800), |root| draw(root, &all, &title))?;
    let ran: Vec<&str> = all.iter().map(|s| s.backend).collect();
    println!(
        "scaling: {} ({} in {:.1} s{})",
        png.display(),
        ran.join(", "),
        started.elapsed().as_secs_f64(),
        if not_run.is_empty() {
            String::new()
        } else {
            format!("; not run: {}", not_run.join("; "))
        }
    );
    Ok(())
}
