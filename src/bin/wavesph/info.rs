//! `wavesph info`: the version, the features and each backend's device.

use crate::backends::{with_backend, BackendChoice, OnBackend};
use std::io::Write;
use wavesph::backend::Backend;

/// Asks a backend for its device.
struct Device;

impl OnBackend for Device {
    type Output = String;
    fn run<B: Backend>(self, backend: B) -> anyhow::Result<String> {
        Ok(backend.device())
    }
}

/// Prints the version, features and backends.
pub fn info(out: &mut dyn Write) -> anyhow::Result<()> {
    let features: Vec<&str> = [
        ("wgpu", cfg!(feature = "wgpu")),
        ("cuda", cfg!(feature = "cuda")),
    ]
    .into_iter()
    .filter_map(|(name, on)| on.then_some(name))
    .collect();
    writeln!(out, "wavesph {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(
        out,
        "features: {}",
        if features.is_empty() {
            "none".to_string()
        } else {
            features.join(", ")
        }
    )?;
    writeln!(out, "backends:")?;
    for choice in BackendChoice::CONCRETE {
        match with_backend(choice, Device) {
            Ok(device) => writeln!(out, "  {:<5} {device}", choice.name())?,
            Err(why) => writeln!(out, "  {:<5} unavailable: {why}", choice.name())?,
        }
    }
    #[cfg(feature = "wgpu")]
    {
        let adapters = wavesph::backend::wgpu::adapters();
        writeln!(
            out,
            "wgpu adapters:{}",
            if adapters.is_empty() { " none" } else { "" }
        )?;
        for a in adapters {
            writeln!(out, "  {} ({}, {:?})", a.name, a.backend, a.device_type)?;
        }
    }
    Ok(())
}
