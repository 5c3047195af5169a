//! Regions: AST to `geometry::Shape`, and shapes to cells.

use super::consts::CVal;
use super::{Checker, RegionState};
use crate::ast::{Point, Region, RegionKind};
use crate::diag::Diagnostic;
use crate::geometry::{Grid, Hex, Shape};
use crate::span::Span;
use num_traits::ToPrimitive;

impl<'a> Checker<'a> {
    /// The shape of a region; `None` after an error.
    pub fn shape(&mut self, r: &Region) -> Option<Shape> {
        match &r.kind {
            RegionKind::Cells(ps) => {
                let mut out = Vec::new();
                let mut ok = true;
                for p in ps {
                    match self.cell(p) {
                        Some(h) => out.push(h),
                        None => ok = false,
                    }
                }
                ok.then_some(Shape::Cells(out))
            }
            RegionKind::Box(es) => {
                let v: Vec<Option<f64>> = es
                    .iter()
                    .map(|e| self.eval_const(e).map(CVal::to_f64))
                    .collect();
                let [Some(x0), Some(x1), Some(y0), Some(y1)] = v[..] else {
                    return None;
                };
                if x0 > x1 || y0 > y1 {
                    let (span, lo, hi) = if x0 > x1 {
                        (es[0].span.join(es[1].span), x0, x1)
                    } else {
                        (es[2].span.join(es[3].span), y0, y1)
                    };
                    self.err(
                        Diagnostic::error("E0334", "the box is reversed")
                            .at(
                                span,
                                format!("[{lo}, {hi}] has its lower bound above its upper bound"),
                            )
                            .with_help("write `box [X0, X1] x [Y0, Y1]` with X0 ≤ X1 and Y0 ≤ Y1"),
                    );
                    return None;
                }
                Some(Shape::Box {
                    x: [x0, x1],
                    y: [y0, y1],
                })
            }
            RegionKind::Disk { center, radius } => {
                let c = self.point(center);
                let rad = self.eval_const(radius).map(CVal::to_f64);
                let (c, rad) = (c?, rad?);
                if rad.is_nan() || rad <= 0.0 {
                    self.err(
                        Diagnostic::error("E0333", "the radius of a disk must be positive")
                            .at(radius.span, format!("is {rad}")),
                    );
                    return None;
                }
                Some(Shape::Disk {
                    center: c,
                    radius: rad,
                })
            }
            RegionKind::Polygon(ps) => {
                let mut vs = Vec::new();
                let mut ok = true;
                for p in ps {
                    match self.point(p) {
                        Some(v) => vs.push(v),
                        None => ok = false,
                    }
                }
                if ps.len() < 3 {
                    self.err(
                        Diagnostic::error("E0332", "a polygon needs at least three vertices")
                            .at(r.span, format!("{} vertices", ps.len()))
                            .with_help("use `disk` or `box` for simpler shapes"),
                    );
                    return None;
                }
                ok.then_some(Shape::Polygon(vs))
            }
            RegionKind::Name(id) => {
                if let Some(&i) = self.region_index.get(&id.name) {
                    return self.named_region(i, id.span);
                }
                let mut d = Diagnostic::error("E0110", format!("unknown region `{}`", id.name))
                    .at(id.span, "no region of this name");
                if self.let_index.contains_key(&id.name) {
                    d = d.with_note(format!("`{}` is a constant, not a region", id.name));
                } else if self.agent_index.contains_key(&id.name) {
                    d = d.with_note(format!("`{}` is an agent, not a region", id.name));
                } else if let Some(s) = crate::suggest::suggest(
                    &id.name,
                    self.region_items.iter().map(|r| r.name.name.as_str()),
                ) {
                    d = d.with_help(format!("did you mean `{s}`?"));
                } else {
                    d = d.with_help("define it with `region NAME = ...;`");
                }
                self.err(d);
                None
            }
            RegionKind::Union(parts) => {
                let mut out = Vec::new();
                let mut ok = true;
                for p in parts {
                    match self.shape(p) {
                        Some(s) => out.push(s),
                        None => ok = false,
                    }
                }
                ok.then_some(Shape::Union(out))
            }
        }
    }

    /// A named region's shape, evaluated once; cycles are E0111.
    pub fn named_region(&mut self, i: usize, use_span: Span) -> Option<Shape> {
        if let Some(u) = self.region_used.get_mut(i) {
            *u = true;
        }
        self.region_body(i, use_span)
    }

