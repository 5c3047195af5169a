//! The compiled form of a coupling term: a flat tape of instructions over registers.
//!
//! Register `k` holds the result of instruction `k` (static single assignment, so the tape is
//! also the register file's layout). Every register has two lanes; a scalar register keeps its
//! value in both lanes, so that a componentwise operation reads lane `c` of each operand
//! whatever the operand's type (this is how scalars broadcast in `*` and `/`). Identical
//! subexpressions are compiled once (hash-consing), and evaluation allocates nothing for tapes
//! of at most [`STACK_REGS`] instructions.
//!
//! The same tape is run over `f64` (values), [`Dual`]`<f64, K>` (forward-mode Jacobians: the
//! `2·(N + 1)` input components seeded on `K` tangents, one pass for up to three neighbours),
//! [`Interval`] (sound value enclosures) and `Dual<Interval, K>` (sound Jacobian enclosures).
//! `∂f/∂x`, the ROCP's hot path, has its own lane-parallel pass over the same tape with the
//! same tangent rules (the same bits as `Dual<f64, 2>`, a third less time).

use super::interval::Interval;
use super::num::{chain_tangent, div_tangent, func_slope, mul_tangent, powi_slope, Dual, Num};
use super::Coupling;
use crate::model::{DynExpr, DynKind, Func, Ty};
use crate::span::Span;
use std::collections::HashMap;

/// Tapes up to this many instructions are evaluated with registers on the stack.
pub const STACK_REGS: usize = 64;

/// Deepest expression nesting [`Compiled::try_new`] accepts.
pub const MAX_DEPTH: usize = 256;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Op {
    /// The bits of an `f64` constant (bits, so that the op can be hashed for sharing).
    Const(u64),
    SelfPos,
    Nbr(u32),
    Vec(u32, u32),
    Comp(u32, u8),
    Neg(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Powi(u32, i32),
    /// A function by its index in [`FUNCS`] (`Func` is not `Hash`).
    Func(u8, u32),
    Norm(u32),
    Dot(u32, u32),
}

const FUNCS: [Func; 8] = [
    Func::Sin,
    Func::Cos,
    Func::Tan,
    Func::Exp,
    Func::Log,
    Func::Sqrt,
    Func::Tanh,
    Func::Abs,
];

fn func_code(f: Func) -> u8 {
    FUNCS.iter().position(|g| *g == f).unwrap_or(0) as u8
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Instr {
    op: Op,
    /// Output is a 2-vector (else a scalar, broadcast in both lanes).
    vec: bool,
}

/// Why an expression could not be compiled (never for a checked model).
#[derive(Clone, Debug, PartialEq)]
pub enum CompileError {
    /// A `Neighbour(slot)` with `slot ≥ n_neighbours`.
    NeighbourSlot {
        slot: usize,
        n_neighbours: usize,
        span: Span,
    },
    /// Operand types violate the typing rules of [`DynExpr`].
    Type { span: Span, message: String },
    /// The whole expression is a scalar; a coupling term is a 2-vector.
    NotVector { span: Span },
    /// Nesting deeper than [`MAX_DEPTH`].
    TooDeep { span: Span },
}

impl std::fmt::Display for CompileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CompileError::NeighbourSlot {
                slot, n_neighbours, ..
            } => write!(
                f,
                "neighbour slot {slot} used, but the agent has {n_neighbours} neighbours"
            ),
            CompileError::Type { message, .. } => write!(f, "ill-typed dynamics: {message}"),
            CompileError::NotVector { .. } => write!(f, "the coupling term is a scalar"),
            CompileError::TooDeep { .. } => {
                write!(f, "dynamics expression nested deeper than {MAX_DEPTH}")
            }
        }
    }
}

impl std::error::Error for CompileError {}

/// A coupling term `f(x, x̄)` compiled to a tape. Cheap to clone, `Send + Sync`.
#[derive(Clone, Debug)]
pub struct Compiled {
    /// The tape for `f64` and dual-number evaluation.
    code: Vec<Instr>,
    /// The tape for interval evaluation: the same function, with rewrites that reduce the
    /// dependency problem (`sin(u)^2 = (1 − cos 2u)/2`, ...).
    icode: Vec<Instr>,
    ispans: Vec<Span>,
    n_neighbours: usize,
    /// Set when compilation failed ([`Compiled::new`] on an unchecked expression): every
    /// evaluation returns NaN.
    error: Option<CompileError>,
}

/// Interval enclosures of `f` and its Jacobians over a box.
#[derive(Clone, Debug, PartialEq)]
pub struct IntervalJacobians {
    pub f: [Interval; 2],
    /// `jx[r][c] ⊇ {∂f_r/∂x_c}`.
    pub jx: [[Interval; 2]; 2],
    /// `jn[k][r][c] ⊇ {∂f_r/∂(x_k)_c}` for neighbour slot `k`.
    pub jn: Vec<[[Interval; 2]; 2]>,
}

/// Where an interval evaluation went wrong, for diagnostics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Trouble {
    /// The instruction is undefined somewhere on the box (log/sqrt of negatives, division by
    /// a range containing 0, a pole of tan).
    Domain(Span),
    /// The instruction's value is unbounded on the box.
    Unbounded(Span),
    /// The instruction's derivative is unbounded or undefined on the box (e.g. `sqrt` at 0).
    Slope(Span),
}

