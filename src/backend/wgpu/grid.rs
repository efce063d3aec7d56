//! The counting sort of [`crate::sph::grid`] on the device (`shaders-wgsl/grid.wgsl`): count
//! per cell, a multi-pass block scan of the counts, scatter, and a gather of every field.

use super::device::{Bound, Gpu, Kernel};
use crate::gpu::ParticleSet;
use wgpu::Buffer;

const SOURCE: &str = include_str!("../../../shaders-wgsl/grid.wgsl");

/// The fields of one particle set, positions first: those of vec4 and those of 4-byte
/// scalars. `reorder` moves the first [`REORDER_VEC4`] and [`REORDER_SCALAR`] of them,
/// `reorder_vec4` and `reorder_scalar` each further one.
#[derive(Clone)]
pub(super) struct Fields {
    pub vec4: Vec<Buffer>,
    pub scalar: Vec<Buffer>,
}

/// The vec4 fields `reorder` moves (`grid.wgsl`'s `src_v0..2`).
const REORDER_VEC4: usize = 3;
/// The scalar fields `reorder` moves (`grid.wgsl`'s `src_s0..1`).
const REORDER_SCALAR: usize = 2;

/// The element sizes of the vec4 and the scalar fields (bytes).
const FIELD_BYTES: [u64; 2] = [16, 4];

/// The pipelines of `grid.wgsl`.
pub(super) struct GridShader {
    count: Kernel,
    scan: Kernel,
    add: Kernel,
    scatter: Kernel,
    reorder: Kernel,
    reorder_vec4: Kernel,
    reorder_scalar: Kernel,
    /// Elements one `scan_blocks` workgroup scans.
    scan_block: u32,
}

/// One set's sort: its scratch buffers and bound kernels. `start` holds, after a sort, the
/// first sorted index of each cell, then that of the particles outside the domain (which a
/// sort that removes them counts past the last cell) and the count.
pub(super) struct CellSort {
    set: Buffer,
    start: Buffer,
    order: Buffer,
    fields: Fields,
    scratch: Fields,
    count: Bound,
    scan: BlockScan,
    scatter: Bound,
    reorder: Bound,
    /// One kernel per field beyond those `reorder` moves.
    reorder_more: Vec<Bound>,
}

impl GridShader {
    pub fn new(gpu: &Gpu) -> anyhow::Result<Self> {
        let m = gpu.module("grid.wgsl", SOURCE)?;
        Ok(Self {
            count: m.kernel(gpu, "count_cells")?,
            scan: m.kernel(gpu, "scan_blocks")?,
            add: m.kernel(gpu, "add_block_offsets")?,
            scatter: m.kernel(gpu, "scatter")?,
            reorder: m.kernel(gpu, "reorder")?,
            reorder_vec4: m.kernel(gpu, "reorder_vec4")?,
            reorder_scalar: m.kernel(gpu, "reorder_scalar")?,
            scan_block: m.constant("SCAN_BLOCK")?,
        })
    }

    /// The sort of a set of up to `capacity` particles whose fields are `fields` (positions
    /// first) over `cells` cells, with the parameters' uniform `params`.
    pub fn cell_sort(
        &self,
        gpu: &Gpu,
        params: &Buffer,
        fields: Fields,
        capacity: usize,
        cells: usize,
    ) -> anyhow::Result<CellSort> {
        let n = capacity as u64;
        let set = gpu.uniform("set", std::mem::size_of::<ParticleSet>() as u64);
        let keys = gpu.storage("keys", 4 * n);
        let ranks = gpu.storage("ranks", 4 * n);
        let order = gpu.storage("order", 4 * n);
        anyhow::ensure!(
            fields.vec4.len() >= REORDER_VEC4 && fields.scalar.len() >= REORDER_SCALAR,
            "wgpu: the sort moves at least {REORDER_VEC4} vec4 and {REORDER_SCALAR} scalar fields, \
             a set has {} and {}",
            fields.vec4.len(),
            fields.scalar.len()
        );
        let [vec4_bytes, scalar_bytes] = FIELD_BYTES;
        let scratch = Fields {
            vec4: (0..fields.vec4.len())
                .map(|_| gpu.storage("sort scratch", vec4_bytes * n))
                .collect(),
            scalar: (0..fields.scalar.len())
                .map(|_| gpu.storage("sort scratch", scalar_bytes * n))
                .collect(),
        };
        // The counts, that of the particles outside the domain, and one extra entry, which the
        // scan turns into the total.
        let start = gpu.storage_u32s("cell scan", cells as u32 + 2);
        let scan = self.block_scan(gpu, &start, cells as u32 + 2)?;
        let (f, s) = (&fields, &scratch);
        let more = |kernel: &Kernel, (src, dst): (u32, u32), from: &[Buffer], to: &[Buffer]| {
            from.iter()
                .zip(to)
                .map(|(from, to)| {
                    kernel.bind(gpu, &[(1, &set), (9, &order), (src, from), (dst, to)])
                })
                .collect::<anyhow::Result<Vec<_>>>()
        };
        let mut reorder_more = more(
            &self.reorder_vec4,
            (20, 22),
            &f.vec4[REORDER_VEC4..],
            &s.vec4[REORDER_VEC4..],
        )?;
        reorder_more.extend(more(
            &self.reorder_scalar,
            (21, 23),
            &f.scalar[REORDER_SCALAR..],
            &s.scalar[REORDER_SCALAR..],
        )?);
        Ok(CellSort {
            count: self.count.bind(
                gpu,
                &[
                    (0, params),
                    (1, &set),
                    (2, &f.vec4[0]),
                    (3, &keys),
                    (4, &ranks),
                    (5, &start),
                ],
            )?,
            scatter: self.scatter.bind(
                gpu,
                &[(1, &set), (3, &keys), (4, &ranks), (8, &start), (9, &order)],
            )?,
            reorder: self.reorder.bind(
                gpu,
                &[
                    (1, &set),
                    (9, &order),
                    (10, &f.vec4[0]),
                    (11, &f.vec4[1]),
                    (12, &f.vec4[2]),
                    (13, &f.scalar[0]),
                    (14, &f.scalar[1]),
                    (15, &s.vec4[0]),
                    (16, &s.vec4[1]),
                    (17, &s.vec4[2]),
                    (18, &s.scalar[0]),
                    (19, &s.scalar[1]),
                ],
            )?,
            scan,
            reorder_more,
            set,
            start,
            order,
            fields,
            scratch,
        })
    }

