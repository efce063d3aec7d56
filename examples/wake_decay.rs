//! The decay of the moving ball's wake (paper §4, Fig. 4; issue 4): the mean turbulence energy
//! of the fluid particles in a box behind the ball's final position, frame by frame after the
//! ball stops, for runs of the moving ball written by `wavesph run`. Writes the series as CSV
//! and plots them as a PNG, relative to their value when the ball stopped and as they are.
//!
//! ```text
//! cargo run --release --example wake_decay -- --stop 0.85 --box 0.3,0.1,0.2,0.7,0.3,0.4 \
//!     --csv wake.csv --png wake.png "184k=out/wake-184k" "23k plain=out/wake-paper:energy" \
//!     "23k paper=out/wake-paper" "23k dissipative=out/wake-dissipative"
//! ```
//!
//! A series `LABEL=DIR` takes the particles' `energy` column (the wavelet energy e_0 of Eq. 4)
//! plus their `sub_energy` column (sum_L E_L, the energy of the vortex sub-particles) where the
//! frames have one; `LABEL=DIR:energy` takes `energy` alone. Times come from `DIR/stats.jsonl`.
//! For each series it prints the decay rate k of E(t) ~ exp(-k t), fitted by least squares to
//! ln E over the frames from the stop on.
//! The labels are drawn with the TrueType font at `WAVESPH_FONT`, by default DejaVu Sans at
//! /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf.

use anyhow::{bail, Context};
use glam::Vec3;
use nalgebra::{DMatrix, DVector};
use plotters::prelude::*;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use wavesph::io::frames::OutputDir;
use wavesph::io::ply;

/// One curve: where its frames are and which energy it sums.
struct Series {
    label: String,
    dir: PathBuf,
    with_sub: bool,
}

/// The mean energy in the box at one frame.
struct Sample {
    frame: u64,
    time: f64,
    count: usize,
    mean: f64,
}

fn parse_series(arg: &str) -> anyhow::Result<Series> {
    let Some((label, rest)) = arg.split_once('=') else {
        bail!("a series is LABEL=DIR or LABEL=DIR:energy, not {arg}");
    };
    let (dir, with_sub) = match rest.strip_suffix(":energy") {
        Some(dir) => (dir, false),
        None => (rest, true),
    };
    Ok(Series {
        label: label.to_string(),
        dir: PathBuf::from(dir),
        with_sub,
    })
}

/// Frame -> simulated time, from `stats.jsonl`.
fn frame_times(dir: &OutputDir) -> anyhow::Result<HashMap<u64, f64>> {
    let text = std::fs::read_to_string(dir.stats())
        .with_context(|| format!("cannot read {}", dir.stats().display()))?;
    let mut times = HashMap::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line)?;
        let (Some(frame), Some(time)) = (v["frame"].as_u64(), v["time"].as_f64()) else {
            bail!("{}: a line without frame and time", dir.stats().display());
        };
        times.insert(frame, time);
    }
    Ok(times)
}

fn samples(s: &Series, lo: Vec3, hi: Vec3, from: f64) -> anyhow::Result<Vec<Sample>> {
    let dir = OutputDir::new(&s.dir, false);
    let times = frame_times(&dir)?;
    let mut out = Vec::new();
    for frame in dir.frames()? {
        let Some(&time) = times.get(&frame) else {
            continue;
        };
        if time < from - 1e-6 {
            continue;
        }
        let points = ply::read_points(&dir.ply(frame))?;
        let column = |name: &str| {
            points
                .column(name)
                .with_context(|| format!("{}: no {name} column", dir.ply(frame).display()))
        };
        let [x, y, z] = ["x", "y", "z"].map(&column);
        let (x, y, z, e) = (x?, y?, z?, column("energy")?);
        let sub = if s.with_sub {
            points.column("sub_energy")
        } else {
            None
        };
        let (mut sum, mut count) = (0.0f64, 0usize);
        for i in 0..points.len() {
            let p = Vec3::new(x[i], y[i], z[i]);
            if p.cmpge(lo).all() && p.cmple(hi).all() {
                sum += e[i] as f64 + sub.map_or(0.0, |s| s[i] as f64);
                count += 1;
            }
        }
        out.push(Sample {
            frame,
            time,
            count,
            mean: sum / count.max(1) as f64,
        });
    }
    match out.first() {
        None => bail!("{}: no frame at or after t = {from} s", s.dir.display()),
        Some(first) if first.mean <= 0.0 => bail!(
            "{}: no energy in the box at t = {:.4} s to measure the decay against",
            s.dir.display(),
            first.time
        ),
        Some(_) => Ok(out),
    }
}

