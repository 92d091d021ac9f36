//! Phase 5: the one IR both backends share.
//!
//! A sorted model is lowered to a *tape*: straight-line instructions in SSA
//! form over `f64` registers, with common subexpressions shared (hash
//! consing). Relations outside `noEvent` become zero-crossing functions and
//! read their branch from the mode vector. The Jacobian is obtained by
//! symbolic forward differentiation of the tape, which adds instructions to
//! the same tape (so f, the Jacobian and the outputs share their
//! subexpressions) and yields the sparsity pattern. Programs are the
//! instruction lists needed for each entry point (`eval`, the Jacobian, the
//! zero crossings, the outputs). The interpreter evaluates them here; the
//! native backend prints them as Rust.
//!
//! One job per file: `tape` (the data), `lower` (lowering, with the
//! checks), `events` (time events), `params` (parameter order, start
//! values), `init` (the initialization problem), `jacobian` (symbolic
//! differentiation), `interp` (the interpreter and the shared arithmetic).

mod events;
mod init;
mod interp;
mod jacobian;
mod lower;
mod params;
mod tape;

pub use interp::{eval_expr, eval_f1, eval_f2, pow};
pub use lower::lower;
pub use tape::{next_sample, sample_instant, Check, MessageOp, Op, Parameter, Reg, Relation, Tape};