    /// The exclusive scan, in place, of `data`, which holds exactly `len` u32s (the kernels
    /// take each level's length from its binding): level 0 is `data`, each next level holds the
    /// totals of the blocks of the one before, down to a single block's total.
    pub fn block_scan(&self, gpu: &Gpu, data: &Buffer, len: u32) -> anyhow::Result<BlockScan> {
        let mut lens = vec![len];
        let mut buffers = vec![data.clone()];
        let mut n = len;
        while n > 1 {
            n = n.div_ceil(self.scan_block);
            lens.push(n);
            buffers.push(gpu.storage_u32s("block sums", n));
        }
        let levels = lens
            .iter()
            .zip(buffers.windows(2))
            .map(|(&len, p)| {
                let pair = [(6, &p[0]), (7, &p[1])];
                Ok((len, self.scan.bind(gpu, &pair)?, self.add.bind(gpu, &pair)?))
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(BlockScan {
            levels,
            block: self.scan_block,
        })
    }

    /// Sorts the first `n` particles of a set by cell, in one submission: the sorted fields
    /// are gathered into scratch buffers and copied back, so that every bind group of the
    /// state stays valid. With `remove_outside`, the particles outside the domain sort after
    /// every cell, to the end.
    pub fn sort(
        &self,
        gpu: &Gpu,
        sort: &CellSort,
        n: u32,
        remove_outside: bool,
    ) -> anyhow::Result<()> {
        gpu.write(
            &sort.set,
            0,
            bytemuck::bytes_of(&ParticleSet {
                n,
                remove_outside: u32::from(remove_outside),
                pad: [0; 2],
            }),
        );
        let mut enc = gpu.encoder("sort");
        enc.clear_buffer(&sort.start, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            sort.count.threads(&mut pass, n);
            sort.scan.encode(&mut pass);
            sort.scatter.threads(&mut pass, n);
            sort.reorder.threads(&mut pass, n);
            for more in &sort.reorder_more {
                more.threads(&mut pass, n);
            }
        }
        let (scratch, fields) = (&sort.scratch, &sort.fields);
        let kinds = [
            (&scratch.vec4, &fields.vec4),
            (&scratch.scalar, &fields.scalar),
        ];
        for ((from, to), bytes) in kinds.into_iter().zip(FIELD_BYTES) {
            for (src, dst) in from.iter().zip(to) {
                enc.copy_buffer_to_buffer(src, 0, dst, 0, bytes * n as u64);
            }
        }
        gpu.submit(enc)?;
        Ok(())
    }
}

/// A multi-pass exclusive scan of one u32 buffer in place: each level's blocks scanned and
/// their totals written to the next level, then each level's scanned totals added back to the
/// level below. No workgroup waits on another, so it needs no forward-progress guarantee.
pub(super) struct BlockScan {
    /// Per level but the last: its length, its block scan and its add-back.
    levels: Vec<(u32, Bound, Bound)>,
    /// Elements one `scan_blocks` workgroup scans.
    block: u32,
}

impl BlockScan {
    /// Records the scan's dispatches in `pass`.
    pub fn encode(&self, pass: &mut wgpu::ComputePass) {
        for (len, scan, _) in &self.levels {
            scan.groups(pass, len.div_ceil(self.block));
        }
        // The coarsest scanned level is a single block, already final.
        for (len, _, add) in self.levels.iter().rev().skip(1) {
            add.threads(pass, *len);
        }
    }
}

impl CellSort {
    /// Cell ranges of the sorted set: `start[c]..start[c + 1]`; `start[cells]` is the count
    /// the sort kept.
    pub fn start(&self) -> &Buffer {
        &self.start
    }

    /// The last sort's order: sorted particle k is old particle `order[k]`.
    pub fn order(&self) -> &Buffer {
        &self.order
    }
}
