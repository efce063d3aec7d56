//! Fig. 1 of the paper: the wavelet energy of a flow taken from a background grid the particle
//! velocities are projected onto (Eq. 3 and 5, top) and from the particles themselves (Eq. 6,
//! bottom), on one colour scale, with how well they agree (Pearson's r at the particles)
//! written on the picture: what `wavesph spectrum` computes
//! ([`wavesph::turbulence::comparison`]), drawn as the paper shows it.
//!
//! The flow is the moving ball (paper-scenes/moving-ball.toml, wavelet turbulence at A = 0.2)
//! at t = 1.0 s, its wake behind the ball, cut through the ball's centre (the mid-plane in z
//! of the grid). `--quick`: the same at twice the spacing, at t = 0.2 s.
//!
//! Writes `fig1.png`, `fig1.json` (the agreement and the run) and `fig1-slice.csv` (both
//! energies at every node of the picture).

use super::opts::FigureOpts;
use super::plot::{self, FONT};
use crate::backends::{with_backend, OnBackend};
use crate::paper_scenes::MOVING_BALL;
use crate::progress;
use crate::provenance::Provenance;
use crate::spectrum::node_colour;
use anyhow::Context;
use indicatif::HumanCount;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::time::Instant;
use wavesph::backend::Backend;
use wavesph::params::{SimParams, TurbulenceParams};
use wavesph::particles::FluidParticles;
use wavesph::scene::Scene;
use wavesph::sim::Simulation;
use wavesph::turbulence::comparison::{Comparison, Slice};

/// Node spacing of the background grid, in particle spacings (`wavesph spectrum`'s default).
const CELL: f32 = 0.5;

/// The frame the figure analyses, as the chosen backend left it.
struct Frame {
    backend: &'static str,
    device: String,
    fluid: FluidParticles,
    params: SimParams,
    turbulence: TurbulenceParams,
    steps: u64,
    time: f64,
}

/// Runs the scene to `time` with a progress bar.
struct RunTo {
    scene: Scene,
    time: f64,
}

impl OnBackend for RunTo {
    type Output = Frame;

    fn run<B: Backend>(self, backend: B) -> anyhow::Result<Frame> {
        let mut sim = Simulation::new(backend, self.scene)?;
        let bar = progress::bar((self.time * 1e6).ceil() as u64);
        bar.set_message(format!("fig1: moving ball on {}", sim.backend().name()));
        while sim.time() < self.time {
            sim.step()?;
            bar.set_position((sim.time() * 1e6) as u64);
        }
        bar.finish_and_clear();
        Ok(Frame {
            backend: sim.backend().name(),
            device: sim.backend().device(),
            fluid: sim.fluid()?,
            params: *sim.params(),
            turbulence: *sim
                .turbulence()
                .context("the scene has no [turbulence] table")?,
            steps: sim.steps(),
            time: sim.time(),
        })
    }
}

/// What `fig1.json` records.
#[derive(serde::Serialize)]
struct Numbers<'a> {
    #[serde(flatten)]
    provenance: Provenance,
    scene: &'static str,
    spacing_m: f32,
    backend: &'static str,
    device: &'a str,
    fluid_particles: usize,
    steps: u64,
    time_s: f64,
    amplitude: f32,
    wavelet_scale_m: f32,
    h_m: f32,
    grid_cell_m: f32,
    grid_nodes: [usize; 3],
    pearson_r: f64,
    particles_inside_grid_fluid: usize,
    mean_particle_energy: f64,
    mean_grid_energy: f64,
    peak_particle_energy: Option<f32>,
    peak_grid_energy: Option<f32>,
    peaks_apart_m: Option<f32>,
    slice_z_m: f32,
    colour_scale_top: f32,
    seconds: f64,
}

/// Draws a slice's energies as squares of their node's colour.
fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    caption: &str,
    slice: &Slice,
    values: &[Option<f32>],
) -> anyhow::Result<()> {
    let [nx, ny] = slice.dims;
    let half = 0.5 * slice.cell;
    let (x0, y0) = (slice.origin.x - half, slice.origin.y - half);
    let (x1, y1) = (x0 + nx as f32 * slice.cell, y0 + ny as f32 * slice.cell);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 22))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()?;
    chart.draw_series((0..nx * ny).map(|c| {
        let (x, y) = (
            slice.origin.x + (c % nx) as f32 * slice.cell,
            slice.origin.y + (c / nx) as f32 * slice.cell,
        );
        let [r, g, b] = node_colour(values[c], slice.top);
        Rectangle::new(
            [(x - half, y - half), (x + half, y + half)],
            RGBColor(r, g, b).filled(),
        )
    }))?;
    Ok(())
}

/// The colour bar: the energy scale 0 to `top`.
fn colour_bar(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    top: f32,
) -> anyhow::Result<()> {
    let top = if top > 0.0 { top } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(90)
        .build_cartesian_2d(0f32..1f32, 0f32..top)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("wavelet energy e (m^2/s^2)")
        .y_label_formatter(&|e| format!("{e:.1e}"))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()?;
    let steps = 200;
    chart.draw_series((0..steps).map(|k| {
        let (a, b) = (
            top * k as f32 / steps as f32,
            top * (k + 1) as f32 / steps as f32,
        );
        let [r, g, bl] = node_colour(Some(0.5 * (a + b)), top);
        Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
    }))?;
    Ok(())
}

