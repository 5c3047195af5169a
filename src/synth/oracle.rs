//! The ROCP-backed transition oracle of the abstraction, and the same ROCP as the closed-loop
//! controller of validation.

use crate::abstraction::{TransitionKey, TransitionOracle, TransitionResult};
use crate::dynamics::{self, Compiled, Coupling};
use crate::geometry::Hex;
use crate::model::{Model, Robustness};
use crate::rocp::{self, Outcome, Problem, Tightening};
use crate::validate::{ControlRequest, Controller, Failure, FailureKind};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// Decides a transition (docs/semantics.md §7): the sampled-data closed loop started at the centre of
/// the source cell (at `x_i(0)` for `k = 0`), the neighbours held at their cells' centres
/// (their start positions for `k = 0`), must reach the terminal set of the target at `T` with
/// every constraint met. With the nominal model and static neighbours the prediction is exact:
/// one ROCP solve at `z = 0`, then the true dynamics are integrated under its inputs (RK4, step
/// h/10) and checked; only if the simulated state departs from the prediction is the full
/// closed loop (a solve at every sample) run.
pub struct RocpOracle<'m> {
    model: &'m Model,
    compiled: &'m [Compiled],
    /// The solution (inputs, predicted states) of every enabled transition, for the
    /// controller's first sample of that transition (a warm start; each entry depends only
    /// on its key, so the map does not depend on the order of the parallel decisions).
    plans: Mutex<BTreeMap<TransitionKey, Plan>>,
}

/// The z = 0 solution of a transition's ROCP as the oracle solved it.
#[derive(Clone)]
struct Plan {
    inputs: Vec<[f64; 2]>,
    states: Vec<[f64; 2]>,
}

impl<'m> RocpOracle<'m> {
    pub fn new(model: &'m Model, compiled: &'m [Compiled]) -> RocpOracle<'m> {
        RocpOracle {
            model,
            compiled,
            plans: Mutex::new(BTreeMap::new()),
        }
    }

    /// The solution of the enabled transition `key`, if the oracle decided it.
    fn plan(&self, key: &TransitionKey) -> Option<Plan> {
        self.plans.lock().ok()?.get(key).cloned()
    }
}

/// The tightening of `agent`'s ROCP for the transition from `cell` in `dir` with its
/// neighbours in `context`, from position `x0`, at sample `z`.
#[allow(clippy::too_many_arguments)]
pub fn tightening(
    model: &Model,
    compiled: &[Compiled],
    agent: usize,
    cell: Hex,
    dir: crate::geometry::Dir,
    context: &[Hex],
    x0: [f64; 2],
    z: u32,
) -> Result<Tightening, String> {
    let ag = &model.agents[agent];
    match ag.controller.robustness.value {
        Robustness::Nominal => Ok(Tightening::Nominal),
        Robustness::Lipschitz => {
            let (xd, nd) = dynamics::local_domains(&model.grid, cell, dir, context);
            let b = dynamics::bounds(&compiled[agent], xd, &nd).map_err(|e| format!("{e:?}"))?;
            let m = model.timing.samples_per_step;
            let h = crate::rational::to_f64(&model.timing.step) / f64::from(m);
            let target = model.grid.center(cell.step(dir));
            let e0 = ((x0[0] - target[0]).powi(2) + (x0[1] - target[1]).powi(2)).sqrt();
            let rho = (0..=(m - z))
                .map(|s| {
                    dynamics::rho(
                        f64::from(s) * h,
                        &b,
                        ag.neighbours.len(),
                        model.grid.side(),
                        e0,
                        ag.umax,
                    )
                })
                .collect();
            Ok(Tightening::Lipschitz {
                rho,
                rho_c: dynamics::rho_connectivity(model.grid.side()),
            })
        }
    }
}

