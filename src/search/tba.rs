//! Type erasure and interning of timed automata for the product: each agent's automaton (of
//! whatever type) is seen through [`AgentAutomaton`], with states as small integers and the
//! successors for the fixed delay `T` cached by `(state, letter)`.

use super::fx::{self, FxHashMap};
use crate::mitl::{Letter, TimedAutomaton};
use crate::rational::Q;
use std::collections::HashMap;

/// The automaton of an agent without a task: one state, accepts every word.
#[derive(Clone, Copy, Debug, Default)]
pub struct TrueAutomaton;

impl TimedAutomaton for TrueAutomaton {
    type State = ();
    fn props(&self) -> &[String] {
        &[]
    }
    fn acceptance_sets(&self) -> usize {
        0
    }
    fn initial(&self, _letter: Letter) -> Vec<()> {
        vec![()]
    }
    fn successors(&self, _s: &(), _delay: &Q, _letter: Letter) -> Vec<()> {
        vec![()]
    }
    fn accepting(&self, _s: &()) -> u64 {
        0
    }
}

pub(crate) static TRUE_AUTOMATON: TrueAutomaton = TrueAutomaton;

/// An automaton as the product uses it: interned states `0, 1, …`, the delay fixed to `T`.
pub trait AgentAutomaton {
    fn props(&self) -> &[String];
    fn acceptance_sets(&self) -> usize;
    /// Interned initial states, in the automaton's order.
    fn initial(&mut self, letter: Letter) -> Vec<u32>;
    /// Interned successors after the delay `T`, in the automaton's order, deduplicated.
    fn successors(&mut self, s: u32, letter: Letter) -> &[u32];
    fn accepting(&self, s: u32) -> u64;
    /// The state's debug text.
    fn describe(&self, s: u32) -> String;
    /// Number of interned states.
    fn interned(&self) -> usize;
    /// The state's simulation class ([`TimedAutomaton::sim_class`], the state itself by
    /// default): states of different classes are never compared.
    fn sim_class(&self, s: u32) -> u64;
    /// Whether `b` simulates `a` ([`TimedAutomaton::simulated_by`]).
    fn simulated_by(&self, a: u32, b: u32) -> bool;
}

/// [`AgentAutomaton`] over any [`TimedAutomaton`].
pub struct Interned<'a, A: TimedAutomaton> {
    aut: &'a A,
    delay: Q,
    states: Vec<A::State>,
    ids: HashMap<A::State, u32>,
    acc: Vec<u64>,
    /// Each state's [`TimedAutomaton::sim_class`] (its id when it has none).
    class: Vec<u64>,
    succ: FxHashMap<(u32, Letter), Box<[u32]>>,
}

impl<'a, A: TimedAutomaton> Interned<'a, A> {
    pub fn new(aut: &'a A, delay: Q) -> Interned<'a, A> {
        Interned {
            aut,
            delay,
            states: Vec::new(),
            ids: HashMap::new(),
            acc: Vec::new(),
            class: Vec::new(),
            succ: fx::map(),
        }
    }

    fn intern(&mut self, s: A::State) -> u32 {
        if let Some(&id) = self.ids.get(&s) {
            return id;
        }
        let id = self.states.len() as u32;
        // Only the declared sets count (stray bits would alias another agent's sets).
        let sets = self.aut.acceptance_sets();
        let full = if sets >= 64 {
            u64::MAX
        } else {
            (1u64 << sets) - 1
        };
        self.acc.push(self.aut.accepting(&s) & full);
        self.class
            .push(self.aut.sim_class(&s).unwrap_or(u64::from(id)));
        self.ids.insert(s.clone(), id);
        self.states.push(s);
        id
    }

    fn intern_all(&mut self, v: Vec<A::State>) -> Vec<u32> {
        let mut out = Vec::with_capacity(v.len());
        for s in v {
            let id = self.intern(s);
            if !out.contains(&id) {
                out.push(id);
            }
        }
        out
    }
}

impl<A: TimedAutomaton> AgentAutomaton for Interned<'_, A> {
    fn props(&self) -> &[String] {
        self.aut.props()
    }
    fn acceptance_sets(&self) -> usize {
        self.aut.acceptance_sets()
    }
    fn initial(&mut self, letter: Letter) -> Vec<u32> {
        let v = self.aut.initial(letter);
        self.intern_all(v)
    }
    fn successors(&mut self, s: u32, letter: Letter) -> &[u32] {
        if !self.succ.contains_key(&(s, letter)) {
            let v = match self.states.get(s as usize) {
                Some(st) => self.aut.successors(st, &self.delay, letter),
                None => Vec::new(),
            };
            let ids = self.intern_all(v);
            self.succ.insert((s, letter), ids.into_boxed_slice());
        }
        self.succ.get(&(s, letter)).map(|b| &b[..]).unwrap_or(&[])
    }
    fn accepting(&self, s: u32) -> u64 {
        self.acc.get(s as usize).copied().unwrap_or(0)
    }
    fn describe(&self, s: u32) -> String {
        match self.states.get(s as usize) {
            Some(st) => format!("{st:?}"),
            None => format!("#{s}"),
        }
    }
    fn interned(&self) -> usize {
        self.states.len()
    }
    fn sim_class(&self, s: u32) -> u64 {
        self.class.get(s as usize).copied().unwrap_or(u64::from(s))
    }
    fn simulated_by(&self, a: u32, b: u32) -> bool {
        if a == b {
            return true;
        }
        match (self.states.get(a as usize), self.states.get(b as usize)) {
            (Some(x), Some(y)) => self.aut.simulated_by(x, y),
            _ => false,
        }
    }
}

/// Boxes the automaton of every agent (the trivial automaton for agents without one).
pub fn erase_all<'a, A: TimedAutomaton>(
    automata: &[Option<&'a A>],
    delay: &Q,
) -> Vec<Box<dyn AgentAutomaton + 'a>> {
    automata
        .iter()
        .map(|a| -> Box<dyn AgentAutomaton + 'a> {
            match a {
                Some(a) => Box::new(Interned::new(*a, *delay)),
                None => Box::new(Interned::new(&TRUE_AUTOMATON, *delay)),
            }
        })
        .collect()
}
