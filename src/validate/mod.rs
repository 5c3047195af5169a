//! Realization and validation (docs/semantics.md §9): execute a plan in closed-loop simulation of the
//! true coupled dynamics and check it.
//!
//! Every agent runs its sampled-data NMPC at every sample with the measured positions of its
//! neighbours; the team is integrated jointly with RK4 at step ≤ h/10. Checked at every
//! integration step: the corridor of the current transition, connectivity with every
//! neighbour, the input bound; at every t_k: the planned cell and the terminal set. Then each
//! agent's task is evaluated on the timed word of its trajectory (cells at t_k = k·T) by the
//! direct evaluator of Definition 4. The prefix and at least two turns of the cycle are run.

use crate::dynamics::{rk4_team, Coupling};
use crate::geometry::{Corridor, Dir, Grid, Hex, Side};
use crate::mitl::word::LassoWord;
use crate::model::Model;
use crate::rational::Q;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeSet;
use std::ops::ControlFlow;

/// One agent's planned lasso of cells: `cells[0]` is the start cell; after the last cell the
/// run continues at `cells[loop_start]`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct CellRun {
    pub cells: Vec<Hex>,
    pub loop_start: usize,
}

impl CellRun {
    /// The planned cell at step `k` (the lasso unrolled).
    pub fn cell_at(&self, k: usize) -> Hex {
        let n = self.cells.len();
        if k < n {
            return self.cells[k];
        }
        let c = n - self.loop_start;
        self.cells[self.loop_start + (k - n) % c]
    }

    pub fn cycle_len(&self) -> usize {
        self.cells.len() - self.loop_start
    }

    pub fn is_well_formed(&self) -> bool {
        !self.cells.is_empty() && self.loop_start < self.cells.len()
    }
}

/// A request to an agent's sampled-data controller: the first input of the decreasing-horizon
/// ROCP at sample `z` of the transition from `cell` in direction `dir`.
#[derive(Clone, Debug)]
pub struct ControlRequest<'a> {
    pub agent: usize,
    pub x: [f64; 2],
    pub cell: Hex,
    pub dir: Dir,
    pub z: u32,
    /// Measured positions of the agent's neighbours, in `Agent::neighbours` order.
    pub nbr_pos: &'a [[f64; 2]],
}

/// The closed-loop controller of every agent (the ROCP solved by SCP, wired in by `synth`).
pub trait Controller: Sync {
    fn first_input(&self, req: &ControlRequest<'_>) -> Result<[f64; 2], String>;
}

/// What went wrong first.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FailureKind {
    Corridor {
        side: Side,
        margin: f64,
    },
    Connectivity {
        other: usize,
        distance: f64,
        radius: f64,
    },
    InputBound {
        norm: f64,
        umax: f64,
    },
    WrongCell {
        expected: Hex,
        actual: Option<Hex>,
    },
    Terminal {
        distance: f64,
        eps: f64,
    },
    Controller {
        message: String,
    },
    NotAdjacent {
        from: Hex,
        to: Hex,
    },
    NonFinite,
}

/// The first failure, with the transition (agent, cell, direction, neighbours' cells) to block.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    pub agent: usize,
    pub step: usize,
    pub time: f64,
    pub kind: FailureKind,
    pub cell: Hex,
    pub dir: Option<Dir>,
    pub context: Vec<Hex>,
}

/// An extreme value with where it was attained.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Extreme {
    pub value: f64,
    pub agent: usize,
    pub other: Option<usize>,
    pub time: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Validation {
    /// The deadline of `Options` passed before the simulation ended: nothing was validated.
    pub timed_out: bool,
    /// Transitions simulated (prefix plus the turns of the cycle).
    pub steps: usize,
    pub substeps_per_sample: u32,
    /// Time of every integration step, shared by all agents.
    pub times: Vec<f64>,
    /// Position of every agent at every entry of `times`.
    pub trajectories: Vec<Vec<[f64; 2]>>,
    /// Input of every agent at every sample.
    pub inputs: Vec<Vec<[f64; 2]>>,
    /// Smallest corridor margin (distance to the nearest corridor side; ≥ 0 inside).
    pub min_corridor_margin: Option<Extreme>,
    /// Largest `‖x_i − x_j‖ / r_ij` over neighbour pairs (≤ 1 means connected).
    pub max_connectivity_ratio: Option<Extreme>,
    /// Largest `‖u_i‖ / u_max`.
    pub max_input_ratio: Option<Extreme>,
    /// Largest distance to the target centre at the end of a transition, over ε.
    pub max_terminal_ratio: Option<Extreme>,
    pub failure: Option<Failure>,
    /// Each agent's timed word read off its trajectory.
    pub words: Vec<Option<LassoWord>>,
    /// Each agent's task on its word (`None` for an agent without a task).
    pub verdicts: Vec<Option<bool>>,
}

