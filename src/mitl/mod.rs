//! MITL: the formula AST, its lowering to timed Büchi automata, and the direct evaluator of
//! Definition 4 (the semantic oracle).

pub mod eval;
pub mod export;
pub mod formula;
pub mod ir;
pub mod search;
pub mod task;
pub mod tba;
pub mod word;

pub use ir::delta;
pub use search::{accepts, witness, witness_limited, witness_with_step, witness_within, Stopped};
pub use task::{check_task, check_task_within};
pub use tba::{lower, lower_syntactic, lower_within, Budget, Tba, TbaLimits, TbaState};

use crate::rational::Q;
use std::fmt::Debug;
use std::hash::Hash;

/// A set of propositions as a bit mask: bit `k` is the automaton's `props()[k]`.
pub type Letter = u64;

/// The run semantics of a timed Büchi automaton over timed words whose time stamps are
/// strictly increasing multiples of δ, as the product (Def. 10) consumes it.
///
/// A state is a location with its clock valuation (saturated above the largest constant), so
/// the reachable state space is finite. `initial(a0)` are the states after reading position 0
/// (time 0, letter `a0`); `successors(s, d, a)` are the states after letting `d > 0` elapse and
/// reading the next position's letter `a`. A run is accepting iff for every acceptance set
/// `k < acceptance_sets()` it visits states with bit `k` of `accepting(s)` set infinitely often.
pub trait TimedAutomaton {
    type State: Clone + Eq + Hash + Ord + Debug + Send + Sync;
    fn props(&self) -> &[String];
    fn acceptance_sets(&self) -> usize;
    fn initial(&self, letter: Letter) -> Vec<Self::State>;
    fn successors(&self, s: &Self::State, delay: &Q, letter: Letter) -> Vec<Self::State>;
    fn accepting(&self, s: &Self::State) -> u64;
    /// The class of `s` for [`TimedAutomaton::simulated_by`]: equal for two states one of
    /// which simulates the other, so that states of different classes are never compared
    /// (a hash: equal classes do not make states related). `None` (the default): every state
    /// is its own class.
    fn sim_class(&self, _s: &Self::State) -> Option<u64> {
        None
    }
    /// Whether `b` simulates `a`: `a` and `b` accept in the same way (same acceptance sets)
    /// and for every delay and letter, every successor of `a` is simulated by a successor of
    /// `b` (so every run from `a`, accepting or not, is matched step by step from `b`). A
    /// preorder; the default is equality. The subsumption searches
    /// (`crate::subsume`, docs/search.md) rely on it.
    fn simulated_by(&self, a: &Self::State, b: &Self::State) -> bool {
        a == b
    }
}
