//! The paper example's u_max sweep (issue: an ROCP that always decides): with every agent's
//! u_max set to each value, the k = 0 ROCP of every agent from its start (the neighbours at
//! theirs), in every direction whose target is in W, is decided — feasible or infeasible, never
//! a solver failure — exactly as the transition oracle decides it (`rocp::decide`, cold). Every
//! feasible answer's inputs are re-simulated with the true dynamics (RK4, 40 steps per sample)
//! and must meet the untightened constraints (corridor, connectivity, input bound, terminal
//! ball) within validation's tolerances. The normal run takes u_max = 20, 22, ..., 60 and the values the issue reported
//! undecided (27.72 to 28.2); the full sweep from 20 to 60 in steps of 0.1 is `#[ignore]`d
//! (`cargo test --release --test rocp_umax_sweep -- --ignored`).

use mitlc::dynamics::{rk4_single_const, Compiled, Coupling};
use mitlc::geometry::Dir;
use mitlc::rocp::{self, Decision, Outcome, Problem};

// The tolerances of validation.
const TOL: f64 = mitlc::validate::POS_TOL;
const INPUT_REL_TOL: f64 = mitlc::validate::INPUT_REL_TOL;

fn spec(umax: f64) -> mitlc::model::Model {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/specs/paper_example.mitlsys"
    ))
    .expect("read the spec");
    assert_eq!(src.matches("umax = 60;").count(), 3);
    let src = src.replace("umax = 60;", &format!("umax = {umax:?};"));
    mitlc::check::check(&src).model.expect("the variant checks")
}

/// The re-simulation of a feasible answer with the true dynamics; `Err` names the violation.
fn resimulate(p: &Problem, f: &dyn Coupling, inputs: &[[f64; 2]]) -> Result<(), String> {
    let sub = 40;
    let dt = p.h / f64::from(sub);
    let mut x = p.x0;
    for (k, u) in inputs.iter().enumerate() {
        let nu = u[0].hypot(u[1]);
        if nu > p.umax * (1.0 + INPUT_REL_TOL) {
            return Err(format!("‖u_{k}‖ = {nu} > {}", p.umax));
        }
        for _ in 0..sub {
            x = rk4_single_const(f, x, *u, &p.nbr_pos, dt);
            let (m, side) = p.corridor.margin(x);
            if m < -TOL {
                return Err(format!("corridor ({side:?}) left by {} in period {k}", -m));
            }
            for l in &p.links {
                let xj = p.nbr_pos[l.slot];
                let d = (x[0] - xj[0]).hypot(x[1] - xj[1]);
                if d > l.radius + TOL {
                    return Err(format!(
                        "connectivity with slot {}: {d} > {}",
                        l.slot, l.radius
                    ));
                }
            }
        }
    }
    let e = (x[0] - p.x_des[0]).hypot(x[1] - p.x_des[1]);
    if e > p.eps + TOL {
        return Err(format!("ends {e} from the target, ε = {}", p.eps));
    }
    Ok(())
}

/// (decided instances, feasible ones, failures as text).
fn sweep(values: &[f64]) -> (usize, usize, Vec<String>) {
    let (mut decided, mut feasible, mut bad) = (0, 0, Vec::new());
    for &umax in values {
        let model = spec(umax);
        let compiled: Vec<Compiled> = model.agents.iter().map(Compiled::for_agent).collect();
        for (i, ag) in model.agents.iter().enumerate() {
            let nbrs = model.neighbour_starts(i);
            let ctx: Vec<_> = ag
                .neighbours
                .iter()
                .map(|&j| model.agents[j].start_cell)
                .collect();
            for dir in Dir::ALL {
                if !model.grid.contains(ag.start_cell.step(dir)) {
                    continue;
                }
                let tight = mitlc::synth::oracle::tightening(
                    &model,
                    &compiled,
                    i,
                    ag.start_cell,
                    dir,
                    &ctx,
                    ag.start,
                    0,
                )
                .expect("nominal tightening");
                let p = rocp::build(&model, i, ag.start, ag.start_cell, dir, 0, &nbrs, tight)
                    .expect("a well-formed instance");
                let what = format!("u_max {umax}, {} {}", ag.name, dir.name());
                match rocp::decide(&p, &compiled[i], None) {
                    Decision::Outcome(Outcome::Feasible(s)) => {
                        decided += 1;
                        feasible += 1;
                        if let Err(e) = resimulate(&p, &compiled[i], &s.inputs) {
                            bad.push(format!("{what}: feasible, but re-simulated: {e}"));
                        }
                    }
                    Decision::Outcome(Outcome::Infeasible(_)) | Decision::Infeasible { .. } => {
                        decided += 1
                    }
                    Decision::Outcome(Outcome::SolverFailure { status, iterations }) => {
                        bad.push(format!("{what}: undecided ({status} after {iterations})"))
                    }
                }
            }
        }
    }
    (decided, feasible, bad)
}

#[test]
fn coarse_umax_sweep_decides_every_instance() {
    let mut values: Vec<f64> = (10..=30).map(|k| f64::from(k) * 2.0).collect();
    values.extend([27.72, 27.8, 28.0, 28.1, 28.2]);
    let (decided, feasible, bad) = sweep(&values);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // Both answers occur: the sweep crosses the feasibility thresholds.
    assert!(
        feasible > 0 && feasible < decided,
        "{feasible} of {decided}"
    );
    eprintln!("{decided} instances decided, {feasible} feasible");
}

#[test]
#[ignore = "the full sweep (401 values, about 7,000 ROCPs); run with --ignored"]
fn full_umax_sweep_decides_every_instance() {
    let values: Vec<f64> = (200..=600).map(|k| f64::from(k) / 10.0).collect();
    let (decided, feasible, bad) = sweep(&values);
    assert!(
        bad.is_empty(),
        "{} undecided or wrong:\n{}",
        bad.len(),
        bad.join("\n")
    );
    eprintln!("{decided} instances decided, {feasible} feasible");
}
