//! Class 2 of docs/semantics.md §10: a task unsatisfiable on the geometry alone (every move between
//! adjacent cells allowed), explained with numbers against the formula's windows.
//!
//! The task's top-level conjunction is flattened. Conjuncts `G_I s` (invariances), `F_I s`
//! (eventualities) and bare state formulas `s` (a constraint on the start cell), with `s` a
//! boolean combination of propositions, are analysed; the others are ignored, so every claim
//! made here holds for the task whatever they say.
//!
//! The analysis follows the pointwise semantics with forced moves (docs/semantics.md §3, §4): the agent
//! occupies one cell at each time μ·T, and moves to an adjacent cell of the workspace at every
//! step. `R_μ`, the cells the agent can occupy at step μ while every invariance holds at every
//! position up to μ, is computed forwards from `R_0 = {start}`, up to a horizon past the largest
//! finite bound where the sets repeat (after the last bound the constraints no longer change, so
//! the sequence is then periodic). An empty `R_μ` is an invariance that must be broken at time
//! μ·T. Otherwise `V_μ ⊆ R_μ`, the cells from which the run can also go on forever, is
//! computed backwards, and each eventuality's proposition is checked against its window at the
//! steps where a cell satisfying it lies in `V_μ`: the latest such time before the window opens
//! and the earliest after it closes are the numbers reported.

use crate::diag::Diagnostic;
use crate::geometry::{Dir, Hex};
use crate::mitl::formula::{Formula, FormulaKind, Interval};
use crate::model::{Model, Proposition};
use crate::rational::{display, div, mul, Q};
use serde::Serialize;
use std::collections::BTreeMap;

/// At most this many steps are analysed (and at most [`MAX_CELL_STEPS`] cells × steps).
pub const MAX_STEPS: usize = 20_000;
/// Bound on cells × steps of the analysis (memory for the reachable sets).
pub const MAX_CELL_STEPS: usize = 20_000_000;

/// A conjunct that constrains every position whose time lies in its window.
struct Inv<'a> {
    conj: &'a Formula,
    /// `None`: a bare state formula, which constrains position 0 only.
    iv: Option<&'a Interval>,
    s: &'a Formula,
    sat: Vec<bool>,
}

impl Inv<'_> {
    fn active(&self, t: &Q) -> bool {
        match self.iv {
            Some(iv) => iv.contains(t),
            None => *t == Q::from_integer(0),
        }
    }
}

/// A conjunct `F_I s`.
struct Ev<'a> {
    conj: &'a Formula,
    iv: &'a Interval,
    s: &'a Formula,
    sat: Vec<bool>,
}

struct Ctx<'a> {
    n: usize,
    start: usize,
    cells: &'a [Hex],
    nbr: Vec<Vec<usize>>,
    step: Q,
}

impl Ctx<'_> {
    fn time(&self, mu: usize) -> Option<Q> {
        mul(&self.step, &Q::from_integer(i128::try_from(mu).ok()?))
    }

    fn image(&self, set: &[bool]) -> Vec<bool> {
        let mut out = vec![false; self.n];
        for (c, &inside) in set.iter().enumerate() {
            if inside {
                for &m in &self.nbr[c] {
                    out[m] = true;
                }
            }
        }
        out
    }
}

/// How the forward computation ended.
enum Reach {
    /// `R_step` is empty: `cand` are the cells reachable at `step` by walks that keep every
    /// invariance before it.
    Broken { step: usize, cand: Vec<bool> },
    /// Every `R_μ` is nonempty; `v[μ]` for `μ < v.len()` are the viable sets `V_μ`, and the
    /// sets from `v.len()` on repeat earlier ones, all at steps past every bound.
    Periodic { v: Vec<Vec<bool>> },
    /// The sets did not repeat within the analysis limit (and no invariance broke before).
    Limit { steps: usize },
    /// A time did not fit the rationals.
    Overflow,
}

fn allowed(ctx: &Ctx, invs: &[&Inv], t: &Q) -> Vec<bool> {
    let mut a = vec![true; ctx.n];
    for inv in invs.iter().filter(|i| i.active(t)) {
        for (x, &ok) in a.iter_mut().zip(&inv.sat) {
            *x &= ok;
        }
    }
    a
}

