//! The initialization problem: which states the general initial equations
//! determine, by a matching that keeps every algebraic unknown matched.

use crate::analysis::{augment, Sorted, Visited};
use crate::diagnostic::Diagnostic;
use crate::flat::FlatModel;

use super::tape::Reg;

/// Choose the states the general initial equations determine: a matching
/// of the rows `[g; initial equations]` to the columns `[z; states]` in which
/// every algebraic unknown stays matched (the rows of `g` are matched to `z`
/// first; augmenting paths never unmatch a column). States with
/// `fixed = true` or set by an initial equation `x = <parameters>` are not
/// candidates; states declared `fixed = false` are tried first. An initial
/// equation left unmatched over-determines the initialization: it is
/// reported with the states it involves.
pub(super) fn initial_unknowns(
    m: &FlatModel,
    sorted: &Sorted,
    set_by_equation: &[bool],
    jac: &[(usize, usize, Reg)],
    init_eqs: &[(usize, Reg)],
    init_jac: &[(usize, usize, Reg)],
) -> Result<Vec<usize>, Vec<Diagnostic>> {
    if init_eqs.is_empty() {
        return Ok(Vec::new());
    }
    let nx = sorted.states.len();
    let nz = sorted.algebraic.len();
    let candidate = |k: usize| !set_by_equation[k] && m.vars[sorted.states[k]].fixed != Some(true);
    // Rows 0..nz are g, rows nz.. the initial equations; columns 0..nx are
    // the states, nx.. the algebraic unknowns (the Jacobian's numbering).
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); nz + init_eqs.len()];
    for &(row, col, _) in jac {
        if row >= nx && (col >= nx || candidate(col)) {
            adj[row - nx].push(col);
        }
    }
    for &(row, col, _) in init_jac {
        if col >= nx || candidate(col) {
            adj[nz + row].push(col);
        }
    }
    let preference = |c: usize| match c {
        c if c >= nx => 0,
        c if m.vars[sorted.states[c]].fixed == Some(false) => 1,
        _ => 2,
    };
    for a in &mut adj {
        a.sort_by_key(|&c| (preference(c), c));
        a.dedup();
    }
    // Rows of g to z first (augmenting paths restricted to z), then the
    // initial equations over every column: a matched column stays matched.
    let adj_z: Vec<Vec<usize>> = adj
        .iter()
        .map(|a| a.iter().copied().filter(|&c| c >= nx).collect())
        .collect();
    let mut owner: Vec<Option<usize>> = vec![None; nx + nz];
    let mut col_of: Vec<Option<usize>> = vec![None; adj.len()];
    let mut visited = Visited::new(nx + nz);
    for row in 0..nz {
        augment(row, &adj_z, &mut owner, &mut col_of, &mut visited);
    }
    let mut diags = Vec::new();
    for (k, &(e_idx, _)) in init_eqs.iter().enumerate() {
        if !augment(nz + k, &adj, &mut owner, &mut col_of, &mut visited) {
            let eq = &m.initial_equations[e_idx];
            let mut involved: Vec<&str> = init_jac
                .iter()
                .filter(|&&(row, col, _)| row == k && col < nx)
                .map(|&(_, col, _)| m.vars[sorted.states[col]].name.as_str())
                .collect();
            involved.dedup();
            let help = if involved.is_empty() {
                "it involves no state; an initial equation must determine a state's start value"
                    .to_string()
            } else {
                format!(
                    "it involves {}, each fixed already (by `fixed = true` or `x = …`) or \
                     determined by another initial equation; drop `fixed = true` from one of \
                     them or drop this equation",
                    involved.join(", ")
                )
            };
            diags.push(
                Diagnostic::error(
                    "the initialization is over-determined: this initial equation has no \
                     state left to determine",
                    eq.origin.span,
                    "initial equation",
                )
                .with_help(help),
            );
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    Ok((0..nx).filter(|&c| owner[c].is_some()).collect())
}