impl Validation {
    pub fn passed(&self) -> bool {
        !self.timed_out && self.failure.is_none() && self.verdicts.iter().all(|v| v.unwrap_or(true))
    }
}

fn dir_between(a: Hex, b: Hex) -> Option<Dir> {
    Dir::ALL.iter().copied().find(|d| a.step(*d) == b)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn update_max(
    slot: &mut Option<Extreme>,
    value: f64,
    agent: usize,
    other: Option<usize>,
    time: f64,
) {
    if slot.as_ref().is_none_or(|e| value > e.value) {
        *slot = Some(Extreme {
            value,
            agent,
            other,
            time,
        });
    }
}

fn update_min(slot: &mut Option<Extreme>, value: f64, agent: usize, time: f64) {
    if slot.as_ref().is_none_or(|e| value < e.value) {
        *slot = Some(Extreme {
            value,
            agent,
            other: None,
            time,
        });
    }
}

/// Tolerances of the checks, absolute, in workspace units (and relative for the input).
pub const POS_TOL: f64 = 1e-6;
pub const INPUT_REL_TOL: f64 = 1e-6;

/// Options of a validation run.
#[derive(Clone, Debug)]
pub struct Options {
    /// Turns of each cycle to run after the prefix (at least 2).
    pub turns: usize,
    /// RK4 steps per sampling period (at least 10, docs/semantics.md §9).
    pub substeps_per_sample: u32,
    /// When the run's time budget (`max_seconds`) ends: the simulation stops at the first
    /// sample after it, unvalidated (`Validation::timed_out`).
    pub deadline: Option<std::time::Instant>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            turns: 2,
            substeps_per_sample: 10,
            deadline: None,
        }
    }
}

/// Estimated bytes of what validating `runs` under `opts` keeps (saturating), before anything
/// is allocated: every agent's position at every integration step with the shared times
/// (`Model::trajectory_bytes`, scaled to the sub-steps per sample), every agent's input at
/// every sample (16 bytes), and as much again for the plan's report, which copies them.
/// `synth` compares it with `max_memory` before it validates.
pub fn estimate_bytes(model: &Model, runs: &[CellRun], opts: &Options) -> u64 {
    // The steps `validate` runs: the prefix and `turns` turns of the cycle.
    let turns = opts.turns.max(2);
    let steps = runs
        .iter()
        .map(|r| {
            r.loop_start
                .saturating_add(turns.saturating_mul(r.cycle_len()))
        })
        .max()
        .unwrap_or(0) as u64;
    let subs = u64::from(opts.substeps_per_sample.max(10));
    let m = u64::from(model.timing.samples_per_step.max(1));
    let n = model.agents.len() as u64;
    let trajectories =
        model.trajectory_bytes(steps).saturating_mul(subs) / crate::model::SUBSTEPS_PER_SAMPLE;
    let inputs = m.saturating_mul(n).saturating_mul(steps).saturating_mul(16);
    trajectories.saturating_add(inputs).saturating_mul(2)
}

/// Runs the closed loop of the whole team along `runs` (one per agent) and checks it.
/// `holds(agent, word)` evaluates the agent's task (the evaluator of Definition 4).
pub fn validate(
    model: &Model,
    f: &[&dyn Coupling],
    ctrl: &dyn Controller,
    runs: &[CellRun],
    holds: &dyn Fn(usize, &LassoWord) -> bool,
    opts: &Options,
) -> Validation {
    validate_observed(model, f, ctrl, runs, holds, opts, &crate::progress::Silent)
}

