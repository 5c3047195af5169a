//! Shared helpers of the ROCP tests: a hand-built model of the paper's example and test
//! couplings (the spec's compiled expressions are another developer's work).
#![allow(dead_code)]

use mitlc::dynamics::Coupling;
use mitlc::geometry::{Grid, Hex};
use mitlc::model::*;
use mitlc::rational::{q, ratio};
use mitlc::rocp::discretize::{rk4_step, Lin};
use mitlc::rocp::socp::{active_links, Layout};
use mitlc::rocp::{build, Problem, Tightening};
use mitlc::span::Span;

pub fn setting<T>(v: T) -> Setting<T> {
    Setting {
        value: v,
        span: None,
    }
}

pub fn sp(a: usize, b: usize) -> Span {
    Span::new(a, b)
}

/// The paper's workspace and timing: W = [-10, 10]², R = 1, T = 3, h = `h_num/h_den`.
/// Agents at the given starts (cells), all with sensing 18 and `umax`.
pub fn model_with(starts: &[[f64; 2]], umax: f64, h: (i128, i128)) -> Model {
    let grid = Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
    let rh = grid.rh();
    let step = q(3);
    let sample = ratio(h.0, h.1).expect("h");
    let m = (3 * h.1 / h.0) as u32;
    let mut agents = Vec::new();
    for (i, s) in starts.iter().enumerate() {
        let base = 100 * (i + 1);
        let neighbours: Vec<usize> = (0..starts.len())
            .filter(|&j| j != i && ((starts[j][0] - s[0]).hypot(starts[j][1] - s[1])) <= 18.0)
            .collect();
        agents.push(Agent {
            name: format!("a{}", i + 1),
            name_span: sp(base, base + 2),
            start: *s,
            start_span: sp(base + 10, base + 20),
            start_cell: grid.hex_at(*s),
            sensing: 18.0,
            sensing_span: sp(base + 30, base + 32),
            umax,
            umax_span: sp(base + 40, base + 42),
            props: vec![],
            neighbours,
            dynamics: Dynamics {
                coupling: DynExpr {
                    kind: DynKind::Const(0.0),
                    ty: Ty::Vec2,
                    span: sp(base + 50, base + 60),
                },
                span: sp(base + 50, base + 60),
            },
            task: None,
            controller: Controller {
                q: setting([1.0, 1.0]),
                r: setting([1.0, 1.0]),
                p: setting([1.0, 1.0]),
                terminal: setting(rh / 4.0),
                // The back-off the ROCP tests were written with: 1e-3 · R.
                backoff: setting(1e-3 * rh * 2.0 / 3f64.sqrt()),
                robustness: setting(Robustness::Nominal),
                solver: SolverSettings {
                    tol_feas: setting(1e-8),
                    tol_gap: setting(1e-8),
                    max_iter: setting(200),
                    scp_max_iter: setting(30),
                    scp_tol: setting(1e-6),
                },
            },
        });
    }
    Model {
        workspace: Workspace {
            x: [-10.0, 10.0],
            y: [-10.0, 10.0],
            hex_side: 1.0,
            bounds_span: sp(0, 10),
            hex_side_span: sp(11, 20),
        },
        timing: Timing {
            step,
            sample,
            samples_per_step: m,
            step_span: sp(21, 25),
            sample_span: sp(26, 30),
        },
        grid,
        agents,
        limits: Limits {
            max_states: setting(1_000_000),
            max_seconds: setting(60.0),
            max_validation_retries: setting(10),
            max_formula_size: setting(200),
            max_tba_locations: setting(100_000),
            max_cells: setting(1_000_000),
            max_memory: setting(4 << 30),
        },
    }
}

/// The paper's three agents at (0,5), (−4,−2), (5,−6).
pub fn paper_starts() -> Vec<[f64; 2]> {
    let g = Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
    [Hex::new(0, 5), Hex::new(-4, -2), Hex::new(5, -6)]
        .iter()
        .map(|h| g.center(*h))
        .collect()
}

pub fn paper_model(umax: f64) -> Model {
    model_with(&paper_starts(), umax, (1, 4))
}

