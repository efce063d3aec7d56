//! Both Martin & Moyce (1952) observables of dam-break scenes on the CPU backend, for
//! parameter and resolution studies (paper-scenes/README.md): the surge front Z at T <= 3 and
//! the residual column height H at tau <= 2.7 (docs/validation.md "Dam break: surge front and
//! residual column"), each point and the mean relative errors.
//!
//! ```text
//! cargo run --release --example dam_break -- tests/scenes/dam-break.toml [MORE.toml ...]
//! ```

#[path = "../tests/common/dam_break.rs"]
mod dam_break;

use std::path::Path;
use std::time::Instant;
use wavesph::scene::Scene;

fn main() -> anyhow::Result<()> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        anyhow::bail!("usage: dam_break SCENE.toml [SCENE.toml ...]");
    }
    for path in paths {
        let scene = Scene::load(Path::new(&path))?;
        let start = Instant::now();
        let c = dam_break::compare(scene);
        let front: Vec<String> = c
            .front
            .iter()
            .map(|(t, s, e)| format!("T={t}: {s:.3} ({:+.1}%)", (s / e - 1.0) * 100.0))
            .collect();
        let column: Vec<String> = c
            .column
            .iter()
            .map(|(t, s, e)| format!("tau={t}: {s:.3} ({:+.1}%)", (s / e - 1.0) * 100.0))
            .collect();
        println!(
            "{path}: front mean {:.1}%, column mean {:.1}% ({:.0} s)\n  front  {}\n  column {}",
            c.front_error() * 100.0,
            c.column_error() * 100.0,
            start.elapsed().as_secs_f64(),
            front.join(", "),
            column.join(", ")
        );
    }
    Ok(())
}