/// [`validate`], reporting the samples simulated to `progress` (of `steps × m` in all).
pub fn validate_observed(
    model: &Model,
    f: &[&dyn Coupling],
    ctrl: &dyn Controller,
    runs: &[CellRun],
    holds: &dyn Fn(usize, &LassoWord) -> bool,
    opts: &Options,
    progress: &dyn crate::progress::Progress,
) -> Validation {
    let n = model.agents.len();
    let m = model.timing.samples_per_step.max(1);
    let step_t = crate::rational::to_f64(&model.timing.step);
    let h = step_t / f64::from(m);
    let subs = opts.substeps_per_sample.max(10);
    let dt = h / f64::from(subs);
    let turns = opts.turns.max(2);
    let steps = runs
        .iter()
        .map(|r| r.loop_start + turns * r.cycle_len())
        .max()
        .unwrap_or(0);

    let v = Validation {
        timed_out: false,
        steps,
        substeps_per_sample: subs,
        times: vec![0.0],
        trajectories: model.agents.iter().map(|a| vec![a.start]).collect(),
        inputs: vec![Vec::new(); n],
        min_corridor_margin: None,
        max_connectivity_ratio: None,
        max_input_ratio: None,
        max_terminal_ratio: None,
        failure: None,
        words: vec![None; n],
        verdicts: vec![None; n],
    };
    if runs.len() != n || runs.iter().any(|r| !r.is_well_formed()) {
        return v;
    }
    let xs: Vec<[f64; 2]> = model.agents.iter().map(|a| a.start).collect();
    let slots: Vec<Vec<usize>> = model.agents.iter().map(|a| a.neighbours.clone()).collect();
    // Cells actually occupied at every t_k, read off the trajectory.
    let seen: Vec<Vec<Option<Hex>>> = xs.iter().map(|x| vec![model.grid.cell_of(*x)]).collect();
    let mut sim = ClosedLoop {
        model,
        f,
        ctrl,
        runs,
        opts,
        progress,
        m,
        step_t,
        h,
        subs,
        dt,
        xs,
        slots,
        seen,
        v,
    };
    for k in 0..steps {
        if sim.step(k).is_break() {
            break;
        }
    }
    let ClosedLoop { mut v, seen, .. } = sim;
    if v.failure.is_some() {
        return v;
    }
    read_words(model, runs, &seen, holds, &mut v);
    v
}

/// The closed-loop simulation of a team along its runs: what is fixed for the run, the
/// team's state, and the validation it fills in.
struct ClosedLoop<'a> {
    model: &'a Model,
    f: &'a [&'a dyn Coupling],
    ctrl: &'a dyn Controller,
    runs: &'a [CellRun],
    opts: &'a Options,
    progress: &'a dyn crate::progress::Progress,
    /// Samples per step.
    m: u32,
    /// The step T, the sampling period h and the integration step dt, in seconds.
    step_t: f64,
    h: f64,
    /// Integration steps per sample.
    subs: u32,
    dt: f64,
    /// The agents' positions.
    xs: Vec<[f64; 2]>,
    /// Each agent's neighbours (the coupling's argument slots).
    slots: Vec<Vec<usize>>,
    /// The cells occupied at every t_k so far.
    seen: Vec<Vec<Option<Hex>>>,
    v: Validation,
}

