//! Batches of device-resident steps as CUDA graphs ([`CUDA_GRAPH_VAR`], README "GPU switches"):
//! from [`Backend::begin_batch`](crate::backend::Backend::begin_batch) to
//! [`Backend::end_batch`](crate::backend::Backend::end_batch) the backend's stream captures its work
//! (cuStreamBeginCapture) instead of running it; the batch's end instantiates the captured
//! graph, or updates an executable graph kept from an earlier batch of the same shape
//! (cuGraphExecUpdate, far cheaper than instantiating), and launches it: one host call for the
//! batch's launches (9 to 16 a step), which the device runs without the gaps between launches
//! enqueued one by one.
//!
//! What a captured batch holds: its stages enqueue kernel launches on the stream and nothing
//! else (the sort keeps its kept count on the device, every stage reads dt through a pointer,
//! `record_step` writes the records), and `start_batch` grows the records and uploads the first
//! dt before the capture begins. The capture is thread-local (CU_STREAM_CAPTURE_MODE_THREAD_LOCAL):
//! an allocation or synchronous call that slips into a batch fails on this thread
//! (CUDA_ERROR_STREAM_CAPTURE_UNSUPPORTED) instead of running at capture time, while CUDA on
//! other threads (tests run side by side) is left alone, as global mode would not leave it; the
//! backend's `sync` and `upload` refuse while a capture is under way. Each kernel node keeps the
//! copy of its argument struct that cuLaunchKernel made at capture, so the ping-pong buffers of
//! the sorts and the scan's epochs are each step's own; a kept graph's update takes the new
//! batch's arguments.
//!
//! Where the capture fails, or a stage fails inside it, the capture is ended and its graph
//! destroyed, so that the stream runs again, and the state is put back as it was before the
//! batch ([`BatchStart`]): none of the batch ran, and the host's side of its stages (the swaps
//! of the sorts' buffer sets) is undone.
//!
//! The bindings: cust 0.3.2's `cust::sys` is cust_raw 0.11.3, generated from CUDA 11.4's
//! cuda.h. It declares cuStreamBeginCapture_v2, cuStreamEndCapture, cuGraphGetNodes,
//! cuGraphInstantiateWithFlags, cuGraphLaunch, cuGraphExecDestroy and cuGraphDestroy as CUDA 12
//! and 13 still have them, and cuGraphExecUpdate in its CUDA 11 form (graph exec, graph, error
//! node out, result out). CUDA 12 gave cuGraphExecUpdate a result-info struct instead, exported
//! as cuGraphExecUpdate_v2, which cuda.h's cuGraphExecUpdate names since; drivers keep exporting
//! the CUDA 11 form under the old name for binaries built against 11.x (the 535 libcuda this
//! builds against exports both, `nm -D`). The CUDA 11 form is the one used here: the binary then
//! needs no symbol that cust's own do not.
//!
//! [`CUDA_GRAPH_VAR`]: crate::backend::switches::CUDA_GRAPH_VAR

use super::{CudaState, FieldBuffer};
use crate::particles::FluidField;
use anyhow::{anyhow, bail, ensure};
use cust::stream::Stream;
use cust::sys;
use std::ptr::null_mut;

/// What the graphs of a backend's batches cost so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GraphCounts {
    /// Batches launched as a graph.
    pub launched: u64,
    /// Graphs instantiated: each batch of a shape no kept graph has, or whose update the driver
    /// refused.
    pub instantiated: u64,
    /// Batches launched through an update of a kept graph.
    pub updated: u64,
}

/// Executable graphs kept, by shape: a run's batches take K steps, but fewer where a frame or
/// the run's end comes first, so a few shapes recur.
const KEPT_SHAPES: usize = 4;

/// The executable graphs kept, by shape (the captured graph's node count: its steps times the
/// launches of a step), the most recently launched last; at most [`KEPT_SHAPES`].
#[derive(Debug)]
struct Kept<T>(Vec<(usize, T)>);

impl<T> Kept<T> {
    /// The graph kept for `nodes` nodes, taken out.
    fn take(&mut self, nodes: usize) -> Option<T> {
        let i = self.0.iter().position(|(n, _)| *n == nodes)?;
        Some(self.0.remove(i).1)
    }

    /// Keeps `graph` for `nodes` nodes as the most recently launched; returns the least recently
    /// launched where that makes more than [`KEPT_SHAPES`].
    fn put(&mut self, nodes: usize, graph: T) -> Option<T> {
        self.0.push((nodes, graph));
        (self.0.len() > KEPT_SHAPES).then(|| self.0.remove(0).1)
    }
}

