//! ROCP solve times on the paper's dynamics (Sec. V): horizons 6, 12, 24 and 30 (h = 0.5,
//! 0.25, 0.125, 0.1 with T = 3), every direction of the three agents from their start cells,
//! neighbours held at the others' starts, u_max = 60, nominal mode (the instances of
//! `benches/common/rocp_instances.rs`).
//!
//! - cold: the problem at z = 0 from no guess, as the transition oracle solves it;
//! - warm: the problem at z = 1 from the z = 0 prediction's x_1 moved by (0.01, −0.01) (a
//!   measured state off the prediction, as the neighbours' motion makes it in the closed
//!   loop), started from the z = 0 solution shifted by one sample (inputs, predicted states,
//!   the SCP's final slack weight: `rocp::solve_warm`), iterated to a stationary point;
//! - RTI: the same warm start with `real_time` (the first accepted iterate whose nonlinear
//!   prediction is feasible), as the closed-loop controller solves it.
//!
//! Run: `cargo bench --bench rocp` (release; `ROCP_BENCH_REPS`, `ROCP_BENCH_N` for
//! profiling, `ROCP_BENCH_METHOD=clarabel` for clarabel alone, `ROCP_BENCH_CARRY=0` for warm
//! starts without the previous SOCP's primal-dual point, `ROCP_BENCH_VERBOSE=1` for each
//! instance's cold median and SCP iterations on stderr). Prints p10, median, p95 of the solve
//! time and the mean number of SCP iterations (SOCPs solved) per instance.

#[path = "common/rocp_instances.rs"]
mod instances;

use instances::{instances, HORIZONS};
use mitlc::rocp::{solve, solve_warm, Outcome, SocpMethod, Warm};
use std::time::Instant;

/// Repetitions per instance; `ROCP_BENCH_REPS` overrides (e.g. 1 under a profiler).
fn reps() -> usize {
    std::env::var("ROCP_BENCH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20)
}

/// `ROCP_BENCH_N=12` runs only that horizon (for profiling).
fn horizon_selected(n: usize) -> bool {
    std::env::var("ROCP_BENCH_N")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .is_none_or(|m| m == n)
}

/// `ROCP_BENCH_METHOD=clarabel` solves every subproblem with clarabel alone (the default:
/// the structured interior-point method, clarabel where it does not solve one).
fn method() -> SocpMethod {
    match std::env::var("ROCP_BENCH_METHOD").as_deref() {
        Ok("clarabel") => SocpMethod::Clarabel,
        _ => SocpMethod::Structured,
    }
}

/// `ROCP_BENCH_CARRY=0`: the warm starts leave out the previous SOCP's primal-dual point
/// (`Warm::carry`), as before it was carried.
fn carry_on() -> bool {
    std::env::var("ROCP_BENCH_CARRY").as_deref() != Ok("0")
}

/// `ROCP_BENCH_VERBOSE=1`: each instance's cold median and SCP iterations on stderr.
fn verbose() -> bool {
    std::env::var("ROCP_BENCH_VERBOSE").as_deref() == Ok("1")
}

fn iterations(o: &Outcome) -> u32 {
    match o {
        Outcome::Feasible(s) => s.iterations,
        Outcome::Infeasible(x) => x.iterations,
        Outcome::SolverFailure { iterations, .. } => *iterations,
    }
}

fn pct(sorted: &[f64], p: usize) -> f64 {
    sorted[(sorted.len() * p / 100).min(sorted.len() - 1)] * 1e3
}

fn main() {
    println!(
        "| N | h | instances | cold p10 | cold median | cold p95 | cold SCP it. | warm median | warm p95 | warm SCP it. | RTI median | RTI p95 | RTI SCP it. | cold outcomes |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let reps = reps();
    for (n, h) in HORIZONS {
        if !horizon_selected(n) {
            continue;
        }
        let mut inst = instances(h);
        for i in &mut inst {
            i.problem.solver.method = method();
        }
        let (mut cold, mut warm, mut rti) = (Vec::new(), Vec::new(), Vec::new());
        let (mut it_cold, mut it_warm, mut n_warm, mut it_rti) = (0u64, 0u64, 0u64, 0u64);
        let (mut feas, mut inf, mut fail) = (0, 0, 0);
        for i in &inst {
            let mut first = None;
            let mark = cold.len();
            for r in 0..reps {
                let t = Instant::now();
                let o = solve(&i.problem, &i.f, None);
                cold.push(t.elapsed().as_secs_f64());
                if r == 0 {
                    it_cold += u64::from(iterations(&o));
                    match &o {
                        Outcome::Feasible(_) => feas += 1,
                        Outcome::Infeasible(_) => inf += 1,
                        Outcome::SolverFailure { .. } => fail += 1,
                    }
                    first = Some(o);
                }
            }
            if verbose() {
                let mut mine = cold[mark..].to_vec();
                mine.sort_by(|a, b| a.total_cmp(b));
                eprintln!(
                    "N = {n}, a{} {:?}: cold median {:.3} ms, {} SCP iterations",
                    i.agent,
                    i.dir,
                    pct(&mine, 50),
                    first.as_ref().map_or(0, iterations)
                );
            }
            let Some(Outcome::Feasible(s)) = first else {
                continue;
            };
            let (_, next) = solve_warm(&i.problem, &i.f, None);
            let carry = next.carry.as_ref().filter(|_| carry_on());
            let x1 = [s.states[1][0] + 0.01, s.states[1][1] - 0.01];
            let Some(p1) = i.problem.at_sample(1, x1, &i.problem.nbr_pos) else {
                continue;
            };
            let warm_start = Warm {
                inputs: &s.inputs[1..],
                states: s.states.get(2..),
                lambda: next.lambda,
                real_time: false,
                carry,
            };
            for r in 0..reps {
                let t = Instant::now();
                let (o, _) = solve_warm(&p1, &i.f, Some(warm_start));
                warm.push(t.elapsed().as_secs_f64());
                if r == 0 {
                    it_warm += u64::from(iterations(&o));
                    n_warm += 1;
                }
            }
            let rti_start = Warm {
                real_time: true,
                ..warm_start
            };
            for r in 0..reps {
                let t = Instant::now();
                let (o, _) = solve_warm(&p1, &i.f, Some(rti_start));
                rti.push(t.elapsed().as_secs_f64());
                if r == 0 {
                    it_rti += u64::from(iterations(&o));
                }
            }
        }
        cold.sort_by(|a, b| a.total_cmp(b));
        warm.sort_by(|a, b| a.total_cmp(b));
        rti.sort_by(|a, b| a.total_cmp(b));
        println!(
            "| {n} | {} | {} | {:.3} ms | {:.3} ms | {:.3} ms | {:.1} | {:.3} ms | {:.3} ms | {:.1} | {:.3} ms | {:.3} ms | {:.1} | {feas} feasible, {inf} infeasible, {fail} failures |",
            h.0 as f64 / h.1 as f64,
            inst.len(),
            pct(&cold, 10),
            pct(&cold, 50),
            pct(&cold, 95),
            it_cold as f64 / inst.len() as f64,
            pct(&warm, 50),
            pct(&warm, 95),
            it_warm as f64 / n_warm.max(1) as f64,
            pct(&rti, 50),
            pct(&rti, 95),
            it_rti as f64 / n_warm.max(1) as f64,
        );
    }
}
