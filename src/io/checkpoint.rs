//! Checkpoints on disk: `DIR/checkpoints/NNNNNN.bin`, NNNNNN the step, the latest two kept.
//! A file is an 8-byte magic, a format version, the payload's length and CRC-32, then the
//! payload: [`Saved`] in postcard (serde's compact binary format, whose wire format is stable
//! from postcard 1.0 on). Files are written to a temporary name and renamed, so a run killed
//! mid-write leaves the previous checkpoint whole; a truncated or damaged file, a file of another
//! format version and a file that is not a checkpoint are reported as such, never decoded.

use crate::sim::Checkpoint;
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"WSPHCKPT";
/// 2: fluid particles carry their wavelet energy, and the parameters the turbulence's.
/// 3: fluid particles carry their vortex sub-particles, and the parameters the sub-particles'.
/// 4: fluid particles carry the synthesised velocity of the turbulence's synthesis model.
/// 5: the payload is postcard instead of bincode 2 (unmaintained, RUSTSEC-2025-0141).
/// 6: the simulation counts the fluid particles removed for leaving the domain.
/// 7: boundary particles carry their wall condition, and the parameters grew the laminar
/// viscosity and the continuity equation's.
/// 8: an emitter records that it stopped for good at the run's capacity.
const VERSION: u32 = 8;
const HEADER: usize = 8 + 4 + 8 + 4;
/// Checkpoints kept in the folder; the older one survives if the newer turns out damaged.
pub const KEEP: usize = 2;

/// What a checkpoint holds: the simulation state and the number of the last frame written
/// before it, so that a resumed run numbers its frames after it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Saved {
    /// The last frame written at or before this state.
    pub frame: u64,
    /// The simulation state.
    pub sim: Checkpoint,
}

/// The checkpoint folder of the output folder `out`.
pub fn folder(out: &Path) -> PathBuf {
    out.join("checkpoints")
}

/// Encodes a checkpoint as the bytes of its file.
pub fn to_bytes(saved: &Saved) -> anyhow::Result<Vec<u8>> {
    let payload = postcard::to_allocvec(saved).context("cannot encode the checkpoint")?;
    let mut bytes = Vec::with_capacity(HEADER + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Decodes the bytes of a checkpoint file, checking its magic, version, length and checksum.
pub fn from_bytes(bytes: &[u8]) -> anyhow::Result<Saved> {
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        bail!("not a wavesph checkpoint");
    }
    let word = |at: usize, n: usize| {
        bytes[at..at + n]
            .iter()
            .rev()
            .fold(0u64, |x, &b| (x << 8) | b as u64)
    };
    let version = word(8, 4) as u32;
    if version != VERSION {
        let by = if version < VERSION {
            "an older"
        } else {
            "a newer"
        };
        bail!(
            "written by {by} wavesph (checkpoint format version {version}); this build reads \
             version {VERSION} only: run the scene again from its start"
        );
    }
    let len = word(12, 8);
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != len {
        bail!(
            "truncated or damaged: {} payload bytes where the header says {len}",
            payload.len()
        );
    }
    if crc32fast::hash(payload) != word(20, 4) as u32 {
        bail!("damaged: the checksum does not match");
    }
    let (saved, rest) =
        postcard::take_from_bytes(payload).context("cannot decode the checkpoint")?;
    if !rest.is_empty() {
        bail!("damaged: {} bytes follow the checkpoint", rest.len());
    }
    Ok(saved)
}

/// Writes a checkpoint into `folder` (created if needed) and deletes all but the latest
/// [`KEEP`]; returns its path.
pub fn save(folder: &Path, saved: &Saved) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(folder)
        .with_context(|| format!("cannot create {}", folder.display()))?;
    let bytes = to_bytes(saved)?;
    let path = folder.join(format!("{:06}.bin", saved.sim.step));
    super::write_atomically(&path, |w| w.write_all(&bytes))?;
    let all = list(folder)?;
    for (_, old) in &all[..all.len().saturating_sub(KEEP)] {
        std::fs::remove_file(old).with_context(|| format!("cannot remove {}", old.display()))?;
    }
    Ok(path)
}

/// Reads a checkpoint file.
pub fn load(path: &Path) -> anyhow::Result<Saved> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("cannot read checkpoint {}", path.display()))?;
    from_bytes(&bytes).with_context(|| format!("checkpoint {}", path.display()))
}

