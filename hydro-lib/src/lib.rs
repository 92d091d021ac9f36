//! hydro runtime: the model trait, the BDF solver, simulation and results.
pub use hydro_dsl as dsl;
/// Compile a `.hyd` model into a type implementing [`Model`] (see `hydro-macros`).
pub use hydro_macros::hydro_model;

pub mod model;
pub mod simulate;
pub mod solver;

pub use model::Model;
pub use simulate::{simulate, OutputTimes, SimulationOptions, Trajectory};
pub use solver::{Method, SolverError, SolverOptions, Stats, Tolerance};
#[cfg(feature = "cli")]
pub mod cli;
pub mod interpreted;
#[cfg(feature = "cli")]
pub mod plot;
#[cfg(feature = "cli")]
pub mod sweep;
