//! Items, blocks and settings: names, workspace, timing, controller, limits, agents.

use super::consts::CVal;
use super::{default, set, AgentFacts, Checker, LetState, RegionState};
use crate::ast::{AgentStmt, Block, BlockKind, Entry, Expr, ExprKind, Item, Value};
use crate::diag::Diagnostic;
use crate::geometry::Grid;
use crate::model::{Controller, Limits, Robustness, SolverSettings, Timing, Workspace};
use crate::rational;
use crate::span::Span;
use num_traits::ToPrimitive;
use std::collections::BTreeMap;

/// Names that a `let`, `region` or agent may not take.
const RESERVED: [&str; 4] = ["rh", "pi", "x", "u"];

/// Coordinates of the workspace, in hexagon sides, beyond which it is rejected (E0336).
const MAX_COORD_IN_SIDES: f64 = 1e7;

const WORKSPACE_KEYS: [&str; 2] = ["bounds", "hex_side"];
const TIMING_KEYS: [&str; 2] = ["step", "sample"];
const CONTROLLER_KEYS: [&str; 11] = [
    "Q",
    "backoff",
    "R",
    "P",
    "terminal",
    "robustness",
    "tol_feas",
    "tol_gap",
    "max_iter",
    "scp_max_iter",
    "scp_tol",
];
const LIMITS_KEYS: [&str; 7] = [
    "max_memory",
    "max_states",
    "max_seconds",
    "max_validation_retries",
    "max_formula_size",
    "max_tba_locations",
    "max_cells",
];
const AGENT_KEYS: [&str; 4] = ["start", "sensing", "umax", "dynamics"];

pub fn default_limits() -> Limits {
    Limits {
        max_states: default(1_000_000),
        max_seconds: default(60.0),
        max_validation_retries: default(10),
        max_formula_size: default(200),
        max_tba_locations: default(100_000),
        max_cells: default(1_000_000),
        max_memory: default(super::DEFAULT_MAX_MEMORY),
    }
}

fn builtin_controller(rh: f64) -> Controller {
    Controller {
        q: default([1.0, 1.0]),
        r: default([1.0, 1.0]),
        p: default([1.0, 1.0]),
        terminal: default(rh / 4.0),
        // 1e-2 · R (r_h = √3/2 · R).
        backoff: default(rh / 3f64.sqrt() * 2.0 * 1e-2),
        robustness: default(Robustness::Nominal),
        solver: SolverSettings {
            tol_feas: default(1e-8),
            tol_gap: default(1e-8),
            max_iter: default(200),
            scp_max_iter: default(100),
            scp_tol: default(1e-6),
        },
    }
}

impl<'a> Checker<'a> {
    // ---- names ---------------------------------------------------------------------------

    pub(super) fn collect(&mut self) {
        let file = self.file;
        for item in &file.items {
            match item {
                Item::Let(l) => {
                    let idx = self.let_items.len();
                    self.let_items.push(l);
                    self.let_state.push(LetState::Todo);
                    self.let_used.push(false);
                    let n = l.name.name.as_str();
                    if RESERVED.contains(&n) {
                        self.err(reserved(n, l.name.span));
                    } else if let Some(prev) = self.first_def(n) {
                        self.err(duplicate("E0102", n, l.name.span, prev));
                    } else {
                        self.let_index.insert(n.to_string(), idx);
                    }
                }
                Item::Region(r) => {
                    let idx = self.region_items.len();
                    self.region_items.push(r);
                    self.region_state.push(RegionState::Todo);
                    self.region_used.push(false);
                    let n = r.name.name.as_str();
                    if RESERVED.contains(&n) {
                        self.err(reserved(n, r.name.span));
                    } else if let Some(prev) = self.first_def(n) {
                        self.err(duplicate("E0102", n, r.name.span, prev));
                    } else {
                        self.region_index.insert(n.to_string(), idx);
                    }
                }
                Item::Block(b) => {
                    if let Some(prev) = self.blocks.get(&b.kind) {
                        let d = Diagnostic::error(
                            "E0106",
                            format!("more than one `{}` block", b.kind.name()),
                        )
                        .at(b.kw_span, "second block")
                        .with_label(prev.kw_span, "first block here")
                        .with_help("merge the two blocks into one");
                        self.err(d);
                    } else {
                        self.blocks.insert(b.kind, b);
                    }
                }
                Item::Agent(a) => {
                    let idx = self.agent_items.len();
                    self.agent_items.push(a);
                    self.facts.push(AgentFacts::default());
                    self.agent_dyn.push(None);
                    self.agent_task.push(None);
                    let n = a.name.name.as_str();
                    if RESERVED.contains(&n) {
                        self.err(reserved(n, a.name.span));
                    } else if let Some(&prev) = self.agent_index.get(n) {
                        let ps = self.agent_items[prev].name.span;
                        self.err(duplicate("E0103", n, a.name.span, ps));
                    } else {
                        self.agent_index.insert(n.to_string(), idx);
                    }
                }
            }
        }
        // Agent names are used in dynamics next to constants: they must not clash.
        let clashes: Vec<(String, Span, Span)> = self
            .agent_index
            .iter()
            .filter_map(|(n, &i)| {
                let other = self.first_def(n)?;
                Some((n.clone(), self.agent_items[i].name.span, other))
            })
            .collect();
        for (n, at, other) in clashes {
            self.err(
                Diagnostic::error(
                    "E0122",
                    format!("`{n}` names both an agent and a constant or region"),
                )
                .at(at, "agent")
                .with_label(other, "also defined here")
                .with_help("rename one of them"),
            );
        }
        if self.agent_items.is_empty() {
            self.err(
                Diagnostic::error("E0108", "the spec has no agent").with_help(
                    "add `agent NAME { start = (X, Y); sensing = R; umax = U; dynamics = u; }`",
                ),
            );
        }
    }