struct Builder {
    code: Vec<Instr>,
    spans: Vec<Span>,
    shared: HashMap<Instr, u32>,
    n: usize,
    /// Building the interval tape (dependency-reducing rewrites on).
    interval: bool,
}

impl Builder {
    fn push(&mut self, op: Op, vec: bool, span: Span) -> u32 {
        let ins = Instr { op, vec };
        if let Some(&r) = self.shared.get(&ins) {
            return r;
        }
        let r = self.code.len() as u32;
        self.code.push(ins);
        self.spans.push(span);
        self.shared.insert(ins, r);
        r
    }

    fn is_vec(&self, r: u32) -> bool {
        self.code.get(r as usize).is_some_and(|i| i.vec)
    }

    fn compile(&mut self, e: &DynExpr, depth: usize) -> Result<u32, CompileError> {
        if depth > MAX_DEPTH {
            return Err(CompileError::TooDeep { span: e.span });
        }
        let d = depth + 1;
        let ty_err = |m: &str| CompileError::Type {
            span: e.span,
            message: m.to_string(),
        };
        let (op, vec) = match &e.kind {
            DynKind::Const(c) => (Op::Const(c.to_bits()), false),
            DynKind::SelfPos => (Op::SelfPos, true),
            DynKind::Neighbour(k) => {
                if *k >= self.n {
                    return Err(CompileError::NeighbourSlot {
                        slot: *k,
                        n_neighbours: self.n,
                        span: e.span,
                    });
                }
                (Op::Nbr(*k as u32), true)
            }
            DynKind::Vec(a, b) => {
                let (ra, rb) = (self.compile(a, d)?, self.compile(b, d)?);
                if self.is_vec(ra) || self.is_vec(rb) {
                    return Err(ty_err("a vector literal needs two scalars"));
                }
                (Op::Vec(ra, rb), true)
            }
            DynKind::Comp(a, c) => {
                let ra = self.compile(a, d)?;
                if !self.is_vec(ra) || *c > 1 {
                    return Err(ty_err("a component of a non-vector"));
                }
                (Op::Comp(ra, *c), false)
            }
            DynKind::Neg(a) => {
                let ra = self.compile(a, d)?;
                (Op::Neg(ra), self.is_vec(ra))
            }
            DynKind::Add(a, b) | DynKind::Sub(a, b) => {
                let (ra, rb) = (self.compile(a, d)?, self.compile(b, d)?);
                if self.is_vec(ra) != self.is_vec(rb) {
                    return Err(ty_err("`+`/`-` of a scalar and a vector"));
                }
                let op = if matches!(e.kind, DynKind::Add(..)) {
                    Op::Add(ra, rb)
                } else {
                    Op::Sub(ra, rb)
                };
                (op, self.is_vec(ra))
            }
            DynKind::Mul(a, b) => {
                let (ra, rb) = (self.compile(a, d)?, self.compile(b, d)?);
                (Op::Mul(ra, rb), self.is_vec(ra) || self.is_vec(rb))
            }
            DynKind::Div(a, b) => {
                let (ra, rb) = (self.compile(a, d)?, self.compile(b, d)?);
                if !self.is_vec(ra) && self.is_vec(rb) {
                    return Err(ty_err("scalar / vector"));
                }
                (Op::Div(ra, rb), self.is_vec(ra))
            }
            DynKind::Pow(a, n) => match (&a.kind, *n, self.interval) {
                // Interval tape: sin(u)² = (1 − cos 2u)/2, cos(u)² = (1 + cos 2u)/2. The same
                // reals, but the value and, above all, the derivative sin(2u)·u' are enclosed
                // without the dependency between sin(u) and cos(u) in 2·sin(u)·cos(u)·u'.
                (DynKind::Func(f @ (Func::Sin | Func::Cos), u), 2, true) => {
                    let ru = self.compile(u, d)?;
                    let vec = self.is_vec(ru);
                    let two = self.push(Op::Const(2f64.to_bits()), false, e.span);
                    let one = self.push(Op::Const(1f64.to_bits()), false, e.span);
                    let half = self.push(Op::Const(0.5f64.to_bits()), false, e.span);
                    let u2 = self.push(Op::Mul(two, ru), vec, e.span);
                    let c2 = self.push(Op::Func(func_code(Func::Cos), u2), vec, e.span);
                    let t = if *f == Func::Sin {
                        self.push(Op::Sub(one, c2), vec, e.span)
                    } else {
                        self.push(Op::Add(one, c2), vec, e.span)
                    };
                    (Op::Mul(half, t), vec)
                }
                _ => {
                    let ra = self.compile(a, d)?;
                    (Op::Powi(ra, *n), self.is_vec(ra))
                }
            },
            DynKind::Func(f, a) => {
                let ra = self.compile(a, d)?;
                (Op::Func(func_code(*f), ra), self.is_vec(ra))
            }
            DynKind::Norm(a) => {
                let ra = self.compile(a, d)?;
                if !self.is_vec(ra) {
                    return Err(ty_err("norm of a scalar"));
                }
                (Op::Norm(ra), false)
            }
            DynKind::Dot(a, b) => {
                let (ra, rb) = (self.compile(a, d)?, self.compile(b, d)?);
                if !self.is_vec(ra) || !self.is_vec(rb) {
                    return Err(ty_err("dot of a scalar"));
                }
                (Op::Dot(ra, rb), false)
            }
        };
        let want_vec = e.ty == Ty::Vec2;
        if want_vec != vec {
            return Err(ty_err(
                "the node's recorded type does not match its operands",
            ));
        }
        Ok(self.push(op, vec, e.span))
    }
}