/// Whether cuGraphExecUpdate's `r` updated the graph (true) or refused the new one (false: a
/// changed topology, node type, function or parameter it cannot update, which instantiating
/// the new graph answers); an error for any other failure.
fn updated(r: sys::CUresult, result: sys::CUgraphExecUpdateResult) -> anyhow::Result<bool> {
    match r {
        sys::cudaError_enum::CUDA_SUCCESS => Ok(true),
        sys::cudaError_enum::CUDA_ERROR_GRAPH_EXEC_UPDATE_FAILURE => Ok(false),
        _ => bail!("cuda graph: updating a batch's graph: {r:?} ({result:?})"),
    }
}

fn check(r: sys::CUresult, what: &str) -> anyhow::Result<()> {
    match r {
        sys::cudaError_enum::CUDA_SUCCESS => Ok(()),
        _ => bail!("cuda graph: {what}: {r:?}"),
    }
}

/// A captured graph, destroyed when dropped.
struct Graph(sys::CUgraph);

impl Graph {
    fn nodes(&self) -> anyhow::Result<usize> {
        let mut n = 0;
        // SAFETY: a null node array asks for the count alone.
        check(
            unsafe { sys::cuGraphGetNodes(self.0, null_mut(), &mut n) },
            "counting a batch's nodes",
        )?;
        Ok(n)
    }
}

impl Drop for Graph {
    fn drop(&mut self) {
        // SAFETY: the graph is this value's; nothing refers to it once an executable graph
        // has been made of it.
        unsafe { sys::cuGraphDestroy(self.0) };
    }
}

/// An executable graph, destroyed when dropped (launches already enqueued run on).
#[derive(Debug)]
struct Exec(sys::CUgraphExec);

impl Exec {
    fn instantiate(graph: &Graph) -> anyhow::Result<Self> {
        let mut exec = null_mut();
        // SAFETY: `graph` is a complete captured graph.
        check(
            unsafe { sys::cuGraphInstantiateWithFlags(&mut exec, graph.0, 0) },
            "instantiating a batch's graph",
        )?;
        Ok(Self(exec))
    }

    /// Makes this the executable graph of `graph`, which the driver may refuse (false).
    fn update(&self, graph: &Graph) -> anyhow::Result<bool> {
        let mut node = null_mut();
        let mut result = sys::CUgraphExecUpdateResult::CU_GRAPH_EXEC_UPDATE_SUCCESS;
        // SAFETY: both are this context's; the CUDA 11 signature (module doc).
        let r = unsafe { sys::cuGraphExecUpdate(self.0, graph.0, &mut node, &mut result) };
        updated(r, result)
    }
}

impl Drop for Exec {
    fn drop(&mut self) {
        // SAFETY: the executable graph is this value's.
        unsafe { sys::cuGraphExecDestroy(self.0) };
    }
}

/// The graphs of a backend's batches on its stream: the capture under way, if any, and the
/// executable graphs kept for the next batches.
#[derive(Debug)]
pub(super) struct BatchGraphs {
    stream: sys::CUstream,
    capturing: bool,
    kept: Kept<Exec>,
    counts: GraphCounts,
}

impl BatchGraphs {
    /// The graphs of batches on `stream`, which must outlive them (the backend drops them
    /// first).
    pub fn new(stream: &Stream) -> Self {
        Self {
            stream: stream.as_inner(),
            capturing: false,
            kept: Kept(Vec::new()),
            counts: GraphCounts::default(),
        }
    }

    pub fn capturing(&self) -> bool {
        self.capturing
    }

    pub fn counts(&self) -> GraphCounts {
        self.counts
    }

    /// Starts capturing the stream's work.
    pub fn begin(&mut self) -> anyhow::Result<()> {
        ensure!(
            !self.capturing,
            "cuda graph: a batch's capture begins while another's is under way"
        );
        let mode = sys::CUstreamCaptureMode::CU_STREAM_CAPTURE_MODE_THREAD_LOCAL;
        // SAFETY: the stream is the backend's, not capturing.
        check(
            unsafe { sys::cuStreamBeginCapture_v2(self.stream, mode) },
            "beginning the capture of a batch",
        )?;
        self.capturing = true;
        Ok(())
    }

    /// Ends the capture and launches its graph, through a kept graph of its shape where the
    /// driver updates that one, else instantiated.
    pub fn end_and_launch(&mut self) -> anyhow::Result<()> {
        let graph = self.end()?;
        let nodes = graph.nodes()?;
        let exec = match self.kept.take(nodes) {
            Some(exec) if exec.update(&graph)? => {
                self.counts.updated += 1;
                exec
            }
            _ => {
                self.counts.instantiated += 1;
                Exec::instantiate(&graph)?
            }
        };
        // SAFETY: the executable graph and the stream are this context's.
        check(
            unsafe { sys::cuGraphLaunch(exec.0, self.stream) },
            "launching a batch's graph",
        )?;
        self.counts.launched += 1;
        drop(self.kept.put(nodes, exec));
        Ok(())
    }

    /// Ends the capture under way, if any, and destroys what it captured.
    pub fn abort(&mut self) {
        if self.capturing {
            drop(self.end());
        }
    }