impl ClosedLoop<'_> {
    /// Records the first failure (with the transition to block) and stops the simulation.
    fn fail(
        &mut self,
        agent: usize,
        k: usize,
        time: f64,
        cells: &[Hex],
        dir: Option<Dir>,
        kind: FailureKind,
    ) -> ControlFlow<()> {
        self.v.failure = Some(failure(
            self.model,
            agent,
            k,
            time,
            cells[agent],
            dir,
            cells,
            kind,
        ));
        ControlFlow::Break(())
    }

    /// Step `k` of the plan, from t_k to t_{k+1}: its samples, then the arrival checks.
    fn step(&mut self, k: usize) -> ControlFlow<()> {
        let n = self.model.agents.len();
        let t0 = k as f64 * self.step_t;
        let cells: Vec<Hex> = self.runs.iter().map(|r| r.cell_at(k)).collect();
        let mut dirs = Vec::with_capacity(n);
        for i in 0..n {
            let next = self.runs[i].cell_at(k + 1);
            match dir_between(cells[i], next) {
                Some(d) => dirs.push(d),
                None => {
                    let kind = FailureKind::NotAdjacent {
                        from: cells[i],
                        to: next,
                    };
                    return self.fail(i, k, t0, &cells, None, kind);
                }
            }
        }
        let grid: &Grid = &self.model.grid;
        let corridors: Vec<Corridor> = (0..n).map(|i| grid.corridor(cells[i], dirs[i])).collect();
        for z in 0..self.m {
            self.sample(k, z, &cells, &dirs, &corridors)?;
        }
        self.arrive(k, &cells, &dirs)
    }

    /// Sample `z` of step `k`: every agent measures and solves, then the team is integrated
    /// over the sampling period, checked at every integration step.
    fn sample(
        &mut self,
        k: usize,
        z: u32,
        cells: &[Hex],
        dirs: &[Dir],
        corridors: &[Corridor],
    ) -> ControlFlow<()> {
        let model = self.model;
        let t0 = k as f64 * self.step_t;
        let deadline = self.opts.deadline;
        if deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            self.v.timed_out = true;
            return ControlFlow::Break(());
        }
        // Every agent measures and solves; the agents' controllers are independent, so they
        // solve in parallel, and their answers are read in agent order.
        // A sample whose solves are still running at the deadline stops there (within one
        // convex subproblem): nothing after the last whole sample is validated.
        let Some(answers) = solve_all(model, self.ctrl, &self.xs, cells, dirs, z, deadline) else {
            self.v.timed_out = true;
            return ControlFlow::Break(());
        };
        let steps = self.v.steps;
        self.progress.samples(
            k as u64 * u64::from(self.m) + u64::from(z) + 1,
            steps as u64 * u64::from(self.m),
        );
        let us = self.inputs(k, z, cells, dirs, answers)?;
        for s in 0..self.subs {
            rk4_team(self.f, &self.slots, &mut self.xs, &us, self.dt);
            let t = t0 + f64::from(z) * self.h + f64::from(s + 1) * self.dt;
            self.v.times.push(t);
            self.check_positions(k, t, cells, dirs, corridors)?;
        }
        ControlFlow::Continue(())
    }

    /// The controllers' answers at sample `z` of step `k`, checked (finite, within the input
    /// bound) and recorded.
    fn inputs(
        &mut self,
        k: usize,
        z: u32,
        cells: &[Hex],
        dirs: &[Dir],
        answers: Vec<Result<[f64; 2], String>>,
    ) -> ControlFlow<(), Vec<[f64; 2]>> {
        let t0 = k as f64 * self.step_t;
        let mut us = Vec::with_capacity(answers.len());
        for (i, answer) in answers.into_iter().enumerate() {
            match answer {
                Ok(u) if u[0].is_finite() && u[1].is_finite() => {
                    let norm = (u[0] * u[0] + u[1] * u[1]).sqrt();
                    let umax = self.model.agents[i].umax;
                    update_max(
                        &mut self.v.max_input_ratio,
                        norm / umax,
                        i,
                        None,
                        t0 + f64::from(z) * self.h,
                    );
                    if norm > umax * (1.0 + INPUT_REL_TOL) {
                        let kind = FailureKind::InputBound { norm, umax };
                        self.fail(i, k, t0, cells, Some(dirs[i]), kind)?;
                    }
                    self.v.inputs[i].push(u);
                    us.push(u);
                }
                Ok(_) => {
                    self.fail(i, k, t0, cells, Some(dirs[i]), FailureKind::NonFinite)?;
                }
                Err(message) => {
                    let kind = FailureKind::Controller { message };
                    self.fail(i, k, t0, cells, Some(dirs[i]), kind)?;
                }
            }
        }
        ControlFlow::Continue(us)
    }

    /// The team's positions at time `t` of step `k` recorded and checked: finite, inside the
    /// corridor, connected to every neighbour.
    fn check_positions(
        &mut self,
        k: usize,
        t: f64,
        cells: &[Hex],
        dirs: &[Dir],
        corridors: &[Corridor],
    ) -> ControlFlow<()> {
        let model = self.model;
        for i in 0..model.agents.len() {
            let x = self.xs[i];
            self.v.trajectories[i].push(x);
            if !(x[0].is_finite() && x[1].is_finite()) {
                self.fail(i, k, t, cells, Some(dirs[i]), FailureKind::NonFinite)?;
            }
            let (margin, side) = corridors[i].margin(x);
            update_min(&mut self.v.min_corridor_margin, margin, i, t);
            if margin < -POS_TOL {
                let kind = FailureKind::Corridor { side, margin };
                self.fail(i, k, t, cells, Some(dirs[i]), kind)?;
            }
            for &j in &model.agents[i].neighbours {
                if j <= i {
                    continue;
                }
                let radius = model.agents[i].sensing.min(model.agents[j].sensing);
                let d = dist(x, self.xs[j]);
                update_max(
                    &mut self.v.max_connectivity_ratio,
                    d / radius,
                    i,
                    Some(j),
                    t,
                );
                if d > radius + POS_TOL {
                    let kind = FailureKind::Connectivity {
                        other: j,
                        distance: d,
                        radius,
                    };
                    self.fail(i, k, t, cells, Some(dirs[i]), kind)?;
                }
            }
        }
        ControlFlow::Continue(())
    }

    /// At t_{k+1}: the planned cell and the terminal set.
    fn arrive(&mut self, k: usize, cells: &[Hex], dirs: &[Dir]) -> ControlFlow<()> {
        let model = self.model;
        let grid: &Grid = &model.grid;
        let t1 = (k + 1) as f64 * self.step_t;
        // `dirs` has one direction per agent.
        for (i, &dir) in dirs.iter().enumerate() {
            let expected = self.runs[i].cell_at(k + 1);
            let actual = grid.cell_of(self.xs[i]);
            self.seen[i].push(actual);
            let eps = model.agents[i].controller.terminal.value;
            let d = dist(self.xs[i], grid.center(expected));
            update_max(&mut self.v.max_terminal_ratio, d / eps, i, None, t1);
            if actual != Some(expected) {
                let kind = FailureKind::WrongCell { expected, actual };
                self.fail(i, k, t1, cells, Some(dir), kind)?;
            }
            if d > eps + POS_TOL {
                let kind = FailureKind::Terminal { distance: d, eps };
                self.fail(i, k, t1, cells, Some(dir), kind)?;
            }
        }
        ControlFlow::Continue(())
    }
}