/// Runs the tape over number type `T`. `input(0)` is `x`, `input(k + 1)` neighbour slot `k`.
/// `regs.len() ≥ code.len()`; returns the output register.
#[inline]
fn run<T: Num, R: Regs<T> + ?Sized>(
    code: &[Instr],
    regs: &mut R,
    input: impl Fn(usize) -> [T; 2],
) -> [T; 2] {
    for (i, ins) in code.iter().enumerate() {
        // Operands always precede their use (SSA), so a read never misses on a built tape.
        let g = |r: u32| -> [T; 2] { regs.read(r) };
        let v = ins.vec;
        let out: [T; 2] = match ins.op {
            Op::Const(b) => {
                let c = T::cst(f64::from_bits(b));
                [c, c]
            }
            Op::SelfPos => input(0),
            Op::Nbr(k) => input(k as usize + 1),
            Op::Vec(a, b) => [g(a)[0], g(b)[0]],
            Op::Comp(a, c) => {
                let v = g(a)[usize::from(c & 1)];
                [v, v]
            }
            Op::Neg(a) => {
                let a = g(a);
                lanes(v, |c| a[c].neg())
            }
            Op::Add(a, b) => {
                let (a, b) = (g(a), g(b));
                lanes(v, |c| a[c].add(b[c]))
            }
            Op::Sub(a, b) => {
                let (a, b) = (g(a), g(b));
                lanes(v, |c| a[c].sub(b[c]))
            }
            // `u·u` and `dot(u, u)` as squares: the same in f64, tight in intervals.
            Op::Mul(a, b) if a == b => {
                let a = g(a);
                lanes(v, |c| a[c].sqr())
            }
            Op::Mul(a, b) => {
                let (a, b) = (g(a), g(b));
                lanes(v, |c| a[c].mul(b[c]))
            }
            Op::Div(a, b) => {
                let (a, b) = (g(a), g(b));
                lanes(v, |c| a[c].div(b[c]))
            }
            Op::Powi(a, n) => {
                let a = g(a);
                lanes(v, |c| if n == 2 { a[c].sqr() } else { a[c].powi(n) })
            }
            Op::Func(f, a) => {
                let a = g(a);
                let f = FUNCS[usize::from(f) & 7];
                lanes(v, |c| a[c].func(f))
            }
            Op::Norm(a) => {
                let a = g(a);
                let n = T::norm(a[0], a[1]);
                [n, n]
            }
            Op::Dot(a, b) if a == b => {
                let a = g(a);
                let s = a[0].sqr().add(a[1].sqr());
                [s, s]
            }
            Op::Dot(a, b) => {
                let (a, b) = (g(a), g(b));
                let s = a[0].mul(b[0]).add(a[1].mul(b[1]));
                [s, s]
            }
        };
        regs.write(i, out);
    }
    // The output is the last instruction's register (read back rather than carried through
    // the loop: a copy of every result kept on the stack cost a store-forwarding stall per
    // instruction).
    match code.len().checked_sub(1) {
        Some(last) => regs.read(last as u32),
        None => {
            let nan = T::cst(f64::NAN);
            [nan, nan]
        }
    }
}

/// Lane 0 always; lane 1 computed for a vector, copied for a scalar.
#[inline(always)]
fn lanes<T: Copy>(vec: bool, f: impl Fn(usize) -> T) -> [T; 2] {
    let l0 = f(0);
    if vec {
        [l0, f(1)]
    } else {
        [l0, l0]
    }
}

/// A register file: `read` of a register an earlier instruction wrote, `write` of
/// instruction `i`'s result.
trait Regs<T> {
    fn read(&self, r: u32) -> [T; 2];
    fn write(&mut self, i: usize, v: [T; 2]);
}

/// A register file on the stack of `N` (a power of two) registers, for tapes of at most `N`
/// instructions: indices are taken modulo `N`, which never changes a valid one and leaves no
/// bounds check in the loop.
struct Fixed<T, const N: usize>([[T; 2]; N]);

impl<T: Copy, const N: usize> Regs<T> for Fixed<T, N> {
    #[inline(always)]
    fn read(&self, r: u32) -> [T; 2] {
        self.0[(r as usize) & (N - 1)]
    }
    #[inline(always)]
    fn write(&mut self, i: usize, v: [T; 2]) {
        self.0[i & (N - 1)] = v;
    }
}

/// A register file on the heap (long tapes), also the interval checks' inspectable one.
impl<T: Num> Regs<T> for [[T; 2]] {
    #[inline]
    fn read(&self, r: u32) -> [T; 2] {
        let nan = T::cst(f64::NAN);
        self.get(r as usize).copied().unwrap_or([nan, nan])
    }
    #[inline]
    fn write(&mut self, i: usize, v: [T; 2]) {
        if let Some(slot) = self.get_mut(i) {
            *slot = v;
        }
    }
}

