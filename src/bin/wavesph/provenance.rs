//! When and from what a measurement was made, for the headers of `bench --paper` and the
//! numbers files of `figure`: the date (UTC) and the commit of the checkout the command runs
//! in (`git rev-parse` at run time; "unknown" outside a git checkout or without git).

use std::process::Command;
use std::time::SystemTime;

/// The date and the commit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Provenance {
    /// Now, as RFC 3339 in UTC to the second.
    pub date: String,
    /// The short hash of HEAD, marked when tracked files have uncommitted changes.
    pub commit: String,
}

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

impl Provenance {
    /// The date and commit now.
    pub fn now() -> Self {
        let commit = match git(&["rev-parse", "--short=12", "HEAD"]) {
            Some(hash) => match git(&["status", "--porcelain", "--untracked-files=no"]) {
                Some(changes) if !changes.is_empty() => format!("{hash} (uncommitted changes)"),
                _ => hash,
            },
            None => "unknown".to_string(),
        };
        Self {
            date: humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
            commit,
        }
    }
}