/// Makes Fig. 1.
pub fn fig1(opts: &FigureOpts) -> anyhow::Result<()> {
    let (started, provenance) = (Instant::now(), Provenance::now());
    let (scene, time) = if opts.quick {
        (MOVING_BALL.scaled(2.0)?, 0.2)
    } else {
        (MOVING_BALL.load()?, 1.0)
    };
    let dp = scene.particles.spacing;
    let frame = with_backend(opts.backend, RunTo { scene, time })?;
    let (fluid, params, t) = (&frame.fluid, &frame.params, &frame.turbulence);
    let c = Comparison::new(fluid, params, t, CELL * dp);
    let slice = c.mid_slice(fluid, params);

    let [nx, ny] = slice.dims;
    let plot_w = 1100u32;
    let plot_h = ((plot_w as f32 * ny as f32 / nx.max(1) as f32) as u32).max(120);
    let panel_h = plot_h + 90;
    let (w, h) = (plot_w + 80 + 150, 50 + 2 * panel_h + 70);
    let title = format!(
        "Wavelet energy of the moving ball at t = {:.2} s, slice z = {:.3} m: grid (Eq. 3, 5) and particles (Eq. 6)",
        frame.time, slice.origin.z
    );
    let peaks = c.peaks_apart(fluid).map_or(String::new(), |d| {
        format!("; peaks {d:.3} m apart ({:.2} h)", d / params.h)
    });
    let agreement = format!(
        "Pearson r = {:.3} over the {} of {} particles inside the grid's fluid{peaks}",
        c.r,
        HumanCount(c.inside as u64),
        HumanCount(fluid.len() as u64)
    );
    let run = format!(
        "{} fluid particles, {} steps on {} ({}); grid nodes {:.4} m apart; grey: outside the fluid",
        HumanCount(fluid.len() as u64),
        frame.steps,
        frame.backend,
        frame.device,
        c.grid.lattice.cell
    );
    let png = opts.out.join("fig1.png");
    plot::png(&png, (w, h), |root| {
        let (top, rest) = root.split_vertically(50);
        top.draw(&Text::new(
            title.as_str(),
            (20, 15),
            (FONT, 22).into_font().color(&BLACK),
        ))?;
        let (body, foot) = rest.split_vertically(2 * panel_h);
        let (panels, bar) = body.split_horizontally(plot_w + 80);
        let (upper, lower) = panels.split_vertically(panel_h);
        panel(
            &upper,
            "grid: velocities projected (Eq. 3), transformed (Eq. 5)",
            &slice,
            &slice.grid,
        )?;
        panel(
            &lower,
            "particles: transformed directly (Eq. 6)",
            &slice,
            &slice.particles,
        )?;
        colour_bar(&bar, slice.top)?;
        foot.draw(&Text::new(
            agreement.as_str(),
            (20, 8),
            (FONT, 22).into_font().color(&BLACK),
        ))?;
        foot.draw(&Text::new(
            run.as_str(),
            (20, 40),
            (FONT, 16).into_font().color(&RGBColor(60, 60, 60)),
        ))?;
        Ok(())
    })?;

    let mut csv = String::from("x_m,y_m,grid_energy_m2_s2,particle_energy_m2_s2\n");
    let field = |v: Option<f32>| v.map_or(String::new(), |e| format!("{e:.6e}"));
    for j in 0..ny {
        for i in 0..nx {
            let k = i + nx * j;
            writeln!(
                csv,
                "{:.5},{:.5},{},{}",
                slice.origin.x + i as f32 * slice.cell,
                slice.origin.y + j as f32 * slice.cell,
                field(slice.grid[k]),
                field(slice.particles[k])
            )?;
        }
    }
    plot::write(&opts.out.join("fig1-slice.csv"), &csv)?;
    let numbers = Numbers {
        provenance,
        scene: MOVING_BALL.file,
        spacing_m: dp,
        backend: frame.backend,
        device: &frame.device,
        fluid_particles: fluid.len(),
        steps: frame.steps,
        time_s: frame.time,
        amplitude: t.amplitude,
        wavelet_scale_m: t.scale,
        h_m: params.h,
        grid_cell_m: c.grid.lattice.cell,
        grid_nodes: c.grid.lattice.dims,
        pearson_r: c.r,
        particles_inside_grid_fluid: c.inside,
        mean_particle_energy: c.mean_particles,
        mean_grid_energy: c.mean_grid,
        peak_particle_energy: c.peak_particles.map(|(_, e)| e),
        peak_grid_energy: c.peak_grid.map(|(_, e)| e),
        peaks_apart_m: c.peaks_apart(fluid),
        slice_z_m: slice.origin.z,
        colour_scale_top: slice.top,
        seconds: started.elapsed().as_secs_f64(),
    };
    plot::write(
        &opts.out.join("fig1.json"),
        &serde_json::to_string_pretty(&numbers)?,
    )?;
    println!(
        "fig1: {} (r = {:.3}, {} particles, t = {:.2} s on {}, {:.1} s)",
        png.display(),
        c.r,
        fluid.len(),
        frame.time,
        frame.backend,
        numbers.seconds
    );
    Ok(())
}
