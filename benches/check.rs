//! Benchmark of `check::check` on generated specs of 10, 100 and 1000 agents.
//!
//! The agents stand on a square lattice of cell centres 9 apart horizontally and 6√3 ≈ 10.4
//! apart vertically, with sensing radius 11, so each is coupled to its left/right/up/down
//! lattice neighbours (sparse coupling, up to 4 neighbours each) and names one of them in
//! its dynamics. Each has one label (a cell next to its start) and a task
//! `F[0, 30] goal && G F goal`. The workspace grows with the team (39 000 cells at 1000 agents).
//!
//! Run: `cargo bench --bench check`. Prints a table of the median time over several runs.

use std::fmt::Write as _;
use std::time::Instant;

fn spec(n: usize) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(side);
    let mut s = String::new();
    let xmax = 9.0 * (side as f64 - 1.0) + 5.0;
    let ymax = 6.0 * 3f64.sqrt() * (rows as f64 - 1.0) + 5.0;
    let _ = writeln!(
        s,
        "workspace {{ bounds = [-5, {xmax}] x [-5, {ymax}]; hex_side = 1; }}"
    );
    let _ = writeln!(s, "timing {{ step = 3; sample = 0.25; }}");
    let _ = writeln!(s, "controller {{ Q = diag(1, 1); R = diag(1, 1); }}");
    for k in 0..n {
        let (i, j) = (k % side, k / side);
        // Axial cell (6i, 6j - 3i) has centre (9i, 6√3 j).
        let (q, r) = (6 * i as i64, 6 * j as i64 - 3 * i as i64);
        let partner = if i > 0 {
            Some(k - 1)
        } else if j > 0 {
            Some(k - side)
        } else {
            None
        };
        let coupling = match partner {
            Some(p) => format!(" + 0.1 * (a{p} - x)"),
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "agent a{k} {{\n  start = ({x}, {j} * 12 * rh);\n  sensing = 11;\n  umax = 20;\n  \
             label goal{k} = cells ({q1}, {r});\n  dynamics = -x{coupling} + u;\n  task = F[0, 30] goal{k} && G F goal{k};\n}}",
            x = 9 * i,
            q1 = q + 1,
        );
    }
    s
}

fn main() {
    println!("| agents | spec bytes | cells | parse (median) | check incl. parse (median) | check per agent |");
    println!("|---:|---:|---:|---:|---:|---:|");
    for n in [10usize, 100, 1000, 3000] {
        let src = spec(n);
        let reps = if n >= 1000 { 7 } else { 21 };
        let mut times = Vec::new();
        let mut cells = 0;
        let mut parse_times = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            let (file, d) = mitlc::syntax::parse(&src);
            parse_times.push(t.elapsed().as_secs_f64());
            assert!(d.is_empty() && file.items.len() == n + 3);
        }
        parse_times.sort_by(f64::total_cmp);
        for _ in 0..reps {
            let t = Instant::now();
            let out = mitlc::check::check(&src);
            times.push(t.elapsed().as_secs_f64());
            match &out.model {
                Some(m) => {
                    assert_eq!(m.agents.len(), n);
                    cells = m.grid.len();
                }
                None => panic!(
                    "generated spec does not check: {:?}",
                    out.diagnostics.iter().take(3).collect::<Vec<_>>()
                ),
            }
        }
        times.sort_by(f64::total_cmp);
        let med = times[times.len() / 2];
        println!(
            "| {n} | {} | {cells} | {:.2} ms | {:.2} ms | {:.1} µs |",
            src.len(),
            parse_times[parse_times.len() / 2] * 1e3,
            med * 1e3,
            med * 1e6 / n as f64
        );
    }
}
