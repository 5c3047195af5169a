//! Class 2 of SEMANTICS §10: a task unsatisfiable on the geometry alone (every move between
//! adjacent cells allowed), explained with numbers against the formula's windows.

use crate::diag::Diagnostic;
use crate::model::Model;
use crate::rational::Q;

/// For each top-level conjunct `F_I p` of a task unsatisfiable on the geometry, the numbers
/// that explain it (SEMANTICS §10, item 2): the nearest cell labelled `p`, the earliest
/// arrival against the window, and what the window would have to be.
pub fn explain(
    model: &Model,
    agent: usize,
    f: &crate::mitl::formula::Formula,
    mut d: Diagnostic,
) -> Diagnostic {
    use crate::mitl::formula::FormulaKind;
    use crate::rational::{display, mul};
    let ag = &model.agents[agent];
    let mut conj = vec![f];
    let mut i = 0;
    while i < conj.len() {
        if let FormulaKind::And(a, b) = &conj[i].kind {
            let (a, b) = (a.as_ref(), b.as_ref());
            conj.remove(i);
            conj.insert(i, b);
            conj.insert(i, a);
        } else {
            i += 1;
        }
    }
    for c in conj {
        let FormulaKind::Eventually(iv, inner) = &c.kind else {
            continue;
        };
        let FormulaKind::Prop(p) = &inner.kind else {
            continue;
        };
        let Some(hi) = iv.hi else { continue };
        let Some(prop) = ag.props.iter().find(|x| &x.name == p) else {
            continue;
        };
        match crate::search::steps_to(&model.grid, ag.start_cell, &prop.cells) {
            None => {
                d = d
                    .with_label(c.span, format!("no cell labelled `{p}` can be reached"))
                    .with_note(format!(
                        "no cell labelled `{p}` is reachable from the start cell {}",
                        ag.start_cell
                    ));
            }
            Some(k) => {
                let Some(earliest) = mul(&model.timing.step, &Q::from_integer(i128::from(k)))
                else {
                    continue;
                };
                let late = earliest > hi || (earliest == hi && !iv.hi_closed);
                if late {
                    let t = display(&model.timing.step);
                    d = d
                        .with_label(iv.span, format!("the window closes at {}", display(&hi)))
                        .with_note(format!(
                            "the nearest cell labelled `{p}` is {k} step{} from the start cell {}: with T = {t} per step the earliest arrival is at {}, after the window {} closes",
                            if k == 1 { "" } else { "s" },
                            ag.start_cell,
                            display(&earliest),
                            iv
                        ))
                        .with_help(format!(
                            "the window would have to end at {} or later{}",
                            display(&earliest),
                            crate::rational::div(&hi, &Q::from_integer(i128::from(k)))
                                .map(|tmax| format!(", or the step T be at most {}", display(&tmax)))
                                .unwrap_or_default()
                        ));
                }
            }
        }
    }
    d
}