fn start_positions(model: &Model, key: &TransitionKey) -> ([f64; 2], Vec<[f64; 2]>) {
    let ag = &model.agents[key.agent];
    if key.initial {
        (ag.start, model.neighbour_starts(key.agent))
    } else {
        (
            model.grid.center(key.cell),
            key.context.iter().map(|c| model.grid.center(*c)).collect(),
        )
    }
}

/// A transition whose start configuration already violates connectivity with a neighbour (the
/// agent at its start point, the neighbours at theirs: cell centres, or the start positions for
/// `k = 0`) is blocked by every closed loop, whatever the input: the first simulated state is
/// already out of range. Checked before any ROCP is built, by both oracles, so that they agree.
fn disconnected_start(model: &Model, key: &TransitionKey) -> Option<String> {
    let (x0, nbrs) = start_positions(model, key);
    let ag = &model.agents[key.agent];
    for (&j, xj) in ag.neighbours.iter().zip(&nbrs) {
        let r = ag.sensing.min(model.agents[j].sensing);
        let d = (x0[0] - xj[0]).hypot(x0[1] - xj[1]);
        if d > r + crate::validate::POS_TOL {
            return Some(format!(
                "the transition starts disconnected from `{}`: distance {d:.4} > sensing radius {r}",
                model.agents[j].name
            ));
        }
    }
    None
}

/// The optimistic abstraction the search runs on before the ROCP has decided a transition:
/// every move to an adjacent cell of W is enabled unless its start configuration is
/// disconnected (which the ROCP oracle blocks too). It contains the ROCP abstraction.
pub struct OptimisticOracle<'m> {
    pub model: &'m Model,
}

impl TransitionOracle for OptimisticOracle<'_> {
    fn decide(&self, key: &TransitionKey) -> TransitionResult {
        let g = &self.model.grid;
        if !g.contains(key.cell) || !g.contains(key.target()) {
            return TransitionResult::blocked("target outside the workspace");
        }
        match disconnected_start(self.model, key) {
            Some(why) => TransitionResult::blocked(why),
            None => TransitionResult::enabled(0.0),
        }
    }
}

/// The optimistic abstraction of [`OptimisticOracle`] less the transitions the ROCP blocks
/// without solving: a disconnected start, no sound tightening, or a constraint set that is
/// empty before any solve (`rocp::presolve`, e.g. a terminal set out of a static neighbour's
/// sensing range). It still contains the ROCP abstraction, and it spares the refinement loop
/// the rounds that would find those blocks one candidate at a time.
///
/// After `deadline` (the end of the run's `max_seconds`) it screens nothing: every move is
/// enabled, as in the optimistic abstraction, so that the search reaches its own time check
/// promptly instead of building ROCPs for a run that ends at its limit anyway.
pub struct ScreenedOracle<'o, 'm> {
    pub rocp: &'o RocpOracle<'m>,
    pub deadline: Option<std::time::Instant>,
}

impl TransitionOracle for ScreenedOracle<'_, '_> {
    fn decide(&self, key: &TransitionKey) -> TransitionResult {
        let model = self.rocp.model;
        let g = &model.grid;
        if !g.contains(key.cell) || !g.contains(key.target()) {
            return TransitionResult::blocked("target outside the workspace");
        }
        if self
            .deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
        {
            return TransitionResult::enabled(0.0);
        }
        match self.rocp.problem(key) {
            Err(why) => TransitionResult::blocked(why),
            Ok((p, _)) => match rocp::presolve(&p) {
                Some(b) => TransitionResult::blocked(rocp::report::binding_text_named(
                    model, key.agent, &b,
                )),
                None => TransitionResult::enabled(0.0),
            },
        }
    }
}