/// Runs the tape with a register file on the stack when it is short (tiers, so that a short
/// tape does not pay for initializing a large buffer).
#[inline]
fn run_tiered<T: Num>(code: &[Instr], input: impl Fn(usize) -> [T; 2]) -> [T; 2] {
    const { assert!(STACK_REGS.is_power_of_two()) };
    let z = T::cst(0.0);
    let n = code.len();
    if n <= 16 {
        run(code, &mut Fixed([[z, z]; 16]), input)
    } else if n <= STACK_REGS {
        run(code, &mut Fixed([[z, z]; STACK_REGS]), input)
    } else {
        run(code, &mut vec![[z, z]; n][..], input)
    }
}

/// A register of the lane-parallel `∂f/∂x` pass ([`run_jx`]): both lanes' values and both
/// tangents, `t[k][c]` being lane `c`'s derivative along `x_k`. The same numbers as a
/// `[Dual<f64, 2>; 2]` register, laid out so that each operation is a few two-wide
/// arithmetic instructions on whole fields (the `Dual` layout made the compiler store lanes
/// one by one and read them back in pairs, a store-forwarding stall per operand).
#[derive(Clone, Copy)]
struct Jx {
    v: [f64; 2],
    t: [[f64; 2]; 2],
}

const JX_ZERO: Jx = Jx {
    v: [0.0; 2],
    t: [[0.0; 2]; 2],
};

/// `[f(0), f(1)]`.
#[inline(always)]
fn l2(f: impl Fn(usize) -> f64) -> [f64; 2] {
    [f(0), f(1)]
}

impl Jx {
    #[inline(always)]
    fn constant(v: [f64; 2]) -> Jx {
        Jx { v, ..JX_ZERO }
    }

    /// Lane `c` broadcast to both lanes.
    #[inline(always)]
    fn lane(self, c: usize) -> Jx {
        Jx {
            v: [self.v[c]; 2],
            t: [[self.t[0][c]; 2], [self.t[1][c]; 2]],
        }
    }

    /// Value `v` with the tangents `slope·t` (a zero tangent stays zero), lane by lane.
    #[inline(always)]
    fn chain(v: [f64; 2], slope: [f64; 2], t: [[f64; 2]; 2]) -> Jx {
        Jx {
            v,
            t: [
                l2(|c| chain_tangent(slope[c], t[0][c])),
                l2(|c| chain_tangent(slope[c], t[1][c])),
            ],
        }
    }

    #[inline(always)]
    fn add(self, o: Jx) -> Jx {
        Jx {
            v: l2(|c| self.v[c] + o.v[c]),
            t: [
                l2(|c| self.t[0][c] + o.t[0][c]),
                l2(|c| self.t[1][c] + o.t[1][c]),
            ],
        }
    }

    #[inline(always)]
    fn sub(self, o: Jx) -> Jx {
        Jx {
            v: l2(|c| self.v[c] - o.v[c]),
            t: [
                l2(|c| self.t[0][c] - o.t[0][c]),
                l2(|c| self.t[1][c] - o.t[1][c]),
            ],
        }
    }

    #[inline(always)]
    fn mul(self, o: Jx) -> Jx {
        Jx {
            v: l2(|c| self.v[c] * o.v[c]),
            t: [
                l2(|c| mul_tangent(self.v[c], self.t[0][c], o.v[c], o.t[0][c])),
                l2(|c| mul_tangent(self.v[c], self.t[1][c], o.v[c], o.t[1][c])),
            ],
        }
    }

    #[inline(always)]
    fn div(self, o: Jx) -> Jx {
        let q = l2(|c| self.v[c] / o.v[c]);
        Jx {
            v: q,
            t: [
                l2(|c| div_tangent(q[c], self.t[0][c], o.v[c], o.t[0][c])),
                l2(|c| div_tangent(q[c], self.t[1][c], o.v[c], o.t[1][c])),
            ],
        }
    }

    #[inline(always)]
    fn sqr(self) -> Jx {
        let two_v = l2(|c| 2.0 * self.v[c]);
        Jx::chain(l2(|c| self.v[c] * self.v[c]), two_v, self.t)
    }
}