fn reach(ctx: &Ctx, invs: &[&Inv], bound_steps: usize) -> Reach {
    let cap = MAX_STEPS.min(MAX_CELL_STEPS / ctx.n.max(1));
    let mut r: Vec<Vec<bool>> = Vec::new();
    let mut seen: BTreeMap<Vec<bool>, usize> = BTreeMap::new();
    let mut mu = 0usize;
    let h = loop {
        if mu > cap {
            return Reach::Limit { steps: cap };
        }
        let Some(t) = ctx.time(mu) else {
            return Reach::Overflow;
        };
        let cand = match r.last() {
            None => {
                let mut s = vec![false; ctx.n];
                s[ctx.start] = true;
                s
            }
            Some(prev) => ctx.image(prev),
        };
        let a = allowed(ctx, invs, &t);
        let next: Vec<bool> = cand.iter().zip(&a).map(|(&c, &ok)| c && ok).collect();
        if !next.iter().any(|&x| x) {
            return Reach::Broken { step: mu, cand };
        }
        if mu >= bound_steps {
            if seen.contains_key(&next) {
                break mu;
            }
            seen.insert(next.clone(), mu);
        }
        r.push(next);
        mu += 1;
    };
    // From `bound_steps` on the constraints are constant: `a_inf`. `w`: the cells of `a_inf`
    // with an infinite walk inside it (greatest fixed point).
    let Some(t) = ctx.time(bound_steps) else {
        return Reach::Overflow;
    };
    let a_inf = allowed(ctx, invs, &t);
    let mut w = a_inf;
    loop {
        let mut changed = false;
        for c in 0..ctx.n {
            if w[c] && !ctx.nbr[c].iter().any(|&m| w[m]) {
                w[c] = false;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let mut v = r;
    for set in v.iter_mut().skip(bound_steps) {
        for (x, &ok) in set.iter_mut().zip(&w) {
            *x &= ok;
        }
    }
    for mu in (0..bound_steps.min(h)).rev() {
        let (lo, hi) = v.split_at_mut(mu + 1);
        let next = &hi[0];
        let cur = &mut lo[mu];
        for (c, x) in cur.iter_mut().enumerate() {
            *x = *x && ctx.nbr[c].iter().any(|&m| next[m]);
        }
    }
    Reach::Periodic { v }
}

/// When the eventuality's proposition can be occupied, against its window.
#[derive(Debug, PartialEq)]
struct EvFacts {
    in_window: bool,
    /// Whether some step time (occupiable or not) lies in the window.
    window_has_step: bool,
    before: Option<usize>,
    after: Option<usize>,
}

fn ev_facts(ctx: &Ctx, ev: &Ev, v: &[Vec<bool>]) -> Option<EvFacts> {
    let mut f = EvFacts {
        in_window: false,
        window_has_step: false,
        before: None,
        after: None,
    };
    for (mu, set) in v.iter().enumerate() {
        f.window_has_step |= ev.iv.contains(&ctx.time(mu)?);
        if !set.iter().zip(&ev.sat).any(|(&a, &b)| a && b) {
            continue;
        }
        let t = ctx.time(mu)?;
        if ev.iv.contains(&t) {
            f.in_window = true;
        } else if t <= ev.iv.lo {
            f.before = Some(mu);
        } else if f.after.is_none() {
            f.after = Some(mu);
        }
    }
    Some(f)
}

fn holds(f: &Formula, props: &[Proposition], c: Hex) -> Option<bool> {
    Some(match &f.kind {
        FormulaKind::True => true,
        FormulaKind::False => false,
        FormulaKind::Prop(p) => props
            .iter()
            .find(|x| &x.name == p)?
            .cells
            .binary_search(&c)
            .is_ok(),
        FormulaKind::Not(a) => !holds(a, props, c)?,
        FormulaKind::And(a, b) => holds(a, props, c)? && holds(b, props, c)?,
        FormulaKind::Or(a, b) => holds(a, props, c)? || holds(b, props, c)?,
        FormulaKind::Implies(a, b) => !holds(a, props, c)? || holds(b, props, c)?,
        _ => return None,
    })
}

fn sat(f: &Formula, props: &[Proposition], cells: &[Hex]) -> Option<Vec<bool>> {
    cells.iter().map(|&c| holds(f, props, c)).collect()
}

fn conjuncts(f: &Formula) -> Vec<&Formula> {
    let mut out = Vec::new();
    let mut stack = vec![f];
    while let Some(g) = stack.pop() {
        if let FormulaKind::And(a, b) = &g.kind {
            stack.push(b);
            stack.push(a);
        } else {
            out.push(g);
        }
    }
    out
}

/// "a cell labelled `p`" or "a cell satisfying `s`".
fn a_cell(s: &Formula) -> String {
    match &s.kind {
        FormulaKind::Prop(p) => format!("a cell labelled `{p}`"),
        _ => format!("a cell satisfying `{s}`"),
    }
}

fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// " (under `A` and `B`)" for the invariances in `invs` (empty when none).
fn keeping(invs: &[&Inv]) -> String {
    if invs.is_empty() {
        return String::new();
    }
    let names: Vec<String> = invs.iter().map(|i| format!("`{}`", i.conj)).collect();
    format!(" (under {})", names.join(" and "))
}

/// For the first analysed conjunct of `f` that is infeasible on the geometry, the numbers that
/// explain it (docs/semantics.md §10, item 2), added to `d` as notes, labels and a help line. The note
/// "N product states explored" that the search added is moved after them.
pub fn explain(model: &Model, agent: usize, f: &Formula, d: Diagnostic) -> Diagnostic {
    explain_with_spot(model, agent, f, d).0
}

/// [`explain`], with what the diagnostic is about, for the picture (the explanation's
/// `Focus`): the cells of the conjunct that fails and the cells the agent can occupy at the
/// step that matters.
pub fn explain_with_spot(
    model: &Model,
    agent: usize,
    f: &Formula,
    d: Diagnostic,
) -> (Diagnostic, Option<Spot>) {
    let mut spot = None;
    let mut d = explain_inner(model, agent, f, d, &mut spot);
    let (last, mut first): (Vec<String>, Vec<String>) = std::mem::take(&mut d.notes)
        .into_iter()
        .partition(|n| n.ends_with(" product states explored"));
    first.extend(last);
    d.notes = first;
    (d, spot)
}

/// What a geometric explanation is about: the conjunct that fails, the cells where its state
/// formula holds, and the cells the agent can occupy at the step that decides it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spot {
    /// The failing conjunct, as written (`F[0, 4] goal`).
    pub conjunct: String,
    /// The cells where the conjunct's state formula holds (its proposition's cells).
    pub cells: Vec<Hex>,
    /// The step that decides it: for an eventuality, the last step in its window (or the
    /// nearest one); for an invariance that must be broken, the step where it breaks.
    pub step: usize,
    /// That step's time, exact (`display` of the rational).
    pub time: String,
    /// The cells the agent can occupy at that step (keeping the invariances that matter).
    pub reachable: Vec<Hex>,
}

fn cells_of(ctx: &Ctx, set: &[bool]) -> Vec<Hex> {
    set.iter()
        .zip(ctx.cells)
        .filter(|(&x, _)| x)
        .map(|(_, &h)| h)
        .collect()
}

/// The spot of an eventuality: its cells, and the viable cells at the last step in its window
/// (the first after it when none is in it), if that step was analysed.
fn ev_spot(ctx: &Ctx, ev: &Ev, v: &[Vec<bool>]) -> Option<Spot> {
    let in_window = (0..v.len()).filter(|&mu| ctx.time(mu).is_some_and(|t| ev.iv.contains(&t)));
    let step = match in_window.max() {
        Some(mu) => mu,
        None => (0..v.len()).find(|&mu| ctx.time(mu).is_some_and(|t| t > ev.iv.lo))?,
    };
    Some(Spot {
        conjunct: ev.conj.to_string(),
        cells: cells_of(ctx, &ev.sat),
        step,
        time: display(&ctx.time(step)?),
        reachable: cells_of(ctx, v.get(step)?),
    })
}

fn explain_inner(
    model: &Model,
    agent: usize,
    f: &Formula,
    d: Diagnostic,
    spot: &mut Option<Spot>,
) -> Diagnostic {
    let Some(ag) = model.agents.get(agent) else {
        return d;
    };
    let cells = model.grid.cells();
    let Some(start) = model.grid.index_of(ag.start_cell) else {
        return d;
    };
    let step = model.timing.step;
    if step <= Q::from_integer(0) {
        return d;
    }
    let nbr = cells
        .iter()
        .map(|&h| {
            Dir::ALL
                .iter()
                .filter_map(|&dir| model.grid.neighbour(h, dir))
                .filter_map(|m| model.grid.index_of(m))
                .collect()
        })
        .collect();
    let ctx = Ctx {
        n: cells.len(),
        start,
        cells,
        nbr,
        step,
    };

    let (invs, evs, bound) = classify(f, &ag.props, cells);
    if invs.is_empty() && evs.is_empty() {
        return d;
    }
    // The first step whose time lies after every bound.
    let Some(bound_steps) = div(&bound, &step)
        .map(|x| x.floor().to_integer())
        .and_then(|x| usize::try_from(x).ok())
        .and_then(|x| x.checked_add(1))
    else {
        return d;
    };
    let all: Vec<&Inv> = invs.iter().collect();
    match reach(&ctx, &all, bound_steps) {
        Reach::Overflow => d,
        Reach::Limit { steps } => d.with_note(format!(
            "the geometric analysis of the explanation stops at its limit of {steps} steps (time {}), before the cells the agent can occupy settle into a cycle: it gives no numbers",
            ctx.time(steps).map(|t| display(&t)).unwrap_or_else(|| "?".into())
        )),
        Reach::Broken { step: mu, cand } => {
            if let Some(t) = ctx.time(mu) {
                let mut cells = vec![false; ctx.n];
                let active: Vec<&&Inv> = all.iter().filter(|i| i.active(&t)).collect();
                for inv in &active {
                    for (x, &ok) in cells.iter_mut().zip(&inv.sat) {
                        *x |= ok;
                    }
                }
                let names: Vec<String> = active.iter().map(|i| i.conj.to_string()).collect();
                *spot = Some(Spot {
                    conjunct: names.join(" and "),
                    cells: cells_of(&ctx, &cells),
                    step: mu,
                    time: display(&t),
                    reachable: cells_of(&ctx, &cand),
                });
            }
            broken(&ctx, ag, &all, mu, &cand, d)
        }
        Reach::Periodic { v } => match unmet_eventuality(&ctx, &invs, &evs, &v, bound_steps) {
            Some((ev, facts, relevant)) => {
                *spot = ev_spot(&ctx, ev, &v);
                eventuality(model, &ctx, ag, ev, &facts, &relevant, d)
            }
            None => d,
        },
    }
}

/// The conjuncts of `f` with a state formula the analysis evaluates: the invariances (and
/// bare state formulas), the eventualities, and the largest bound of their intervals.
fn classify<'f>(
    f: &'f Formula,
    props: &[Proposition],
    cells: &[Hex],
) -> (Vec<Inv<'f>>, Vec<Ev<'f>>, Q) {
    let mut invs: Vec<Inv> = Vec::new();
    let mut evs: Vec<Ev> = Vec::new();
    let mut bound = Q::from_integer(0);
    for c in conjuncts(f) {
        let (iv, s, is_ev) = match &c.kind {
            FormulaKind::Always(iv, s) => (Some(iv), s.as_ref(), false),
            FormulaKind::Eventually(iv, s) => (Some(iv), s.as_ref(), true),
            _ => (None, c, false),
        };
        let Some(sat) = sat(s, props, cells) else {
            continue;
        };
        if let Some(iv) = iv {
            bound = bound.max(iv.lo);
            if let Some(hi) = iv.hi {
                bound = bound.max(hi);
            }
        }
        match (iv, is_ev) {
            (Some(iv), true) => evs.push(Ev {
                conj: c,
                iv,
                s,
                sat,
            }),
            _ => invs.push(Inv {
                conj: c,
                iv,
                s,
                sat,
            }),
        }
    }
    (invs, evs, bound)
}

/// The first eventuality of `evs` that the viable sets `v` leave unmet in its window, with
/// its facts and the invariances that change the answer for it.
fn unmet_eventuality<'e, 'f>(
    ctx: &Ctx,
    invs: &'e [Inv<'f>],
    evs: &'e [Ev<'f>],
    v: &[Vec<bool>],
    bound_steps: usize,
) -> Option<(&'e Ev<'f>, EvFacts, Vec<&'e Inv<'f>>)> {
    for ev in evs {
        let Some(facts) = ev_facts(ctx, ev, v) else {
            continue;
        };
        if facts.in_window {
            continue;
        }
        // The invariances that change the answer for this eventuality.
        let mut relevant = Vec::new();
        for (j, inv) in invs.iter().enumerate() {
            let others: Vec<&Inv> = invs
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != j)
                .map(|(_, x)| x)
                .collect();
            let same = match reach(ctx, &others, bound_steps) {
                Reach::Periodic { v: v2 } => ev_facts(ctx, ev, &v2).as_ref() == Some(&facts),
                _ => false,
            };
            if !same {
                relevant.push(inv);
            }
        }
        return Some((ev, facts, relevant));
    }
    None
}

