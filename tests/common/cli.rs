//! Running the `wavesph` binary from a test, and the small scene the command-line tests share.

use std::path::Path;
use std::process::{Command, Output};

/// A dam break of 15 x 15 x 6 particles in a closed box (tests/scenes/small-dam-break.toml).
pub const DAM: &str = include_str!("../scenes/small-dam-break.toml");

/// Runs `wavesph args` in `cwd`.
pub fn wavesph(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wavesph"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("the wavesph binary runs")
}

/// As [`wavesph`], with the variables `env` set.
pub fn wavesph_env(args: &[&str], cwd: &Path, env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wavesph"))
        .args(args)
        .envs(env.iter().copied())
        .current_dir(cwd)
        .output()
        .expect("the wavesph binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn assert_ok(o: &Output) {
    assert!(o.status.success(), "wavesph failed:\n{}", stderr(o));
}

/// Exits with 1, says `error`, names the problem, no panic.
pub fn assert_refused(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "exit code; stderr:\n{err}");
    assert!(!err.contains("panicked"), "wavesph panicked:\n{err}");
    assert!(err.contains("error"), "no `error` in:\n{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in:\n{err}");
    }
}
