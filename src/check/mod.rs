//! Checking: AST to the typed model (`crate::model::Model`), or diagnostics.
//!
//! Every semantic error of a file is reported in one run. Syntax errors stop the check after
//! parsing (the parser itself reports one error per broken item), so that a missing `;` does
//! not cascade into "unknown name" errors.

mod consts;
mod dynamics;
mod finite;
mod formula;
mod items;
mod limits;
mod neighbours;
mod regions;
pub mod summary;
pub mod tasks;

pub use tasks::{check_tasks, check_tasks_within};

use crate::ast::{self, File};
use crate::diag::{self, Diagnostic};
use crate::geometry::{Grid, Shape};
use crate::mitl::formula::Formula;
use crate::model::{Controller, Limits, Model, Setting, Timing, Workspace};
use crate::span::Span;
use consts::CVal;
use std::collections::BTreeMap;

pub use summary::Summary;

/// The result of checking a source text: the model when there is no error, and every
/// diagnostic (errors and warnings) in source order.
#[derive(Debug)]
pub struct CheckOutput {
    pub model: Option<Model>,
    pub diagnostics: Vec<Diagnostic>,
}

/// Stack size of the thread the checker runs on: deep (but bounded, see E0008) nesting must
/// not overflow the caller's stack.
const STACK: usize = 256 * 1024 * 1024;

pub(crate) fn with_stack<T: Send>(f: impl Fn() -> T + Sync) -> T {
    let joined = std::thread::scope(|s| {
        std::thread::Builder::new()
            .stack_size(STACK)
            .spawn_scoped(s, &f)
            .ok()
            .map(|h| h.join())
    });
    match joined {
        Some(Ok(v)) => v,
        Some(Err(p)) => std::panic::resume_unwind(p),
        // No thread available: run here, on the caller's stack.
        None => f(),
    }
}