/// f ≡ 0.
pub struct Zero;
impl Coupling for Zero {
    fn eval(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn jacobian_x(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
}

/// f = A x + Σ_j b_j x_j + c.
pub struct Linear {
    pub a: [[f64; 2]; 2],
    pub b: Vec<f64>,
    pub c: [f64; 2],
}
impl Coupling for Linear {
    fn eval(&self, x: [f64; 2], n: &[[f64; 2]]) -> [f64; 2] {
        let mut v = [
            self.a[0][0] * x[0] + self.a[0][1] * x[1] + self.c[0],
            self.a[1][0] * x[0] + self.a[1][1] * x[1] + self.c[1],
        ];
        for (bj, xj) in self.b.iter().zip(n) {
            v[0] += bj * xj[0];
            v[1] += bj * xj[1];
        }
        v
    }
    fn jacobian_x(&self, _x: [f64; 2], _n: &[[f64; 2]]) -> [[f64; 2]; 2] {
        self.a
    }
}

/// The paper's coupling, componentwise: f = −2x + Σ_j x_j − sin²(x − x_{slot}) (no sine
/// term when `sin_slot` is `None`, as for agent 3).
pub struct Paper {
    pub sin_slot: Option<usize>,
}
impl Coupling for Paper {
    fn eval(&self, x: [f64; 2], n: &[[f64; 2]]) -> [f64; 2] {
        let mut v = [-2.0 * x[0], -2.0 * x[1]];
        for xj in n {
            v[0] += xj[0];
            v[1] += xj[1];
        }
        if let Some(s) = self.sin_slot.and_then(|s| n.get(s)) {
            v[0] -= (x[0] - s[0]).sin().powi(2);
            v[1] -= (x[1] - s[1]).sin().powi(2);
        }
        v
    }
    fn jacobian_x(&self, x: [f64; 2], n: &[[f64; 2]]) -> [[f64; 2]; 2] {
        let mut j = [[-2.0, 0.0], [0.0, -2.0]];
        if let Some(s) = self.sin_slot.and_then(|s| n.get(s)) {
            j[0][0] -= (2.0 * (x[0] - s[0])).sin();
            j[1][1] -= (2.0 * (x[1] - s[1])).sin();
        }
        j
    }
}

/// The paper's coupling of agent `i` (0-based): agents 1 and 2 have the sine term with each
/// other (slot 0 is the other one of the pair), agent 3 has none.
pub fn paper_coupling(i: usize) -> Paper {
    Paper {
        sin_slot: if i < 2 { Some(0) } else { None },
    }
}

/// The ROCP of agent `i` (0-based) from its start cell in direction `dir`, at sample 0,
/// nominal, neighbours at their starts; `None` if the target cell is outside the workspace.
pub fn start_problem(model: &Model, i: usize, dir: mitlc::geometry::Dir) -> Option<Problem> {
    let ag = &model.agents[i];
    if !model.grid.contains(ag.start_cell.step(dir)) {
        return None;
    }
    let nb = model.neighbour_starts(i);
    let p = build(
        model,
        i,
        ag.start,
        ag.start_cell,
        dir,
        0,
        &nb,
        Tightening::Nominal,
    );
    Some(p.expect("build"))
}

/// The linearization of the paper's dynamics along `(xs, us)` (RK4, 4 substeps).
pub fn linearize(p: &Problem, f: &Paper, xs: &[[f64; 2]], us: &[[f64; 2]]) -> Vec<Lin> {
    (0..us.len())
        .map(|k| Lin::of(&rk4_step(f, &p.nbr_pos, xs[k], us[k], p.h, 4), xs[k], us[k]))
        .collect()
}

/// The subproblem layout of `p` linearized as `lins` (its interior checks) with the links the
/// corridor does not imply.
pub fn layout_of(p: &Problem, lins: &[Lin]) -> Layout {
    let inner = lins.first().map_or(0, |l| l.inner.len());
    Layout::new(p.horizon, inner, active_links(p))
}

/// The straight line from x0 to x_des (states x_0..x_N) with every input `u`.
pub fn line(p: &Problem, u: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let n = p.horizon;
    let xs = (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            [
                p.x0[0] + s * (p.x_des[0] - p.x0[0]),
                p.x0[1] + s * (p.x_des[1] - p.x0[1]),
            ]
        })
        .collect();
    (xs, vec![u; n])
}

/// The ROCP of every agent in `agents` (0-based) from its start cell in every direction whose
/// target is inside the workspace ([`start_problem`]), with the agent and the direction.
pub fn start_problems(
    model: &Model,
    agents: std::ops::Range<usize>,
) -> Vec<(usize, mitlc::geometry::Dir, Problem)> {
    agents
        .flat_map(|i| {
            mitlc::geometry::Dir::ALL
                .into_iter()
                .filter_map(move |dir| start_problem(model, i, dir).map(|p| (i, dir, p)))
        })
        .collect()
}
