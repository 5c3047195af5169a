//! Class 4 of docs/semantics.md §10 (the coupling blocks it: each task is feasible alone, not
//! together), and the dispatch of an exhausted component between classes 3, 4 and 5.

use super::conjuncts::{self, tasks_of};
use super::dynamics;
use super::explainer::{Explainer, Level};
use crate::abstraction::{TransitionKey, TransitionOracle};
use crate::diag::Diagnostic;
use crate::mitl::formula::Formula;
use crate::model::Model;
use crate::search::{self, AgentRun, ComponentPlan, Plan};
use crate::synth::{Feasibility, RocpOracle};

/// The longest combined lasso walked to find the conflict step.
const MAX_WALK: usize = 10_000;

/// Explains a component whose joint product (in the ROCP abstraction) has no accepting run.
pub fn explain(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    base: Diagnostic,
    states: u64,
) -> Vec<Diagnostic> {
    let model = ex.model;
    ex.component = agents.to_vec();
    let explored = Some(search::exhausted_note(states));
    let tasked: Vec<usize> = agents
        .iter()
        .copied()
        .filter(|&g| {
            model
                .agents
                .get(g)
                .map(|a| a.task.is_some())
                .unwrap_or(false)
        })
        .collect();
    // Does the component have any run at all (every task `true`)? Agents must move at every
    // step, so blocked transitions can leave none.
    let free: Vec<Option<Formula>> = vec![None; model.agents.len()];
    match ex.feasible(&free) {
        Ok(Feasibility::NoPlan(_)) => return dynamics::explain(ex, agents, &free, explored),
        Ok(_) => {}
        Err(conjuncts::Stopped(why)) => {
            return vec![base.with_note(format!(
            "the explanation stopped at a limit while testing the component without tasks: {why}"
        ))]
        }
    }
    if tasked.len() <= 1 {
        let tasks = tasks_of(model, agents, None);
        let mut out = dynamics::explain(ex, agents, &tasks, explored);
        let all = conjuncts::of_agents(model, &tasked);
        out.extend(ex.minimal_subset(&all, Level::Rocp));
        return out;
    }
    // Each task alone, the other agents of the component moving freely.
    let mut alone: Vec<(usize, Box<Plan>)> = Vec::new();
    for &g in &tasked {
        let tasks = tasks_of(model, agents, Some(g));
        match ex.feasible(&tasks) {
            Err(conjuncts::Stopped(why)) => {
                return vec![base.with_note(format!(
                    "the explanation stopped at a limit while testing the task of `{}` alone: {why}",
                    model.agents[g].name
                ))];
            }
            Ok(Feasibility::Plan(p)) => alone.push((g, p)),
            Ok(_) => {
                // The dynamics block this task even with the others free: class 3 for it.
                let mut out = dynamics::explain(ex, agents, &tasks, explored);
                let all = conjuncts::of_agents(model, &[g]);
                out.extend(ex.minimal_subset(&all, Level::Rocp));
                return out;
            }
        }
    }
    let mut out = vec![conflict(ex, agents, &alone, explored)];
    let all = conjuncts::of_agents(model, &tasked);
    out.extend(ex.minimal_subset(&all, Level::Rocp));
    out
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The joint run that gives each tasked agent its run from its own plan alone (and every other
/// agent of the component its run from the first plan), unrolled to a common lasso shape.
fn combine(model: &Model, agents: &[usize], alone: &[(usize, Box<Plan>)]) -> Option<Plan> {
    let first = &alone.first()?.1;
    let run_of = |g: usize| -> Option<&AgentRun> {
        let plan = alone
            .iter()
            .find(|(a, _)| *a == g)
            .map(|(_, p)| p)
            .unwrap_or(first);
        plan.agents.iter().find(|r| r.agent == g)
    };
    let mut prefix = 0;
    let mut cycle = 1;
    for &g in agents {
        let r = run_of(g)?;
        prefix = prefix.max(r.loop_start);
        let c = r.cycle_len().max(1);
        cycle = cycle / gcd(cycle, c) * c;
        if prefix + cycle > MAX_WALK {
            return None;
        }
    }
    let runs = agents
        .iter()
        .map(|&g| {
            let r = run_of(g)?;
            Some(AgentRun {
                agent: g,
                name: model.agents.get(g)?.name.clone(),
                cells: (0..prefix + cycle).map(|mu| r.cell_at(mu)).collect(),
                tba_states: Vec::new(),
                labels: Vec::new(),
                loop_start: prefix,
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some(Plan {
        step: model.timing.step,
        agents: runs,
        components: vec![ComponentPlan {
            agents: agents.to_vec(),
            prefix,
            cycle,
        }],
        stats: Default::default(),
        hint: Default::default(),
    })
}

/// Class 4: every task of the component is feasible alone; the first step at which the runs
/// planned alone cannot be executed together names the agents that conflict.
fn conflict(
    ex: &mut Explainer<'_>,
    agents: &[usize],
    alone: &[(usize, Box<Plan>)],
    explored: Option<String>,
) -> Diagnostic {
    let model = ex.model;
    let name = |g: usize| model.agents.get(g).map(|a| a.name.as_str()).unwrap_or("?");
    let names = alone
        .iter()
        .map(|(g, _)| format!("`{}`", name(*g)))
        .collect::<Vec<_>>()
        .join(", ");
    let mut d = Diagnostic::error(
        "E0609",
        format!("the tasks of {names} are each feasible alone, but not together"),
    );
    for (n, (g, _)) in alone.iter().enumerate() {
        if let Some(t) = model.agents.get(*g).and_then(|a| a.task.as_ref()) {
            d = if n == 0 {
                d.at(t.span, "feasible alone")
            } else {
                d.with_label(t.span, "feasible alone")
            };
        }
    }
    d = d.with_note(
        "each task alone has a run in the abstraction the ROCP decides, the other agents moving freely; the coupling (each agent's transitions depend on its neighbours' cells) rules out every joint run",
    );
    let oracle = RocpOracle::new(model, &ex.compiled);
    let mut found: Option<(usize, TransitionKey, String)> = None;
    if let Some(joint) = combine(model, agents, alone) {
        let len = joint.agents.first().map(|r| r.cells.len()).unwrap_or(0);
        'walk: for mu in 0..len {
            for &g in agents {
                let Some(k) = search::transition_key(&joint, model, g, mu) else {
                    continue;
                };
                let r = match ex.decided.get(&k) {
                    Some(r) => r.clone(),
                    None => {
                        let r = oracle.decide(&k);
                        ex.decided.insert(k.clone(), r.clone());
                        r
                    }
                };
                if !r.enabled {
                    found = Some((mu, k, dynamics::reason(&r)));
                    break 'walk;
                }
            }
        }
    }
    let mut sub = None;
    match found {
        Some((mu, k, why)) => {
            let t = crate::rational::mul(
                &model.timing.step,
                &crate::rational::Q::from_integer(mu as i128),
            )
            .map(|t| crate::rational::display(&t))
            .unwrap_or_else(|| "?".into());
            let others: Vec<String> = alone
                .iter()
                .filter(|(g, _)| *g != k.agent)
                .map(|(g, _)| format!("`{}`", name(*g)))
                .collect();
            d = d.with_note(format!(
                "executed together, the runs planned alone conflict at step {mu} (t = {t}): {} is blocked, because of where {} {}: {why}",
                dynamics::describe(model, &k),
                others.join(", "),
                if others.len() == 1 { "is" } else { "are" }
            ));
            if let Some(ag) = model.agents.get(k.agent) {
                d = d.with_label(
                    ag.name_span,
                    format!("`{}` is blocked at step {mu}", ag.name),
                );
            }
            if let Some((p, inf)) = oracle.infeasibility(&k) {
                let mut x = crate::rocp::report::explain_infeasible(model, k.agent, &p, &inf);
                x.message = format!("{} (the conflict at step {mu})", x.message);
                sub = Some(x);
            }
        }
        None => {
            d = d.with_note(
                "the runs planned alone could not be combined to find the step of the conflict (lasso too long)",
            );
        }
    }
    d = d.with_help("relax one of the tasks (a minimal infeasible subset of their conjuncts follows), or loosen the coupling (sensing radii, dynamics)");
    let d = match sub {
        // The sub-diagnostic's facts are folded into the headline's notes, so that one
        // diagnostic carries the class-4 explanation.
        Some(x) => {
            let mut d = d;
            d = d.with_note(format!("binding constraint: {}", x.message));
            for n in x.notes {
                d = d.with_note(n);
            }
            if let Some(l) = x.primary {
                d = d.with_label(l.span, l.message);
            }
            d
        }
        None => d,
    };
    match explored {
        Some(n) => d.with_note(n),
        None => d,
    }
}
