//! `hydro_model!`: a `.hyd` model compiled to Rust at compile time.
//!
//! ```ignore
//! hydro::hydro_model!(Fig16 from "models/lifting_system.hyd");        // type = model name
//! hydro::hydro_model!(MyLift = LiftingSystem from "lifting.hyd");    // another type name
//! hydro::hydro_model!(Rig = Hydro.Examples.VolumeCompression
//!                     from "../models/Hydro/Examples/VolumeCompression.hyd"); // a library model
//! hydro::hydro_model!(Decay = Decay, r#"model Decay Real x(start = 1, fixed = true);
//!                                     equation der(x) = -x; end Decay;"#); // inline text
//! ```
//!
//! The path is relative to the using crate's `CARGO_MANIFEST_DIR`; the
//! built-in library is always on the library path, followed by the user's
//! library directories of `HYDRO_PATH` (relative entries from the crate's
//! directory; the variable is tracked, so changing it rebuilds). The macro
//! runs the whole
//! `hydro-dsl` pipeline (parse, flatten, analyse, lower) and emits the type
//! with `hydro_dsl::codegen::rust_model`. A `.hyd` error becomes a compile
//! error quoting `file:line:column` and the message; the model file and
//! every `.hyd` file of the user's library directories are tracked with
//! `include_str!`, so editing one triggers a rebuild (the built-in library
//! is embedded in `hydro-dsl`, whose rebuild does the same). The pipeline
//! runs on a thread with a large stack; the Rust is generated on the
//! macro's own thread.

use std::path::PathBuf;

use proc_macro::TokenStream;
use proc_macro2::Span;
use quote::quote;
use syn::parse::{Parse, ParseStream};
use syn::{Ident, LitStr, Token};

use hydro_dsl::library::Library;
use hydro_dsl::{analysis, codegen, diagnostic, flatten, ir};

enum Source {
    File(LitStr),
    Inline(LitStr),
}

struct Input {
    type_name: Ident,
    /// The model's full name (`Fig16`, `Hydro.Examples.VolumeCompression`).
    model: String,
    source: Source,
}

impl Parse for Input {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let type_name: Ident = input.parse()?;
        let model = if input.peek(Token![=]) {
            input.parse::<Token![=]>()?;
            if input.peek(LitStr) {
                input.parse::<LitStr>()?.value()
            } else {
                let mut parts = vec![input.parse::<Ident>()?.to_string()];
                while input.peek(Token![.]) {
                    input.parse::<Token![.]>()?;
                    parts.push(input.parse::<Ident>()?.to_string());
                }
                parts.join(".")
            }
        } else {
            type_name.to_string()
        };
        let source = if input.peek(Token![,]) {
            input.parse::<Token![,]>()?;
            Source::Inline(input.parse()?)
        } else {
            let kw: Ident = input.parse()?;
            if kw != "from" {
                return Err(syn::Error::new(
                    kw.span(),
                    "expected `from \"file.hyd\"` or `, \"inline .hyd text\"`",
                ));
            }
            Source::File(input.parse()?)
        };
        Ok(Input {
            type_name,
            model,
            source,
        })
    }
}

/// Compile a `.hyd` model into a type implementing `hydro::Model`.
#[proc_macro]
pub fn hydro_model(input: TokenStream) -> TokenStream {
    let input = syn::parse_macro_input!(input as Input);
    match expand(&input) {
        Ok(ts) => ts.into(),
        Err((msg, span)) => syn::Error::new(span, msg).to_compile_error().into(),
    }
}

/// The stack of the thread that runs the compiler: its phases recurse over
/// expression trees (a sum of 10,000 terms is 10,000 deep), which overflowed
/// rustc's own stack (a crash of the compiler, not an error). Only the
/// pages used are committed.
const STACK_SIZE: usize = 1 << 30;

/// Where the model's text comes from, as plain data (a thread of its own
/// compiles it, and the tokens of the input cannot go there).
enum Text {
    File { path: String, file: PathBuf },
    Inline(String),
}