impl RocpOracle<'_> {
    /// The ROCP of `key` at `z = 0`, or why there is none: the start is disconnected, no sound
    /// bounds exist for the tightening, or the instance is invalid.
    fn problem(&self, key: &TransitionKey) -> Result<(Problem, Vec<[f64; 2]>), String> {
        let model = self.model;
        if let Some(why) = disconnected_start(model, key) {
            return Err(why);
        }
        let (x0, nbrs) = start_positions(model, key);
        let tight = tightening(
            model,
            self.compiled,
            key.agent,
            key.cell,
            key.dir,
            &key.context,
            x0,
            0,
        )
        .map_err(|e| format!("no sound bounds for the robust tightening: {e}"))?;
        let p = rocp::build(model, key.agent, x0, key.cell, key.dir, 0, &nbrs, tight)
            .map_err(|d| d.message)?;
        Ok((p, nbrs))
    }

    /// The ROCP of a transition and its proof of infeasibility (the binding constraint with its
    /// numbers), `None` if the ROCP is not infeasible (blocked for another reason, a solver
    /// failure, or enabled). `rocp::report::explain_infeasible` turns it into a diagnostic.
    pub fn infeasibility(&self, key: &TransitionKey) -> Option<(Problem, rocp::Infeasibility)> {
        let (p, _) = self.problem(key).ok()?;
        match rocp::solve(&p, &self.compiled[key.agent], None) {
            Outcome::Infeasible(inf) => Some((p, inf)),
            _ => None,
        }
    }
}

impl TransitionOracle for RocpOracle<'_> {
    fn decide(&self, key: &TransitionKey) -> TransitionResult {
        let (p, nbrs) = match self.problem(key) {
            Ok(x) => x,
            Err(why) => return TransitionResult::blocked(why),
        };
        let f: &dyn Coupling = &self.compiled[key.agent];
        // Feasibility only: the binding constraint of an infeasible ROCP is diagnosed later,
        // for the transitions an explanation needs (`infeasibility`).
        let outcome = match rocp::decide(&p, f, None) {
            rocp::Decision::Outcome(o) => o,
            rocp::Decision::Infeasible {
                evidence, slack, ..
            } => {
                return TransitionResult::blocked(match evidence {
                    rocp::Evidence::Slack => format!(
                        "the ROCP is infeasible (sequential convex programming converged with dynamics slack {})",
                        rocp::report::sig(slack, 4)
                    ),
                    _ => "the ROCP is infeasible (clarabel proved the convex subproblem infeasible)".into(),
                })
            }
        };
        match outcome {
            Outcome::Feasible(sol) => match simulate_open_loop(&p, f, &sol.inputs) {
                Ok(()) => {
                    if let Ok(mut plans) = self.plans.lock() {
                        plans.insert(
                            key.clone(),
                            Plan {
                                inputs: sol.inputs.clone(),
                                states: sol.states.clone(),
                            },
                        );
                    }
                    TransitionResult::enabled(sol.cost)
                }
                Err(open_loop) => {
                    // The open-loop inputs do not survive the finer integration: the sampled
                    // feedback (a solve at every sample) may still make it.
                    let cl = rocp::closed_loop(&p, f, &|_| nbrs.clone(), 10);
                    if cl.ok(crate::validate::POS_TOL) {
                        TransitionResult::enabled(sol.cost)
                    } else {
                        TransitionResult::blocked(format!(
                            "{open_loop}, and the sampled-data closed loop does not recover"
                        ))
                    }
                }
            },
            Outcome::Infeasible(inf) => TransitionResult::blocked(
                rocp::report::binding_text_named(self.model, key.agent, &inf.binding),
            ),
            Outcome::SolverFailure { status, .. } => TransitionResult::solver_failure(status),
        }
    }
}

