//! Lowering: the formula's size checks, its clocks and copy policies, then the graph
//! (`build`).

use super::build::build_semantic_or_syntactic;
use super::*;

/// Lowers `f` over the alphabet `props` (the agent's Σ_i, in order: letter bit `k` is
/// `props[k]`) with the transition time `step` (T).
pub fn lower(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
) -> Result<Tba, Diagnostic> {
    lower_mode(f, props, step, limits, false, &Budget::default())
}

/// [`lower`] within a time and memory [`Budget`]: E0603 when the deadline passes during the
/// construction, E0402 (the `max_memory` cap) when the estimated size exceeds `max_bytes`.
pub fn lower_within(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
    budget: &Budget,
) -> Result<Tba, Diagnostic> {
    lower_mode(f, props, step, limits, false, budget)
}

/// [`lower`] forced to the syntactic construction (every candidate edge of every reached set of
/// obligations, no pruning by clock values). Same language on δ-words, usually larger; for
/// tests and comparisons.
pub fn lower_syntactic(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
) -> Result<Tba, Diagnostic> {
    lower_mode(f, props, step, limits, true, &Budget::default())
}

fn lower_mode(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
    force_syntactic: bool,
    budget: &Budget,
) -> Result<Tba, Diagnostic> {
    let delta = check_task_size(f, props, step, limits)?;
    let ir = Ir::build(f, props, delta)?;
    let k = ir.max_constant();
    let saturation = k + 1;

    // Clocks and copy policies.
    let ClockPlan {
        clocks,
        copies,
        acceptance,
        acc_index,
    } = plan_clocks(&ir, f, &delta)?;

    let mut tba = Tba {
        formula: f.to_string(),
        span: f.span,
        delta,
        saturation,
        clocks,
        clock_map: Vec::new(),
        copies,
        acceptance,
        locations: Vec::new(),
        cores: Vec::new(),
        ir,
        lu: Vec::new(),
    };
    build_semantic_or_syntactic(&mut tba, &acc_index, f, limits, force_syntactic, budget)?;
    tba.lu = lu_bounds(&tba);
    Ok(tba)
}

/// The limits on the task itself (E0401, E0405) and its time unit δ (E0406).
fn check_task_size(
    f: &Formula,
    props: &[String],
    step: &Q,
    limits: &TbaLimits,
) -> Result<Q, Diagnostic> {
    let size = f.size();
    if size > limits.max_formula_size as usize {
        return Err(Diagnostic::error(
            "E0401",
            format!(
                "the task has {size} operators and atoms, more than the limit {}",
                limits.max_formula_size
            ),
        )
        .at(f.span, "this formula")
        .with_help("raise `max_formula_size` in the spec's limits, or split the task"));
    }
    if props.len() > 64 {
        return Err(Diagnostic::error(
            "E0405",
            format!(
                "the agent has {} propositions, at most 64 are supported",
                props.len()
            ),
        )
        .at(f.span, "the task of this agent"));
    }
    let Some(delta) = crate::mitl::ir::delta(step, f) else {
        return Err(Diagnostic::error(
            "E0406",
            "cannot compute the time unit δ of the task (arithmetic overflow or a non-positive step)",
        )
        .at(f.span, "this task")
        .with_note(format!("step T = {}", rational::display(step))));
    };
    Ok(delta)
}

/// The clocks of a task and how each timed obligation uses them.
struct ClockPlan {
    clocks: Vec<ClockInfo>,
    copies: Vec<Option<Copies>>,
    acceptance: Vec<Id>,
    /// Per node: its acceptance set, for an unbounded until.
    acc_index: Vec<Option<u8>>,
}

