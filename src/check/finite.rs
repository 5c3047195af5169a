//! The dynamics evaluated where the team starts: `f_i(x_i(0), x̄_i(0))` must be finite
//! (E0221). A coupling term that is NaN or infinite at the start (`x / (x - x)`) is a fault of
//! the dynamics, reported here with the operation's span, not later as a solver failure.

use crate::diag::Diagnostic;
use crate::dynamics::{all_finite, Compiled, Interval, Trouble};
use crate::model::Model;

pub(super) fn dynamics_at_start(model: &Model) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    for (i, a) in model.agents.iter().enumerate() {
        let f = Compiled::for_agent(a);
        let nbrs = model.neighbour_starts(i);
        let v = f.eval(a.start, &nbrs);
        if all_finite(v) {
            continue;
        }
        let pt = |p: [f64; 2]| [Interval::point(p[0]), Interval::point(p[1])];
        let inbrs: Vec<[Interval; 2]> = nbrs.iter().map(|&p| pt(p)).collect();
        let at = match f.trouble(pt(a.start), &inbrs) {
            Some(Trouble::Domain(s) | Trouble::Unbounded(s) | Trouble::Slope(s))
                if !s.is_empty() =>
            {
                s
            }
            _ => a.dynamics.span,
        };
        let show = |c: f64| format!("{c}");
        let d = Diagnostic::error(
            "E0221",
            format!("the dynamics of agent `{}` are not finite at its start", a.name),
        )
        .at(at, "not finite here")
        .with_label(a.start_span, "the start")
        .with_note(format!(
            "f(x, x̄) = ({}, {}) at x = ({}, {}) with the neighbours at their starts",
            show(v[0]),
            show(v[1]),
            a.start[0],
            a.start[1]
        ))
        .with_help("write dynamics that are finite on the workspace (no division by a quantity that is 0, no `log` of 0)");
        out.push(d);
    }
    out
}