/// Integrates the true dynamics under the planned inputs (neighbours static, RK4 at h/10) and
/// checks the corridor and connectivity at every step and the terminal set at the end. The
/// verdict is the simulation's, not the prediction's.
fn simulate_open_loop(p: &Problem, f: &dyn Coupling, inputs: &[[f64; 2]]) -> Result<(), String> {
    let sub = 10;
    let dt = p.h / f64::from(sub);
    let mut x = p.x0;
    let tol = crate::validate::POS_TOL;
    for u in inputs {
        for _ in 0..sub {
            x = dynamics::rk4_single_const(f, x, *u, &p.nbr_pos, dt);
            if !(x[0].is_finite() && x[1].is_finite()) {
                return Err("the simulated state is not finite".into());
            }
            let (m, side) = p.corridor.margin(x);
            if m < -tol {
                return Err(format!(
                    "the simulated state leaves the corridor ({} side) by {:.3e}",
                    rocp::report::side_name(side),
                    -m
                ));
            }
            for l in &p.links {
                if let Some(xj) = p.nbr_pos.get(l.slot) {
                    let d = (x[0] - xj[0]).hypot(x[1] - xj[1]);
                    if d > l.radius + tol {
                        return Err(format!(
                            "the simulated state loses connectivity with neighbour slot {} ({d:.4} > {:.4})",
                            l.slot, l.radius
                        ));
                    }
                }
            }
        }
    }
    let e = (x[0] - p.x_des[0]).hypot(x[1] - p.x_des[1]);
    if e > p.eps + tol {
        return Err(format!(
            "the simulated state ends {e:.4} from the target centre, outside ε = {}",
            p.eps
        ));
    }
    Ok(())
}

/// The ROCP as the sampled-data controller of validation: at each sample, the
/// decreasing-horizon problem from the measured state with the measured neighbours, warm-started
/// by the previous solution of the same agent shifted by one sample (predicted states, inputs
/// and its SCP's final slack weight), as a real-time iteration; the first sample of a
/// transition is warm-started by the oracle's solution of that transition in that context
/// (when [`RocpController::with_oracle`] gave one and it has it; otherwise cold). Each agent
/// has its own state, so the agents of one sample can be solved in parallel, and each
/// agent's answers depend only on its own requests.
pub struct RocpController<'m> {
    model: &'m Model,
    compiled: &'m [Compiled],
    warm: Vec<Mutex<Option<Warm>>>,
    oracle: Option<&'m RocpOracle<'m>>,
    /// The wall-clock time of every ROCP solve, in seconds (for `--timings`).
    solve_times: Mutex<Vec<f64>>,
}

/// An agent's last solution: inputs, predicted states, the SCP's final slack weight and its
/// last SOCP's primal-dual point.
struct Warm {
    inputs: Vec<[f64; 2]>,
    states: Vec<[f64; 2]>,
    next: rocp::Next,
}

impl<'m> RocpController<'m> {
    pub fn new(model: &'m Model, compiled: &'m [Compiled]) -> RocpController<'m> {
        RocpController {
            model,
            compiled,
            warm: model.agents.iter().map(|_| Mutex::new(None)).collect(),
            oracle: None,
            solve_times: Mutex::new(Vec::new()),
        }
    }

    /// The wall-clock times of the ROCP solves so far, in seconds, ascending.
    pub fn solve_times(&self) -> Vec<f64> {
        let mut t = self
            .solve_times
            .lock()
            .map(|t| t.clone())
            .unwrap_or_default();
        t.sort_by(f64::total_cmp);
        t
    }

    /// The first sample of each transition starts from `oracle`'s solution of it.
    pub fn with_oracle(self, oracle: &'m RocpOracle<'m>) -> RocpController<'m> {
        RocpController {
            oracle: Some(oracle),
            ..self
        }
    }

    /// The oracle's solution of the transition a first-sample request starts (its context is
    /// the neighbours' cells; the initial transition from the start positions is tried too).
    fn first_plan(&self, r: &ControlRequest<'_>, context: &[Hex]) -> Option<Plan> {
        let oracle = self.oracle?;
        if r.z != 0 {
            return None;
        }
        let mut key = TransitionKey {
            agent: r.agent,
            cell: r.cell,
            dir: r.dir,
            context: context.to_vec(),
            initial: false,
        };
        oracle.plan(&key).or_else(|| {
            key.initial = true;
            oracle.plan(&key)
        })
    }
}

