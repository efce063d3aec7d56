//! Memory estimates checked before anything large is allocated: what the machine has free,
//! and the node count of a regular lattice, in floating point so that an absurd spacing gives
//! a large count instead of an integer overflow.

use glam::Vec3;

/// Memory a run may use: MemAvailable from /proc/meminfo, else 8 GiB.
pub fn available() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(8 << 30)
}

/// An upper bound on the nodes of a lattice of spacing `cell` over the box `[min, max]`:
/// ceil(extent / cell) + 1 along each axis.
pub fn lattice_nodes(min: Vec3, max: Vec3, cell: f32) -> f64 {
    lattice_dims(min, max, cell).iter().product()
}

/// The nodes along each axis of [`lattice_nodes`]' lattice.
pub fn lattice_dims(min: Vec3, max: Vec3, cell: f32) -> [f64; 3] {
    std::array::from_fn(|k| {
        ((max[k] as f64 - min[k] as f64) / cell as f64)
            .ceil()
            .max(0.0)
            + 1.0
    })
}

/// Whether `bytes` fit in the available memory; if not, a phrase saying what they need and
/// what there is ("need about N MiB, more than the M MiB of memory available").
pub fn fits(bytes: f64) -> Result<(), String> {
    let have = available() as f64;
    if bytes.is_finite() && bytes <= have {
        Ok(())
    } else {
        Err(format!(
            "need about {:.3e} MiB, more than the {:.0} MiB of memory available",
            bytes / 1048576.0,
            have / 1048576.0
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bound counts both end nodes and stays finite where the exact count would overflow.
    #[test]
    fn lattice_nodes_count_both_ends_and_never_overflow() {
        assert_eq!(
            lattice_nodes(Vec3::ZERO, Vec3::new(1.0, 2.0, 0.5), 0.5),
            3.0 * 5.0 * 2.0
        );
        let huge = lattice_nodes(Vec3::ZERO, Vec3::splat(1e4), 1e-30);
        assert!(huge.is_finite() && huge > 1e100, "{huge}");
        assert!(fits(huge * 24.0).is_err());
        assert!(fits(1.0).is_ok());
    }
}
