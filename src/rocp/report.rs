//! Reporting: a text report of an instance and its outcome, the JSON export of an instance
//! (schema in `docs/rocp-json.md`), and diagnostics for infeasible instances.

use super::discretize::Discretization;
use super::problem::Problem;
use super::scp::{chebyshev, Binding, Evidence, Infeasibility, Outcome, Tightened};
use crate::diag::Diagnostic;
use crate::geometry::Side;
use crate::model::{Model, Robustness};
use crate::span::Span;
use serde_json::{json, Value};
use std::fmt::Write;

/// `x` to `digits` significant digits, without `-0` and without trailing zeros.
pub fn sig(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    if x.abs() < 1e-4 || x.abs() >= 1e9 {
        return format!("{:.*e}", digits.saturating_sub(1), x);
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    let factor = 10f64.powi(digits as i32 - 1 - mag);
    let r = (x * factor).round() / factor;
    if r == 0.0 {
        return "0".into();
    }
    let mut s = format!("{r:.decimals$}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

/// The smallest number of `digits` significant digits that is at least `x` (for a threshold a
/// user may copy: "u_max must be at least ..."), written as [`sig`] writes it.
pub fn sig_up(x: f64, digits: usize) -> String {
    if !x.is_finite() || x <= 0.0 || x.abs() < 1e-4 || x.abs() >= 1e9 {
        return sig(x, digits);
    }
    sig(super::scp::round_up_sig(x, digits as u32), digits + 1)
}

fn v2(v: [f64; 2]) -> String {
    format!("({}, {})", sig(v[0], 4), sig(v[1], 4))
}

pub fn side_name(s: Side) -> &'static str {
    match s {
        Side::Back => "back",
        Side::Front => "front",
        Side::Left => "left",
        Side::Right => "right",
        Side::WorkspaceXMin => "workspace x-min",
        Side::WorkspaceXMax => "workspace x-max",
        Side::WorkspaceYMin => "workspace y-min",
        Side::WorkspaceYMax => "workspace y-max",
    }
}

fn disc_text(d: Discretization) -> String {
    match d {
        Discretization::Rk4 { substeps } => format!(
            "RK4 with sensitivities, {} substeps per period",
            super::discretize::even_substeps(substeps)
        ),
        Discretization::Affine => "exact (affine dynamics, matrix exponential)".into(),
    }
}

/// One line per fact of the binding constraint.
/// [`binding_text`] with the neighbour of a connectivity binding named (`` `a2` `` rather than
/// "neighbour slot 0"), for agent `agent` of `model`.
pub fn binding_text_named(model: &Model, agent: usize, b: &Binding) -> String {
    let text = binding_text(b);
    let slot = match b {
        Binding::Connectivity { slot, .. } => Some(*slot),
        Binding::RobustTightening {
            constraint: Tightened::Connectivity { slot },
            ..
        } => Some(*slot),
        _ => None,
    };
    let name = slot.and_then(|s| {
        let j = *model.agents.get(agent)?.neighbours.get(s)?;
        Some((s, model.agents.get(j)?.name.clone()))
    });
    match name {
        Some((s, n)) => text.replace(&format!("neighbour slot {s}"), &format!("`{n}`")),
        None => text,
    }
}

pub fn binding_text(b: &Binding) -> String {
    match b {
        Binding::InputBound { needed, umax } => format!(
            "input bound: u_max = {} is too small, at least {} is needed",
            sig(*umax, 4),
            sig_up(*needed, 4)
        ),
        Binding::Corridor { side, margin, at } => format!(
            "corridor: the {} side, margin {} at t = {}",
            side_name(*side),
            sig(*margin, 4),
            sig(*at, 4)
        ),
        Binding::Connectivity {
            slot,
            distance,
            radius,
            sample,
        } => format!(
            "connectivity with neighbour slot {slot}: distance {} exceeds the radius {} at sample {sample}",
            sig(*distance, 4),
            sig(*radius, 4)
        ),
        Binding::Terminal { distance, eps } => format!(
            "terminal set: the closest trajectory ends {} from the target, the radius is {}",
            sig(*distance, 4),
            sig(*eps, 4)
        ),
        Binding::RobustTightening {
            rho,
            at,
            margin,
            constraint,
        } => {
            let what = match constraint {
                Tightened::Corridor => format!("the corridor's inscribed radius {}", sig(*margin, 4)),
                Tightened::Terminal => format!("the terminal radius ε = {}", sig(*margin, 4)),
                Tightened::Connectivity { slot } => format!(
                    "the connectivity radius {} of neighbour slot {slot}",
                    sig(*margin, 4)
                ),
            };
            let name = if matches!(constraint, Tightened::Connectivity { .. }) {
                "ρ_c".to_string()
            } else {
                format!("ρ({})", sig(*at, 4))
            };
            let verb = if rho >= margin { "exceeds" } else { "leaves no feasible input against" };
            format!("robust tightening {name} = {} {verb} {what}", sig(*rho, 4))
        }
    }
}

/// The instance and its outcome as text, rounded to 4 significant digits (stable for
/// snapshots).
pub fn report_text(p: &Problem, o: &Outcome) -> String {
    let mut s = String::new();
    instance_text(&mut s, p);
    constraints_text(&mut s, p);
    outcome_text(&mut s, p, o);
    s
}

/// The instance's header: transition, horizon, states, the SOCP's size, cost weights.
fn instance_text(s: &mut String, p: &Problem) {
    let _ = writeln!(
        s,
        "ROCP agent {} transition {} -> {} {} (direction {}), sample z = {} of m = {}",
        p.agent,
        p.cell,
        p.dir.name(),
        p.target,
        p.dir.index(),
        p.z,
        p.m
    );
    let _ = writeln!(
        s,
        "  horizon N = {}, h = {}, T_z = {}",
        p.horizon,
        sig(p.h, 4),
        sig(p.t_z(), 4)
    );
    let e0 = (p.x0[0] - p.x_des[0]).hypot(p.x0[1] - p.x_des[1]);
    let _ = writeln!(
        s,
        "  x0 = {}, x_des = {}, |e0| = {}",
        v2(p.x0),
        v2(p.x_des),
        sig(e0, 4)
    );
    let inner = if p.midpoints {
        super::discretize::INNER
    } else {
        0
    };
    let lay = super::socp::Layout::new(p.horizon, inner, super::socp::active_links(p));
    let _ = writeln!(
        s,
        "  SOCP per SCP step: {} variables, {} equalities, {} half-planes per sample, {} second-order cones",
        lay.nvar,
        2 * p.horizon,
        p.corridor.halfplanes.len(),
        p.horizon * (1 + lay.links.len()) + 1
    );
    let _ = writeln!(s, "  discretization: {}", disc_text(p.discretization));
    let _ = writeln!(
        s,
        "  cost: Q = diag{}, R = diag{}, P = diag{}",
        v2(p.q),
        v2(p.r),
        v2(p.p)
    );
}

/// The constraints: input bound, corridor, connectivity, terminal set, tightening.
fn constraints_text(s: &mut String, p: &Problem) {
    let inner = if p.midpoints {
        super::discretize::INNER
    } else {
        0
    };
    let lay = super::socp::Layout::new(p.horizon, inner, super::socp::active_links(p));
    let _ = writeln!(s, "  constraints:");
    let _ = writeln!(s, "    input: |u| <= {}", sig(p.umax, 4));
    let _ = writeln!(
        s,
        "    corridor at samples 1..={}{}:",
        p.horizon,
        if inner > 0 {
            " and at the predicted midpoints".to_string()
        } else {
            String::new()
        }
    );
    for hp in &p.corridor.halfplanes {
        let _ = writeln!(
            s,
            "      {:<16} a = {}, b = {}",
            side_name(hp.side),
            v2(hp.a),
            sig(hp.b, 4)
        );
    }
    if let Some((c, r)) = chebyshev(&p.corridor.halfplanes) {
        let _ = writeln!(s, "      inscribed radius {} at {}", sig(r, 4), v2(c));
    }
    for (i, l) in p.links.iter().enumerate() {
        let _ = writeln!(
            s,
            "    connectivity: slot {} (agent {}) at {}, |x - x_j| <= {}{}",
            l.slot,
            l.agent,
            v2(p.nbr_pos.get(l.slot).copied().unwrap_or([f64::NAN; 2])),
            sig(l.radius, 4),
            if lay.links.contains(&i) {
                ""
            } else {
                " (implied by the corridor, not in the SOCP)"
            }
        );
    }
    let _ = writeln!(s, "    terminal: |e_N| <= eps = {}", sig(p.eps, 4));
    match p.robustness {
        Robustness::Nominal if p.rho.iter().all(|r| *r == 0.0) && p.rho_c == 0.0 => {
            let _ = writeln!(s, "  tightening: nominal (rho = 0, rho_c = 0)");
        }
        _ => {
            let rs: Vec<String> = p.rho.iter().map(|r| sig(*r, 4)).collect();
            let _ = writeln!(
                s,
                "  tightening: rho(k h) = [{}], rho_c = {}",
                rs.join(", "),
                sig(p.rho_c, 4)
            );
        }
    }
}

/// The outcome: cost and trajectory, the infeasibility's evidence and binding constraint, or
/// the solver failure.
fn outcome_text(s: &mut String, p: &Problem, o: &Outcome) {
    match o {
        Outcome::Feasible(sol) => {
            let _ = writeln!(
                s,
                "outcome: feasible, cost {}, {} SCP iterations{}",
                sig(sol.cost, 4),
                sol.iterations,
                if sol.unconverged {
                    " (budget spent before convergence: a feasible iterate, its cost an upper bound of the local optimum)"
                } else {
                    ""
                }
            );
            let _ = writeln!(s, "  k  t       x                     u");
            for (k, x) in sol.states.iter().enumerate() {
                let u = sol
                    .inputs
                    .get(k)
                    .map(|u| v2(*u))
                    .unwrap_or_else(|| "-".into());
                let _ = writeln!(
                    s,
                    "  {:<2} {:<7} {:<21} {}",
                    k,
                    sig(k as f64 * p.h, 4),
                    v2(*x),
                    u
                );
            }
        }
        Outcome::Infeasible(inf) => {
            let ev = match inf.evidence {
                Evidence::EmptySet => {
                    "a constraint set is empty, checked before solving".to_string()
                }
                Evidence::PrimalInfeasible => "clarabel proved the SOCP primal infeasible".into(),
                Evidence::Slack => {
                    format!("SCP converged with dynamics slack {}", sig(inf.slack, 4))
                }
            };
            let _ = writeln!(
                s,
                "outcome: infeasible after {} SCP iterations ({ev})",
                inf.iterations
            );
            let _ = writeln!(s, "  binding: {}", binding_text(&inf.binding));
        }
        Outcome::SolverFailure { status, iterations } => {
            let _ = writeln!(
                s,
                "outcome: solver failure {status} after {iterations} SCP iterations (not a statement about feasibility)"
            );
        }
    }
}

/// The complete instance as JSON (schema `mitlc.rocp.v1`, `docs/rocp-json.md`).
pub fn instance_json(p: &Problem, dynamics_text: &str) -> Value {
    let (method, substeps) = match p.discretization {
        Discretization::Rk4 { substeps } => {
            ("rk4", Some(super::discretize::even_substeps(substeps)))
        }
        Discretization::Affine => ("affine_exact", None),
    };
    json!({
        "schema": "mitlc.rocp.v1",
        "agent": p.agent,
        "cell": [p.cell.q, p.cell.r],
        "direction": p.dir.name(),
        "target": [p.target.q, p.target.r],
        "z": p.z,
        "m": p.m,
        "h": p.h,
        "horizon": p.horizon,
        "x0": p.x0,
        "x_des": p.x_des,
        "hex_side": p.side,
        "dynamics": {
            "form": "xdot = f(x, nbrs) + u",
            "f": dynamics_text,
            "neighbours": p.nbr_pos,
        },
        "cost": { "Q": p.q, "R": p.r, "P": p.p },
        "constraints": {
            "umax": p.umax,
            "corridor": p.corridor.halfplanes.iter().map(|hp| json!({
                "a": hp.a, "b": hp.b, "side": hp.side,
            })).collect::<Vec<_>>(),
            "midpoints": p.midpoints,
            "backoff": p.backoff,
            "connectivity": p.links.iter().map(|l| json!({
                "slot": l.slot,
                "agent": l.agent,
                "position": p.nbr_pos.get(l.slot),
                "radius": l.radius,
            })).collect::<Vec<_>>(),
            "terminal_radius": p.eps,
        },
        "tightening": {
            "mode": p.robustness,
            "rho": p.rho,
            "rho_c": p.rho_c,
        },
        "discretization": { "method": method, "substeps": substeps },
        "solver": p.solver,
    })
}

/// The solution of an instance for the JSON export (`docs/rocp-json.md`, `solution`): the
/// outcome, and for a feasible one the cost, the inputs `u_0..u_{N-1}` and the predicted states
/// `x_0..x_N` at full precision; for an infeasible one the binding constraint (as the report
/// prints it, and as data) and the evidence; for a solver failure its status. Deterministic:
/// no timing.
pub fn solution_json(o: &Outcome) -> Value {
    match o {
        Outcome::Feasible(s) => json!({
            "status": "feasible",
            "cost": s.cost,
            "inputs": s.inputs,
            "states": s.states,
            "scp_iterations": s.iterations,
            "converged": !s.unconverged,
        }),
        Outcome::Infeasible(inf) => json!({
            "status": "infeasible",
            "binding": inf.binding,
            "binding_text": binding_text(&inf.binding),
            "evidence": inf.evidence,
            "slack": inf.slack,
            "scp_iterations": inf.iterations,
        }),
        Outcome::SolverFailure { status, iterations } => json!({
            "status": "solver_failure",
            "failure": status,
            "scp_iterations": iterations,
        }),
    }
}

fn setting_span<T>(s: &crate::model::Setting<T>, fallback: Span) -> Span {
    s.span.unwrap_or(fallback)
}

/// A diagnostic for an infeasible ROCP of `agent`, quoting the binding constraint's numbers
/// against the spec's spans.
pub fn explain_infeasible(
    model: &Model,
    agent: usize,
    p: &Problem,
    inf: &Infeasibility,
) -> Diagnostic {
    let Some(ag) = model.agents.get(agent) else {
        return Diagnostic::error(
            "E0530",
            format!("invalid ROCP instance: agent index {agent}"),
        );
    };
    let tr = format!(
        "agent `{}` cannot move from {} to {} ({}) in T = {}",
        ag.name,
        p.cell,
        p.target,
        p.dir.name(),
        sig(p.t_z(), 4)
    );
    let c = &ag.controller;
    let d = match &inf.binding {
        Binding::InputBound { needed, umax } => Diagnostic::error(
            "E0540",
            format!("{tr}: the input bound is too small"),
        )
        .at(ag.umax_span, format!("u_max = {} here", sig(*umax, 4)))
        .with_note(format!(
            "with u_max = {} the transition is feasible (bisection on its ROCP to a relative 1e-3, rounded up and solved again at this value)",
            sig_up(*needed, 4)
        ))
        .with_help(format!(
            "u_max must be at least {} for this transition: raise `umax`, or lengthen `step`",
            sig_up(*needed, 4)
        )),
        Binding::Corridor { side, margin, at } => Diagnostic::error(
            "E0541",
            format!("{tr}: the dynamics push it out of the corridor"),
        )
        .at(ag.dynamics.span, "these dynamics")
        .with_label(model.workspace.hex_side_span, "the corridor is one hexagon side wide")
        .with_note(format!(
            "the closest trajectory found leaves the corridor's {} side by {} at t = {}",
            side_name(*side),
            sig(-margin, 4),
            sig(*at, 4)
        ))
        .with_note("without the corridor constraint the transition is feasible"),
        Binding::Connectivity {
            slot,
            distance,
            radius,
            sample,
        } => connectivity_diagnostic(model, ag, p, inf, &tr, *slot, (*distance, *radius, *sample)),
        Binding::Terminal { distance, eps } => Diagnostic::error(
            "E0543",
            format!("{tr}: the terminal set is not reached"),
        )
        .at(
            setting_span(&c.terminal, ag.name_span),
            format!("terminal radius ε = {}", sig(p.eps, 4)),
        )
        .with_label(ag.dynamics.span, "under these dynamics")
        .with_note(format!(
            "the closest trajectory found ends {} from the target centre, the (tightened) radius is {}",
            sig(*distance, 4),
            sig(*eps, 4)
        ))
        .with_note("no single relaxation (corridor, connectivity, input bound) restores feasibility"),
        Binding::RobustTightening {
            rho,
            at,
            margin,
            constraint,
        } => tightening_diagnostic(model, ag, p, &tr, (*rho, *at, *margin), constraint),
    };
    d.with_note(match inf.evidence {
        Evidence::EmptySet => {
            "evidence: a constraint set is empty, checked before solving".to_string()
        }
        Evidence::PrimalInfeasible => {
            "evidence: clarabel proved the convex subproblem infeasible".into()
        }
        Evidence::Slack => format!(
            "evidence: sequential convex programming converged with dynamics slack {}",
            sig(inf.slack, 4)
        ),
    })
}

/// E0542: connectivity with the neighbour in `slot` would break (`distance` from it at
/// `sample`, against `radius`).
fn connectivity_diagnostic(
    model: &Model,
    ag: &crate::model::Agent,
    p: &Problem,
    inf: &Infeasibility,
    tr: &str,
    slot: usize,
    (distance, radius, sample): (f64, f64, usize),
) -> Diagnostic {
    let j = ag.neighbours.get(slot).copied();
    let mut d = Diagnostic::error(
        "E0542",
        format!("{tr}: connectivity with a neighbour would break"),
    )
    .at(
        ag.sensing_span,
        format!("sensing radius {} here", sig(ag.sensing, 4)),
    );
    d = if inf.evidence == Evidence::EmptySet {
        d.with_note(format!(
                    "the terminal set of the target cell lies at least {} from the neighbour, beyond the radius {}",
                    sig(distance, 4),
                    sig(radius, 4)
                ))
    } else {
        d.with_note(format!(
            "the closest trajectory found is {} from the neighbour at t = {}, the radius is {}",
            sig(distance, 4),
            sig(sample as f64 * p.h, 4),
            sig(radius, 4)
        ))
        .with_note("without the connectivity constraint the transition is feasible")
    };
    if let Some(aj) = j.and_then(|j| model.agents.get(j)) {
        d = d
            .with_label(aj.start_span, format!("neighbour `{}`", aj.name))
            .with_label(
                aj.sensing_span,
                format!("`{}` senses {}", aj.name, sig(aj.sensing, 4)),
            );
    }
    d.with_help("raise the sensing radii, or plan the neighbour to move along")
}

/// E0544: the robust tightening `rho` (at time `at`) leaves nothing of `margin`.
fn tightening_diagnostic(
    model: &Model,
    ag: &crate::model::Agent,
    p: &Problem,
    tr: &str,
    (rho, at, margin): (f64, f64, f64),
    constraint: &Tightened,
) -> Diagnostic {
    let c = &ag.controller;
    let (what, span, label) = match constraint {
        Tightened::Terminal => (
            format!("the terminal radius ε = {}", sig(margin, 4)),
            setting_span(&c.terminal, ag.name_span),
            format!("ε = {}", sig(p.eps, 4)),
        ),
        Tightened::Corridor => (
            format!("the corridor's inscribed radius {}", sig(margin, 4)),
            model.workspace.hex_side_span,
            format!("R = {}", sig(p.side, 4)),
        ),
        Tightened::Connectivity { .. } => (
            format!("the connectivity radius {}", sig(margin, 4)),
            ag.sensing_span,
            format!("sensing radius {}", sig(ag.sensing, 4)),
        ),
    };
    let name = if matches!(constraint, Tightened::Connectivity { .. }) {
        "ρ_c".to_string()
    } else {
        format!("ρ({})", sig(at, 4))
    };
    let verb = if rho >= margin {
        "exceeds"
    } else {
        "leaves no feasible input against"
    };
    let mut d = Diagnostic::error(
        "E0544",
        format!(
            "{tr}: robust tightening {name} = {} {verb} {what}",
            sig(rho, 4)
        ),
    )
    .at(span, label);
    if let Some(sp) = c.robustness.span {
        d = d.with_label(sp, "robustness = lipschitz (Lemma 2)");
    }
    d.with_note("with `robustness = nominal` (ρ ≡ 0) nothing is tightened; the Lipschitz bound of Lemma 2 is very conservative (docs/semantics.md §6)")
                .with_help("use `robustness = nominal` (soundness then comes from closed-loop validation), or shorten `sample`")
}

/// A diagnostic for a solver failure (never an infeasibility claim).
pub fn explain_solver_failure(
    model: &Model,
    agent: usize,
    p: &Problem,
    status: &str,
    iterations: u32,
) -> Diagnostic {
    let mut d = Diagnostic::error(
        "E0549",
        format!(
            "the ROCP of transition {} -> {} ({}) was not solved: {status}",
            p.cell,
            p.target,
            p.dir.name()
        ),
    )
    .with_note(format!(
        "after {iterations} SCP iterations; this says nothing about feasibility"
    ));
    if let Some(ag) = model.agents.get(agent) {
        d = d.at(ag.name_span, format!("agent `{}`", ag.name));
        if let Some(sp) = ag.controller.solver.scp_max_iter.span {
            d = d.with_label(sp, "SCP iteration limit");
        }
    }
    d.with_help("raise `scp_max_iter` or `max_iter`, or loosen `tol_feas`/`tol_gap`")
}