/// The checkpoints in `folder` as (step, path), oldest first; none if the folder is missing.
pub fn list(folder: &Path) -> anyhow::Result<Vec<(u64, PathBuf)>> {
    let entries = match std::fs::read_dir(folder) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot list {}", folder.display())),
    };
    let mut found = Vec::new();
    for entry in entries {
        let path = entry
            .with_context(|| format!("cannot list {}", folder.display()))?
            .path();
        let step = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix(".bin"))
            .filter(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|s| s.parse().ok());
        if let Some(step) = step {
            found.push((step, path));
        }
    }
    found.sort();
    Ok(found)
}

/// The newest checkpoint in `folder`, if any.
pub fn latest(folder: &Path) -> anyhow::Result<Option<PathBuf>> {
    Ok(list(folder)?.pop().map(|(_, p)| p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::{BoundaryParticles, FluidParticles};
    use glam::Vec3;

    fn saved(step: u64) -> Saved {
        Saved {
            frame: step / 10,
            sim: Checkpoint {
                step,
                time: step as f64 * 1e-3,
                dt: 1e-3,
                fluid: FluidParticles::at_rest(
                    vec![Vec3::new(0.1, 0.2, 0.3)],
                    vec![Vec3::new(f32::MIN_POSITIVE, -0.0, 1e-30)],
                    1000.0,
                ),
                boundary: BoundaryParticles::default(),
                emitters: vec![],
                removed: 7,
                params_bytes: vec![1, 2, 3],
            },
        }
    }

    #[test]
    fn a_checkpoint_reads_back_bit_for_bit() {
        let s = saved(40);
        let back = from_bytes(&to_bytes(&s).unwrap()).unwrap();
        assert_eq!(back.frame, 4);
        assert_eq!(back.sim.step, 40);
        assert_eq!(back.sim.time.to_bits(), s.sim.time.to_bits());
        assert_eq!(back.sim.fluid, s.sim.fluid);
        assert_eq!(back.sim.fluid.velocity[0].y.to_bits(), (-0.0f32).to_bits());
        assert_eq!(back.sim.params_bytes, s.sim.params_bytes);
    }

    #[test]
    fn the_folder_keeps_the_latest_two_and_latest_finds_the_newest() {
        let dir = tempfile::tempdir().unwrap();
        let folder = folder(dir.path());
        assert_eq!(latest(&folder).unwrap(), None, "no folder yet");
        for step in [5, 100, 20, 1_000_000] {
            save(&folder, &saved(step)).unwrap();
        }
        let steps: Vec<u64> = list(&folder).unwrap().into_iter().map(|(s, _)| s).collect();
        assert_eq!(steps, [100, 1_000_000], "sorted by step, not by name");
        assert_eq!(latest(&folder).unwrap(), Some(folder.join("1000000.bin")));
        let leftovers = std::fs::read_dir(&folder).unwrap().count();
        assert_eq!(leftovers, 2, "no temporary file stays behind");
    }

    #[test]
    fn truncated_damaged_and_foreign_files_are_named_as_such() {
        let bytes = to_bytes(&saved(10)).unwrap();
        let err = |b: &[u8]| from_bytes(b).unwrap_err().to_string();
        assert!(err(&bytes[..bytes.len() - 3]).contains("truncated"));
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert!(err(&flipped).contains("checksum"));
        assert!(err(b"PK\x03\x04 a zip file, say").contains("not a wavesph checkpoint"));
        assert!(err(b"").contains("not a wavesph checkpoint"));
        let dir = tempfile::tempdir().unwrap();
        let e = load(&dir.path().join("000001.bin")).unwrap_err();
        assert!(format!("{e:#}").contains("cannot read checkpoint"), "{e:#}");
    }

    /// A checkpoint that wavesph wrote in format version 4 (bincode 2), of two steps of eight
    /// particles in a box, and a file of a future version: both refused by their version,
    /// with what to do, before their payload is looked at.
    #[test]
    fn checkpoints_of_another_format_version_are_refused() {
        let old = include_bytes!("../../tests/data/checkpoint-v4.bin");
        let e = from_bytes(old).unwrap_err().to_string();
        assert!(e.contains("an older wavesph"), "{e}");
        assert!(e.contains("format version 4"), "{e}");
        assert!(e.contains(&format!("reads version {VERSION} only")), "{e}");
        let mut newer = to_bytes(&saved(10)).unwrap();
        newer[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
        let e = from_bytes(&newer).unwrap_err().to_string();
        assert!(e.contains("a newer wavesph"), "{e}");
    }
}
