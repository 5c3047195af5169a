//! Conjuncts of tasks and the deletion-based minimal infeasible subset (docs/semantics.md §10, item 5).

use crate::mitl::formula::{Formula, FormulaKind};
use crate::model::Model;

/// One top-level conjunct of an agent's task.
#[derive(Clone, Debug)]
pub struct Conjunct<'f> {
    pub agent: usize,
    pub formula: &'f Formula,
}

/// The top-level conjuncts of `f`, left to right (`a && (b && c)` gives `a`, `b`, `c`).
pub fn flatten(f: &Formula) -> Vec<&Formula> {
    match &f.kind {
        FormulaKind::And(a, b) => {
            let mut out = flatten(a);
            out.extend(flatten(b));
            out
        }
        _ => vec![f],
    }
}

/// The model's tasks of `agents` (`None` for every other agent and for `only`'s complement
/// when `only` is given).
pub(super) fn tasks_of(
    model: &Model,
    agents: &[usize],
    only: Option<usize>,
) -> Vec<Option<Formula>> {
    model
        .agents
        .iter()
        .enumerate()
        .map(|(g, a)| {
            let wanted = agents.contains(&g) && only.map(|o| o == g).unwrap_or(true);
            if wanted {
                a.task.as_ref().map(|t| t.formula.clone())
            } else {
                None
            }
        })
        .collect()
}

/// The conjuncts of the tasks of `agents`, agent by agent, in declaration order.
pub fn of_agents<'m>(model: &'m Model, agents: &[usize]) -> Vec<Conjunct<'m>> {
    let mut out = Vec::new();
    for &g in agents {
        if let Some(t) = model.agents.get(g).and_then(|a| a.task.as_ref()) {
            for f in flatten(&t.formula) {
                out.push(Conjunct {
                    agent: g,
                    formula: f,
                });
            }
        }
    }
    out
}

/// One task per agent of the model: the conjunction of the chosen conjuncts of that agent, in
/// their order (`None`, the task `true`, for an agent with none).
pub fn tasks(model: &Model, all: &[Conjunct<'_>], chosen: &[usize]) -> Vec<Option<Formula>> {
    let mut out: Vec<Option<Formula>> = vec![None; model.agents.len()];
    for &i in chosen {
        let Some(c) = all.get(i) else { continue };
        let Some(slot) = out.get_mut(c.agent) else {
            continue;
        };
        *slot = Some(match slot.take() {
            None => c.formula.clone(),
            Some(prev) => {
                let span = prev.span.join(c.formula.span);
                Formula::new(
                    FormulaKind::And(Box::new(prev), Box::new(c.formula.clone())),
                    span,
                )
            }
        });
    }
    out
}

/// Why a minimal subset was not found.
#[derive(Clone, Debug, PartialEq)]
pub struct Stopped(pub String);

/// A deletion cut short: `keep` is still infeasible (a superset of a minimal infeasible
/// subset), `why` names the limit.
#[derive(Clone, Debug, PartialEq)]
pub struct Partial {
    pub keep: Vec<usize>,
    pub why: String,
}

/// Deletion-based minimal infeasible subset of `0..n`, given that the whole set is infeasible.
/// `infeasible(subset)` answers for a subset (`Err` when it cannot, e.g. at a limit).
///
/// Each element is dropped in turn when the rest stays infeasible. Infeasibility of a
/// conjunction is monotone (fewer conjuncts, more runs), so the result is minimal: every kept
/// element was needed when it was tested, against a superset of the final set.
pub fn minimal_infeasible_subset(
    n: usize,
    mut infeasible: impl FnMut(&[usize]) -> Result<bool, Stopped>,
) -> Result<Vec<usize>, Partial> {
    let mut keep: Vec<usize> = (0..n).collect();
    let mut i = 0;
    while i < keep.len() {
        let mut rest = keep.clone();
        rest.remove(i);
        match infeasible(&rest) {
            Ok(true) => keep = rest,
            Ok(false) => i += 1,
            Err(Stopped(why)) => return Err(Partial { keep, why }),
        }
    }
    Ok(keep)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A monotone predicate: a subset is infeasible iff it contains one of the `cores`.
    fn by_cores<'a>(cores: &'a [&'a [usize]]) -> impl Fn(&[usize]) -> Result<bool, Stopped> + 'a {
        move |s: &[usize]| Ok(cores.iter().any(|c| c.iter().all(|x| s.contains(x))))
    }

    #[test]
    fn the_subset_found_is_infeasible_and_minimal() {
        for cores in [
            &[&[1usize, 3][..]][..],
            &[&[0, 1, 2, 3, 4]],
            &[&[4], &[0, 1]],
            &[&[2, 3], &[1, 4]],
        ] {
            let pred = by_cores(cores);
            let m = minimal_infeasible_subset(5, &pred).expect("no stop");
            assert!(pred(&m).expect("answer"), "{m:?} is feasible");
            for i in 0..m.len() {
                let mut rest = m.clone();
                rest.remove(i);
                assert!(!pred(&rest).expect("answer"), "{m:?} is not minimal");
            }
        }
    }

    #[test]
    fn a_stop_is_passed_on() {
        // The first test stops: the whole (infeasible) set is what is known.
        let r = minimal_infeasible_subset(3, |_| Err(Stopped("limit".into())));
        assert_eq!(
            r,
            Err(Partial {
                keep: vec![0, 1, 2],
                why: "limit".into()
            })
        );
        // A stop after some progress keeps what was removed.
        let mut calls = 0;
        let r = minimal_infeasible_subset(4, |s| {
            calls += 1;
            if calls > 2 {
                Err(Stopped("budget".into()))
            } else {
                Ok(!s.contains(&3) || s.len() > 2)
            }
        });
        let Err(p) = r else { panic!("expected a stop") };
        assert!(p.keep.len() < 4 && p.why == "budget");
    }
}
