//! The balance check: as many equations as unknowns. When they differ, a
//! matching of equations to the unknowns they contain names the unknowns no
//! equation determines, or the equations left with nothing to determine,
//! beside the components whose local count is off.

use std::collections::BTreeMap;

use crate::diagnostic::Diagnostic;
use crate::flat::*;
use crate::source::Span;

/// How many names a list in a message shows.
const SHOWN: usize = 8;

pub fn check(m: &FlatModel, span: Span, open_inputs_ok: bool) -> Result<(), Vec<Diagnostic>> {
    let unknowns = m.unknowns().count();
    let equations = m.equations.len();
    if unknowns == equations {
        return Ok(());
    }
    // Local balance of each top-level component: its unknowns, less the
    // flows and inputs of its own connectors (fixed from outside), against
    // the equations written inside it.
    let mut per: BTreeMap<String, (i64, i64)> = BTreeMap::new();
    for v in m.unknowns() {
        let var = &m.vars[v];
        let Some((comp, rest)) = var.name.split_once('.') else {
            per.entry(String::new()).or_default().0 += 1;
            continue;
        };
        let interface =
            (rest.matches('.').count() == 1 && var.flow) || (!rest.contains('.') && var.input);
        let owner = if interface {
            String::new()
        } else {
            comp.to_string()
        };
        per.entry(owner).or_default().0 += 1;
    }
    for e in &m.equations {
        let c = &e.origin.component;
        let top = e.origin.kind == OriginKind::Unconnected && !c.contains('.');
        let owner = if top {
            String::new()
        } else {
            c.split('.').next().unwrap_or("").to_string()
        };
        per.entry(owner).or_default().1 += 1;
    }
    let culprits: Vec<String> = per
        .iter()
        .filter(|(_, (u, e))| u != e)
        .map(|(c, (u, e))| {
            let who = if c.is_empty() {
                "the model itself (its own variables, connections and the interfaces of its components)".to_string()
            } else {
                format!("`{c}`")
            };
            format!("{who} has {e} equation(s) for {u} unknown(s)")
        })
        .collect();
    let (more, what) = if unknowns > equations {
        (unknowns - equations, "unknowns than equations")
    } else {
        (equations - unknowns, "equations than unknowns")
    };
    let mut d = Diagnostic::error(
        format!(
            "the model `{}` is not balanced: {unknowns} unknowns, {equations} equations ({more} more {what})",
            m.name
        ),
        span,
        "in this model",
    );
    // Inputs of the model's own components left unconnected (a component
    // simulated on its own, say) are the usual reason.
    let open_inputs: Vec<String> = m
        .unknowns()
        .filter(|&v| {
            let var = &m.vars[v];
            var.input
                && var.name.matches('.').count() <= 1
                && !m.equations.iter().any(|e| {
                    matches!(e.origin.kind, OriginKind::Connection | OriginKind::Binding)
                        && (e.lhs == Expr::Var(v) || e.rhs == Expr::Var(v))
                })
        })
        .map(|v| format!("`{}`", m.vars[v].name))
        .collect();
    if open_inputs_ok && unknowns == equations + open_inputs.len() {
        return Ok(());
    }
    if unknowns > equations && !open_inputs.is_empty() {
        d = d.with_label(
            span,
            format!("unconnected input(s): {}", open_inputs.join(", ")),
        );
        d.help = Some(format!(
            "the input(s) {} have no value: connect them to a signal source \
             (for example Hydro.Blocks.Constant)",
            open_inputs.join(", ")
        ));
        return Err(vec![d]);
    }
    let mut help = vec![if culprits.is_empty() {
        "check the equations of the model itself and its connections".to_string()
    } else {
        format!("locally unbalanced: {}", culprits.join("; "))
    }];
    let (free_vars, free_eqs) = leftovers(m);
    if !free_vars.is_empty() {
        help.push(format!(
            "no equation determines {}",
            shown(free_vars.iter().map(|&v| format!("`{}`", m.vars[v].name)))
        ));
    }
    if !free_eqs.is_empty() {
        help.push(format!(
            "nothing is left to determine for {}",
            shown(free_eqs.iter().map(|&e| {
                let q = &m.equations[e];
                format!("`{} = {}`", m.expr_text(&q.lhs), m.expr_text(&q.rhs))
            }))
        ));
    }
    d = d.with_help(help.join("\n"));
    Err(vec![d])
}

fn shown(items: impl Iterator<Item = String>) -> String {
    let all: Vec<String> = items.collect();
    let n = all.len();
    let mut s = all.into_iter().take(SHOWN).collect::<Vec<_>>().join(", ");
    if n > SHOWN {
        s.push_str(&format!(" and {} more", n - SHOWN));
    }
    s
}

/// A maximum matching of equations to the unknowns they contain (a
/// variable and its derivative count as one): the unknowns and the
/// equations it leaves unmatched.
fn leftovers(m: &FlatModel) -> (Vec<VarId>, Vec<usize>) {
    let mut col: Vec<Option<usize>> = vec![None; m.vars.len()];
    let mut cols = Vec::new();
    for v in m.unknowns() {
        col[v] = Some(cols.len());
        cols.push(v);
    }
    let inc: Vec<Vec<usize>> = m
        .equations
        .iter()
        .map(|e| {
            let mut vs = Vec::new();
            e.lhs.vars(&mut vs);
            e.rhs.vars(&mut vs);
            let mut cs: Vec<usize> = vs.into_iter().filter_map(|v| col[v]).collect();
            cs.sort_unstable();
            cs.dedup();
            cs
        })
        .collect();
    let (eq_of, var_of) = matching(&inc, cols.len());
    let free_vars = (0..cols.len())
        .filter(|&c| eq_of[c].is_none())
        .map(|c| cols[c])
        .collect();
    let free_eqs = (0..inc.len()).filter(|&e| var_of[e].is_none()).collect();
    (free_vars, free_eqs)
}

/// Augmenting paths (Kuhn), with an explicit stack.
fn matching(inc: &[Vec<usize>], ncols: usize) -> (Vec<Option<usize>>, Vec<Option<usize>>) {
    let mut eq_of: Vec<Option<usize>> = vec![None; ncols];
    let mut var_of: Vec<Option<usize>> = vec![None; inc.len()];
    let mut seen = vec![usize::MAX; ncols];
    for root in 0..inc.len() {
        // (row, next column index to try), and the column that led there
        let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
        let mut via: Vec<usize> = Vec::new();
        let mut found = None;
        while let Some(&mut (row, ref mut k)) = stack.last_mut() {
            if *k >= inc[row].len() {
                stack.pop();
                via.pop();
                continue;
            }
            let c = inc[row][*k];
            *k += 1;
            if seen[c] == root {
                continue;
            }
            seen[c] = root;
            match eq_of[c] {
                None => {
                    found = Some(c);
                    break;
                }
                Some(other) => {
                    via.push(c);
                    stack.push((other, 0));
                }
            }
        }
        let Some(mut c) = found else { continue };
        // flip the path: each row on the stack takes the column after it
        while let Some((row, _)) = stack.pop() {
            let prev = var_of[row];
            var_of[row] = Some(c);
            eq_of[c] = Some(row);
            match (prev, via.pop()) {
                (_, Some(v)) => c = v,
                (_, None) => break,
            }
        }
    }
    (eq_of, var_of)
}