/// `f` and `∂f/∂x` in one lane-parallel forward pass over `regs` (at least `code.len()`
/// registers, a power of two; indices are taken modulo their number): the same operations on
/// the same values as the generic pass over `Dual<f64, 2>` with `x` seeded, so the same bits.
/// Both lanes are computed (a scalar's functions and powers once, then copied): a scalar
/// register holds equal lanes, and a scalar instruction reads only scalar registers, so its
/// lane 1 is its lane 0.
#[inline]
fn run_jx<const N: usize>(
    code: &[Instr],
    regs: &mut [Jx; N],
    x: [f64; 2],
    nbrs: &[[f64; 2]],
) -> ([f64; 2], [[f64; 2]; 2]) {
    let m = N - 1;
    for (i, ins) in code.iter().enumerate() {
        let g = |r: u32| regs[(r as usize) & m];
        let out = match ins.op {
            Op::Const(b) => Jx::constant([f64::from_bits(b); 2]),
            Op::SelfPos => Jx {
                v: x,
                t: [[1.0, 0.0], [0.0, 1.0]],
            },
            Op::Nbr(k) => Jx::constant(nbrs.get(k as usize).copied().unwrap_or([f64::NAN; 2])),
            Op::Vec(a, b) => {
                let (a, b) = (g(a), g(b));
                Jx {
                    v: [a.v[0], b.v[0]],
                    t: [[a.t[0][0], b.t[0][0]], [a.t[1][0], b.t[1][0]]],
                }
            }
            Op::Comp(a, c) => g(a).lane(usize::from(c & 1)),
            Op::Neg(a) => {
                let a = g(a);
                Jx {
                    v: l2(|c| -a.v[c]),
                    t: [l2(|c| -a.t[0][c]), l2(|c| -a.t[1][c])],
                }
            }
            Op::Add(a, b) => g(a).add(g(b)),
            Op::Sub(a, b) => g(a).sub(g(b)),
            Op::Mul(a, b) if a == b => g(a).sqr(),
            Op::Mul(a, b) => g(a).mul(g(b)),
            Op::Div(a, b) => g(a).div(g(b)),
            Op::Powi(a, 2) => g(a).sqr(),
            Op::Powi(_, 0) => Jx::constant([1.0; 2]),
            // A transcendental function of a scalar once, not once per (equal) lane.
            Op::Powi(a, n) => {
                let a = g(a);
                let p0 = powi_slope(a.v[0], n);
                let p1 = if ins.vec { powi_slope(a.v[1], n) } else { p0 };
                Jx::chain([p0.0, p1.0], [p0.1, p1.1], a.t)
            }
            Op::Func(f, a) => {
                let a = g(a);
                let f = FUNCS[usize::from(f) & 7];
                let p0 = func_slope(a.v[0], f);
                let p1 = if ins.vec { func_slope(a.v[1], f) } else { p0 };
                Jx::chain([p0.0, p1.0], [p0.1, p1.1], a.t)
            }
            Op::Norm(a) => {
                let a = g(a);
                let n = a.v[0].hypot(a.v[1]);
                Jx {
                    v: [n; 2],
                    t: [
                        [f64::norm_tangent(a.v[0], a.v[1], n, a.t[0][0], a.t[0][1]); 2],
                        [f64::norm_tangent(a.v[0], a.v[1], n, a.t[1][0], a.t[1][1]); 2],
                    ],
                }
            }
            // Lane 0's product plus lane 1's, as the generic pass adds them.
            Op::Dot(a, b) if a == b => {
                let p = g(a).sqr();
                p.lane(0).add(p.lane(1))
            }
            Op::Dot(a, b) => {
                let p = g(a).mul(g(b));
                p.lane(0).add(p.lane(1))
            }
        };
        regs[i & m] = out;
    }
    let out = match code.len().checked_sub(1) {
        Some(last) => regs[last & m],
        None => Jx::constant([f64::NAN; 2]),
    };
    // Row r of the Jacobian is lane r's tangents.
    (
        out.v,
        [[out.t[0][0], out.t[1][0]], [out.t[0][1], out.t[1][1]]],
    )
}

/// Dual inputs for input `input`: inputs `first .. first + K/2` are seeded, input `p`'s
/// component `c` on tangent `2·(p − first) + c`; the others are constants.
#[inline]
fn seeded<V: Num, const K: usize>(p: [V; 2], input: usize, first: usize) -> [Dual<V, K>; 2] {
    match input.checked_sub(first) {
        Some(o) if o < K / 2 => [Dual::seeded(p[0], 2 * o), Dual::seeded(p[1], 2 * o + 1)],
        _ => [Dual::constant(p[0]), Dual::constant(p[1])],
    }
}

/// The 2×2 Jacobian block on tangents `2s, 2s + 1`, as rows.
#[inline]
fn jac_of<V: Num, const K: usize>(out: [Dual<V, K>; 2], s: usize) -> [[V; 2]; 2] {
    let g = |r: usize, c: usize| out[r].d.get(2 * s + c).copied().unwrap_or(V::cst(f64::NAN));
    [[g(0, 0), g(0, 1)], [g(1, 0), g(1, 1)]]
}

/// The value and the Jacobian blocks of all `n_inputs` inputs (0 = x, k + 1 = slot k), in
/// `⌈n_inputs / (K/2)⌉` forward passes of `K` tangents.
fn jacobians_k<V: Num, const K: usize>(
    code: &[Instr],
    n_inputs: usize,
    input: &impl Fn(usize) -> [V; 2],
) -> ([V; 2], Vec<[[V; 2]; 2]>) {
    let per = (K / 2).max(1);
    let nan = V::cst(f64::NAN);
    let mut val = [nan, nan];
    let mut jacs = Vec::with_capacity(n_inputs);
    let mut first = 0;
    while first < n_inputs {
        let out = run_tiered(code, |k| seeded::<V, K>(input(k), k, first));
        if first == 0 {
            val = [out[0].v, out[1].v];
        }
        for s in 0..per.min(n_inputs - first) {
            jacs.push(jac_of(out, s));
        }
        first += per;
    }
    (val, jacs)
}