/// Limits given outside the spec (by the command line). Each replaces the spec's value, and
/// the diagnostics that cite it name the flag (`flag_*`) instead of a spec line.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub max_states: Option<(u64, &'static str)>,
    pub max_seconds: Option<(f64, &'static str)>,
    pub max_validation_retries: Option<(u32, &'static str)>,
    pub max_memory: Option<(u64, &'static str)>,
    /// The value of `max_memory` when neither the spec nor a flag sets it (the binary passes
    /// a fraction of the machine's physical memory; the library's default is
    /// [`DEFAULT_MAX_MEMORY`]).
    pub default_max_memory: Option<u64>,
}

/// `max_memory` when nothing sets it and the caller gives no default: 4 GiB.
pub const DEFAULT_MAX_MEMORY: u64 = 4 << 30;

/// Parses and checks a `.mitlsys` source text.
pub fn check(src: &str) -> CheckOutput {
    check_with(src, &Overrides::default())
}

/// [`check`] with limits given outside the spec.
pub fn check_with(src: &str, overrides: &Overrides) -> CheckOutput {
    with_stack(|| check_here(src, overrides))
}

fn check_here(src: &str, overrides: &Overrides) -> CheckOutput {
    let (file, diags) = crate::syntax::parse(src);
    check_parsed_here(&file, diags, overrides)
}

/// Parses and checks `src` like [`check`], and also returns the syntax tree (the language
/// server indexes names in it; one parse serves both).
pub fn parse_and_check(src: &str) -> (File, CheckOutput) {
    let (file, _, out) = parse_and_check_with(src, crate::syntax::parse);
    (file, out)
}

/// [`parse_and_check`] with the parser given (the language server's re-parse of an edit,
/// [`crate::syntax::incremental`], must give what [`crate::syntax::parse`] gives). Also says
/// whether the parse had no diagnostics.
pub fn parse_and_check_with(
    src: &str,
    parse: impl Fn(&str) -> (File, Vec<Diagnostic>) + Sync,
) -> (File, bool, CheckOutput) {
    with_stack(|| {
        let (file, diags) = parse(src);
        let clean = diags.is_empty();
        let out = check_parsed_here(&file, diags, &Overrides::default());
        (file, clean, out)
    })
}

/// Checks a parsed file; `diags` are the syntax errors of its parse.
fn check_parsed_here(
    file: &File,
    mut diags: Vec<Diagnostic>,
    overrides: &Overrides,
) -> CheckOutput {
    if diag::has_errors(&diags) {
        diag::sort(&mut diags);
        return CheckOutput {
            model: None,
            diagnostics: diags,
        };
    }
    let mut cx = Checker::new(file, false);
    cx.overrides = overrides.clone();
    let model = cx.run();
    diags.extend(cx.diags);
    if let Some(m) = &model {
        if !diag::has_errors(&diags) {
            diags.extend(finite::dynamics_at_start(m));
        }
    }
    diag::sort(&mut diags);
    let model = if diag::has_errors(&diags) {
        None
    } else {
        match model {
            Some(m) => Some(m),
            None => {
                diags.push(
                    Diagnostic::error("E0001", "internal error: no model and no error")
                        .with_note("this is a bug in mitlc; please report it with the input"),
                );
                None
            }
        }
    };
    CheckOutput {
        model,
        diagnostics: diags,
    }
}

/// Parses a standalone MITL formula (as given to `mitlc tba --formula`) and checks it.
/// Propositions are any identifiers; interval bounds are constant expressions (numbers, `pi`
/// and arithmetic).
pub fn parse_formula(src: &str) -> Result<Formula, Vec<Diagnostic>> {
    with_stack(|| {
        let f = crate::syntax::parse_formula_ast(src)?;
        lower_standalone_here(&f)
    })
}

/// Resolves and checks a standalone formula (from [`crate::syntax::parse_formula_ast`]).
pub fn lower_standalone_formula(f: &ast::Formula) -> Result<Formula, Vec<Diagnostic>> {
    with_stack(|| lower_standalone_here(f))
}

pub(crate) fn lower_standalone_here(f: &ast::Formula) -> Result<Formula, Vec<Diagnostic>> {
    let file = File::default();
    let mut cx = Checker::new(&file, true);
    let out = cx.formula(f, &formula::Props::Any);
    if diag::has_errors(&cx.diags) {
        let mut d = cx.diags;
        diag::sort(&mut d);
        return Err(d);
    }
    match out {
        Some(f) => Ok(f),
        None => Err(vec![Diagnostic::error(
            "E0001",
            "internal error: formula rejected without a diagnostic",
        )
        .at(f.span, "here")]),
    }
}

/// Deepest chain of `let` or `region` definitions that refer to each other (E0125).
pub(crate) const MAX_DEF_DEPTH: usize = 256;

pub(crate) fn too_deep(def: Span, use_span: Span) -> Diagnostic {
    Diagnostic::error(
        "E0125",
        format!("definitions refer to each other more than {MAX_DEF_DEPTH} deep"),
    )
    .at(use_span, "used here")
    .with_label(def, "this definition is too deep in the chain")
    .with_help("shorten the chain of `let` or `region` definitions")
}

#[derive(Clone, Debug)]
pub(crate) enum LetState {
    Todo,
    InProgress,
    Done(CVal),
    Failed,
}

#[derive(Clone, Debug)]
pub(crate) enum RegionState {
    Todo,
    InProgress,
    Done(Shape),
    Failed,
}

/// An agent's facts gathered in the first pass.
#[derive(Clone, Debug, Default)]
pub(crate) struct AgentFacts {
    pub start: Option<[f64; 2]>,
    pub start_span: Span,
    pub start_cell: Option<crate::geometry::Hex>,
    /// The start lies outside the workspace or in no cell (E0316, E0317): errors that follow
    /// from it (E0118) are not reported.
    pub start_outside: bool,
    pub sensing: Option<f64>,
    pub sensing_span: Span,
    pub umax: Option<f64>,
    pub umax_span: Span,
    pub props: Vec<crate::model::Proposition>,
    pub neighbours: Vec<usize>,
    pub dynamics: Option<crate::model::Dynamics>,
    pub task: Option<crate::model::Task>,
    pub controller: Option<Controller>,
    pub has_task: bool,
}

pub(crate) struct Checker<'a> {
    pub diags: Vec<Diagnostic>,
    pub standalone: bool,
    pub let_items: Vec<&'a ast::LetItem>,
    pub let_index: BTreeMap<String, usize>,
    pub let_state: Vec<LetState>,
    pub let_used: Vec<bool>,
    pub region_items: Vec<&'a ast::RegionItem>,
    pub region_index: BTreeMap<String, usize>,
    pub region_state: Vec<RegionState>,
    pub region_used: Vec<bool>,
    pub agent_items: Vec<&'a ast::AgentItem>,
    pub agent_index: BTreeMap<String, usize>,
    pub blocks: BTreeMap<ast::BlockKind, &'a ast::Block>,
    pub hex_side_in_progress: bool,
    pub rh: Option<f64>,
    pub grid: Option<Grid>,
    pub workspace: Option<Workspace>,
    pub timing: Option<Timing>,
    pub limits: Limits,
    pub defaults: Option<Controller>,
    pub facts: Vec<AgentFacts>,
    pub agent_dyn: Vec<Option<(&'a ast::Expr, Span)>>,
    pub agent_task: Vec<Option<(&'a ast::Formula, Span)>>,
    pub hex_side: Option<(f64, Span)>,
    /// Proposition name → the agents that label it, with the first label's span.
    pub prop_owners: BTreeMap<String, Vec<(usize, Span)>>,
    /// Nesting of `let` and `region` definitions being evaluated (E0125).
    pub def_depth: usize,
    /// Limits given on the command line.
    pub overrides: Overrides,
    /// The neighbour lists were not built (E0339): no "not a neighbour" errors (E0118).
    pub neighbours_unknown: bool,
    pub file: &'a File,
}

impl<'a> Checker<'a> {
    fn new(file: &'a File, standalone: bool) -> Checker<'a> {
        Checker {
            diags: Vec::new(),
            standalone,
            let_items: Vec::new(),
            let_index: BTreeMap::new(),
            let_state: Vec::new(),
            let_used: Vec::new(),
            region_items: Vec::new(),
            region_index: BTreeMap::new(),
            region_state: Vec::new(),
            region_used: Vec::new(),
            agent_items: Vec::new(),
            agent_index: BTreeMap::new(),
            blocks: BTreeMap::new(),
            hex_side_in_progress: false,
            rh: None,
            grid: None,
            workspace: None,
            timing: None,
            limits: items::default_limits(),
            defaults: None,
            facts: Vec::new(),
            agent_dyn: Vec::new(),
            agent_task: Vec::new(),
            hex_side: None,
            prop_owners: BTreeMap::new(),
            def_depth: 0,
            overrides: Overrides::default(),
            neighbours_unknown: false,
            file,
        }
    }

    pub fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn run(&mut self) -> Option<Model> {
        self.collect();
        self.workspace_hex_side();
        self.limits_block();
        self.apply_overrides();
        self.workspace_rest();
        self.timing_block();
        self.controller_defaults();
        for i in 0..self.let_items.len() {
            let span = self.let_items[i].name.span;
            let used = self.let_used[i];
            let _ = self.eval_let_by_index(i, span);
            self.let_used[i] = used;
        }
        for i in 0..self.region_items.len() {
            let _ = self.region_body(i, self.region_items[i].name.span);
        }
        self.agents_first_pass();
        self.props_across_agents();
        self.neighbours();
        self.agents_second_pass();
        self.warnings();
        self.build_model()
    }

    fn eval_let_by_index(&mut self, i: usize, span: Span) -> Option<CVal> {
        let name = self.let_items.get(i)?.name.name.clone();
        if self.let_index.get(&name) == Some(&i) {
            self.const_name(&name, span)
        } else {
            // A duplicate or reserved name: evaluate its body for errors only.
            let item = self.let_items.get(i).copied()?;
            self.eval_const(&item.value)
        }
    }

    fn build_model(&mut self) -> Option<Model> {
        if diag::has_errors(&self.diags) {
            return None;
        }
        let grid = self.grid.clone()?;
        let workspace = self.workspace.clone()?;
        let timing = self.timing.clone()?;
        let mut agents = Vec::new();
        let facts = std::mem::take(&mut self.facts);
        for (i, f) in facts.into_iter().enumerate() {
            let item = self.agent_items.get(i)?;
            agents.push(crate::model::Agent {
                name: item.name.name.clone(),
                name_span: item.name.span,
                start: f.start?,
                start_span: f.start_span,
                start_cell: f.start_cell?,
                sensing: f.sensing?,
                sensing_span: f.sensing_span,
                umax: f.umax?,
                umax_span: f.umax_span,
                props: f.props,
                neighbours: f.neighbours,
                dynamics: f.dynamics?,
                task: f.task,
                controller: f.controller?,
            });
        }
        Some(Model {
            workspace,
            timing,
            grid,
            agents,
            limits: self.limits.clone(),
        })
    }
}

/// A setting written at `span`.
pub(crate) fn set<T>(value: T, span: Span) -> Setting<T> {
    Setting {
        value,
        span: Some(span),
    }
}

/// A built-in default.
pub(crate) fn default<T>(value: T) -> Setting<T> {
    Setting { value, span: None }
}

#[cfg(test)]
mod tests;
