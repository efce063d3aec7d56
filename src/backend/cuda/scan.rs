//! The exclusive prefix sum of `kernels-cuda/scan.cu`, one launch by decoupled look-back, for
//! the neighbour grid's cell counts and the surface's vertex and triangle counts.

use super::args::{ExclusiveScanArgs, SCAN_ITEMS, SCAN_THREADS};
use super::launch::{alloc, ptr, Kernel};
use super::CudaBackend;
use anyhow::ensure;
use cust::memory::DeviceBuffer;
use cust::module::Module;
use std::cell::{Cell, RefCell};

/// The elements one block of `exclusive_scan` scans.
const SCAN_TILE: usize = (SCAN_THREADS * SCAN_ITEMS) as usize;

/// The largest total a scan may reach: the status words hold 30-bit values.
pub(super) const SCAN_TOTAL_LIMIT: u64 = 1 << 30;

/// The scan's kernel.
#[derive(Debug)]
pub(super) struct ScanKernel(Kernel<ExclusiveScanArgs>);

impl ScanKernel {
    pub fn find(module: &Module) -> anyhow::Result<Self> {
        Ok(Self(Kernel::find(module)?))
    }
}

/// One user's look-back state: a status word per tile, the tile ticket and the epoch of the
/// next launch. Launches of one user must be ordered (one stream).
#[derive(Debug)]
pub(super) struct ScanScratch {
    status: RefCell<DeviceBuffer<u64>>,
    ticket: DeviceBuffer<u32>,
    epoch: Cell<u32>,
}

impl ScanScratch {
    pub fn new(backend: &CudaBackend) -> anyhow::Result<Self> {
        let ticket = alloc(1)?;
        backend.upload(&ticket, 0, &[0])?;
        Ok(Self {
            status: RefCell::new(alloc(0)?),
            ticket,
            epoch: Cell::new(1),
        })
    }
}

impl CudaBackend {
    /// Enqueues `out[i] = in[0] + .. + in[i - 1]` for i in 0..=n (`out` holds n + 1, `out[n]`
    /// the total, which must stay below [`SCAN_TOTAL_LIMIT`]); `in` may be `out`; `clear`
    /// zeroes `in[..n]` as it is read.
    pub(super) fn exclusive_scan(
        &self,
        scratch: &ScanScratch,
        n: usize,
        input: &DeviceBuffer<u32>,
        out: &DeviceBuffer<u32>,
        clear: bool,
    ) -> anyhow::Result<()> {
        ensure!(
            input.len() >= n && out.len() > n,
            "scan of {n} elements from {} into {}",
            input.len(),
            out.len()
        );
        let tiles = n.div_ceil(SCAN_TILE).max(1);
        let mut status = scratch.status.borrow_mut();
        if status.len() < tiles {
            *status = alloc(tiles + tiles / 4)?;
            self.upload(&status, 0, &vec![0; status.len()])?;
            scratch.epoch.set(1);
        }
        let epoch = scratch.epoch.get();
        scratch.epoch.set(epoch.wrapping_add(1).max(1));
        let (n32, clear) = (u32::try_from(n)?, u32::from(clear));
        // SAFETY: `input` holds n, `out` n + 1; status holds a word per tile, zero or of an
        // earlier epoch, and the ticket is zero between launches.
        unsafe {
            self.launch_blocks(
                &self.scan.0,
                u32::try_from(tiles)?,
                SCAN_THREADS,
                &ExclusiveScanArgs {
                    n: n32,
                    r#in: ptr(input),
                    out: ptr(out),
                    clear,
                    status: ptr(&status),
                    ticket: ptr(&scratch.ticket),
                    epoch,
                },
            )
        }
    }
}
