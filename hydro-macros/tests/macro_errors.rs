//! `hydro_model!` turns `.hyd` problems into compile errors that quote
//! `file:line:column` and the message (trybuild compile-fail tests; the
//! expected compiler output is in `tests/ui/*.stderr`).
//!
//! The cases live here, in the macro's own crate, and call
//! `hydro_macros::hydro_model!` rather than the `hydro::hydro_model!`
//! re-export: trybuild builds every dependency of the crate under test in
//! its own target directory, and this crate's are few (the compiler
//! front end), where the tests crate's are the whole runtime and the
//! compiled models. The message is the same either way: the macro emits
//! it before any runtime path is involved.

#[test]
fn hyd_errors_become_compile_errors() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
}
