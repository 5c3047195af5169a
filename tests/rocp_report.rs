//! The text report and the JSON export of an ROCP instance.

mod rocp_common;
use mitlc::geometry::{Corridor, Dir, HalfPlane, Hex, Side};
use mitlc::model::Robustness;
use mitlc::rocp::{
    build, instance_json, report_text, solve, Discretization, Link, Problem, SolverOptions,
    Tightening,
};
use rocp_common::*;
use serde_json::Value;

#[test]
fn report_of_a_feasible_paper_instance() {
    let model = paper_model(60.0);
    let ag = &model.agents[0];
    let nb = model.neighbour_starts(0);
    let p = build(
        &model,
        0,
        ag.start,
        ag.start_cell,
        Dir::S,
        0,
        &nb,
        Tightening::Nominal,
    )
    .expect("build");
    let o = solve(&p, &paper_coupling(0), None);
    insta::assert_snapshot!(report_text(&p, &o));
}

#[test]
fn report_of_infeasible_instances() {
    let m0 = model_with(&[[0.0, 0.0]], 0.4, (1, 2));
    let p = build(
        &m0,
        0,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::NE,
        0,
        &[],
        Tightening::Nominal,
    )
    .expect("build");
    let o = solve(&p, &Zero, None);
    let mut text = report_text(&p, &o);
    let m1 = model_with(&[[0.0, 0.0]], 60.0, (1, 2));
    let rho: Vec<f64> = (0..=6).map(|k| 0.55 * k as f64).collect();
    let p = build(
        &m1,
        0,
        [0.0, 0.0],
        Hex::new(0, 0),
        Dir::N,
        0,
        &[],
        Tightening::Lipschitz { rho, rho_c: 0.0 },
    )
    .expect("build");
    let o = solve(&p, &Zero, None);
    text.push('\n');
    text.push_str(&report_text(&p, &o));
    insta::assert_snapshot!(text);
}

fn f2(v: &Value) -> [f64; 2] {
    [v[0].as_f64().expect("x"), v[1].as_f64().expect("y")]
}

/// Rebuilds a [`Problem`] from the exported JSON alone (what another solver would read).
fn from_json(j: &Value) -> Problem {
    let side = |s: &str| match s {
        "back" => Side::Back,
        "front" => Side::Front,
        "left" => Side::Left,
        "right" => Side::Right,
        "workspace_x_min" => Side::WorkspaceXMin,
        "workspace_x_max" => Side::WorkspaceXMax,
        "workspace_y_min" => Side::WorkspaceYMin,
        _ => Side::WorkspaceYMax,
    };
    let c = &j["constraints"];
    let cell = Hex::new(
        j["cell"][0].as_i64().expect("q") as i32,
        j["cell"][1].as_i64().expect("r") as i32,
    );
    let target = Hex::new(
        j["target"][0].as_i64().expect("q") as i32,
        j["target"][1].as_i64().expect("r") as i32,
    );
    Problem {
        agent: j["agent"].as_u64().expect("agent") as usize,
        cell,
        dir: Dir::from_name(j["direction"].as_str().expect("dir")).expect("dir"),
        target,
        z: j["z"].as_u64().expect("z") as u32,
        m: j["m"].as_u64().expect("m") as u32,
        h: j["h"].as_f64().expect("h"),
        horizon: j["horizon"].as_u64().expect("N") as usize,
        x0: f2(&j["x0"]),
        x_des: f2(&j["x_des"]),
        side: j["hex_side"].as_f64().expect("R"),
        rh: j["hex_side"].as_f64().expect("R") * 3f64.sqrt() / 2.0,
        corridor: Corridor {
            halfplanes: c["corridor"]
                .as_array()
                .expect("corridor")
                .iter()
                .map(|h| HalfPlane {
                    a: f2(&h["a"]),
                    b: h["b"].as_f64().expect("b"),
                    side: side(h["side"].as_str().expect("side")),
                })
                .collect(),
        },
        nbr_pos: j["dynamics"]["neighbours"]
            .as_array()
            .expect("nbrs")
            .iter()
            .map(f2)
            .collect(),
        links: c["connectivity"]
            .as_array()
            .expect("links")
            .iter()
            .map(|l| Link {
                slot: l["slot"].as_u64().expect("slot") as usize,
                agent: l["agent"].as_u64().expect("agent") as usize,
                radius: l["radius"].as_f64().expect("radius"),
            })
            .collect(),
        umax: c["umax"].as_f64().expect("umax"),
        q: f2(&j["cost"]["Q"]),
        r: f2(&j["cost"]["R"]),
        p: f2(&j["cost"]["P"]),
        eps: c["terminal_radius"].as_f64().expect("eps"),
        robustness: if j["tightening"]["mode"] == "lipschitz" {
            Robustness::Lipschitz
        } else {
            Robustness::Nominal
        },
        rho: j["tightening"]["rho"]
            .as_array()
            .expect("rho")
            .iter()
            .map(|v| v.as_f64().expect("rho"))
            .collect(),
        rho_c: j["tightening"]["rho_c"].as_f64().expect("rho_c"),
        solver: SolverOptions {
            tol_feas: j["solver"]["tol_feas"].as_f64().expect("tol"),
            tol_gap: j["solver"]["tol_gap"].as_f64().expect("tol"),
            max_iter: j["solver"]["max_iter"].as_u64().expect("it") as u32,
            scp_max_iter: j["solver"]["scp_max_iter"].as_u64().expect("it") as u32,
            scp_tol: j["solver"]["scp_tol"].as_f64().expect("tol"),
            ..SolverOptions::default()
        },
        discretization: match j["discretization"]["method"].as_str() {
            Some("affine_exact") => Discretization::Affine,
            _ => Discretization::Rk4 {
                substeps: j["discretization"]["substeps"].as_u64().expect("substeps") as u32,
            },
        },
        midpoints: c["midpoints"].as_bool().expect("midpoints"),
        backoff: c["backoff"].as_f64().expect("backoff"),
    }
}

