//! Task formulas: propositions resolved, intervals evaluated exactly and checked.

use super::Checker;
use crate::ast::{self, Bound, FormulaKind as A};
use crate::diag::Diagnostic;
use crate::mitl::formula::{Formula, FormulaKind as F, Interval};
use crate::rational::{self, Q};
use crate::span::Span;

/// Which propositions a formula may use.
pub enum Props {
    /// Any identifier (a standalone formula).
    Any,
    /// The propositions of agent `i`.
    Agent(usize),
}

impl<'a> Checker<'a> {
    /// Lowers a formula; `None` after an error (every error in the formula is reported).
    pub fn formula(&mut self, f: &ast::Formula, props: &Props) -> Option<Formula> {
        let span = f.span;
        let kind = match &f.kind {
            A::True => F::True,
            A::False => F::False,
            A::Prop(p) => {
                self.prop(p, span, props)?;
                F::Prop(p.clone())
            }
            A::Not(a) => F::Not(Box::new(self.formula(a, props)?)),
            A::And(a, b) | A::Or(a, b) | A::Implies(a, b) => {
                let (x, y) = (self.formula(a, props), self.formula(b, props));
                let (x, y) = (Box::new(x?), Box::new(y?));
                match &f.kind {
                    A::And(..) => F::And(x, y),
                    A::Or(..) => F::Or(x, y),
                    _ => F::Implies(x, y),
                }
            }
            A::Next(op, iv, a) | A::Eventually(op, iv, a) | A::Always(op, iv, a) => {
                let i = self.interval(*op, iv.as_ref());
                let x = self.formula(a, props);
                let (i, x) = (i?, Box::new(x?));
                match &f.kind {
                    A::Next(..) => F::Next(i, x),
                    A::Eventually(..) => F::Eventually(i, x),
                    _ => F::Always(i, x),
                }
            }
            A::Until(op, iv, a, b) => {
                let x = self.formula(a, props);
                let i = self.interval(*op, iv.as_ref());
                let y = self.formula(b, props);
                F::Until(i?, Box::new(x?), Box::new(y?))
            }
        };
        Some(Formula::new(kind, span))
    }