/// Clocks and copy policies of every timed node of `ir` (E0403 when they do not fit).
fn plan_clocks(ir: &Ir, f: &Formula, delta: &Q) -> Result<ClockPlan, Diagnostic> {
    let mut clocks = Vec::new();
    let mut copies = vec![None; ir.nodes.len()];
    let mut acceptance = Vec::new();
    let mut acc_index = vec![None; ir.nodes.len()];
    for (id, n) in ir.nodes.iter().enumerate() {
        let (t, is_until, is_next) = match n {
            Node::Next(t, _) | Node::WNext(t, _) => (t, false, true),
            Node::Until(t, ..) => (t, true, false),
            Node::Release(t, ..) => (t, false, false),
            _ => continue,
        };
        if is_until && t.clockless() {
            if acceptance.len() >= 64 {
                return Err(Diagnostic::error(
                    "E0403",
                    "the task has more than 64 unbounded until/eventually operators",
                )
                .at(ir.spans[id], "the 65th")
                .with_note("each one is an acceptance set of the automaton"));
            }
            acc_index[id] = Some(acceptance.len() as u8);
            acceptance.push(id as Id);
        }
        let base = clocks.len();
        let c = copy_policy(t, is_until, is_next, base, ir.spans[id], delta)?;
        let count = match c {
            Copies::Clockless => 0,
            Copies::Single { .. } => 1,
            Copies::Multi { count, .. } | Copies::Blocks { count, .. } => count as usize,
            Copies::Pair { .. } => 2,
        };
        if base + count > MAX_CLOCKS {
            return Err(Diagnostic::error(
                "E0403",
                format!("the task needs more than {MAX_CLOCKS} clocks"),
            )
            .at(f.span, "this task"));
        }
        for i in 0..count {
            clocks.push(ClockInfo {
                obligation: id as Id,
                copy: i as u16,
            });
        }
        copies[id] = Some(c);
    }
    Ok(ClockPlan {
        clocks,
        copies,
        acceptance,
        acc_index,
    })
}

/// How a timed obligation (interval `t`, at `span`) keeps its copies, its clocks from `base`.
fn copy_policy(
    t: &TickIv,
    is_until: bool,
    is_next: bool,
    base: usize,
    span: Span,
    delta: &Q,
) -> Result<Copies, Diagnostic> {
    Ok(if t.clockless() {
        Copies::Clockless
    } else if is_next {
        Copies::Single {
            clock: base as u16,
            youngest: true,
        }
    } else if t.lo == 0 {
        // lower bound 0: U keeps the oldest, R the youngest
        Copies::Single {
            clock: base as u16,
            youngest: !is_until,
        }
    } else if t.hi.is_none() && !is_until {
        Copies::Single {
            clock: base as u16,
            youngest: false,
        }
    } else if is_until && t.hi.is_none() {
        Copies::Pair { base: base as u16 }
    } else {
        // Two-sided `U`: carried ages are distinct and below sup I, one clock each.
        // Two-sided `R`: blocks whose youngest copies are more than u − l + 1 ticks
        // apart, all below sup I: at most ⌊(sup − 1)/(u − l + 2)⌋ + 1, two clocks each.
        let sup = t.hi_raw.unwrap_or(1) as usize;
        let count = if is_until {
            sup
        } else {
            let gap = (t.hi.unwrap_or(0) as usize + 2)
                .saturating_sub(t.lo as usize)
                .max(1);
            2 * (sup.saturating_sub(1) / gap + 1)
        };
        if base + count > MAX_CLOCKS {
            return Err(Diagnostic::error(
                "E0403",
                format!("the task needs more than {MAX_CLOCKS} clocks"),
            )
            .at(
                span,
                "this bounded operator alone needs one clock per tick of its upper bound",
            )
            .with_note(format!(
                "its upper bound is {count} ticks of δ = {}",
                rational::display(delta)
            ))
            .with_help("use bounds that are small multiples of the step, or a lower bound 0"));
        }
        if is_until {
            Copies::Multi {
                base: base as u16,
                count: count as u16,
            }
        } else {
            Copies::Blocks {
                base: base as u16,
                count: count as u16,
            }
        }
    })
}