    /// The span of the first `let` or `region` of this name.
    fn first_def(&self, n: &str) -> Option<Span> {
        if let Some(&i) = self.let_index.get(n) {
            return self.let_items.get(i).map(|l| l.name.span);
        }
        if let Some(&i) = self.region_index.get(n) {
            return self.region_items.get(i).map(|r| r.name.span);
        }
        None
    }

    // ---- entries -------------------------------------------------------------------------

    /// The entries of a block by key (first occurrence), reporting unknown keys (E0104),
    /// duplicates (E0105) and missing required keys (E0109) when `report`.
    fn entries(
        &mut self,
        entries: &'a [Entry],
        allowed: &[&str],
        required: &[&str],
        what: &str,
        at: Span,
        report: bool,
    ) -> BTreeMap<&'a str, &'a Entry> {
        let mut map: BTreeMap<&'a str, &'a Entry> = BTreeMap::new();
        for e in entries {
            let k = e.key.name.as_str();
            if !allowed.contains(&k) {
                if report {
                    let mut d = Diagnostic::error("E0104", format!("unknown key `{k}` in {what}"))
                        .at(e.key.span, "unknown key")
                        .with_note(format!("the keys of {what} are {}", allowed.join(", ")));
                    if let Some(s) = crate::suggest::suggest(k, allowed.iter().copied()) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    }
                    self.err(d);
                }
                continue;
            }
            if let Some(prev) = map.get(k) {
                if report {
                    let d = Diagnostic::error("E0105", format!("`{k}` is given twice in {what}"))
                        .at(e.key.span, "second value")
                        .with_label(prev.key.span, "first value here")
                        .with_help("keep one of them");
                    self.err(d);
                }
                continue;
            }
            map.insert(k, e);
        }
        if report {
            let missing: Vec<&str> = required
                .iter()
                .copied()
                .filter(|k| !map.contains_key(k))
                .collect();
            for k in missing {
                self.err(
                    Diagnostic::error("E0109", format!("{what} has no `{k}`"))
                        .at(at, format!("`{k}` is required here"))
                        .with_help(format!("add `{k} = ...;`")),
                );
            }
        }
        map
    }

    fn entry_expr(&mut self, e: &'a Entry) -> Option<&'a Expr> {
        match &e.value {
            Value::Expr(x) => Some(x),
            Value::Box2(_, s) => {
                self.err(wrong_value(&e.key.name, *s, "a box", "a number"));
                None
            }
            Value::Word(w) => {
                self.err(wrong_value(
                    &e.key.name,
                    w.span,
                    &format!("`{}`", w.name),
                    "a number",
                ));
                None
            }
        }
    }

    fn entry_const(&mut self, e: &'a Entry) -> Option<CVal> {
        let x = self.entry_expr(e)?;
        self.eval_const(x)
    }

    /// A finite positive real, or `code`.
    fn pos_real(&mut self, e: &'a Entry, code: &'static str, what: &str) -> Option<f64> {
        let v = self.entry_const(e)?.to_f64();
        if v > 0.0 && v.is_finite() {
            Some(v)
        } else {
            let span = e.value.span();
            self.err(
                Diagnostic::error(code, format!("{what} must be positive"))
                    .at(span, format!("is {v}")),
            );
            None
        }
    }

    /// An exact integer in `min..=max`, or E0330.
    fn int_in(&mut self, e: &'a Entry, min: u64, max: u64) -> Option<u64> {
        let v = self.entry_const(e)?;
        let span = e.value.span();
        let n = match v {
            CVal::Exact(q) if q.is_integer() => q.to_integer().to_u64(),
            _ => None,
        };
        match n {
            Some(n) if (min..=max).contains(&n) => Some(n),
            _ => {
                self.err(
                    Diagnostic::error(
                        "E0330",
                        format!(
                            "`{}` must be a whole number from {min} to {max}",
                            e.key.name
                        ),
                    )
                    .at(span, format!("is {}", show(v))),
                );
                None
            }
        }
    }

    // ---- workspace -----------------------------------------------------------------------

    pub(super) fn workspace_hex_side(&mut self) {
        let Some(b) = self.blocks.get(&BlockKind::Workspace).copied() else {
            self.err(
                Diagnostic::error("E0107", "the spec has no `workspace` block")
                    .with_help("add `workspace { bounds = [-10, 10] x [-10, 10]; hex_side = 1; }`"),
            );
            return;
        };
        let m = self.entries(
            &b.entries,
            &WORKSPACE_KEYS,
            &WORKSPACE_KEYS,
            "the workspace",
            b.kw_span,
            true,
        );
        if let Some(e) = m.get("hex_side").copied() {
            self.hex_side_in_progress = true;
            let r = self.pos_real(e, "E0301", "the hex side `hex_side`");
            self.hex_side_in_progress = false;
            if let Some(r) = r {
                self.rh = Some(3f64.sqrt() / 2.0 * r);
                self.hex_side = Some((r, e.value.span()));
            }
        }
    }

    pub(super) fn workspace_rest(&mut self) {
        let Some(b) = self.blocks.get(&BlockKind::Workspace).copied() else {
            return;
        };
        let m = self.entries(
            &b.entries,
            &WORKSPACE_KEYS,
            &[],
            "the workspace",
            b.kw_span,
            false,
        );
        let Some(e) = m.get("bounds").copied() else {
            return;
        };
        let Value::Box2(es, bspan) = &e.value else {
            self.err(wrong_value(
                "bounds",
                e.value.span(),
                "a single value",
                "`[XMIN, XMAX] x [YMIN, YMAX]`",
            ));
            return;
        };
        let vals: Vec<Option<f64>> = es
            .iter()
            .map(|x| self.eval_const(x).map(CVal::to_f64))
            .collect();
        let [Some(x0), Some(x1), Some(y0), Some(y1)] = vals[..] else {
            return;
        };
        let mut ok = true;
        if x0 >= x1 {
            self.err(
                Diagnostic::error("E0313", "the workspace is empty: XMIN ≥ XMAX")
                    .at(es[0].span.join(es[1].span), format!("[{x0}, {x1}]"))
                    .with_help("give the bounds as `[XMIN, XMAX]` with XMIN < XMAX"),
            );
            ok = false;
        }
        if y0 >= y1 {
            self.err(
                Diagnostic::error("E0313", "the workspace is empty: YMIN ≥ YMAX")
                    .at(es[2].span.join(es[3].span), format!("[{y0}, {y1}]"))
                    .with_help("give the bounds as `[YMIN, YMAX]` with YMIN < YMAX"),
            );
            ok = false;
        }
        let Some((side, side_span)) = self.hex_side else {
            return;
        };
        if !ok {
            return;
        }
        let est = Grid::estimate_cells([x0, x1], [y0, y1], side);
        let limit = self.limits.max_cells.clone();
        if est > limit.value as f64 {
            let mut d = Diagnostic::error("E0315", "the workspace has too many cells")
                .at(*bspan, format!("about {est:.0} cells"))
                .with_label(side_span, "hex side")
                .with_note(format!("the limit `max_cells` is {}", limit.value))
                .with_help("use a larger `hex_side`, a smaller workspace, or raise `max_cells` in `limits`");
            if let Some(s) = limit.span {
                d = d.with_label(s, "limit set here");
            }
            self.err(d);
            return;
        }
        let bytes = (est * crate::model::GRID_BYTES_PER_CELL as f64).min(u64::MAX as f64) as u64;
        if !self.fits_memory(
            bytes,
            &format!("the grid of about {est:.0} cells"),
            *bspan,
            format!("about {est:.0} cells"),
        ) {
            return;
        }
        let far = [x0, x1, y0, y1].iter().fold(0f64, |a, v| a.max(v.abs()));
        if far / side > MAX_COORD_IN_SIDES {
            self.err(
                Diagnostic::error(
                    "E0336",
                    "the workspace lies too far from the origin for its hex side",
                )
                .at(*bspan, format!("coordinates up to {far}"))
                .with_label(side_span, format!("hex side {side}"))
                .with_note(format!(
                    "coordinates may be at most {MAX_COORD_IN_SIDES:e} hex sides from the origin"
                )),
            );
            return;
        }
        let grid = Grid::new([x0, x1], [y0, y1], side);
        if grid.len() as u64 > limit.value {
            // The estimate was just below the limit.
            self.err(
                Diagnostic::error("E0315", "the workspace has too many cells")
                    .at(*bspan, format!("{} cells", grid.len()))
                    .with_note(format!("the limit `max_cells` is {}", limit.value))
                    .with_help("use a larger `hex_side`, a smaller workspace, or raise `max_cells` in `limits`"),
            );
            return;
        }
        if grid.is_empty() {
            self.err(
                Diagnostic::error("E0314", "no cell centre lies in the workspace")
                    .at(*bspan, "no hexagon centre in this box")
                    .with_label(side_span, "hex side")
                    .with_note("cells are the hexagons whose centre lies in the workspace")
                    .with_help("make the workspace larger or the hex side smaller"),
            );
            return;
        }
        self.workspace = Some(Workspace {
            x: [x0, x1],
            y: [y0, y1],
            hex_side: side,
            bounds_span: e.span,
            hex_side_span: side_span,
        });
        self.grid = Some(grid);
    }

    // ---- limits --------------------------------------------------------------------------

    pub(super) fn limits_block(&mut self) {
        let Some(b) = self.blocks.get(&BlockKind::Limits).copied() else {
            return;
        };
        let m = self.entries(&b.entries, &LIMITS_KEYS, &[], "`limits`", b.kw_span, true);
        let u32max = u64::from(u32::MAX);
        for (k, e) in m {
            let s = e.span;
            match k {
                "max_states" => {
                    if let Some(v) = self.int_in(e, 1, u64::MAX) {
                        self.limits.max_states = set(v, s);
                    }
                }
                "max_seconds" => {
                    if let Some(v) = self.pos_real(e, "E0331", "`max_seconds`") {
                        self.limits.max_seconds = set(v, s);
                    }
                }
                "max_validation_retries" => {
                    if let Some(v) = self.int_in(e, 0, u32max) {
                        self.limits.max_validation_retries = set(v as u32, s);
                    }
                }
                "max_formula_size" => {
                    if let Some(v) = self.int_in(e, 1, u32max) {
                        self.limits.max_formula_size = set(v as u32, s);
                    }
                }
                "max_tba_locations" => {
                    if let Some(v) = self.int_in(e, 1, u32max) {
                        self.limits.max_tba_locations = set(v as u32, s);
                    }
                }
                "max_memory" => {
                    if let Some(v) = self.int_in(e, 1 << 20, u64::MAX) {
                        self.limits.max_memory = set(v, s);
                    }
                }
                _ => {
                    if let Some(v) = self.int_in(e, 1, u64::MAX) {
                        self.limits.max_cells = set(v, s);
                    }
                }
            }
        }
    }

    // ---- timing --------------------------------------------------------------------------

    pub(super) fn timing_block(&mut self) {
        let Some(b) = self.blocks.get(&BlockKind::Timing).copied() else {
            self.err(
                Diagnostic::error("E0107", "the spec has no `timing` block")
                    .with_help("add `timing { step = 3; sample = 0.25; }`"),
            );
            return;
        };
        let m = self.entries(
            &b.entries,
            &TIMING_KEYS,
            &TIMING_KEYS,
            "`timing`",
            b.kw_span,
            true,
        );
        let step = m
            .get("step")
            .copied()
            .and_then(|e| self.exact_pos(e, "E0302", "the step `T`"));
        let sample = m
            .get("sample")
            .copied()
            .and_then(|e| self.exact_pos(e, "E0303", "the sampling period `h`"));
        let (Some((t, ts)), Some((h, hs))) = (step, sample) else {
            return;
        };
        let ratio = rational::div(&t, &h);
        let m_int = ratio
            .filter(|r| r.is_integer())
            .and_then(|r| r.to_integer().to_u32());
        match m_int {
            Some(m) if m >= 1 => {
                if !self.check_samples(m, ts, hs) {
                    return;
                }
                self.timing = Some(Timing {
                    step: t,
                    sample: h,
                    samples_per_step: m,
                    step_span: ts,
                    sample_span: hs,
                });
            }
            _ => {
                let what = match ratio {
                    Some(r) => format!("T / h = {}", rational::display(&r)),
                    None => "T / h overflows".into(),
                };
                self.err(
                    Diagnostic::error(
                        "E0304",
                        "the step `T` is not a positive whole multiple of the sample `h`",
                    )
                    .at(ts, format!("T = {}", rational::display(&t)))
                    .with_label(hs, format!("h = {}", rational::display(&h)))
                    .with_note(format!(
                        "{what}; it must be a whole number from 1 to {}",
                        u32::MAX
                    ))
                    .with_help("choose h so that T = m·h for a whole m, e.g. h = T / 10"),
                );
            }
        }
    }

    /// An exact positive rational with its span.
    fn exact_pos(
        &mut self,
        e: &'a Entry,
        code: &'static str,
        what: &str,
    ) -> Option<(rational::Q, Span)> {
        let v = self.entry_const(e)?;
        let span = e.value.span();
        let q = self.need_exact(v, span, what)?;
        if q > rational::q(0) {
            Some((q, span))
        } else {
            self.err(
                Diagnostic::error(code, format!("{what} must be positive"))
                    .at(span, format!("is {}", rational::display(&q))),
            );
            None
        }
    }

    // ---- controller ----------------------------------------------------------------------

    pub(super) fn controller_defaults(&mut self) {
        let base = builtin_controller(self.rh.unwrap_or(f64::NAN));
        let c = match self.blocks.get(&BlockKind::Controller).copied() {
            Some(b) => self.controller(b, base),
            None => base,
        };
        self.defaults = Some(c);
    }

    fn controller(&mut self, b: &'a Block, mut c: Controller) -> Controller {
        let m = self.entries(
            &b.entries,
            &CONTROLLER_KEYS,
            &[],
            "`controller`",
            b.kw_span,
            true,
        );
        for (k, e) in m {
            let s = e.span;
            match k {
                "Q" | "R" | "P" => self.controller_weight(k, e, &mut c),
                "terminal" => self.controller_terminal(e, &mut c),
                "backoff" => {
                    if let Some(v) = self.entry_const(e).map(CVal::to_f64) {
                        if v >= 0.0 && v.is_finite() {
                            c.backoff = set(v, s);
                        } else {
                            self.err(
                                Diagnostic::error("E0337", "the back-off `backoff` must be zero or positive")
                                    .at(e.value.span(), format!("is {v}"))
                                    .with_help("`backoff = 0.01` is a small safety margin; `0` imposes the constraints exactly"),
                            );
                        }
                    }
                }
                "robustness" => match &e.value {
                    Value::Word(w) if w.name == "nominal" => {
                        c.robustness = set(Robustness::Nominal, s)
                    }
                    Value::Word(_) => c.robustness = set(Robustness::Lipschitz, s),
                    other => {
                        self.err(
                            Diagnostic::error("E0215", "`robustness` must be `nominal` or `lipschitz`")
                                .at(other.span(), "not a robustness mode")
                                .with_note("`nominal`: closed-loop validation; `lipschitz`: the paper's bound (Lemma 2)"),
                        );
                    }
                },
                "tol_feas" | "tol_gap" | "scp_tol" => {
                    if let Some(v) = self.pos_real(e, "E0331", &format!("`{k}`")) {
                        match k {
                            "tol_feas" => c.solver.tol_feas = set(v, s),
                            "tol_gap" => c.solver.tol_gap = set(v, s),
                            _ => c.solver.scp_tol = set(v, s),
                        }
                    }
                }
                _ => {
                    if let Some(v) = self.int_in(e, 1, u64::from(u32::MAX)) {
                        if k == "max_iter" {
                            c.solver.max_iter = set(v as u32, s);
                        } else {
                            c.solver.scp_max_iter = set(v as u32, s);
                        }
                    }
                }
            }
        }
        self.check_backoff(&c);
        c
    }

    /// `Q`, `R` or `P` of the `controller` block (E0310–E0312).
    fn controller_weight(&mut self, k: &str, e: &'a Entry, c: &mut Controller) {
        let s = e.span;
        if let Some(v) = self.weight(e) {
            let (code, ok, what) = match k {
                "Q" => (
                    "E0310",
                    v[0] >= 0.0 && v[1] >= 0.0,
                    "positive semidefinite (Q ⪰ 0): its entries must be ≥ 0",
                ),
                "R" => (
                    "E0311",
                    v[0] > 0.0 && v[1] > 0.0,
                    "positive definite (R ≻ 0): its entries must be > 0",
                ),
                _ => (
                    "E0312",
                    v[0] > 0.0 && v[1] > 0.0,
                    "positive definite (P ≻ 0): its entries must be > 0",
                ),
            };
            if ok {
                match k {
                    "Q" => c.q = set(v, s),
                    "R" => c.r = set(v, s),
                    _ => c.p = set(v, s),
                }
            } else {
                self.err(
                    Diagnostic::error(code, format!("`{k}` must be {what}"))
                        .at(e.value.span(), format!("diag({}, {})", v[0], v[1])),
                );
            }
        }
    }

    /// `terminal` of the `controller` block (E0308, E0309).
    fn controller_terminal(&mut self, e: &'a Entry, c: &mut Controller) {
        let s = e.span;
        if let Some(v) = self.pos_real(e, "E0308", "the terminal radius `terminal`") {
            match self.rh {
                Some(rh) if v < rh => c.terminal = set(v, s),
                Some(rh) => {
                    let mut d = Diagnostic::error(
                        "E0309",
                        "the terminal radius must be smaller than the inscribed radius r_h",
                    )
                    .at(e.value.span(), format!("ε = {v}"))
                    .with_note(format!("r_h = √3/2 · hex_side = {rh}"))
                    .with_help("the terminal ball must lie inside the target cell; try `rh / 4`");
                    if let Some((_, hs)) = self.hex_side {
                        d = d.with_label(hs, "hex side");
                    }
                    self.err(d);
                }
                None => {}
            }
        }
    }

    /// The back-off must leave a terminal set (E0338).
    fn check_backoff(&mut self, c: &Controller) {
        if c.backoff.value >= c.terminal.value
            && (c.backoff.span.is_some() || c.terminal.span.is_some())
        {
            let mut d = Diagnostic::error(
                "E0338",
                "the back-off leaves no terminal set: it must be smaller than the terminal radius",
            )
            .with_note(format!(
                "the ROCP's terminal ball has radius ε − backoff = {} − {} ≤ 0",
                c.terminal.value, c.backoff.value
            ))
            .with_help("lower `backoff` or raise `terminal`");
            if let Some(bs) = c.backoff.span {
                d = d.at(bs, format!("backoff = {}", c.backoff.value));
                if let Some(ts) = c.terminal.span {
                    d = d.with_label(ts, format!("terminal = {}", c.terminal.value));
                }
            } else if let Some(ts) = c.terminal.span {
                d = d.at(
                    ts,
                    format!(
                        "terminal = {} ≤ backoff = {}",
                        c.terminal.value, c.backoff.value
                    ),
                );
            }
            self.err(d);
        }
    }

    /// `diag(A, B)`.
    fn weight(&mut self, e: &'a Entry) -> Option<[f64; 2]> {
        let x = self.entry_expr(e)?;
        match &x.kind {
            ExprKind::Call(f, args) if f.name == "diag" && args.len() == 2 => {
                let a = self.eval_const(&args[0]).map(CVal::to_f64);
                let b = self.eval_const(&args[1]).map(CVal::to_f64);
                Some([a?, b?])
            }
            _ => {
                self.err(
                    Diagnostic::error(
                        "E0216",
                        format!("`{}` must be written `diag(A, B)`", e.key.name),
                    )
                    .at(x.span, "not a diagonal matrix")
                    .with_note("weights are 2×2 diagonal matrices"),
                );
                None
            }
        }
    }

    // ---- agents --------------------------------------------------------------------------

    pub(super) fn agents_first_pass(&mut self) {
        for i in 0..self.agent_items.len() {
            self.agent_first(i);
        }
    }

    fn agent_first(&mut self, i: usize) {
        let a = self.agent_items[i];
        let what = format!("agent `{}`", a.name.name);
        let mut plain: Vec<&'a Entry> = Vec::new();
        let mut ctrl: Option<&'a Block> = None;
        let mut task: Option<(&'a crate::ast::Formula, Span)> = None;
        let mut labels: BTreeMap<String, Span> = BTreeMap::new();
        let mut props = Vec::new();
        for st in &a.stmts {
            match st {
                AgentStmt::Entry(e) => plain.push(e),
                AgentStmt::Controller(b) => {
                    if let Some(prev) = ctrl {
                        self.err(
                            Diagnostic::error(
                                "E0106",
                                format!("more than one `controller` block in {what}"),
                            )
                            .at(b.kw_span, "second block")
                            .with_label(prev.kw_span, "first block here")
                            .with_help("merge the two blocks into one"),
                        );
                    } else {
                        ctrl = Some(b);
                    }
                }
                AgentStmt::Task { formula, span } => {
                    if let Some((_, prev)) = task {
                        self.err(
                            Diagnostic::error("E0116", format!("{what} has more than one task"))
                                .at(*span, "second task")
                                .with_label(prev, "first task here")
                                .with_help("join the tasks with `&&` into one formula"),
                        );
                    } else {
                        task = Some((formula, *span));
                    }
                }
                AgentStmt::Label { name, region, span } => {
                    if let Some(prev) = labels.get(&name.name) {
                        self.err(
                            Diagnostic::error(
                                "E0115",
                                format!("proposition `{}` is labelled twice in {what}", name.name),
                            )
                            .at(name.span, "second label")
                            .with_label(*prev, "first label here")
                            .with_help("use one label with a union `A | B`"),
                        );
                        let _ = self.shape(region);
                        continue;
                    }
                    labels.insert(name.name.clone(), name.span);
                    let shape = self.shape(region);
                    if let (Some(shape), Some(_)) = (shape, self.grid.as_ref()) {
                        let cells = self.cells_of(&shape);
                        if cells.is_empty() {
                            self.err(
                                Diagnostic::error(
                                    "E0318",
                                    format!("the region of `{}` has no cell in the workspace", name.name),
                                )
                                .at(region.span, "no cell centre lies in this region")
                                .with_note("a shape labels the cells whose centre lies in it; `cells` must be cells of the workspace"),
                            );
                        } else {
                            props.push(crate::model::Proposition {
                                name: name.name.clone(),
                                span: *span,
                                cells,
                            });
                        }
                    }
                }
            }
        }
        let m = self.entries_owned(&plain, &what, a.name.span);
        self.facts[i].props = props;
        self.facts[i].has_task = task.is_some();
        self.agent_task[i] = task;
        if let Some(e) = m.get("start").copied() {
            self.start(i, e);
        }
        if let Some(e) = m.get("sensing").copied() {
            let v = self.pos_real(e, "E0307", "the sensing radius `sensing`");
            self.facts[i].sensing = v;
            self.facts[i].sensing_span = e.span;
        }
        if let Some(e) = m.get("umax").copied() {
            let v = self.pos_real(e, "E0306", "the input bound `umax`");
            self.facts[i].umax = v;
            self.facts[i].umax_span = e.span;
        }
        if let Some(e) = m.get("dynamics").copied() {
            match &e.value {
                Value::Expr(x) => self.agent_dyn[i] = Some((x, e.span)),
                other => {
                    let d = wrong_value(
                        "dynamics",
                        other.span(),
                        "not an expression",
                        "an expression `f + u`",
                    );
                    self.err(d);
                }
            }
        }
        let base = self
            .defaults
            .clone()
            .unwrap_or_else(|| builtin_controller(self.rh.unwrap_or(f64::NAN)));
        let c = match ctrl {
            Some(b) => self.controller(b, base),
            None => base,
        };
        self.facts[i].controller = Some(c);
    }

    fn entries_owned(
        &mut self,
        plain: &[&'a Entry],
        what: &str,
        at: Span,
    ) -> BTreeMap<&'a str, &'a Entry> {
        let mut map: BTreeMap<&'a str, &'a Entry> = BTreeMap::new();
        for e in plain.iter().copied() {
            let k = e.key.name.as_str();
            if !AGENT_KEYS.contains(&k) {
                let mut d = Diagnostic::error("E0104", format!("unknown key `{k}` in {what}"))
                    .at(e.key.span, "unknown key")
                    .with_note("an agent has `start`, `sensing`, `umax`, `dynamics`, `label`, `task` and `controller`");
                let all = AGENT_KEYS
                    .iter()
                    .copied()
                    .chain(["label", "task", "controller"]);
                if let Some(s) = crate::suggest::suggest(k, all) {
                    d = d.with_help(format!("did you mean `{s}`?"));
                }
                self.err(d);
                continue;
            }
            if let Some(prev) = map.get(k) {
                let d = Diagnostic::error("E0105", format!("`{k}` is given twice in {what}"))
                    .at(e.key.span, "second value")
                    .with_label(prev.key.span, "first value here")
                    .with_help("keep one of them");
                self.err(d);
                continue;
            }
            map.insert(k, e);
        }
        for k in AGENT_KEYS {
            if !map.contains_key(k) {
                self.err(
                    Diagnostic::error("E0109", format!("{what} has no `{k}`"))
                        .at(at, format!("`{k}` is required"))
                        .with_help(format!("add `{k} = ...;`")),
                );
            }
        }
        map
    }

    fn start(&mut self, i: usize, e: &'a Entry) {
        self.facts[i].start_span = e.span;
        let Some(x) = self.entry_expr(e) else { return };
        let ExprKind::Tuple(parts) = &x.kind else {
            self.err(
                Diagnostic::error("E0219", "`start` must be a point `(X, Y)`")
                    .at(x.span, "not a point"),
            );
            return;
        };
        if parts.len() != 2 {
            self.err(
                Diagnostic::error("E0219", "`start` must be a point `(X, Y)`")
                    .at(x.span, format!("{} coordinates", parts.len())),
            );
            return;
        }
        let px = self.eval_const(&parts[0]).map(CVal::to_f64);
        let py = self.eval_const(&parts[1]).map(CVal::to_f64);
        let (Some(px), Some(py)) = (px, py) else {
            return;
        };
        let p = [px, py];
        let Some(grid) = self.grid.as_ref() else {
            self.facts[i].start = Some(p);
            return;
        };
        match grid.cell_of(p) {
            Some(h) => {
                self.facts[i].start = Some(p);
                self.facts[i].start_cell = Some(h);
            }
            None => {
                let ((wx, wy), _) = (grid.bounds(), ());
                let inside = px >= wx[0] && px <= wx[1] && py >= wy[0] && py <= wy[1];
                let mut d = if inside {
                    Diagnostic::error("E0317", "the start lies in no cell of the workspace")
                        .at(x.span, format!("({px}, {py})"))
                        .with_note(format!(
                            "it lies in hexagon {}, whose centre is outside the workspace",
                            grid.hex_at(p)
                        ))
                        .with_help("move the start into a cell whose centre lies in the workspace")
                } else {
                    Diagnostic::error("E0316", "the start lies outside the workspace")
                        .at(x.span, format!("({px}, {py})"))
                        .with_note(format!(
                            "the workspace is [{}, {}] x [{}, {}]",
                            wx[0], wx[1], wy[0], wy[1]
                        ))
                };
                if let Some(ws) = &self.workspace {
                    d = d.with_label(ws.bounds_span, "workspace bounds");
                }
                self.err(d);
                // Keep the position for the neighbour computation.
                self.facts[i].start = Some(p);
                self.facts[i].start_outside = true;
            }
        }
    }

    /// Which agents declare each proposition name (the first label of each, in agent order).
    /// The same local name in two agents is allowed: each agent's propositions are its own, and
    /// outputs qualify them `agent.name` (docs/semantics.md §4). The table only serves the hints
    /// of E0113 and E0114.
    pub(super) fn props_across_agents(&mut self) {
        let mut owners: BTreeMap<String, Vec<(usize, Span)>> = BTreeMap::new();
        for (i, a) in self.agent_items.iter().enumerate() {
            for st in &a.stmts {
                if let AgentStmt::Label { name, .. } = st {
                    let list = owners.entry(name.name.clone()).or_default();
                    if list.last().map(|&(j, _)| j) != Some(i) {
                        list.push((i, name.span));
                    }
                }
            }
        }
        self.prop_owners = owners;
    }

    pub(super) fn agents_second_pass(&mut self) {
        for i in 0..self.agent_items.len() {
            if let Some((x, span)) = self.agent_dyn[i] {
                if let Some(f) = self.dynamics(i, x) {
                    self.facts[i].dynamics = Some(crate::model::Dynamics {
                        coupling: f,
                        span: {
                            let _ = span;
                            x.span
                        },
                    });
                }
            }
            if let Some((f, span)) = self.agent_task[i] {
                if let Some(formula) = self.formula(f, &super::formula::Props::Agent(i)) {
                    let size = formula.size();
                    let limit = self.limits.max_formula_size.clone();
                    if size > limit.value as usize {
                        let mut d = Diagnostic::error("E0335", "the task formula is too large")
                            .at(f.span, format!("{size} operators and atoms"))
                            .with_note(format!("the limit `max_formula_size` is {}", limit.value))
                            .with_help("simplify the task or raise `max_formula_size` in `limits`");
                        if let Some(s) = limit.span {
                            d = d.with_label(s, "limit set here");
                        }
                        self.err(d);
                    } else {
                        self.facts[i].task = Some(crate::model::Task { formula, span });
                    }
                }
            }
        }
    }

    pub(super) fn warnings(&mut self) {
        let mut ws = Vec::new();
        let mut by_cell: BTreeMap<crate::geometry::Hex, usize> = BTreeMap::new();
        for (i, a) in self.agent_items.iter().enumerate() {
            let f = &self.facts[i];
            match (&f.task, self.agent_task[i]) {
                (Some(t), _) => {
                    let used: Vec<&str> = t.formula.props().into_iter().map(|(p, _)| p).collect();
                    for p in &f.props {
                        if !used.contains(&p.name.as_str()) {
                            let span = label_name_span(a, &p.name).unwrap_or(p.span);
                            ws.push(
                                Diagnostic::warning(
                                    "W0001",
                                    format!(
                                        "proposition `{}` is not used by the task of `{}`",
                                        p.name, a.name.name
                                    ),
                                )
                                .at(span, "never used")
                                .with_label(t.span, "the task"),
                            );
                        }
                    }
                }
                (None, None) => ws.push(
                    Diagnostic::warning("W0002", format!("agent `{}` has no task", a.name.name))
                        .at(a.name.span, "no `task`")
                        .with_note("it will be planned to move forever with no goal")
                        .with_help("add `task = FORMULA;`"),
                ),
                (None, Some(_)) => {}
            }
            if let Some(h) = f.start_cell {
                if let Some(&j) = by_cell.get(&h) {
                    ws.push(
                        Diagnostic::warning(
                            "W0003",
                            format!(
                                "agents `{}` and `{}` start in the same cell {h}",
                                self.agent_items[j].name.name, a.name.name
                            ),
                        )
                        .at(f.start_span, "starts here")
                        .with_label(self.facts[j].start_span, "and the other starts here")
                        .with_note("nothing keeps them apart: mitlc does not model collisions"),
                    );
                }
                // Each agent is paired with the previous one in its cell: the two labels
                // stay close in the text, so rendering many of these stays linear.
                by_cell.insert(h, i);
            }
        }
        // Unused definitions are only worth a warning when everything was evaluated.
        let clean = !crate::diag::has_errors(&self.diags);
        for (i, l) in self.let_items.iter().enumerate() {
            if clean && !self.let_used[i] && self.let_index.get(&l.name.name) == Some(&i) {
                ws.push(
                    Diagnostic::warning(
                        "W0004",
                        format!("constant `{}` is never used", l.name.name),
                    )
                    .at(l.name.span, "unused"),
                );
            }
        }
        for (i, r) in self.region_items.iter().enumerate() {
            if clean && !self.region_used[i] && self.region_index.get(&r.name.name) == Some(&i) {
                ws.push(
                    Diagnostic::warning("W0005", format!("region `{}` is never used", r.name.name))
                        .at(r.name.span, "unused")
                        .with_help("use it in a `label`, or remove it"),
                );
            }
        }
        for w in ws {
            self.err(w);
        }
    }
}

fn label_name_span(a: &crate::ast::AgentItem, name: &str) -> Option<Span> {
    a.stmts.iter().find_map(|s| match s {
        AgentStmt::Label { name: n, .. } if n.name == name => Some(n.span),
        _ => None,
    })
}

fn reserved(n: &str, span: Span) -> Diagnostic {
    let what = match n {
        "rh" => "the inscribed radius of a cell",
        "pi" => "π",
        "x" => "the agent's position in dynamics",
        _ => "the agent's input in dynamics",
    };
    Diagnostic::error(
        "E0120",
        format!("`{n}` is predefined and cannot be redefined"),
    )
    .at(span, format!("`{n}` is {what}"))
    .with_help("choose another name")
}

fn duplicate(code: &'static str, n: &str, at: Span, prev: Span) -> Diagnostic {
    Diagnostic::error(code, format!("`{n}` is defined twice"))
        .at(at, "second definition")
        .with_label(prev, "first definition here")
        .with_help("rename one of them")
}

fn wrong_value(key: &str, span: Span, found: &str, want: &str) -> Diagnostic {
    Diagnostic::error("E0217", format!("`{key}` takes {want}")).at(span, format!("found {found}"))
}

fn show(v: CVal) -> String {
    match v {
        CVal::Exact(q) => rational::display(&q),
        CVal::Real(x, _) => format!("{x}"),
    }
}