    fn prop(&mut self, p: &str, span: Span, props: &Props) -> Option<()> {
        let Props::Agent(i) = props else {
            if p.contains('.') {
                // Its propositions are identifiers (the exports name them in other tools).
                self.err(
                    Diagnostic::error(
                        "E0114",
                        format!("a standalone formula's propositions are identifiers, not `{p}`"),
                    )
                    .at(span, "a qualified name")
                    .with_help(format!(
                        "write one identifier, e.g. `{}`",
                        p.replace('.', "_")
                    )),
                );
                return None;
            }
            return Some(());
        };
        let i = *i;
        if let Some((agent, local)) = p.split_once('.') {
            self.qualified_prop(i, agent, local, span);
            return None;
        }
        let me = self.agent_items.get(i)?;
        let own: Vec<&str> = me
            .stmts
            .iter()
            .filter_map(|s| match s {
                ast::AgentStmt::Label { name, .. } => Some(name.name.as_str()),
                _ => None,
            })
            .collect();
        if own.contains(&p) {
            // A label whose region failed was reported there; the proposition itself is fine.
            return if self.facts[i].props.iter().any(|q| q.name == p) {
                Some(())
            } else {
                None
            };
        }
        let name = me.name.name.clone();
        let others: Vec<(String, Span)> = self
            .prop_owners
            .get(p)
            .into_iter()
            .flatten()
            .filter_map(|&(j, decl)| Some((self.agent_items.get(j)?.name.name.clone(), decl)))
            .collect();
        if let Some((first, decl)) = others.first() {
            let by = others
                .iter()
                .map(|(a, _)| format!("`{a}`"))
                .collect::<Vec<_>>()
                .join(", ");
            let qualified = others
                .iter()
                .map(|(a, _)| format!("`{a}.{p}`"))
                .collect::<Vec<_>>()
                .join(", ");
            let (agents, theirs) = if others.len() == 1 {
                ("agent", "is another agent's proposition")
            } else {
                ("agents", "are other agents' propositions")
            };
            let mut d = Diagnostic::error(
                "E0113",
                format!("`{p}` is declared by {agents} {by}, not `{name}`"),
            )
            .at(span, format!("not a proposition of `{name}`"))
            .with_label(*decl, format!("`{first}.{p}` labelled here"))
            .with_note(format!(
                "the task of `{name}` is a formula over the propositions of `{name}` only \
                 (docs/semantics.md §4): {qualified} {theirs}, which a task cannot refer to"
            ));
            d = match crate::suggest::suggest(p, own.iter().copied()) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help(format!(
                    "label the region in agent `{name}` too: `label {p} = REGION;`"
                )),
            };
            self.err(d);
            return None;
        }
        let mut d = Diagnostic::error(
            "E0112",
            format!("unknown proposition `{p}` in the task of `{name}`"),
        )
        .at(span, "not labelled");
        if let Some(s) = crate::suggest::suggest(p, own.iter().copied()) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else {
            d = d.with_help(format!(
                "declare it in agent `{name}` with `label {p} = REGION;`"
            ));
        }
        self.err(d);
        None
    }

    /// A qualified name `agent.local` in the task of agent `i`: always an error (E0114). A task
    /// is over its own agent's propositions, written unqualified; `agent.name` is the form the
    /// outputs use where several agents' names meet.
    fn qualified_prop(&mut self, i: usize, agent: &str, local: &str, span: Span) {
        let Some(me) = self.agent_items.get(i) else {
            return;
        };
        let name = me.name.name.clone();
        let declares = |a: &ast::AgentItem| {
            a.stmts
                .iter()
                .any(|s| matches!(s, ast::AgentStmt::Label { name, .. } if name.name == local))
        };
        let own_has = declares(me);
        let target = self.agent_items.iter().find(|a| a.name.name == agent);
        let mut d = if agent == name {
            Diagnostic::error(
                "E0114",
                format!("a task names its propositions unqualified: `{agent}.{local}`"),
            )
            .at(span, format!("write `{local}`"))
            .with_note(format!(
                "inside the task of `{name}` a bare name is a proposition of `{name}`; \
                 `agent.name` is the form of the outputs"
            ))
        } else {
            let what = match target {
                Some(a) if declares(a) => format!("a proposition of agent `{agent}`"),
                Some(_) => format!("agent `{agent}` declares no proposition `{local}`"),
                None => format!("there is no agent `{agent}`"),
            };
            let mut d = Diagnostic::error(
                "E0114",
                format!("the task of `{name}` names `{agent}.{local}`: {what}"),
            )
            .at(span, "another agent's name")
            .with_note(format!(
                "the task of `{name}` is a formula over the propositions of `{name}` only \
                 (Σ_i ∩ Σ_j = ∅, docs/semantics.md §4): a task cannot refer to another agent's \
                 propositions"
            ));
            let decl = target.and_then(|a| {
                a.stmts.iter().find_map(|s| match s {
                    ast::AgentStmt::Label { name, .. } if name.name == local => Some(name.span),
                    _ => None,
                })
            });
            match (target, decl) {
                (_, Some(s)) => d = d.with_label(s, format!("`{agent}.{local}` labelled here")),
                (Some(a), None) => d = d.with_label(a.name.span, format!("agent `{agent}`")),
                (None, None) => {}
            }
            d
        };
        d = match (own_has, agent == name) {
            (true, true) => d.with_help(format!("write `{local}`")),
            (true, false) => d.with_help(format!(
                "a bare `{local}` here is `{name}.{local}`, another proposition; to use the \
                 region of `{agent}.{local}`, label it in agent `{name}` under a name of its own"
            )),
            (false, _) => d.with_help(format!(
                "label the region in agent `{name}`: `label {local} = REGION;`"
            )),
        };
        self.err(d);
    }

    fn bound(&mut self, b: &Bound, what: &str) -> Option<Option<Q>> {
        match b {
            Bound::Inf(_) => Some(None),
            Bound::Expr(e) => {
                let v = self.eval_const(e)?;
                let q = self.need_exact(v, e.span, what)?;
                Some(Some(q))
            }
        }
    }

    fn interval(&mut self, op: Span, iv: Option<&ast::Interval>) -> Option<Interval> {
        let Some(iv) = iv else {
            return Some(Interval::unbounded(op));
        };
        let lo = self.bound(&iv.lo, "an interval bound");
        let hi = self.bound(&iv.hi, "an interval bound");
        let (lo, hi) = (lo?, hi?);
        let show = |q: &Q| rational::display(q);
        let Some(lo) = lo else {
            self.err(
                Diagnostic::error("E0324", "the lower bound of an interval cannot be `inf`")
                    .at(iv.lo.span(), "infinite lower bound")
                    .with_note("intervals are [a, b] with 0 ≤ a < b, b finite or inf"),
            );
            return None;
        };
        let zero = rational::q(0);
        let mut bad = false;
        if lo < zero {
            self.err(
                Diagnostic::error("E0322", "interval bounds cannot be negative")
                    .at(iv.lo.span(), format!("{} < 0", show(&lo)))
                    .with_note("MITL intervals measure time from now on: 0 ≤ a < b"),
            );
            bad = true;
        }
        match &hi {
            None => {
                if iv.hi_closed {
                    self.err(
                        Diagnostic::error("E0323", "an interval cannot be closed at `inf`")
                            .at(iv.span, "`inf]`")
                            .with_help(format!(
                                "write `{}{}, inf)`",
                                if iv.lo_closed { '[' } else { '(' },
                                show(&lo)
                            )),
                    );
                    bad = true;
                }
            }
            Some(h) => {
                if *h < zero && !bad {
                    self.err(
                        Diagnostic::error("E0322", "interval bounds cannot be negative")
                            .at(iv.hi.span(), format!("{} < 0", show(h))),
                    );
                    bad = true;
                } else if lo > *h {
                    self.err(
                        Diagnostic::error("E0320", "the interval is reversed")
                            .at(iv.span, format!("{} > {}", show(&lo), show(h)))
                            .with_help(format!(
                                "write the smaller bound first: [{}, {}]",
                                show(h),
                                show(&lo)
                            )),
                    );
                    bad = true;
                } else if lo == *h {
                    if iv.lo_closed && iv.hi_closed {
                        self.err(
                            Diagnostic::error("E0321", "punctual intervals are not allowed")
                                .at(iv.span, format!("only the instant {}", show(&lo)))
                                .with_note("MITL is non-punctual: intervals need a < b")
                                .with_help(format!(
                                    "widen it, e.g. [{}, {}]",
                                    show(&lo),
                                    show(&rational::add(&lo, &rational::q(1)).unwrap_or(lo))
                                )),
                        );
                    } else {
                        self.err(
                            Diagnostic::error("E0325", "the interval is empty")
                                .at(
                                    iv.span,
                                    format!("no time lies in it (both bounds are {})", show(&lo)),
                                )
                                .with_note("intervals need a < b"),
                        );
                    }
                    bad = true;
                }
            }
        }
        if bad {
            return None;
        }
        Some(Interval {
            lo,
            lo_closed: iv.lo_closed,
            hi_closed: hi.is_some() && iv.hi_closed,
            hi,
            span: iv.span,
        })
    }
}
