//! Dynamics benchmark: tape evaluation, forward-mode Jacobians, interval enclosures, bounds and
//! RK4 on the paper's coupling `−2x + a + b − sin(x − a)²`. `cargo bench --bench dynamics`.

use mitlc::dynamics::build::*;
use mitlc::dynamics::{bounds, local_domains, rk4_team, Compiled, Coupling, Interval};
use mitlc::geometry::{Dir, Grid, Hex};
use std::hint::black_box;
use std::time::Instant;

/// On-CPU time of this thread in ns (Linux `schedstat`), so that the figures do not depend on
/// how loaded the shared machine is; `None` elsewhere.
fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn time(name: &str, iters: u64, mut f: impl FnMut(u64)) {
    // Warm-up.
    for i in 0..iters / 10 + 1 {
        f(i);
    }
    let c0 = cpu_ns();
    let t = Instant::now();
    for i in 0..iters {
        f(i);
    }
    let wall = t.elapsed().as_nanos() as f64 / iters as f64;
    let cpu = match (c0, cpu_ns()) {
        (Some(a), Some(b)) => format!("{:.1}", (b - a) as f64 / iters as f64),
        _ => "-".to_string(),
    };
    println!("| {name:<38} | {iters:>10} | {wall:>10.1} | {cpu:>10} |");
}

fn main() {
    let c = Compiled::new(&paper_coupled(), 2);
    let nb = [[1.0, 2.0], [-0.5, 0.25]];
    println!("tape length: {} instructions", c.len());
    println!(
        "| {:<38} | {:>10} | {:>10} | {:>10} |",
        "operation", "iterations", "wall ns", "cpu ns"
    );
    println!("|{:-<40}|{:-<12}|{:-<12}|{:-<12}|", "", "", "", "");
    time("eval", 2_000_000, |i| {
        let x = [i as f64 * 1e-6, 0.3];
        black_box(c.eval(black_box(x), black_box(&nb)));
    });
    time("jacobian_x", 1_000_000, |i| {
        let x = [i as f64 * 1e-6, 0.3];
        black_box(c.jacobian_x(black_box(x), black_box(&nb)));
    });
    time("eval_with_jacobians (N = 2)", 500_000, |i| {
        let x = [i as f64 * 1e-6, 0.3];
        black_box(c.eval_with_jacobians(black_box(x), black_box(&nb)));
    });
    let iv = |a: f64, b: f64| Interval::new(a, b);
    let ix = [iv(-1.0, 1.0), iv(0.0, 2.0)];
    let inb = [[iv(1.0, 3.0), iv(-1.0, 0.0)], [iv(4.0, 5.0), iv(2.0, 3.0)]];
    time("eval_interval", 500_000, |_| {
        black_box(c.eval_interval(black_box(ix), black_box(&inb)));
    });
    time("jacobians_interval (N = 2)", 200_000, |_| {
        black_box(c.jacobians_interval(black_box(ix), black_box(&inb)));
    });
    let grid = Grid::new([-10.0, 10.0], [-10.0, 10.0], 1.0);
    let (xd, nd) = local_domains(
        &grid,
        Hex::new(0, 5),
        Dir::S,
        &[Hex::new(-4, -2), Hex::new(5, -6)],
    );
    time("bounds (default budget, 48 splits)", 200, |_| {
        black_box(bounds(&c, black_box(xd), black_box(&nd)).ok());
    });
    let lin = Compiled::new(&paper_linear(), 2);
    let refs: [&dyn Coupling; 3] = [&c, &c, &lin];
    let slots = vec![vec![1, 2], vec![0, 2], vec![0, 1]];
    let mut xs = [[0.0, 8.66], [-6.0, -6.93], [7.5, -6.06]];
    let us = [[0.1, 0.0], [0.0, 0.1], [0.0, 0.0]];
    time("rk4_team step (3 agents)", 200_000, |_| {
        rk4_team(&refs, &slots, black_box(&mut xs), &us, 1e-3);
    });
}