/// An invariance that must be broken at step `mu`.
fn broken(
    ctx: &Ctx,
    ag: &crate::model::Agent,
    invs: &[&Inv],
    mu: usize,
    cand: &[bool],
    d: Diagnostic,
) -> Diagnostic {
    let Some(t) = ctx.time(mu) else {
        return d;
    };
    let tt = display(&t);
    let ncand = cand.iter().filter(|&&x| x).count();
    if ncand == 0 && mu == 1 {
        return d.with_note(format!(
            "the agent must move at every step, but the start cell {} has no neighbour in the workspace",
            ag.start_cell
        ));
    }
    if ncand == 0 {
        return d.with_note(format!(
            "the agent must move at every step, but at time {} none of the cells it can occupy has a neighbour in the workspace",
            ctx.time(mu.saturating_sub(1)).map(|t| display(&t)).unwrap_or_else(|| "?".into())
        ));
    }
    let active: Vec<&&Inv> = invs.iter().filter(|i| i.active(&t)).collect();
    let before: Vec<&Inv> = invs
        .iter()
        .copied()
        .filter(|i| (0..mu).any(|k| ctx.time(k).is_some_and(|tk| i.active(&tk))))
        .collect();
    let culprit = active
        .iter()
        .find(|i| !cand.iter().zip(&i.sat).any(|(&c, &s)| c && s));
    // "is labelled `p`" / "satisfies `s`", and the negation.
    let is = |inv: &Inv, yes: bool| match (&inv.s.kind, yes) {
        (FormulaKind::Prop(p), true) => format!("is labelled `{p}`"),
        (FormulaKind::Prop(p), false) => format!("is not labelled `{p}`"),
        (_, true) => format!("satisfies `{}`", inv.s),
        (_, false) => format!("does not satisfy `{}`", inv.s),
    };
    let span_of = |inv: &Inv| inv.iv.map(|iv| iv.span).unwrap_or(inv.conj.span);
    match culprit {
        Some(inv) => {
            let head = match inv.iv {
                Some(_) => format!("`{}` must be broken at time {tt}", inv.conj),
                None => format!("`{}` does not hold", inv.conj),
            };
            let note = if mu == 0 {
                format!(
                    "{head}: the start cell {} {}",
                    ag.start_cell,
                    is(inv, false)
                )
            } else {
                let keep = if before.is_empty() {
                    String::new()
                } else {
                    let names: Vec<String> =
                        before.iter().map(|i| format!("`{}`", i.conj)).collect();
                    format!(", keeping {} until then", names.join(" and "))
                };
                let cells = if ncand == 1 {
                    let c = cand
                        .iter()
                        .position(|&x| x)
                        .map(|k| format!(" {}", ctx.cells[k]))
                        .unwrap_or_default();
                    format!(
                        "the only cell{c} it can occupy at step {mu}{keep}, {}",
                        is(inv, false)
                    )
                } else {
                    format!(
                        "none of the {ncand} cells it can occupy at step {mu}{keep}, {}",
                        is(inv, true)
                    )
                };
                let cells = format!(
                    "the agent moves to an adjacent cell at every step of T = {}, and {cells}",
                    display(&ctx.step)
                );
                format!("{head}: {cells}")
            };
            d.with_label(span_of(inv), format!("must be broken at time {tt}"))
                .with_note(note)
        }
        None => {
            let names: Vec<String> = active.iter().map(|i| format!("`{}`", i.conj)).collect();
            let mut d = d.with_note(format!(
                "{} cannot {} hold at time {tt}: each of the {ncand} cells the agent can occupy at step {mu} breaks one of them",
                match names.as_slice() {
                    [a, b] => format!("{a} and {b}"),
                    _ => names.join(", "),
                },
                if names.len() == 2 { "both" } else { "all" }
            ));
            for inv in active {
                d = d.with_label(span_of(inv), format!("broken at time {tt}"));
            }
            d
        }
    }
}