/// [`jacobians_k`] with the tangent count fitted to the number of inputs: one pass for up to
/// three neighbours, passes of four inputs beyond.
fn jacobians_all<V: Num>(
    code: &[Instr],
    n_inputs: usize,
    input: impl Fn(usize) -> [V; 2],
) -> ([V; 2], Vec<[[V; 2]; 2]>) {
    match n_inputs {
        0 | 1 => jacobians_k::<V, 2>(code, n_inputs.max(1), &input),
        2 => jacobians_k::<V, 4>(code, n_inputs, &input),
        3 => jacobians_k::<V, 6>(code, n_inputs, &input),
        _ => jacobians_k::<V, 8>(code, n_inputs, &input),
    }
}

/// Builds one tape; `interval` turns on the dependency-reducing rewrites.
fn build(
    expr: &DynExpr,
    n_neighbours: usize,
    interval: bool,
) -> Result<(Vec<Instr>, Vec<Span>), CompileError> {
    let mut b = Builder {
        code: Vec::new(),
        spans: Vec::new(),
        shared: HashMap::new(),
        n: n_neighbours,
        interval,
    };
    let out = b.compile(expr, 0)?;
    if !b.is_vec(out) {
        return Err(CompileError::NotVector { span: expr.span });
    }
    // The output is the last instruction unless it was shared with an earlier one; then
    // append a copy so that `run`'s last value is the output.
    if out as usize + 1 != b.code.len() {
        let zero = b.push(Op::Const(0f64.to_bits()), false, expr.span);
        b.code.push(Instr {
            op: Op::Add(out, zero),
            vec: true,
        });
        b.spans.push(expr.span);
    }
    Ok((b.code, b.spans))
}

impl Compiled {
    /// Compiles `expr` for an agent with `n_neighbours` neighbour slots.
    ///
    /// The expression is expected to be checked (see [`DynExpr`]); one that is not compiles
    /// to a tape whose every evaluation is NaN, and [`Compiled::error`] says why. Use
    /// [`Compiled::try_new`] to get the error instead.
    pub fn new(expr: &DynExpr, n_neighbours: usize) -> Compiled {
        match Compiled::try_new(expr, n_neighbours) {
            Ok(c) => c,
            Err(e) => Compiled {
                code: Vec::new(),
                icode: Vec::new(),
                ispans: Vec::new(),
                n_neighbours,
                error: Some(e),
            },
        }
    }

    /// The coupling term of a checked agent, with its neighbour slots.
    pub fn for_agent(agent: &crate::model::Agent) -> Compiled {
        Compiled::new(&agent.dynamics.coupling, agent.neighbours.len())
    }

    /// Compiles `expr`, or says why it violates the typing rules of [`DynExpr`] or the slots.
    pub fn try_new(expr: &DynExpr, n_neighbours: usize) -> Result<Compiled, CompileError> {
        let (code, _) = build(expr, n_neighbours, false)?;
        let (icode, ispans) = build(expr, n_neighbours, true)?;
        Ok(Compiled {
            code,
            icode,
            ispans,
            n_neighbours,
            error: None,
        })
    }

    /// Why compilation failed, for a tape built by [`Compiled::new`] from an unchecked
    /// expression.
    pub fn error(&self) -> Option<&CompileError> {
        self.error.as_ref()
    }

    pub fn n_neighbours(&self) -> usize {
        self.n_neighbours
    }