impl Controller for RocpController<'_> {
    fn first_input(&self, r: &ControlRequest<'_>) -> Result<[f64; 2], String> {
        let model = self.model;
        let context: Vec<Hex> = r.nbr_pos.iter().map(|p| model.grid.hex_at(*p)).collect();
        let tight = tightening(
            model,
            self.compiled,
            r.agent,
            r.cell,
            r.dir,
            &context,
            r.x,
            r.z,
        )?;
        let p = rocp::build(model, r.agent, r.x, r.cell, r.dir, r.z, r.nbr_pos, tight)
            .map_err(|d| d.message)?;
        let (slot, f) = match (self.warm.get(r.agent), self.compiled.get(r.agent)) {
            (Some(s), Some(f)) => (s, f),
            _ => return Err(format!("internal: no controller for agent {}", r.agent)),
        };
        let mut warm = slot
            .lock()
            .map_err(|_| "internal: controller state poisoned".to_string())?;
        let plan = self
            .first_plan(r, &context)
            .filter(|pl| pl.inputs.len() == p.horizon && pl.states.len() == p.horizon + 1);
        let warm_start = match &plan {
            Some(pl) => Some(rocp::Warm {
                inputs: &pl.inputs,
                states: pl.states.get(1..),
                lambda: None,
                real_time: true,
                carry: None,
            }),
            None => warm
                .as_ref()
                .filter(|w| r.z > 0 && w.inputs.len() == p.horizon + 1)
                .map(|w| rocp::Warm {
                    inputs: &w.inputs[1..],
                    states: w.states.get(2..),
                    lambda: w.next.lambda,
                    real_time: true,
                    carry: w.next.carry.as_ref(),
                }),
        };
        let t0 = std::time::Instant::now();
        let (outcome, next) = rocp::solve_warm(&p, f, warm_start);
        if let Ok(mut t) = self.solve_times.lock() {
            t.push(t0.elapsed().as_secs_f64());
        }
        match outcome {
            Outcome::Feasible(sol) => {
                let u = sol.inputs.first().copied().ok_or("empty ROCP solution")?;
                *warm = Some(Warm {
                    inputs: sol.inputs,
                    states: sol.states,
                    next,
                });
                Ok(u)
            }
            Outcome::Infeasible(inf) => Err(format!(
                "ROCP infeasible at sample {}: {}",
                r.z,
                rocp::report::binding_text(&inf.binding)
            )),
            Outcome::SolverFailure { status, .. } => {
                Err(format!("solver failure at sample {}: {status}", r.z))
            }
        }
    }
}

/// One line on a validation failure, for the blocked transition's record.
pub fn failure_text(model: &Model, f: &Failure) -> String {
    let name = |i: usize| model.agents.get(i).map(|a| a.name.as_str()).unwrap_or("?");
    let what = match &f.kind {
        FailureKind::Corridor { side, margin } => format!(
            "left the corridor ({} side) by {:.3e}",
            rocp::report::side_name(*side),
            -margin
        ),
        FailureKind::Connectivity {
            other,
            distance,
            radius,
        } => format!(
            "lost connectivity with `{}` ({distance:.4} > {radius})",
            name(*other)
        ),
        FailureKind::InputBound { norm, umax } => {
            format!("needed ‖u‖ = {norm:.4} > u_max = {umax}")
        }
        FailureKind::WrongCell { expected, actual } => match actual {
            Some(a) => format!("ended in cell {a}, not {expected}"),
            None => format!("ended outside every cell, not in {expected}"),
        },
        FailureKind::Terminal { distance, eps } => {
            format!("ended {distance:.4} from the target centre, outside ε = {eps}")
        }
        FailureKind::Controller { message } => message.clone(),
        FailureKind::NotAdjacent { from, to } => {
            format!("planned a move from {from} to the non-adjacent {to}")
        }
        FailureKind::NonFinite => "the simulated state is not finite".into(),
    };
    format!(
        "agent `{}` at step {} (t = {:.3}): {what}",
        name(f.agent),
        f.step,
        f.time
    )
}