fn eventuality(
    model: &Model,
    ctx: &Ctx,
    ag: &crate::model::Agent,
    ev: &Ev,
    facts: &EvFacts,
    relevant: &[&Inv],
    mut d: Diagnostic,
) -> Diagnostic {
    let iv = ev.iv;
    let t = |mu: usize| {
        ctx.time(mu)
            .map(|t| display(&t))
            .unwrap_or_else(|| "?".into())
    };
    let what = a_cell(ev.s);
    // The plain case of a proposition and no invariance: the nearest labelled cell by BFS.
    if let (FormulaKind::Prop(p), true, None) = (&ev.s.kind, relevant.is_empty(), facts.before) {
        let prop = ag.props.iter().find(|x| &x.name == p);
        let bfs =
            prop.and_then(|prop| crate::search::steps_to(&model.grid, ag.start_cell, &prop.cells));
        match (facts.after, bfs, iv.hi) {
            (None, None, _) => {
                return d
                    .with_label(
                        ev.conj.span,
                        format!("no cell labelled `{p}` can be reached"),
                    )
                    .with_note(format!(
                        "no cell labelled `{p}` is reachable from the start cell {}",
                        ag.start_cell
                    ));
            }
            (Some(a), Some(k), Some(hi)) if usize::try_from(k).ok() == Some(a) => {
                let ts = display(&ctx.step);
                let tmax = div(&hi, &Q::from_integer(i128::from(k)))
                    .map(|x| {
                        format!(
                            ", or the step T be {} {}",
                            if iv.hi_closed { "at most" } else { "below" },
                            display(&x)
                        )
                    })
                    .unwrap_or_default();
                return d
                    .with_label(iv.span, format!("the window closes at {}", display(&hi)))
                    .with_note(format!(
                        "the nearest cell labelled `{p}` is {} from the start cell {}: with T = {ts} per step the earliest arrival is at {}, after the window {iv} closes",
                        plural(a, "step", "steps"),
                        ag.start_cell,
                        t(a),
                    ))
                    .with_help(format!(
                        "the window would have to end {}{tmax}",
                        end_at(iv, &t(a))
                    ));
            }
            _ => {}
        }
    }
    let keep = keeping(relevant);
    for inv in relevant {
        if let Some(i) = inv.iv {
            d = d.with_label(
                i.span,
                format!("this window limits when {what} can be occupied"),
            );
        }
    }
    let window = format!("the window {iv}");
    match (facts.before, facts.after) {
        (None, None) => d
            .with_label(ev.conj.span, "never possible")
            .with_note(format!("{what} can be occupied at no time{keep}")),
        (Some(b), None) => d
            .with_label(iv.span, format!("the window opens at {}", display(&iv.lo)))
            .with_note(format!(
                "{what} can be occupied at time {} (step {b}) at the latest{keep}, before {window} opens",
                t(b)
            ))
            .with_help(format!(
                "the window would have to begin {}",
                begin_at(iv, &t(b))
            )),
        (None, Some(a)) => {
            let closes = iv.hi.map(|h| display(&h)).unwrap_or_else(|| "?".into());
            d.with_label(iv.span, format!("the window closes at {closes}"))
                .with_note(format!(
                    "{what} can be occupied at time {} (step {a}) at the earliest{keep}, after {window} closes",
                    t(a)
                ))
                .with_help(format!("the window would have to end {}", end_at(iv, &t(a))))
        }
        (Some(b), Some(a)) => d
            .with_label(
                iv.span,
                if facts.window_has_step {
                    format!("{what} cannot be occupied at any step time in here")
                } else {
                    "no step time in here".to_string()
                },
            )
            .with_note(format!(
                "{what} can be occupied at time {} (step {b}) before {window} opens and at time {} (step {a}) after it closes, but at no time within it{keep}",
                t(b),
                t(a)
            ))
            .with_help(format!(
                "the window would have to begin {}, or end {}",
                begin_at(iv, &t(b)),
                end_at(iv, &t(a))
            )),
    }
}

fn begin_at(iv: &Interval, t: &str) -> String {
    if iv.lo_closed {
        format!("at {t} or earlier")
    } else {
        format!("before {t}")
    }
}

fn end_at(iv: &Interval, t: &str) -> String {
    if iv.hi_closed {
        format!("at {t} or later")
    } else {
        format!("after {t}")
    }
}
