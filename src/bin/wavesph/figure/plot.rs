//! What the figures share: the font of their text (DejaVu Sans, compiled in from `dejavu`,
//! the font of `wavesph render`'s labels, so that no system font is needed), a picture drawn into a buffer
//! and saved as PNG, and the numbers files beside it.

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The font family the figures' text names.
pub const FONT: &str = "sans-serif";

/// Draws a `w` x `h` picture on white with `draw` and saves it as PNG at `path`.
pub fn png(
    path: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| anyhow::anyhow!("the compiled-in font is not a TrueType font"))?;
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    image::RgbImage::from_raw(w, h, buffer)
        .context("the picture's pixels")?
        .save(path)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The ticks of a logarithmic axis from `lo` to `hi`: 1, 2 and 5 times the powers of ten
/// between them.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut ticks = Vec::new();
    let mut decade = 10f64.powf(lo.log10().floor());
    while decade <= hi {
        for m in [1.0, 2.0, 5.0] {
            let t = m * decade;
            if (lo..=hi).contains(&t) {
                ticks.push(t);
            }
        }
        decade *= 10.0;
    }
    ticks
}

/// Writes a numbers file.
pub fn write(path: &Path, contents: &str) -> anyhow::Result<()> {
    std::fs::write(path, contents).with_context(|| format!("cannot write {}", path.display()))
}

/// A CSV field: quoted, its quotes doubled.
pub fn csv_text(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}
