//! Everything a run writes and reads back: particle and mesh files (PLY, legacy VTK), the
//! per-frame statistics, checkpoints, and the folder layout that holds them.
//!
//! ```text
//! DIR/particles/000000.ply   frame 0 = the initial state, then one frame every K steps
//! DIR/particles/000000.vtk   the same frame as legacy VTK, with --vtk
//! DIR/stats.jsonl            one JSON object per frame
//! DIR/checkpoints/NNNNNN.bin the latest two checkpoints, named by step
//! ```

pub mod checkpoint;
pub mod frames;
pub mod obj;
pub mod ply;
pub mod points;
pub mod stats;
pub mod vtk;

use anyhow::Context;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Whether a mesh to write has normals: none, or one per vertex (an error otherwise).
fn has_normals(mesh: &crate::mesh::Mesh) -> std::io::Result<bool> {
    let (normals, vertices) = (mesh.normals.len(), mesh.vertices.len());
    if normals != 0 && normals != vertices {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("the mesh has {normals} normals for {vertices} vertices"),
        ));
    }
    Ok(normals != 0)
}

/// Writes `path` through a temporary file beside it that is renamed over `path` only once
/// `write` has succeeded and the data is on disk, so that a crash never leaves half a file.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> anyhow::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let result = (|| -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}
