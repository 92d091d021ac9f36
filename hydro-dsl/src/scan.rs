//! The words of `.hyd` code, without parsing: what
//! [`crate::library::Library::load_builtin_reachable`] matches, and what the
//! build script precomputes for the built-in library (it includes this file
//! as a module of its own, so this file uses nothing of the crate).

/// `text` without its comments and string literals (each replaced by a
/// space): the code, whose words are names.
pub fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '/' if chars.peek() == Some(&'/') => {
                for c in chars.by_ref() {
                    if c == '\n' {
                        break;
                    }
                }
                out.push('\n');
            }
            '/' if chars.peek() == Some(&'*') => {
                chars.next();
                let mut prev = ' ';
                for c in chars.by_ref() {
                    if prev == '*' && c == '/' {
                        break;
                    }
                    prev = c;
                }
                out.push(' ');
            }
            // a string, or a quoted identifier ('a "b" // c'): a name, none
            // of the library's; what either holds is neither code nor comment
            '"' | '\'' => {
                let mut escaped = false;
                for d in chars.by_ref() {
                    if escaped {
                        escaped = false;
                    } else if d == '\\' {
                        escaped = true;
                    } else if d == c {
                        break;
                    }
                }
                out.push(' ');
            }
            c => out.push(c),
        }
    }
    out
}

/// The identifiers of `code`, the segments of dotted names one by one.
pub fn words(code: &str) -> impl Iterator<Item = &str> {
    code.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| w.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_'))
}

/// The names of the classes `code` defines, by the keyword before them.
#[allow(dead_code)] // (the build script's; the crate reads what it found)
pub fn defined_names(code: &str) -> Vec<&str> {
    const KEYWORDS: [&str; 9] = [
        "model",
        "block",
        "connector",
        "record",
        "type",
        "package",
        "function",
        "class",
        "operator",
    ];
    let mut out = Vec::new();
    let mut prev: Option<&str> = None;
    for w in words(code) {
        if prev.is_some_and(|p| KEYWORDS.contains(&p)) && !KEYWORDS.contains(&w) && w != "end" {
            out.push(w);
        }
        prev = Some(w);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_and_strings_are_not_code() {
        let text =
            "model A \"a model of \\\"B\\\" // C\"\n  /* model D */ E e; // model F\nend A;\n";
        let code = code_only(text);
        let w: Vec<&str> = words(&code).collect();
        assert_eq!(w, ["model", "A", "E", "e", "end", "A"]);
        assert_eq!(defined_names(&code), ["A"]);
        // quoted identifiers may hold quotes and comment marks
        let code = code_only("Real 'h\"' = 1; Constant c; Real 'm//' = 2; Orifice o;");
        assert_eq!(
            words(&code).collect::<Vec<_>>(),
            ["Real", "Constant", "c", "Real", "Orifice", "o"]
        );
    }

    #[test]
    fn classes_by_their_keyword() {
        let code = "package P\n  partial model M\n  end M;\n  type T = Real;\n  expandable connector C\n  end C;\n  encapsulated function f\n  end f;\nend P;\n";
        assert_eq!(defined_names(code), ["P", "M", "T", "C", "f"]);
        // dotted names are words segment by segment
        assert_eq!(
            words("Hydro.Valves.Orifice o;").collect::<Vec<_>>(),
            ["Hydro", "Valves", "Orifice", "o"]
        );
    }
}
