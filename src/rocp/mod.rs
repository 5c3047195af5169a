//! The robust optimal control problem of Sec. IV-A (eq. 8), solved by sequential convex
//! programming with clarabel (SEMANTICS §6).