fn expand(input: &Input) -> Result<proc_macro2::TokenStream, (String, Span)> {
    let base = std::env::var("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_default();
    let (text, span) = match &input.source {
        Source::File(path) => {
            let file = base.join(path.value());
            if !file.is_file() {
                return Err((
                    format!(
                        "cannot read `{}`: the path is relative to the directory of this crate's Cargo.toml",
                        path.value()
                    ),
                    path.span(),
                ));
            }
            (
                Text::File {
                    path: path.value(),
                    file,
                },
                path.span(),
            )
        }
        Source::Inline(text) => (Text::Inline(text.value()), text.span()),
    };
    let model = input.model.clone();
    let worker = std::thread::Builder::new()
        .stack_size(STACK_SIZE)
        .spawn(move || generate(&text, &model, &base));
    let generated = match worker {
        Ok(h) => h
            .join()
            .unwrap_or_else(|_| Err("the hydro compiler panicked".to_string())),
        Err(e) => Err(format!("cannot start the hydro compiler's thread: {e}")),
    };
    let (tape, files) = generated.map_err(|msg| (msg, span))?;
    let code = codegen::rust_model(&tape, &input.type_name.to_string());
    let track = files.iter().map(|f| {
        quote!(
            const _: &str = include_str!(#f);
        )
    });
    // (`option_env!` makes rustc record the variable, so that cargo rebuilds
    // when the library path changes)
    let var = Library::PATH_VAR;
    Ok(quote! {
        #code
        #(#track)*
        const _: ::core::option::Option<&str> = ::core::option_env!(#var);
    })
}

/// The pipeline, from the model's text to the tape, and the `.hyd` files it
/// read; a `.hyd` error becomes the message. (The Rust is generated from the
/// tape on the macro's own thread: tokens are the compiler's there, and
/// cannot be made on another one. The tape is flat: no deep recursion.)
fn generate(
    text: &Text,
    model: &str,
    base: &std::path::Path,
) -> Result<(ir::Tape, Vec<String>), String> {
    // The user's library directories (`HYDRO_PATH`), relative ones from the
    // crate's directory.
    let dirs: Vec<PathBuf> = Library::path_from_env()
        .into_iter()
        .map(|d| if d.is_absolute() { d } else { base.join(d) })
        .collect();
    let (lib, tracked) = match text {
        Text::File { path, file } => {
            // (a file that cannot be read becomes a diagnostic of the library)
            let lib = Library::for_file_on(file, path, &dirs);
            (lib, Some(file.clone()))
        }
        Text::Inline(text) => {
            let mut lib = Library::with_user_dirs(&dirs);
            lib.load_text("<inline .hyd>", text);
            (lib, None)
        }
    };
    let report = |lib: &Library, d: &[diagnostic::Diagnostic]| {
        let first: Vec<String> = d.iter().map(|x| x.short(&lib.sources)).collect();
        format!(
            "{}\n\n{}",
            first.join("\n"),
            diagnostic::render_all(d, &lib.sources, false)
        )
    };
    if !lib.diagnostics.is_empty() {
        return Err(report(&lib, &lib.diagnostics));
    }
    let mut flat = flatten::flatten(&lib, model).map_err(|d| report(&lib, &d))?;
    let sorted = analysis::analyse(&mut flat).map_err(|d| report(&lib, &d))?;
    let tape = ir::lower(&flat, &sorted).map_err(|d| report(&lib, &d))?;
    // Every .hyd file of the user's libraries and the user file, for
    // rebuilds. (The built-in library is embedded in hydro-dsl: a change to
    // it rebuilds that crate, this one, and every expansion.)
    let mut files: Vec<String> = Vec::new();
    for d in &dirs {
        collect(d, &mut files);
    }
    if let Some(f) = tracked {
        files.push(f.display().to_string());
    }
    Ok((tape, files))
}

fn collect(dir: &std::path::Path, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|x| x == "hyd") {
            out.push(p.display().to_string());
        }
    }
}