    /// A named region's shape without marking it used.
    pub fn region_body(&mut self, i: usize, use_span: Span) -> Option<Shape> {
        let item = self.region_items.get(i).copied()?;
        match self.region_state.get(i).cloned()? {
            RegionState::Done(s) => Some(s),
            RegionState::Failed => None,
            RegionState::InProgress => {
                self.err(
                    Diagnostic::error(
                        "E0111",
                        format!("region `{}` is defined in terms of itself", item.name.name),
                    )
                    .at(use_span, "used here while it is being defined")
                    .with_label(item.name.span, "defined here"),
                );
                self.region_state[i] = RegionState::Failed;
                None
            }
            RegionState::Todo => {
                if self.def_depth >= super::MAX_DEF_DEPTH {
                    self.err(super::too_deep(item.name.span, use_span));
                    self.region_state[i] = RegionState::Failed;
                    return None;
                }
                self.region_state[i] = RegionState::InProgress;
                self.def_depth += 1;
                let s = self.shape(&item.region);
                self.def_depth -= 1;
                let failed = matches!(self.region_state[i], RegionState::Failed);
                match s {
                    Some(s) if !failed => {
                        self.region_state[i] = RegionState::Done(s.clone());
                        Some(s)
                    }
                    _ => {
                        self.region_state[i] = RegionState::Failed;
                        None
                    }
                }
            }
        }
    }

    fn point(&mut self, p: &Point) -> Option<[f64; 2]> {
        let x = self.eval_const(&p.x).map(CVal::to_f64);
        let y = self.eval_const(&p.y).map(CVal::to_f64);
        Some([x?, y?])
    }

    fn cell(&mut self, p: &Point) -> Option<Hex> {
        let q = self.eval_const(&p.x);
        let r = self.eval_const(&p.y);
        let (q, r) = (q?, r?);
        let as_int = |v: CVal| match v {
            CVal::Exact(x) if x.is_integer() => x.to_integer().to_i32(),
            _ => None,
        };
        match (as_int(q), as_int(r)) {
            (Some(q), Some(r)) if q.abs() < 1 << 28 && r.abs() < 1 << 28 => Some(Hex::new(q, r)),
            _ => {
                self.err(
                    Diagnostic::error("E0319", "cell coordinates must be whole numbers")
                        .at(p.span, "not an axial coordinate pair (q, r) of whole numbers below 2²⁸ in magnitude")
                        .with_note(
                            "`cells` takes axial coordinates; use `disk` or `box` for positions",
                        ),
                );
                None
            }
        }
    }

    /// The cells of the grid whose centre lies in `shape`, sorted and deduplicated. Equal to
    /// `Grid::cells_in`, but shapes only look at the cells near their bounding box.
    pub fn cells_of(&self, shape: &Shape) -> Vec<Hex> {
        let Some(grid) = self.grid.as_ref() else {
            return Vec::new();
        };
        cells_near(grid, shape)
    }
}

fn bbox(shape: &Shape) -> Option<([f64; 2], [f64; 2])> {
    match shape {
        Shape::Box { x, y } => Some((*x, *y)),
        Shape::Disk { center, radius } => Some((
            [center[0] - radius, center[0] + radius],
            [center[1] - radius, center[1] + radius],
        )),
        Shape::Polygon(vs) => {
            let mut x = [f64::INFINITY, f64::NEG_INFINITY];
            let mut y = [f64::INFINITY, f64::NEG_INFINITY];
            for v in vs {
                x = [x[0].min(v[0]), x[1].max(v[0])];
                y = [y[0].min(v[1]), y[1].max(v[1])];
            }
            Some((x, y))
        }
        Shape::Cells(_) | Shape::Union(_) => None,
    }
}

pub(crate) fn cells_near(grid: &Grid, shape: &Shape) -> Vec<Hex> {
    let mut out: Vec<Hex> = match shape {
        Shape::Cells(hs) => hs.iter().copied().filter(|h| grid.contains(*h)).collect(),
        Shape::Union(parts) => parts.iter().flat_map(|s| cells_near(grid, s)).collect(),
        _ => {
            let Some((bx, by)) = bbox(shape) else {
                return Vec::new();
            };
            let (wx, wy) = grid.bounds();
            let scale = 1.0
                + wx[0]
                    .abs()
                    .max(wx[1].abs())
                    .max(wy[0].abs())
                    .max(wy[1].abs());
            let m = 1e-6 * scale;
            let x = [bx[0].max(wx[0]) - m, bx[1].min(wx[1]) + m];
            let y = [by[0].max(wy[0]) - m, by[1].min(wy[1]) + m];
            if !(x[0] <= x[1] && y[0] <= y[1]) {
                return Vec::new();
            }
            let sub = Grid::new(x, y, grid.side());
            sub.cells_in(shape)
                .into_iter()
                .filter(|h| grid.contains(*h))
                .collect()
        }
    };
    out.sort();
    out.dedup();
    out
}