/// The timed word of each trajectory: prefix and first turn of the cycle, read off the
/// simulated cells `seen`; the later turns must repeat the first. Each agent's task is
/// evaluated on its word (`holds`).
fn read_words(
    model: &Model,
    runs: &[CellRun],
    seen: &[Vec<Option<Hex>>],
    holds: &dyn Fn(usize, &LassoWord) -> bool,
    v: &mut Validation,
) {
    let steps = v.steps;
    for (i, run) in runs.iter().enumerate() {
        let agent = &model.agents[i];
        let c = run.cycle_len();
        let len = run.cells.len();
        let observed: Option<Vec<Hex>> = seen[i].iter().take(steps + 1).copied().collect();
        let Some(observed) = observed else {
            if agent.task.is_some() {
                v.verdicts[i] = Some(false);
            }
            continue;
        };
        let periodic = (len..observed.len()).all(|k| observed[k] == observed[k - c]);
        if !periodic || observed.len() < len {
            // No lasso word can be read off: the task is not shown to hold.
            if agent.task.is_some() {
                v.verdicts[i] = Some(false);
            }
            continue;
        }
        let letters: Vec<BTreeSet<String>> = observed[..len]
            .iter()
            .map(|h| {
                agent
                    .props
                    .iter()
                    .filter(|p| p.cells.binary_search(h).is_ok())
                    .map(|p| p.name.clone())
                    .collect()
            })
            .collect();
        let times: Vec<Q> = (0..len)
            .map(|k| model.timing.step * Q::from_integer(k as i128))
            .collect();
        let word = LassoWord {
            letters,
            times,
            loop_start: run.loop_start,
            period: model.timing.step * Q::from_integer(c as i128),
        };
        if agent.task.is_some() {
            v.verdicts[i] = Some(holds(i, &word));
        }
        v.words[i] = Some(word);
    }
}

/// The first input of every agent's controller at sample `z`, in agent order (solved in
/// parallel; each answer depends only on its own request and agent).
fn solve_all(
    model: &Model,
    ctrl: &dyn Controller,
    xs: &[[f64; 2]],
    cells: &[Hex],
    dirs: &[Dir],
    z: u32,
    deadline: Option<std::time::Instant>,
) -> Option<Vec<Result<[f64; 2], String>>> {
    (0..model.agents.len())
        .into_par_iter()
        .map(|i| {
            let nbr: Vec<[f64; 2]> = model.agents[i].neighbours.iter().map(|&j| xs[j]).collect();
            crate::rocp::with_deadline(deadline, || {
                ctrl.first_input(&ControlRequest {
                    agent: i,
                    x: xs[i],
                    cell: cells[i],
                    dir: dirs[i],
                    z,
                    nbr_pos: &nbr,
                })
            })
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn failure(
    model: &Model,
    agent: usize,
    step: usize,
    time: f64,
    cell: Hex,
    dir: Option<Dir>,
    cells: &[Hex],
    kind: FailureKind,
) -> Failure {
    Failure {
        agent,
        step,
        time,
        kind,
        cell,
        dir,
        context: model.agents[agent]
            .neighbours
            .iter()
            .map(|&j| cells[j])
            .collect(),
    }
}
