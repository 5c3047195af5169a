//! The validated plan as a report: the search's plan with the closed-loop data filled in, and
//! its text form.

use super::{Invalidated, SynthStats};
use crate::emit::{
    BlockedTransition, CheckReport, PlanReport, SampleInput, TrajectoryPoint, ValidationReport,
};
use crate::model::Model;
use crate::search::Plan;
use crate::validate::Validation;
use std::fmt::Write;

/// The JSON report of a validated plan: inputs per transition and sample, the trajectory at
/// every integration step, and every check with its worst margin.
pub fn plan_report(
    model: &Model,
    plan: &Plan,
    v: &Validation,
    invalidated: &[Invalidated],
    stats: &SynthStats,
) -> PlanReport {
    let mut r = PlanReport::new(model, plan);
    let m = model.timing.samples_per_step.max(1) as usize;
    let h = crate::rational::to_f64(&model.timing.sample);
    for (i, a) in r.agents.iter_mut().enumerate() {
        let n = plan.agents.get(i).map(|x| x.cells.len()).unwrap_or(0);
        if let Some(us) = v.inputs.get(i) {
            a.inputs = us
                .chunks(m)
                .take(n)
                .enumerate()
                .map(|(k, c)| {
                    c.iter()
                        .enumerate()
                        .map(|(z, u)| SampleInput {
                            t: (k * m + z) as f64 * h,
                            u: *u,
                        })
                        .collect()
                })
                .collect();
        }
        if let Some(tr) = v.trajectories.get(i) {
            a.trajectory = v
                .times
                .iter()
                .zip(tr)
                .map(|(t, x)| TrajectoryPoint { t: *t, x: *x })
                .collect();
        }
    }
    r.validation = Some(ValidationReport {
        passed: v.passed(),
        cycle_turns: 2,
        integration_step: h / f64::from(v.substeps_per_sample),
        rounds: stats.rounds,
        checks: checks(model, v),
        blocked: invalidated
            .iter()
            .map(|x| BlockedTransition {
                transition: x.transition.clone(),
                reason: x.reason.clone(),
            })
            .collect(),
    });
    r
}

fn checks(model: &Model, v: &Validation) -> Vec<CheckReport> {
    let name = |i: usize| {
        model
            .agents
            .get(i)
            .map(|a| a.name.clone())
            .unwrap_or_default()
    };
    let mut out = Vec::new();
    if let Some(e) = &v.min_corridor_margin {
        out.push(CheckReport {
            name: "corridor".into(),
            agent: Some(e.agent),
            passed: e.value >= -crate::validate::POS_TOL,
            margin: Some(e.value),
            detail: format!(
                "smallest distance to a corridor side {:.4} (agent `{}`, t = {:.3})",
                e.value,
                name(e.agent),
                e.time
            ),
        });
    }
    if let Some(e) = &v.max_connectivity_ratio {
        let j = e.other.unwrap_or(e.agent);
        let radius = model
            .agents
            .get(e.agent)
            .map(|a| a.sensing)
            .unwrap_or(0.0)
            .min(model.agents.get(j).map(|a| a.sensing).unwrap_or(0.0));
        out.push(CheckReport {
            name: "connectivity".into(),
            agent: Some(e.agent),
            passed: e.value <= 1.0 + 1e-9,
            margin: Some(radius * (1.0 - e.value)),
            detail: format!(
                "closest approach to the sensing radius: `{}`–`{}` at {:.4} of {} (t = {:.3})",
                name(e.agent),
                name(j),
                e.value * radius,
                radius,
                e.time
            ),
        });
    }
    if let Some(e) = &v.max_input_ratio {
        let umax = model.agents.get(e.agent).map(|a| a.umax).unwrap_or(0.0);
        out.push(CheckReport {
            name: "input_bound".into(),
            agent: Some(e.agent),
            passed: e.value <= 1.0 + crate::validate::INPUT_REL_TOL,
            margin: Some(umax * (1.0 - e.value)),
            detail: format!(
                "largest ‖u‖ = {:.4} against u_max = {} (agent `{}`, t = {:.3})",
                e.value * umax,
                umax,
                name(e.agent),
                e.time
            ),
        });
    }
    if let Some(e) = &v.max_terminal_ratio {
        let eps = model
            .agents
            .get(e.agent)
            .map(|a| a.controller.terminal.value)
            .unwrap_or(0.0);
        out.push(CheckReport {
            name: "terminal_set".into(),
            agent: Some(e.agent),
            passed: e.value <= 1.0 + 1e-9,
            margin: Some(eps * (1.0 - e.value)),
            detail: format!(
                "largest distance to the target centre at t_k: {:.3e} against ε = {} (agent `{}`)",
                e.value * eps,
                eps,
                name(e.agent)
            ),
        });
    }
    out.push(CheckReport {
        name: "cell_at_sample".into(),
        agent: None,
        passed: !matches!(
            v.failure.as_ref().map(|f| &f.kind),
            Some(crate::validate::FailureKind::WrongCell { .. })
        ),
        margin: None,
        detail: format!(
            "every agent in its planned cell at every t_k, over {} transitions",
            v.steps
        ),
    });
    for (i, verdict) in v.verdicts.iter().enumerate() {
        if let Some(ok) = verdict {
            let task = model.agents[i]
                .task
                .as_ref()
                .map(|t| t.formula.to_string())
                .unwrap_or_default();
            out.push(CheckReport {
                name: "task".into(),
                agent: Some(i),
                passed: *ok,
                margin: None,
                detail: format!(
                    "`{}`: {} {} on the trajectory's timed word (Definition 4)",
                    name(i),
                    task,
                    if *ok { "holds" } else { "fails" }
                ),
            });
        }
    }
    out
}

/// The validation summary and statistics as text (ends with a newline).
pub fn validation_text(report: &PlanReport, stats: &SynthStats) -> String {
    let mut out = String::new();
    if let Some(v) = &report.validation {
        let _ = writeln!(
            out,
            "validation: {} (closed loop of the true coupled dynamics, prefix + {} turns of the cycle, RK4 step {})",
            if v.passed { "passed" } else { "FAILED" },
            v.cycle_turns,
            crate::rocp::report::sig(v.integration_step, 4)
        );
        for c in &v.checks {
            let _ = writeln!(
                out,
                "  {:<6} {:<14} {}",
                if c.passed { "ok" } else { "FAIL" },
                c.name,
                c.detail
            );
        }
        for b in &v.blocked {
            let _ = writeln!(
                out,
                "  blocked after a failed validation: {} ({})",
                b.transition, b.reason
            );
        }
    }
    let _ = writeln!(
        out,
        "refinement: {} search round{} ({} ended by the ROCP blocking a transition of the candidate, {} by a failed validation), {} product states in all",
        stats.rounds,
        if stats.rounds == 1 { "" } else { "s" },
        stats.rounds.saturating_sub(1 + stats.validation_failures),
        stats.validation_failures,
        stats.product_states
    );
    out
}