    /// Number of instructions.
    pub fn len(&self) -> usize {
        self.code.len()
    }

    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// `f(x, x̄)`. Non-finite components signal a domain problem (log of a negative, division
    /// by zero, ...) or a missing neighbour (`nbrs` shorter than the slots used); check with
    /// `is_finite`. Never panics.
    pub fn eval(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [f64; 2] {
        if self.error.is_some() {
            return [f64::NAN; 2];
        }
        run_tiered(&self.code, |k| Self::point_input(x, nbrs, k))
    }

    /// The input positions: 0 = x, k + 1 = neighbour slot k (NaN when missing).
    #[inline]
    fn point_input(x: [f64; 2], nbrs: &[[f64; 2]], k: usize) -> [f64; 2] {
        if k == 0 {
            x
        } else {
            nbrs.get(k - 1).copied().unwrap_or([f64::NAN; 2])
        }
    }

    /// `∂f/∂x` as rows (`jac[r][c] = ∂f_r/∂x_c`), by forward-mode AD (one pass, two tangents).
    /// Where `f` is not differentiable the result may be non-finite (`sqrt` at 0, `log` at 0),
    /// except at the kinks of `abs` and `norm`, where the slope 0 (an element of the Clarke
    /// gradient) is used.
    pub fn jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [[f64; 2]; 2] {
        self.eval_jacobian_x(x, nbrs).1
    }

    /// `(f, ∂f/∂x)` from the one forward pass of [`Compiled::jacobian_x`] (the duals carry the
    /// value), bit for bit the values `eval` and `jacobian_x` give.
    pub fn eval_jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> ([f64; 2], [[f64; 2]; 2]) {
        if self.error.is_some() {
            return ([f64::NAN; 2], [[f64::NAN; 2]; 2]);
        }
        match self.code.len() {
            0..=16 => run_jx(&self.code, &mut [JX_ZERO; 16], x, nbrs),
            17..=STACK_REGS => run_jx(&self.code, &mut [JX_ZERO; STACK_REGS], x, nbrs),
            _ => self.eval_jacobian_x_dual(x, nbrs),
        }
    }

    /// [`Compiled::eval_jacobian_x`] by the generic pass over `Dual<f64, 2>` (long tapes, and
    /// the reference the lane-parallel pass is tested against).
    fn eval_jacobian_x_dual(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> ([f64; 2], [[f64; 2]; 2]) {
        let out = run_tiered(&self.code, |k| {
            seeded::<f64, 2>(Self::point_input(x, nbrs, k), k, 0)
        });
        ([out[0].v, out[1].v], jac_of(out, 0))
    }

    /// `∂f/∂x_k` for each neighbour slot `k`, as rows.
    pub fn jacobian_nbr(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> Vec<[[f64; 2]; 2]> {
        self.eval_with_jacobians(x, nbrs).2
    }

    /// `(f, ∂f/∂x, [∂f/∂x_k])` in one forward pass with `2·(N + 1)` tangents (for N ≤ 3;
    /// passes of four inputs beyond).
    #[allow(clippy::type_complexity)]
    pub fn eval_with_jacobians(
        &self,
        x: [f64; 2],
        nbrs: &[[f64; 2]],
    ) -> ([f64; 2], [[f64; 2]; 2], Vec<[[f64; 2]; 2]>) {
        if self.error.is_some() {
            let j = [[f64::NAN; 2]; 2];
            return ([f64::NAN; 2], j, vec![j; self.n_neighbours]);
        }
        let (f, mut jacs) = jacobians_all::<f64>(&self.code, self.n_neighbours + 1, |k| {
            Self::point_input(x, nbrs, k)
        });
        let jx = if jacs.is_empty() {
            [[f64::NAN; 2]; 2]
        } else {
            jacs.remove(0)
        };
        (f, jx, jacs)
    }

    /// A sound enclosure of `f` over the box `x × nbrs` (outward rounding).
    pub fn eval_interval(&self, x: [Interval; 2], nbrs: &[[Interval; 2]]) -> [Interval; 2] {
        if self.error.is_some() {
            return [Interval::ENTIRE.div(Interval::point(0.0)); 2];
        }
        run_tiered(&self.icode, |k| interval_input(k, x, nbrs))
    }

    /// Sound enclosures of `f` and of its Jacobians over the box `x × nbrs`, by forward-mode
    /// AD over intervals (one pass for N ≤ 3).
    pub fn jacobians_interval(
        &self,
        x: [Interval; 2],
        nbrs: &[[Interval; 2]],
    ) -> IntervalJacobians {
        if self.error.is_some() {
            let e = Interval::ENTIRE.div(Interval::point(0.0));
            let j = [[e; 2]; 2];
            return IntervalJacobians {
                f: [e; 2],
                jx: j,
                jn: vec![j; self.n_neighbours],
            };
        }
        let (f, mut jacs) = jacobians_all::<Interval>(&self.icode, self.n_neighbours + 1, |k| {
            interval_input(k, x, nbrs)
        });
        let e = Interval::ENTIRE.div(Interval::point(0.0));
        let jx = if jacs.is_empty() {
            [[e; 2]; 2]
        } else {
            jacs.remove(0)
        };
        IntervalJacobians { f, jx, jn: jacs }
    }

    /// The first instruction (in evaluation order) whose interval value or derivative goes
    /// wrong on the box, with its span; `None` when all are bounded and defined.
    pub fn trouble(&self, x: [Interval; 2], nbrs: &[[Interval; 2]]) -> Option<Trouble> {
        if let Some(e) = &self.error {
            let span = match e {
                CompileError::NeighbourSlot { span, .. }
                | CompileError::Type { span, .. }
                | CompileError::NotVector { span }
                | CompileError::TooDeep { span } => *span,
            };
            return Some(Trouble::Domain(span));
        }
        let n = self.icode.len();
        let mut first: Option<(usize, Trouble)> = None;
        for seed in 0..=self.n_neighbours {
            let z = Dual::<Interval, 2>::constant(Interval::point(0.0));
            let mut regs = vec![[z, z]; n];
            run(&self.icode, &mut regs[..], |k| {
                seeded::<Interval, 2>(interval_input(k, x, nbrs), k, seed)
            });
            for (i, (r, ins)) in regs.iter().zip(&self.icode).enumerate() {
                if first.is_some_and(|(j, _)| j <= i) {
                    break;
                }
                let lanes = if ins.vec { &r[..] } else { &r[..1] };
                let span = self.ispans.get(i).copied().unwrap_or_default();
                let t = if lanes.iter().any(|l| l.v.domain_error) {
                    Some(Trouble::Domain(span))
                } else if lanes.iter().any(|l| !l.v.is_bounded()) {
                    Some(Trouble::Unbounded(span))
                } else if lanes.iter().any(|l| l.d.iter().any(|d| !d.is_bounded())) {
                    Some(Trouble::Slope(span))
                } else {
                    None
                };
                if let Some(t) = t {
                    first = Some((i, t));
                    break;
                }
            }
        }
        first.map(|(_, t)| t)
    }
}

fn interval_input(k: usize, x: [Interval; 2], nbrs: &[[Interval; 2]]) -> [Interval; 2] {
    if k == 0 {
        x
    } else {
        let bad = Interval::ENTIRE.div(Interval::point(0.0));
        nbrs.get(k - 1).copied().unwrap_or([bad, bad])
    }
}

impl Coupling for Compiled {
    fn eval(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [f64; 2] {
        Compiled::eval(self, x, nbrs)
    }

    fn jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> [[f64; 2]; 2] {
        Compiled::jacobian_x(self, x, nbrs)
    }

    fn eval_jacobian_x(&self, x: [f64; 2], nbrs: &[[f64; 2]]) -> ([f64; 2], [[f64; 2]; 2]) {
        Compiled::eval_jacobian_x(self, x, nbrs)
    }
}

/// All components finite (a convenience for callers of [`Compiled::eval`] and the Jacobians).
pub fn all_finite<const N: usize>(v: [f64; N]) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// All entries finite.
pub fn jac_finite(j: &[[f64; 2]; 2]) -> bool {
    j.iter().flatten().all(|c| c.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::build::*;

    /// Expressions with every instruction, scalar and vector forms, zero tangents meeting
    /// infinite or undefined values, and tapes for both stack tiers.
    fn family() -> Vec<DynExpr> {
        let s0 = comp(x(), 0);
        let s1 = comp(sub(x(), nbr(0)), 1);
        let mut out = vec![
            paper_coupled(),
            paper_linear(),
            add(mul(cst(-2.0), x()), nbr(1)),
            neg(x()),
            mul(x(), x()),
            mul(s0.clone(), x()),
            mul(x(), nbr(0)),
            mul(cst(0.0), nbr(0)),
            div(x(), s1.clone()),
            div(nbr(0), add(s0.clone(), cst(1.0))),
            div(cvec(1.0, 2.0), s0.clone()),
            pow(x(), 3),
            pow(x(), -2),
            pow(x(), 0),
            mul(pow(s0.clone(), 3), x()),
            mul(pow(s1.clone(), -1), nbr(1)),
            pow(sub(x(), nbr(0)), 2),
            vec2(s1.clone(), mul(s0.clone(), s1.clone())),
            vec2(cst(0.0), s0.clone()),
            mul(norm(x()), x()),
            mul(norm(sub(x(), x())), x()),
            mul(dot(x(), x()), nbr(0)),
            mul(dot(x(), nbr(1)), x()),
            add(mul(dot(nbr(0), nbr(1)), x()), nbr(0)),
            mul(cst(f64::INFINITY), nbr(0)),
            mul(div(cst(1.0), cst(0.0)), x()),
            mul(cst(f64::NAN), x()),
            consensus(&[0, 1], 0.5),
        ];
        for f in FUNCS {
            out.push(func(f, x()));
            out.push(mul(func(f, s0.clone()), nbr(0)));
            out.push(add(func(f, sub(x(), nbr(0))), nbr(1)));
            out.push(mul(func(f, comp(nbr(1), 0)), x()));
        }
        // Long tapes: the 64-register tier and the heap.
        for m in [12, 40, 70] {
            let e = (0..m)
                .map(|i| sin(add(mul(cst(0.1 * (i + 1) as f64), x()), nbr(0))))
                .reduce(add);
            out.extend(e);
        }
        out
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn the_lane_parallel_jacobian_pass_gives_the_dual_pass_bits() {
        let special = [0.0, -0.0, 1.0, -1.0, f64::INFINITY, f64::NAN, 1e-300];
        let mut tiers = [false; 3];
        for e in family() {
            let c = Compiled::new(&e, 2);
            assert!(c.error().is_none(), "{:?}", c.error());
            tiers[match c.len() {
                0..=16 => 0,
                17..=STACK_REGS => 1,
                _ => 2,
            }] = true;
            // Points spread over [−3, 3]² (an irrational rotation), then the special values.
            let p = |i: f64| [3.0 * (1.7 * i).sin(), 3.0 * (2.3 * i + 0.4).cos()];
            let mut points: Vec<([f64; 2], [[f64; 2]; 2])> = (0..40)
                .map(f64::from)
                .map(|i| (p(i), [p(i + 100.0), p(i + 200.0)]))
                .collect();
            for &a in &special {
                for &b in &special {
                    points.push(([a, b], [[b, a], [1.0, 0.5]]));
                    points.push(([0.5, -0.25], [[a, b], [b, a]]));
                }
            }
            for (x, n) in points {
                let (v, j) = c.eval_jacobian_x(x, &n);
                let (vd, jd) = c.eval_jacobian_x_dual(x, &n);
                let all = v.iter().chain(j.iter().flatten());
                let all_d = vd.iter().chain(jd.iter().flatten());
                assert!(
                    all.zip(all_d).all(|(a, b)| same(*a, *b)),
                    "tape {c:?} at x = {x:?}, nbrs = {n:?}: {v:?} {j:?} vs {vd:?} {jd:?}"
                );
            }
            // A missing neighbour is NaN in both.
            let (v, _) = c.eval_jacobian_x([0.1, 0.2], &[]);
            let (vd, _) = c.eval_jacobian_x_dual([0.1, 0.2], &[]);
            assert!(v.iter().zip(&vd).all(|(a, b)| same(*a, *b)));
        }
        assert_eq!(tiers, [true; 3], "every register-file tier is exercised");
    }
}
