//! The plan as JSON: [`PlanReport`] (schema `mitlc-plan/1`, documented in `docs/plan-json.md`).
//! The search fills the plan; validation results, per-sample inputs and trajectories are
//! optional fields that later stages fill in. Without a plan, [`NoPlanReport`] (schema
//! `mitlc-no-plan/1`, same document): what the explanation is about.

use crate::abstraction::TransitionKey;
use crate::model::Model;
use crate::rational::{self, Q};
use crate::search::{ComponentPlan, Plan, SearchStats};
use serde::Serialize;

pub const PLAN_SCHEMA: &str = "mitlc-plan/1";
pub const NO_PLAN_SCHEMA: &str = "mitlc-no-plan/1";

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanReport {
    pub schema: &'static str,
    /// Transition time `T` and sampling period `h`, exact (`"3"`, `"7.5"`, `"1/3"`).
    pub step: String,
    pub sample: String,
    pub components: Vec<ComponentPlan>,
    pub agents: Vec<AgentReport>,
    pub search: SearchStats,
    /// Closed-loop validation (docs/semantics.md §9); `None` until it has run.
    pub validation: Option<ValidationReport>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AgentReport {
    pub index: usize,
    pub name: String,
    /// The task in canonical form, `None` for an agent without one.
    pub task: Option<String>,
    pub start: [f64; 2],
    pub loop_start: usize,
    pub cycle_len: usize,
    pub steps: Vec<StepReport>,
    /// Per transition `μ → μ+1` (in step order, the cycle's closing transition last), the
    /// inputs applied at each sample: filled by realization, empty until then.
    pub inputs: Vec<Vec<SampleInput>>,
    /// The simulated closed-loop trajectory: filled by realization, empty until then.
    pub trajectory: Vec<TrajectoryPoint>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepReport {
    pub step: usize,
    /// `μ·T`, exact, and as a float.
    pub time: String,
    pub time_f64: f64,
    /// Axial coordinates `[q, r]`.
    pub cell: [i32; 2],
    pub center: [f64; 2],
    pub labels: Vec<String>,
    pub tba_state: String,
    pub in_cycle: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleInput {
    pub t: f64,
    pub u: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajectoryPoint {
    pub t: f64,
    pub x: [f64; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Every check passed.
    pub passed: bool,
    /// Turns of the cycle simulated after the prefix.
    pub cycle_turns: u32,
    pub integration_step: f64,
    /// Search-and-validate rounds used.
    pub rounds: u32,
    pub checks: Vec<CheckReport>,
    /// Transitions blocked after failing validation, in the order they were blocked.
    pub blocked: Vec<BlockedTransition>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckReport {
    /// `corridor`, `connectivity`, `input_bound`, `cell_at_sample`, `task`, …
    pub name: String,
    pub agent: Option<usize>,
    pub passed: bool,
    /// The worst margin seen (≥ 0 when passed), where the check has one.
    pub margin: Option<f64>,
    pub detail: String,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockedTransition {
    pub transition: TransitionKey,
    pub reason: String,
}

impl PlanReport {
    /// The report of a plan, without validation data.
    pub fn new(model: &Model, plan: &Plan) -> PlanReport {
        let t = plan.step;
        let agents = plan
            .agents
            .iter()
            .map(|run| {
                let ag = model.agents.get(run.agent);
                let steps = (0..run.cells.len())
                    .map(|mu| {
                        let time = Q::from_integer(mu as i128) * t;
                        let c = run.cells[mu];
                        StepReport {
                            step: mu,
                            time: rational::display(&time),
                            time_f64: rational::to_f64(&time),
                            cell: [c.q, c.r],
                            center: model.grid.center(c),
                            labels: run.labels[mu].clone(),
                            tba_state: run.tba_states[mu].clone(),
                            in_cycle: mu >= run.loop_start,
                        }
                    })
                    .collect();
                AgentReport {
                    index: run.agent,
                    name: run.name.clone(),
                    task: ag
                        .and_then(|a| a.task.as_ref())
                        .map(|t| t.formula.to_string()),
                    start: ag.map(|a| a.start).unwrap_or([0.0, 0.0]),
                    loop_start: run.loop_start,
                    cycle_len: run.cycle_len(),
                    steps,
                    inputs: Vec::new(),
                    trajectory: Vec::new(),
                }
            })
            .collect();
        PlanReport {
            schema: PLAN_SCHEMA,
            step: rational::display(&t),
            sample: rational::display(&model.timing.sample),
            components: plan.components.clone(),
            agents,
            search: plan.stats.clone(),
            validation: None,
        }
    }

    /// Pretty-printed JSON (ends with a newline).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self)
            .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
        s.push('\n');
        s
    }
}

/// The result of `mitlc synth --format json` when there is no plan (status `no_plan`): what
/// the explanation is about, the data `--svg` draws (built from `explain::Focus`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NoPlanReport {
    pub schema: &'static str,
    pub focus: FocusReport,
}

/// `explain::Focus` with names for the agents and `[q, r]` for the cells.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FocusReport {
    /// The agents without a run (the component the explanation is about), by name.
    pub agents: Vec<String>,
    /// E0605: the failing conjunct and the cells where its state formula holds.
    pub conjunct: Option<ConjunctReport>,
    /// E0605: the step that decides, its time, and the cells the agent can occupy then.
    pub reachable: Option<ReachableReport>,
    /// E0608: the blocked transitions found needed, in the order of their keys.
    pub blocked: Vec<NeededTransition>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConjunctReport {
    /// The conjunct as written (`F[0, 6] goal`).
    pub text: String,
    /// Axial coordinates `[q, r]`.
    pub cells: Vec<[i32; 2]>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReachableReport {
    pub step: usize,
    /// The step's time, exact (`"6"`, `"7/2"`).
    pub time: String,
    /// Axial coordinates `[q, r]`.
    pub cells: Vec<[i32; 2]>,
}

/// A blocked transition in its context.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NeededTransition {
    /// The agent that moves, by name.
    pub agent: String,
    /// The source cell `[q, r]`.
    pub cell: [i32; 2],
    /// `"N"` … `"NW"`.
    pub dir: &'static str,
    /// The cells of the agent's neighbours, in their declaration order.
    pub context: Vec<NeighbourCell>,
    /// The first step, from the start positions (not the cell centres).
    pub initial: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NeighbourCell {
    pub agent: String,
    pub cell: [i32; 2],
}
