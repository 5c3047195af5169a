//! The plan as text: per agent a table (step, time, cell, labels, TBA state) with the cycle
//! marked, then the statistics.

use crate::model::Model;
use crate::rational::{self, Q};
use crate::search::{AgentRun, Plan};
use std::fmt::Write;

fn pad(s: &str, w: usize) -> String {
    let n = s.chars().count();
    if n >= w {
        s.to_string()
    } else {
        format!("{s}{}", " ".repeat(w - n))
    }
}

/// The plan as a human-readable text (ends with a newline).
pub fn text(model: &Model, plan: &Plan) -> String {
    let mut out = String::new();
    write_header(&mut out, model, plan);
    for run in &plan.agents {
        write_agent(&mut out, model, run, &plan.step);
    }
    write_stats(&mut out, plan);
    out
}

/// The first lines: the number of agents, T, and per component its prefix and cycle.
fn write_header(out: &mut String, model: &Model, plan: &Plan) {
    let t = &plan.step;
    let _ = writeln!(
        out,
        "plan for {} agent{}, T = {}",
        plan.agents.len(),
        if plan.agents.len() == 1 { "" } else { "s" },
        rational::display(t)
    );
    for c in &plan.components {
        let names: Vec<String> = c
            .agents
            .iter()
            .map(|&g| {
                model
                    .agents
                    .get(g)
                    .map(|a| a.name.clone())
                    .unwrap_or_default()
            })
            .collect();
        let _ = writeln!(
            out,
            "component {}: prefix {} step{}, cycle {} steps (period {})",
            names.join(", "),
            c.prefix,
            if c.prefix == 1 { "" } else { "s" },
            c.cycle,
            rational::display(&(Q::from_integer(c.cycle as i128) * *t))
        );
    }
}

/// One agent's task and its table (step, time, cell, labels, TBA state), the cycle marked.
fn write_agent(out: &mut String, model: &Model, run: &AgentRun, t: &Q) {
    let ag = model.agents.get(run.agent);
    let _ = writeln!(out);
    let task = ag
        .and_then(|a| a.task.as_ref())
        .map(|t| t.formula.to_string())
        .unwrap_or_else(|| "none".into());
    let _ = writeln!(out, "agent {}: task {}", run.name, task);
    let rows = agent_rows(run, t);
    let head = ["", "step", "time", "cell", "labels", "TBA state"];
    let mut w = [0usize; 6];
    for (k, h) in head.iter().enumerate() {
        w[k] = h.chars().count();
    }
    for r in &rows {
        for k in 0..6 {
            w[k] = w[k].max(r[k].chars().count());
        }
    }
    let _ = writeln!(out, "{}", table_line(&w, head));
    for r in &rows {
        let _ = writeln!(
            out,
            "{}",
            table_line(&w, [&r[0], &r[1], &r[2], &r[3], &r[4], &r[5]])
        );
    }
    let _ = writeln!(
        out,
        "  then back to step {} (-> marks the cycle start, | the cycle)",
        run.loop_start
    );
}

/// The cells of one agent's table, one row per step.
fn agent_rows(run: &AgentRun, t: &Q) -> Vec<[String; 6]> {
    (0..run.cells.len())
        .map(|mu| {
            let mark = if mu == run.loop_start {
                "->".to_string()
            } else if mu > run.loop_start {
                " |".to_string()
            } else {
                String::new()
            };
            let time = rational::display(&(Q::from_integer(mu as i128) * *t));
            let labels = if run.labels[mu].is_empty() {
                "-".to_string()
            } else {
                run.labels[mu].join(" ")
            };
            [
                mark,
                mu.to_string(),
                time,
                run.cells[mu].to_string(),
                labels,
                run.tba_states[mu].clone(),
            ]
        })
        .collect()
}

/// One line of a table with column widths `w`.
fn table_line(w: &[usize; 6], cols: [&str; 6]) -> String {
    let mut s = String::from("  ");
    for k in 0..6 {
        if k > 0 {
            s.push_str("  ");
        }
        if k == 1 || k == 2 {
            // right-align numbers
            let n = cols[k].chars().count();
            s.push_str(&" ".repeat(w[k] - n));
            s.push_str(cols[k]);
        } else if k == 5 {
            s.push_str(cols[k]);
        } else {
            s.push_str(&pad(cols[k], w[k]));
        }
    }
    s.trim_end().to_string()
}

/// The statistics of the search and of the abstraction.
fn write_stats(out: &mut String, plan: &Plan) {
    let s = &plan.stats;
    let a = &s.abstraction;
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "search: {} product states ({} joint, {} relaxed), prefix iterations: {}, cycle searches: {}",
        s.explored, s.joint_states, s.relaxed_states, s.iterations, s.cycle_tests
    );
    let _ = write!(
        out,
        "components: {} planned by decomposition ({} conflicts repaired), {} by the exact search",
        s.decomposed, s.repairs, s.exact
    );
    if s.subsumption > 0 {
        let _ = write!(out, ", {} by the subsumption search", s.subsumption);
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "abstraction: {} transitions decided ({} enabled, {} blocked, {} solver failures), {} cache hits, {} blocked by validation",
        a.decided, a.enabled, a.blocked, a.solver_failures, a.cache_hits, a.invalidated
    );
}