    fn end(&mut self) -> anyhow::Result<Graph> {
        ensure!(
            self.capturing,
            "cuda graph: the end of a batch whose capture did not begin"
        );
        self.capturing = false;
        let mut graph = null_mut();
        // SAFETY: the stream is capturing, begun on this thread.
        let r = unsafe { sys::cuStreamEndCapture(self.stream, &mut graph) };
        let graph = (!graph.is_null()).then_some(Graph(graph));
        match (r, graph) {
            (sys::cudaError_enum::CUDA_SUCCESS, Some(graph)) => Ok(graph),
            (r, _) => Err(anyhow!(
                "cuda graph: ending the capture of a batch: {r:?} (an operation a graph cannot \
                 hold, a synchronisation or an allocation, ran inside the batch)"
            )),
        }
    }
}

impl Drop for BatchGraphs {
    fn drop(&mut self) {
        self.abort();
    }
}

/// The device address of a fluid field's buffer, which tells the two buffers of a field apart.
fn address(buffer: &FieldBuffer) -> u64 {
    match buffer {
        FieldBuffer::Vec4(b) => b.as_device_ptr().as_raw(),
        FieldBuffer::Scalar(b) => b.as_device_ptr().as_raw(),
    }
}

/// What the host's side of a batch's stages changes in a state, as it was when the batch began:
/// which buffer of each pair held each fluid field, the boundary and the sub-particles' rows,
/// and the sorts' counts. Restoring it undoes a batch none of whose work ran.
#[derive(Debug)]
pub(super) struct BatchStart {
    fluid: [u64; FluidField::COUNT],
    boundary: u64,
    rows: Option<u64>,
    n_fluid: usize,
    removed: u32,
    left: Option<(usize, usize)>,
}

impl BatchStart {
    pub fn of(s: &CudaState) -> Self {
        Self {
            fluid: FluidField::ALL.map(|f| address(&s.fluid[f])),
            boundary: s.boundary.pos.as_device_ptr().as_raw(),
            rows: s.subparticles.as_ref().map(|b| b.rows_address()),
            n_fluid: s.n_fluid,
            removed: s.removed,
            left: s.left,
        }
    }

    /// Puts `s` back as it was, its batch ended.
    pub fn restore(self, s: &mut CudaState) {
        for f in FluidField::ALL {
            if address(&s.fluid[f]) != self.fluid[f as usize] {
                std::mem::swap(&mut s.fluid[f], &mut s.fluid_spare[f]);
            }
        }
        if s.boundary.pos.as_device_ptr().as_raw() != self.boundary {
            std::mem::swap(&mut s.boundary, &mut s.boundary_spare);
        }
        if let (Some(b), Some(rows)) = (&mut s.subparticles, self.rows) {
            if b.rows_address() != rows {
                b.swap_rows();
            }
        }
        s.n_fluid = self.n_fluid;
        s.removed = self.removed;
        s.left = self.left;
        s.batch = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sys::cudaError_enum as E;
    use sys::CUgraphExecUpdateResult as U;

    #[test]
    fn a_kept_graph_is_found_by_its_shape_and_the_least_recently_launched_goes_first() {
        let mut kept = Kept(Vec::new());
        assert_eq!(kept.put(160, 'a'), None);
        assert_eq!(kept.take(150), None, "no graph of 150 nodes");
        assert_eq!(kept.take(160), Some('a'));
        assert_eq!(kept.take(160), None, "taken out while it runs");
        for (nodes, g) in [(160, 'a'), (150, 'b'), (140, 'c'), (130, 'd')] {
            assert_eq!(kept.put(nodes, g), None);
        }
        let a = kept.take(160).unwrap();
        assert_eq!(
            kept.put(160, a),
            None,
            "launched again: now the most recent"
        );
        assert_eq!(kept.put(120, 'e'), Some('b'));
        assert_eq!(kept.take(150), None);
        assert_eq!(kept.take(160), Some('a'));
    }

    #[test]
    fn a_refused_update_instantiates_and_any_other_failure_is_an_error() {
        assert!(updated(E::CUDA_SUCCESS, U::CU_GRAPH_EXEC_UPDATE_SUCCESS).unwrap());
        for why in [
            U::CU_GRAPH_EXEC_UPDATE_ERROR_TOPOLOGY_CHANGED,
            U::CU_GRAPH_EXEC_UPDATE_ERROR_PARAMETERS_CHANGED,
            U::CU_GRAPH_EXEC_UPDATE_ERROR_NOT_SUPPORTED,
        ] {
            assert!(!updated(E::CUDA_ERROR_GRAPH_EXEC_UPDATE_FAILURE, why).unwrap());
        }
        let e = updated(E::CUDA_ERROR_INVALID_VALUE, U::CU_GRAPH_EXEC_UPDATE_ERROR).unwrap_err();
        assert!(e.to_string().contains("CUDA_ERROR_INVALID_VALUE"), "{e}");
    }
}
