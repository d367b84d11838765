//! The pure core of vbi, shared by `vbi-server` and `vbi-worker`.
//!
//! - [`physics`]: a simply supported bridge (modal superposition) crossed by vehicle models over a
//!   random road, integrated with Newmark-beta (docs/physics.md).
//! - [`vehicle`]: the vehicle models, their mechanics (`M, C, K`, axles, gravity loads) apart
//!   from any bridge (docs/physics.md §2).
//! - [`scenario`]: the scenario document that describes one simulation.
//! - [`study`], [`batch`]: the study definition, grouped Sobol' indices by the Saltelli design, and
//!   batches as the unit of distributed work (docs/statistics.md).
//! - [`convergence`]: each output recomputed with finer modes, time step and road grid, and
//!   warnings where it moved (docs/physics.md §8).
//! - [`sweep`]: speed studies over speeds and bridge frequencies, their local maxima and critical
//!   frequency ratios (docs/physics.md §6.1); [`plot`]: their Fig. 5 picture as SVG.
//! - [`validation`]: field-level errors that every document reports; `limits`: the sizes every
//!   kind of study is held to.
//!
//! No I/O lives here: no threads, no sockets, no database. The binaries are the edges.

pub mod api;
pub mod batch;
pub mod convergence;
pub mod lease;
pub(crate) mod limits;
pub mod physics;
pub mod plot;
pub mod scenario;
pub mod sensitivity;
pub mod study;
pub mod sweep;
pub mod validation;
pub mod vehicle;