/// The decay rate k (1/s) of E(t) ~ E_0 exp(-k t) through the points (t, E): minus the slope of
/// the least-squares line through (t, ln E), solved by SVD; `None` where fewer than two points
/// have energy or their times are all equal.
fn decay_rate(points: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let (t, ln_e): (Vec<f64>, Vec<f64>) = points
        .into_iter()
        .filter(|&(_, e)| e > 0.0)
        .map(|(t, e)| (t, e.ln()))
        .unzip();
    let n = t.len();
    if n < 2 {
        return None;
    }
    let design = DMatrix::from_fn(n, 2, |i, j| if j == 0 { 1.0 } else { t[i] });
    let svd = design.svd(true, true);
    if svd.rank(1e-12 * svd.singular_values.max()) < 2 {
        return None;
    }
    let fit = svd.solve(&DVector::from_vec(ln_e), 0.0).ok()?;
    Some(-fit[1])
}

/// Draws the curves on `area`, relative to their value at the stop or, `absolute`, as they are
/// on a log scale.
fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    from: f64,
    curves: &[(String, Vec<Sample>)],
    absolute: bool,
) -> anyhow::Result<()> {
    let value = |s: &[Sample], x: &Sample| if absolute { x.mean } else { x.mean / s[0].mean };
    let points = || {
        curves
            .iter()
            .flat_map(move |(_, s)| s.iter().map(move |x| (x.time - from, value(s, x))))
    };
    let t_max = points().map(|p| p.0).fold(0.0, f64::max);
    let y_max = points().map(|p| p.1).fold(0.0, f64::max);
    let y_min = points().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let mut chart = ChartBuilder::on(area);
    chart
        .caption(
            if absolute {
                "mean energy in the wake box (m^2/s^2)"
            } else {
                "relative to its value when the ball stopped"
            },
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75);
    let colours = [BLACK, BLUE, RED, RGBColor(0, 150, 0), MAGENTA, CYAN];
    let style = |k: usize| colours[k % colours.len()].stroke_width(3);
    if absolute {
        let mut chart =
            chart.build_cartesian_2d(0.0..t_max, (0.7 * y_min..1.4 * y_max).log_scale())?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("time since the ball stopped (s)")
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()?;
        for (k, (_, s)) in curves.iter().enumerate() {
            chart.draw_series(LineSeries::new(
                s.iter().map(|x| (x.time - from, value(s, x))),
                style(k),
            ))?;
        }
    } else {
        let mut chart = chart.build_cartesian_2d(0.0..t_max, 0.0..1.05 * y_max)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("time since the ball stopped (s)")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()?;
        for (k, (label, s)) in curves.iter().enumerate() {
            chart
                .draw_series(LineSeries::new(
                    s.iter().map(|x| (x.time - from, value(s, x))),
                    style(k),
                ))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style(k)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 18))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

fn plot(
    png: &Path,
    from: f64,
    curves: &[(String, Vec<Sample>)],
    font: &'static [u8],
) -> anyhow::Result<()> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, font)
        .map_err(|_| anyhow::anyhow!("the font is not a TrueType font"))?;
    let (w, h) = (1400u32, 600u32);
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Moving ball: the wake's turbulence energy after the ball stops",
            ("sans-serif", 26),
        )?;
        let panels = root.split_evenly((1, 2));
        panel(&panels[0], from, curves, false)?;
        panel(&panels[1], from, curves, true)?;
        root.present()?;
    }
    let image = image::RgbImage::from_raw(w, h, buffer).context("the plot's pixels")?;
    image
        .save(png)
        .with_context(|| format!("cannot write {}", png.display()))?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut from, mut bounds, mut csv, mut png) = (None, None, None, None);
    let mut series = Vec::new();
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value"));
        match a.as_str() {
            "--stop" => from = Some(value("--stop")?.parse::<f64>()?),
            "--box" => {
                let v: Vec<f32> = value("--box")?
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, _>>()?;
                if v.len() != 6 {
                    bail!("--box takes xmin,ymin,zmin,xmax,ymax,zmax");
                }
                bounds = Some((Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5])));
            }
            "--csv" => csv = Some(PathBuf::from(value("--csv")?)),
            "--png" => png = Some(PathBuf::from(value("--png")?)),
            _ => series.push(parse_series(&a)?),
        }
    }
    let (Some(from), Some((lo, hi)), Some(csv), Some(png)) = (from, bounds, csv, png) else {
        bail!("usage: wake_decay --stop T --box xmin,ymin,zmin,xmax,ymax,zmax --csv F --png F LABEL=DIR[:energy]...");
    };
    let mut curves = Vec::new();
    let mut table =
        String::from("series,frame,time_s,particles_in_box,mean_energy_m2_s2,relative\n");
    for s in &series {
        let samples = samples(s, lo, hi, from)?;
        for x in &samples {
            writeln!(
                table,
                "\"{}\",{},{:.4},{},{:.6e},{:.4}",
                s.label.replace('"', "\"\""),
                x.frame,
                x.time,
                x.count,
                x.mean,
                x.mean / samples[0].mean
            )?;
        }
        match decay_rate(samples.iter().map(|x| (x.time, x.mean))) {
            Some(k) => println!(
                "{}: decay rate {k:.3} 1/s (least-squares fit of ln E over {} frames from t = {:.4} s)",
                s.label,
                samples.len(),
                samples[0].time
            ),
            None => println!("{}: too few frames with energy to fit a decay rate", s.label),
        }
        curves.push((s.label.clone(), samples));
    }
    std::fs::write(&csv, table).with_context(|| format!("cannot write {}", csv.display()))?;
    let font_path = std::env::var_os("WAVESPH_FONT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"));
    let font = std::fs::read(&font_path).with_context(|| {
        format!(
            "cannot read the font {} (set WAVESPH_FONT)",
            font_path.display()
        )
    })?;
    plot(&png, from, &curves, Box::leak(font.into_boxed_slice()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::decay_rate;

    /// An exact exponential gives its rate back, a constant gives zero, and one point or one
    /// time gives none.
    #[test]
    fn the_fit_recovers_an_exponential_rate() {
        let k = decay_rate((0..12).map(|i| {
            let t = 0.85 + 0.035 * i as f64;
            (t, 3e-4 * (-4.5 * t).exp())
        }))
        .unwrap();
        assert!((k - 4.5).abs() < 1e-9, "{k}");
        let flat = decay_rate((0..5).map(|i| (i as f64, 2.0))).unwrap();
        assert!(flat.abs() < 1e-9, "{flat}");
        assert_eq!(decay_rate([(1.0, 1.0)]), None);
        assert_eq!(decay_rate([(1.0, 1.0), (1.0, 2.0)]), None);
        assert_eq!(decay_rate([(1.0, 0.0), (2.0, 1.0)]), None);
    }

    /// The series of paper-scenes/figures/wake-decay.csv give the decay rates that
    /// paper-scenes/README.md tabulates for them, to its digits.
    #[test]
    fn the_committed_series_give_the_readme_rates() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/paper-scenes/figures/wake-decay.csv"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let rows: Vec<(String, f64, f64)> = text
            .lines()
            .skip(1)
            .map(|line| {
                let (label, rest) = line[1..].split_once("\",").unwrap();
                let cols: Vec<&str> = rest.split(',').collect();
                (
                    label.to_string(),
                    cols[1].parse().unwrap(),
                    cols[3].parse().unwrap(),
                )
            })
            .collect();
        for (label, readme) in [
            ("184k", 4.2),
            ("23k, no sub-particles", 4.5),
            ("23k, paper's model", 0.09),
            ("23k, dissipative", 4.6),
        ] {
            let series = rows.iter().filter(|r| r.0 == label).map(|r| (r.1, r.2));
            let k = decay_rate(series).unwrap();
            let digits = if readme < 1.0 { 0.005 } else { 0.05 };
            assert!((k - readme).abs() < digits, "{label}: {k} vs {readme}");
        }
    }
}
