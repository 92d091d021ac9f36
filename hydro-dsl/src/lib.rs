//! The `.hyd` language and its compiler front end.
//!
//! The pipeline is a sequence of phases, each a module with its own data type
//! (see ARCHITECTURE.md at the repository root):
//!
//! - [`syntax`]: text → [`ast::StoredDefinition`] (pest grammar, error recovery)
//! - [`printer`]: AST → canonical `.hyd` text
//! - [`diagnostic`]: errors as values, rendered with `file:line:column`
//! - [`source`]: source files, spans, line/column lookup
//! - [`check`]: checks of a parsed file that need no other file
//! - [`library`]: the class tree of a library path, Modelica's lookup
//! - [`flatten`]: instantiation and flattening → [`flat::FlatModel`]
//! - [`analysis`]: matching, BLT sorting, symbolic solving → [`analysis::Sorted`]
//! - [`ir`]: the tape (one IR for both backends), Jacobian, interpreter
//! - [`codegen`]: the tape as straight-line Rust (the native backend)

pub mod analysis;
pub mod ast;
pub mod check;
pub mod codegen;
pub mod diagnostic;
pub mod flat;
pub mod flatten;
pub mod ir;
pub mod library;
pub mod printer;
mod scan;
pub mod source;
pub mod syntax;

pub use diagnostic::{Diagnostic, Severity};
pub use source::{FileId, SourceMap, Span};