#[test]
fn json_export_is_complete() {
    let model = paper_model(60.0);
    let ag = &model.agents[1];
    let nb = model.neighbour_starts(1);
    let rho: Vec<f64> = (0..=12).map(|k| 0.001 * k as f64).collect();
    let p = build(
        &model,
        1,
        ag.start,
        ag.start_cell,
        Dir::NE,
        0,
        &nb,
        Tightening::Lipschitz { rho, rho_c: 0.01 },
    )
    .expect("build");
    let j = instance_json(&p, "-2*x + a1 + a3 - sin(x - a1)^2");
    insta::assert_snapshot!(serde_json::to_string_pretty(&j).expect("json"));
    // Every number survives the round trip: the instance can be re-solved from the JSON.
    let q = from_json(&j);
    assert_eq!(q, p);
    let f = paper_coupling(1);
    assert_eq!(solve(&q, &f, None), solve(&p, &f, None));
}

#[test]
fn every_rocp_error_code_has_its_explanation() {
    for code in [
        "E0530", "E0531", "E0532", "E0540", "E0541", "E0542", "E0543", "E0544", "E0549",
    ] {
        let path = format!("{}/docs/errors/{code}.md", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(text.starts_with(&format!("# {code}: ")), "{path}");
    }
}

#[test]
fn diagnostics_quote_the_binding_numbers() {
    use mitlc::rocp::{explain_infeasible, Outcome};
    let mut out = String::new();
    // Lipschitz tightening that empties the corridor at the first sample (as on the paper's
    // example, where ρ(h) exceeds r_h).
    let model = paper_model(60.0);
    let ag = &model.agents[0];
    let nb = model.neighbour_starts(0);
    let rho: Vec<f64> = (0..=12).map(|k| 3.1 * k as f64).collect();
    let p = build(
        &model,
        0,
        ag.start,
        ag.start_cell,
        Dir::S,
        0,
        &nb,
        Tightening::Lipschitz { rho, rho_c: 0.0 },
    )
    .expect("build");
    let Outcome::Infeasible(inf) = solve(&p, &paper_coupling(0), None) else {
        panic!("feasible")
    };
    let d = explain_infeasible(&model, 0, &p, &inf);
    out.push_str(&serde_json::to_string_pretty(&d).expect("json"));
    out.push('\n');
    // Connectivity: the terminal ball of a2's S transition lies beyond a1's sensing radius.
    let ag = &model.agents[1];
    let nb = model.neighbour_starts(1);
    let p = build(
        &model,
        1,
        ag.start,
        ag.start_cell,
        Dir::S,
        0,
        &nb,
        Tightening::Nominal,
    )
    .expect("build");
    let Outcome::Infeasible(inf) = solve(&p, &paper_coupling(1), None) else {
        panic!("feasible")
    };
    let d = explain_infeasible(&model, 1, &p, &inf);
    out.push_str(&serde_json::to_string_pretty(&d).expect("json"));
    insta::assert_snapshot!(out);
}

#[test]
fn outcomes_and_closed_loops_serialize() {
    let model = paper_model(60.0);
    let ag = &model.agents[2];
    let nb = model.neighbour_starts(2);
    let p = build(
        &model,
        2,
        ag.start,
        ag.start_cell,
        Dir::N,
        0,
        &nb,
        Tightening::Nominal,
    )
    .expect("build");
    let f = paper_coupling(2);
    let o = solve(&p, &f, None);
    let v = serde_json::to_value(&o).expect("outcome");
    assert_eq!(v["outcome"], "feasible");
    let nb2 = nb.clone();
    let cl = mitlc::rocp::closed_loop(&p, &f, &move |_t| nb2.clone(), 10);
    let v = serde_json::to_value(&cl).expect("closed loop");
    assert_eq!(v["end"]["end"], "completed");
    let mut q = p.clone();
    q.rho = (0..=12).map(|k| k as f64).collect();
    let v = serde_json::to_value(solve(&q, &f, None)).expect("infeasible");
    assert_eq!(v["outcome"], "infeasible");
    assert_eq!(v["binding"]["kind"], "robust_tightening");
    assert_eq!(v["binding"]["constraint"]["kind"], "corridor");
}
