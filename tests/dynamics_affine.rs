//! Structural detection of affine couplings.

use mitlc::dynamics::build::*;
use mitlc::dynamics::{affine_form, is_affine, Compiled};

#[test]
fn affine_shapes_are_recognised_with_their_coefficients() {
    // 0.5·(x₀ − x) + dot((1, 2), x)·(0, 1) + (3, 4)/2 − (1, 1)·norm((3, 4)).
    let e = sub(
        add(
            add(
                mul(cst(0.5), sub(nbr(0), x())),
                mul(dot(cvec(1.0, 2.0), x()), cvec(0.0, 1.0)),
            ),
            div(cvec(3.0, 4.0), cst(2.0)),
        ),
        mul(cvec(1.0, 1.0), norm(cvec(3.0, 4.0))),
    );
    assert!(is_affine(&e));
    let (a, b, c) = affine_form(&e, 1).unwrap();
    assert_eq!(a, [[-0.5, 0.0], [1.0, 1.5]]);
    assert_eq!(b, vec![[[0.5, 0.0], [0.0, 0.5]]]);
    assert_eq!(c, [1.5 - 5.0, 2.0 - 5.0]);
    // The form reproduces the compiled function.
    let compiled = Compiled::new(&e, 1);
    let (x0, n0) = ([0.7, -1.1], [2.0, 0.5]);
    let f = compiled.eval(x0, &[n0]);
    for r in 0..2 {
        let v = a[r][0] * x0[0] + a[r][1] * x0[1] + b[0][r][0] * n0[0] + b[0][r][1] * n0[1] + c[r];
        assert!((f[r] - v).abs() < 1e-12);
    }
    // Constant functions of constants, powers 0 and 1, components and literals.
    let e = vec2(
        add(comp(x(), 1), sin(cst(0.0))),
        mul(pow(comp(nbr(1), 0), 1), comp(pow(x(), 0), 1)),
    );
    let (a, b, c) = affine_form(&e, 2).unwrap();
    assert_eq!(a, [[0.0, 1.0], [0.0, 0.0]]);
    assert_eq!(b, vec![[[0.0; 2]; 2], [[0.0, 0.0], [1.0, 0.0]]]);
    assert_eq!(c, [0.0, 0.0]);
}

#[test]
fn non_affine_shapes_are_rejected() {
    let d = || sub(nbr(0), x());
    for e in [
        paper_coupled(),
        mul(x(), nbr(0)),
        mul(comp(x(), 0), x()),
        pow(x(), 2),
        sin(x()),
        mul(norm(d()), d()),
        div(cvec(1.0, 1.0), comp(x(), 0)),
        div(x(), cst(0.0)),
        mul(cvec(1.0, 1.0), log(cst(-1.0))),
    ] {
        assert!(!is_affine(&e), "{e:?}");
    }
    // Neighbour slots beyond n_neighbours extend the list; a scalar is not a coupling.
    let (_, b, _) = affine_form(&nbr(2), 1).unwrap();
    assert_eq!(b.len(), 3);
    assert!(affine_form(&comp(x(), 0), 0).is_none());
}
