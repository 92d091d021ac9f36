//! The annotations flattening reads: `experiment` of the model, `obsolete`
//! of the classes it uses.

use crate::ast::{self, ClassBody};
use crate::flat::Experiment;
use crate::library::{ClassId, Library};

/// `annotation(experiment(…))` of class `id`.
pub fn experiment_of(lib: &Library, id: ClassId) -> Experiment {
    let mut ex = Experiment::default();
    let info = lib.class(id);
    if let ClassBody::Long { annotations, .. } = &info.def.body {
        for a in annotations {
            for arg in &a.args {
                if arg.name.dotted() != "experiment" {
                    continue;
                }
                let Some(cm) = arg.modification.as_ref().and_then(|m| m.class_mod.as_ref()) else {
                    continue;
                };
                for x in &cm.args {
                    let v = x
                        .modification
                        .as_ref()
                        .and_then(|m| m.binding.as_ref())
                        .and_then(number_value);
                    match x.name.dotted().as_str() {
                        "StartTime" => ex.start_time = v,
                        "StopTime" => ex.stop_time = v,
                        "Interval" => ex.interval = v,
                        "Tolerance" => ex.tolerance = v,
                        _ => {}
                    }
                }
            }
        }
    }
    ex
}

fn number_value(e: &ast::Expr) -> Option<f64> {
    match &e.kind {
        ast::ExprKind::Integer(i) => Some(*i as f64),
        ast::ExprKind::Real { value, .. } => Some(*value),
        ast::ExprKind::Unary {
            op: ast::UnOp::Neg,
            operand,
        } => number_value(operand).map(|v| -v),
        _ => None,
    }
}

/// `annotation(obsolete = "…")` of class `id`: the text, if it is obsolete.
pub fn obsolete_of(lib: &Library, id: ClassId) -> Option<String> {
    let ClassBody::Long { annotations, .. } = &lib.class(id).def.body else {
        return None;
    };
    annotations.iter().flat_map(|a| &a.args).find_map(|arg| {
        if arg.name.dotted() != "obsolete" {
            return None;
        }
        match arg.modification.as_ref().and_then(|m| m.binding.as_ref()) {
            Some(ast::Expr {
                kind: ast::ExprKind::String(s),
                ..
            }) => Some(s.unescaped()),
            _ => Some(String::new()),
        }
    })
}
