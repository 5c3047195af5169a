//! Completeness of the search: on small instances (uncoupled and coupled, tasks with F, G, U and
//! a two-set recurrence), the search's verdict and lasso shape (prefix, cycle) equal those of
//! an independent, exhaustive brute-force search over the same abstraction, and every plan
//! passes the independent re-check.

#![allow(clippy::needless_range_loop, clippy::vec_init_then_push)]

use mitlc::abstraction::{Abstraction, GeometricOracle, TransitionKey, TransitionOracle};
use mitlc::geometry::{Dir, Hex};
use mitlc::mitl::TimedAutomaton;
use mitlc::model::Model;
use mitlc::rational::{q, ratio, Q};
use mitlc::search::testing::*;
use mitlc::search::{recheck, search, SearchLimits, SearchOutcome, Strategy};
use std::collections::{BTreeMap, HashMap, VecDeque};

type JState = (bool, Vec<Hex>, Vec<TestState>);
/// A node of the layered graph: joint state id, sets visited.
type Node = (usize, u64);

/// Components of the neighbour graph, computed here independently.
fn comps(model: &Model) -> Vec<Vec<usize>> {
    let n = model.agents.len();
    let mut seen = vec![false; n];
    let mut out = Vec::new();
    for s in 0..n {
        if seen[s] {
            continue;
        }
        let mut c = vec![s];
        seen[s] = true;
        let mut i = 0;
        while i < c.len() {
            let a = c[i];
            i += 1;
            for b in 0..n {
                let linked = model.agents[a].neighbours.contains(&b)
                    || model.agents[b].neighbours.contains(&a);
                if linked && !seen[b] {
                    seen[b] = true;
                    c.push(b);
                }
            }
        }
        c.sort();
        out.push(c);
    }
    out
}

fn letter(model: &Model, agent: usize, aut: &TestTask, cell: Hex) -> u64 {
    let mut l = 0;
    for (k, name) in aut.props().iter().enumerate() {
        if model.agents[agent]
            .props
            .iter()
            .any(|p| &p.name == name && p.cells.contains(&cell))
        {
            l |= 1 << k;
        }
    }
    l
}

/// The preferred lasso as the brute force finds it: shape and each agent's cells.
#[derive(Debug, PartialEq)]
struct Lasso {
    l: usize,
    c: usize,
    cells: Vec<Vec<Hex>>,
}

/// Brute force: the whole reachable joint product of a component, its SCCs, and the smallest
/// (loop start, cycle length) over all accepting lassos. `None`: no accepting lasso.
fn brute(
    model: &Model,
    comp: &[usize],
    tasks: &[TestTask],
    oracle: &dyn TransitionOracle,
) -> Option<Lasso> {
    let grid = &model.grid;
    let off_centre = comp.iter().any(|&g| {
        let a = &model.agents[g];
        let c = grid.center(a.start_cell);
        (c[0] - a.start[0]).abs() > 1e-9 || (c[1] - a.start[1]).abs() > 1e-9
    });
    let mut shift = Vec::new();
    let mut total = 0;
    for &g in comp {
        shift.push(total);
        total += tasks[g].acceptance_sets();
    }
    let full: u64 = (1u64 << total) - 1;
    let acc = |s: &JState| -> u64 {
        let mut m = 0;
        for (a, &g) in comp.iter().enumerate() {
            m |= tasks[g].accepting(&s.2[a]) << shift[a];
        }
        m
    };
    let inits = initial_states(model, comp, tasks, off_centre);
    let p = explore(inits, |s| joint_successors(model, comp, tasks, oracle, s));
    let n = p.states.len();
    assert!(n < 400_000, "brute force instance too large: {n}");
    let accs: Vec<u64> = p.states.iter().map(acc).collect();
    let (scc, nscc) = kosaraju(&p.edges);
    let mut has_edge = vec![false; nscc];
    let mut cover = vec![0u64; nscc];
    for v in 0..n {
        cover[scc[v]] |= accs[v];
        for &w in &p.edges[v] {
            if scc[w] == scc[v] {
                has_edge[scc[v]] = true;
            }
        }
    }
    let good: Vec<usize> = (0..n)
        .filter(|&v| has_edge[scc[v]] && cover[scc[v]] == full)
        .collect();
    let l = good.iter().map(|&v| p.dist[v]).min()?;
    // shortest accepting cycle through each good state at depth l; the first such state in
    // breadth-first order (= lexicographic order of its prefix) with the shortest cycle wins
    let mut best: Option<(usize, Vec<usize>, usize)> = None; // (c, cycle states, s)
    for &s in good.iter().filter(|&&v| p.dist[v] == l) {
        if let Some((c, cyc)) = shortest_cycle(&p.edges, &accs, full, s) {
            if best.as_ref().is_none_or(|b| c < b.0) {
                best = Some((c, cyc, s));
            }
        }
    }
    let (c, cyc, s) = best.expect("a good state without a cycle");
    let mut prefix = vec![];
    let mut v = s;
    while v != usize::MAX {
        prefix.push(v);
        v = p.parent[v];
    }
    prefix.reverse();
    prefix.pop(); // s starts the cycle
    let all: Vec<usize> = prefix.into_iter().chain(cyc).collect();
    let cells = (0..comp.len())
        .map(|a| all.iter().map(|&v| p.states[v].1[a]).collect())
        .collect();
    Some(Lasso { l, c, cells })
}

/// The joint successors of `s`: every combination of the agents' enabled moves with their
/// automaton successors.
fn joint_successors(
    model: &Model,
    comp: &[usize],
    tasks: &[TestTask],
    oracle: &dyn TransitionOracle,
    s: &JState,
) -> Vec<JState> {
    let grid = &model.grid;
    let t: Q = model.timing.step;
    let mut per: Vec<Vec<(Hex, TestState)>> = Vec::new();
    for (a, &g) in comp.iter().enumerate() {
        let mut opts = Vec::new();
        for d in Dir::ALL {
            let to = s.1[a].step(d);
            if !grid.contains(to) {
                continue;
            }
            let key = TransitionKey {
                agent: g,
                cell: s.1[a],
                dir: d,
                context: model.agents[g]
                    .neighbours
                    .iter()
                    .map(|j| s.1[comp.iter().position(|x| x == j).unwrap()])
                    .collect(),
                initial: s.0,
            };
            if !oracle.decide(&key).enabled {
                continue;
            }
            for t2 in tasks[g].successors(&s.2[a], &t, letter(model, g, &tasks[g], to)) {
                opts.push((to, t2));
            }
        }
        per.push(opts);
    }
    let mut out: Vec<JState> = vec![(false, vec![], vec![])];
    for opts in per {
        let mut next = Vec::new();
        for o in &out {
            for (c, t2) in &opts {
                let mut n = o.clone();
                n.1.push(*c);
                n.2.push(t2.clone());
                next.push(n);
            }
        }
        out = next;
    }
    out
}

/// The initial joint states: the start cells with every combination of initial automaton
/// states.
fn initial_states(
    model: &Model,
    comp: &[usize],
    tasks: &[TestTask],
    off_centre: bool,
) -> Vec<JState> {
    let mut inits: Vec<JState> = vec![(off_centre, vec![], vec![])];
    for &g in comp {
        let c = model.agents[g].start_cell;
        let mut next = Vec::new();
        for o in &inits {
            for t0 in tasks[g].initial(letter(model, g, &tasks[g], c)) {
                let mut n = o.clone();
                n.1.push(c);
                n.2.push(t0);
                next.push(n);
            }
        }
        inits = next;
    }
    inits
}

/// The reachable joint product, breadth first: states, their depth and BFS parent, and edges.
struct Product {
    states: Vec<JState>,
    dist: Vec<usize>,
    parent: Vec<usize>,
    edges: Vec<Vec<usize>>,
}

/// BFS from `inits` with the successors `succs`.
fn explore(inits: Vec<JState>, succs: impl Fn(&JState) -> Vec<JState>) -> Product {
    let mut ids: HashMap<JState, usize> = HashMap::new();
    let mut states: Vec<JState> = Vec::new();
    let mut dist: Vec<usize> = Vec::new();
    let mut parent: Vec<usize> = Vec::new();
    let mut edges: Vec<Vec<usize>> = Vec::new();
    let mut queue = VecDeque::new();
    for s in inits {
        if !ids.contains_key(&s) {
            ids.insert(s.clone(), states.len());
            states.push(s);
            dist.push(0);
            parent.push(usize::MAX);
            queue.push_back(states.len() - 1);
        }
    }
    while let Some(v) = queue.pop_front() {
        let mut e = Vec::new();
        for s in succs(&states[v]) {
            let id = match ids.get(&s) {
                Some(&id) => id,
                None => {
                    ids.insert(s.clone(), states.len());
                    states.push(s);
                    dist.push(dist[v] + 1);
                    parent.push(v);
                    queue.push_back(states.len() - 1);
                    states.len() - 1
                }
            };
            e.push(id);
        }
        edges.resize(edges.len().max(v + 1), Vec::new());
        edges[v] = e;
    }
    edges.resize(states.len(), Vec::new());
    Product {
        states,
        dist,
        parent,
        edges,
    }
}

/// Kosaraju: order by finish time, then components on the reverse graph. The component of
/// each node, and the number of components.
fn kosaraju(edges: &[Vec<usize>]) -> (Vec<usize>, usize) {
    let n = edges.len();
    let mut order = Vec::new();
    let mut vis = vec![false; n];
    for r in 0..n {
        if vis[r] {
            continue;
        }
        vis[r] = true;
        let mut st = vec![(r, 0usize)];
        while let Some((v, i)) = st.pop() {
            if i < edges[v].len() {
                st.push((v, i + 1));
                let w = edges[v][i];
                if !vis[w] {
                    vis[w] = true;
                    st.push((w, 0));
                }
            } else {
                order.push(v);
            }
        }
    }
    let mut rev = vec![Vec::new(); n];
    for v in 0..n {
        for &w in &edges[v] {
            rev[w].push(v);
        }
    }
    let mut scc = vec![usize::MAX; n];
    let mut nscc = 0;
    for &r in order.iter().rev() {
        if scc[r] != usize::MAX {
            continue;
        }
        let mut st = vec![r];
        scc[r] = nscc;
        while let Some(v) = st.pop() {
            for &w in &rev[v] {
                if scc[w] == usize::MAX {
                    scc[w] = nscc;
                    st.push(w);
                }
            }
        }
        nscc += 1;
    }
    (scc, nscc)
}

/// The shortest cycle through `s` that meets every acceptance set (`accs`: each state's):
/// its length and states from `s` on, breadth first over (state, sets met).
fn shortest_cycle(
    edges: &[Vec<usize>],
    accs: &[u64],
    full: u64,
    s: usize,
) -> Option<(usize, Vec<usize>)> {
    let m0 = accs[s];
    let mut seen: HashMap<Node, (usize, Option<Node>)> = HashMap::new();
    let mut q = VecDeque::new();
    seen.insert((s, m0), (0, None));
    q.push_back((s, m0));
    let mut found = None;
    'bfs: while let Some((v, m)) = q.pop_front() {
        let d = seen[&(v, m)].0;
        for &w in &edges[v] {
            let m2 = m | accs[w];
            if w == s && m2 == full {
                found = Some((d + 1, (v, m)));
                break 'bfs;
            }
            if let std::collections::hash_map::Entry::Vacant(e) = seen.entry((w, m2)) {
                e.insert((d + 1, Some((v, m))));
                q.push_back((w, m2));
            }
        }
    }
    let (c, last) = found?;
    let mut cyc = vec![];
    let mut node = Some(last);
    while let Some(nd) = node {
        cyc.push(nd.0);
        node = seen[&nd].1;
    }
    cyc.reverse();
    Some((c, cyc))
}

struct Instance {
    name: String,
    model: Model,
    tasks: Vec<Option<TestTask>>,
    /// `None`: geometric oracle; `Some(k)`: proximity oracle with distance `k`.
    coupling: Option<u32>,
}

fn check(inst: &Instance) -> String {
    let grid = &inst.model.grid;
    let geo = GeometricOracle { grid };
    let prox = ProximityOracle {
        grid,
        k: inst.coupling.unwrap_or(0),
    };
    let oracle: &dyn TransitionOracle = match inst.coupling {
        None => &geo,
        Some(_) => &prox,
    };
    check_with(inst, oracle)
}

/// Fine time forced (`relaxed_first: 0`): every component searched by subsumption first, the
/// exact searches only when it finds no lasso. A plan exactly when the brute force has one,
/// and every plan re-checks.
fn check_subsumption_first(
    inst: &Instance,
    oracle: &dyn TransitionOracle,
    refs: &[Option<&TestTask>],
    default: &SearchLimits,
    all_found: bool,
    enabled: &dyn Fn(&TransitionKey) -> bool,
    holds: &dyn Fn(usize, &mitlc::mitl::word::LassoWord) -> bool,
) {
    let model = &inst.model;
    let mut abs = Abstraction::new(oracle, &model.grid);
    let fine = SearchLimits {
        relaxed_first: 0,
        ..*default
    };
    match search(model, refs, &mut abs, &fine).expect("search input is valid") {
        SearchOutcome::Plan(plan) => {
            assert!(
                all_found,
                "{}: subsumption: a plan, brute force none",
                inst.name
            );
            recheck(&plan, model, enabled, holds)
                .unwrap_or_else(|e| panic!("{}: subsumption plan: recheck failed: {e}", inst.name));
            SUBSUMED.with(|c| c.set(c.get() + plan.stats.subsumption));
        }
        SearchOutcome::NoPlan { reason, .. } => assert!(
            !all_found,
            "{}: subsumption first: no plan ({reason:?}), brute force has one",
            inst.name
        ),
        SearchOutcome::LimitReached { .. } => panic!("{}: subsumption: limit reached", inst.name),
    }
}

thread_local! {
    /// Components planned by the subsumption search in this test's thread.
    static SUBSUMED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// The search against the brute force over the abstraction `oracle` decides.
fn check_with(inst: &Instance, oracle: &dyn TransitionOracle) -> String {
    let model = &inst.model;
    let grid = &model.grid;
    // agents without a task get the trivial automaton, in the brute force as Never on an
    // unused proposition (accepts every run)
    let brute_tasks: Vec<TestTask> = inst
        .tasks
        .iter()
        .map(|t| {
            t.clone()
                .unwrap_or_else(|| TestTask::Never(Never::new("__none")))
        })
        .collect();
    let refs: Vec<Option<&TestTask>> = inst.tasks.iter().map(|t| t.as_ref()).collect();
    let limits = SearchLimits {
        max_states: 5_000_000,
        max_seconds: 600.0,
        strategy: Strategy::Optimal,
        max_memory: 4 << 30,
        relaxed_first: mitlc::search::RELAXED_FIRST,
    };
    let mut expect: BTreeMap<Vec<usize>, Option<Lasso>> = BTreeMap::new();
    for c in comps(model) {
        let r = brute(model, &c, &brute_tasks, oracle);
        expect.insert(c, r);
    }
    let all_found = expect.values().all(|r| r.is_some());
    let enabled = |k: &TransitionKey| oracle.decide(k).enabled;
    let holds = |i: usize, w: &mitlc::mitl::word::LassoWord| match &inst.tasks[i] {
        Some(t) => t.holds(w),
        None => true,
    };
    // The default strategy: a plan exactly when the brute force has one, and a plan that
    // re-checks (every transition enabled in its context, every task true on its word).
    let mut abs = Abstraction::new(oracle, grid);
    let default = SearchLimits {
        strategy: Strategy::Decomposed,
        max_memory: 4 << 30,
        ..limits
    };
    match search(model, &refs, &mut abs, &default).expect("search input is valid") {
        SearchOutcome::Plan(plan) => {
            assert!(
                all_found,
                "{}: the default search found a plan, brute force none: {expect:?}",
                inst.name
            );
            assert_eq!(plan.components.len(), expect.len());
            recheck(&plan, model, &enabled, &holds)
                .unwrap_or_else(|e| panic!("{}: default plan: recheck failed: {e}", inst.name));
        }
        SearchOutcome::NoPlan { reason, .. } => assert!(
            !all_found,
            "{}: the default search found no plan ({reason:?}), brute force did: {expect:?}",
            inst.name
        ),
        SearchOutcome::LimitReached { .. } => panic!("{}: default: limit reached", inst.name),
    }
    check_subsumption_first(inst, oracle, &refs, &default, all_found, &enabled, &holds);
    // `Strategy::Optimal`: the preferred lasso, the very same runs as the brute force.
    let mut abs = Abstraction::new(oracle, grid);
    let out = search(model, &refs, &mut abs, &limits).expect("search input is valid");
    match &out {
        SearchOutcome::Plan(plan) => {
            assert!(
                all_found,
                "{}: search found a plan, brute force none: {expect:?}",
                inst.name
            );
            for cp in &plan.components {
                let b = expect[&cp.agents].as_ref().unwrap();
                assert_eq!(
                    (b.l, b.c),
                    (cp.prefix, cp.cycle),
                    "{}: component {:?}",
                    inst.name,
                    cp.agents
                );
                // the tie-breaking order too: the very same runs
                for (a, &g) in cp.agents.iter().enumerate() {
                    assert_eq!(
                        b.cells[a], plan.agents[g].cells,
                        "{}: run of agent {g}",
                        inst.name
                    );
                }
            }
            assert_eq!(plan.components.len(), expect.len());
            recheck(plan, model, &enabled, &holds)
                .unwrap_or_else(|e| panic!("{}: recheck failed: {e}", inst.name));
            format!(
                "{}: plan {:?}",
                inst.name,
                plan.components
                    .iter()
                    .map(|c| (c.prefix, c.cycle))
                    .collect::<Vec<_>>()
            )
        }
        SearchOutcome::NoPlan { reason, .. } => {
            assert!(
                !all_found,
                "{}: search found no plan ({reason:?}), brute force did: {expect:?}",
                inst.name
            );
            format!("{}: no plan", inst.name)
        }
        SearchOutcome::LimitReached { .. } => panic!("{}: limit reached", inst.name),
    }
}

fn task_model(
    name: &str,
    side: f64,
    half: f64,
    step: Q,
    agents: Vec<AgentSpec>,
    tasks: Vec<Option<TestTask>>,
    coupling: Option<u32>,
) -> Instance {
    let agents = agents
        .into_iter()
        .zip(&tasks)
        .map(|(a, t)| match t {
            Some(t) => a.task(t.formula()),
            None => a,
        })
        .collect();
    Instance {
        name: name.into(),
        model: model([-half, half], [-half, half], side, step, agents),
        tasks,
        coupling,
    }
}

fn ev(p: &str, lo: i128, hi: Option<i128>) -> Option<TestTask> {
    Some(TestTask::Eventually(Eventually::new(p, q(lo), hi.map(q))))
}

#[test]
fn handmade_instances_match_brute_force() {
    let h = Hex::new;
    let mut insts = Vec::new();
    // one agent, F with a window it must wait for
    insts.push(task_model(
        "F-window",
        1.0,
        4.0,
        q(1),
        vec![AgentSpec::new("a", h(0, 0)).prop("p", &[h(1, 0)])],
        vec![ev("p", 4, Some(6))],
        None,
    ));
    // one agent, window too early to reach: no plan
    insts.push(task_model(
        "F-unreachable",
        1.0,
        4.0,
        q(1),
        vec![AgentSpec::new("a", h(-2, 1)).prop("p", &[h(2, -1)])],
        vec![ev("p", 0, Some(2))],
        None,
    ));
    // two uncoupled agents, G and U
    insts.push(task_model(
        "G-and-U",
        1.0,
        4.0,
        q(1),
        vec![
            AgentSpec::new("a", h(0, 0)).prop("p", &[h(0, 1), h(1, 0), h(1, -1)]),
            AgentSpec::new("b", h(-1, 0))
                .prop("p", &[h(-1, 1), h(0, 0), h(0, 1)])
                .prop("q", &[h(1, 1)]),
        ],
        vec![
            Some(TestTask::Never(Never::new("p"))),
            Some(TestTask::Until(Until::new("p", "q", q(3)))),
        ],
        None,
    ));
    // three coupled agents with F tasks and a proximity constraint
    insts.push(task_model(
        "coupled-F",
        1.0,
        3.5,
        q(1),
        vec![
            AgentSpec::new("a", h(0, 0))
                .prop("p", &[h(2, -1)])
                .neighbours(&[1]),
            AgentSpec::new("b", h(-1, 0))
                .prop("p", &[h(-2, 2)])
                .neighbours(&[0, 2]),
            AgentSpec::new("c", h(0, -1))
                .prop("p", &[h(0, 1)])
                .neighbours(&[1]),
        ],
        vec![ev("p", 2, Some(5)), ev("p", 0, None), ev("p", 1, Some(6))],
        Some(2),
    ));
    // coupling forbids it: two agents must be far apart, neighbours within 1
    insts.push(task_model(
        "coupled-too-far",
        1.0,
        3.5,
        q(1),
        vec![
            AgentSpec::new("a", h(0, 0))
                .prop("p", &[h(2, -1)])
                .neighbours(&[1]),
            AgentSpec::new("b", h(-1, 0))
                .prop("p", &[h(-2, 1)])
                .neighbours(&[0]),
        ],
        vec![ev("p", 0, Some(4)), ev("p", 0, Some(4))],
        Some(1),
    ));
    // generalized Büchi: recurrence with two sets, coupled with a trivial agent
    insts.push(task_model(
        "recurrence",
        1.0,
        3.5,
        ratio(3, 2).unwrap(),
        vec![
            AgentSpec::new("a", h(0, 0))
                .prop("p", &[h(1, 0)])
                .prop("q", &[h(-1, 1)])
                .neighbours(&[1]),
            AgentSpec::new("b", h(0, -1)).neighbours(&[0]),
        ],
        vec![Some(TestTask::Recurrence(Recurrence::new("p", "q"))), None],
        Some(1),
    ));
    // start off the centre: the first step is distinct, the cycle cannot return to step 0
    let mut off = task_model(
        "off-centre",
        1.0,
        3.5,
        q(1),
        vec![AgentSpec::new("a", h(0, 0)).prop("p", &[h(0, 0)])],
        vec![Some(TestTask::Recurrence(Recurrence::new("p", "p")))],
        None,
    );
    off.model.agents[0].start[0] += 0.1;
    insts.push(off);
    let mut report = Vec::new();
    for i in &insts {
        report.push(check(i));
    }
    // the expectations above are independent; this pins what each instance exercises
    let joined = report.join("\n");
    assert!(joined.contains("F-unreachable: no plan"), "{joined}");
    assert!(joined.contains("coupled-too-far: no plan"), "{joined}");
    assert!(joined.contains("coupled-F: plan"), "{joined}");
    assert!(joined.contains("off-centre: plan [(1, 2)]"), "{joined}");
    // the subsumption search planned some of them itself
    assert!(SUBSUMED.with(|c| c.get()) > 0);
}

/// A small deterministic generator (no external randomness: same cases on every run).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[test]
fn random_instances_match_brute_force() {
    let mut rng = Lcg(0x5eed);
    let mut plans = 0;
    let mut none = 0;
    let mut coupled_plans = 0;
    for case in 0..40 {
        let half = [2.5, 3.0, 3.5][rng.below(3) as usize];
        let grid = mitlc::geometry::Grid::new([-half, half], [-half, half], 1.0);
        let cells = grid.cells().to_vec();
        let pick = |rng: &mut Lcg| cells[rng.below(cells.len() as u64) as usize];
        let n_agents = 1 + rng.below(3) as usize;
        let coupled = n_agents > 1 && rng.below(3) > 0;
        let mut agents = Vec::new();
        let mut tasks = Vec::new();
        for i in 0..n_agents {
            let p: Vec<Hex> = (0..1 + rng.below(3)).map(|_| pick(&mut rng)).collect();
            let qq: Vec<Hex> = (0..1 + rng.below(4)).map(|_| pick(&mut rng)).collect();
            let mut a = AgentSpec::new(&format!("a{i}"), pick(&mut rng))
                .prop("p", &p)
                .prop("q", &qq);
            if coupled {
                let nb: Vec<usize> = (0..n_agents)
                    .filter(|&j| j != i && (j + 1 == i || i + 1 == j || rng.below(2) == 0))
                    .collect();
                a = a.neighbours(&nb);
            }
            agents.push(a);
            let t = match rng.below(5) {
                0 => {
                    let lo = rng.below(4) as i128;
                    let hi = if rng.below(3) == 0 {
                        None
                    } else {
                        Some(lo + 1 + rng.below(4) as i128)
                    };
                    ev("p", lo, hi)
                }
                1 => Some(TestTask::Never(Never::new("p"))),
                2 => Some(TestTask::Until(Until::new(
                    "q",
                    "p",
                    q(1 + rng.below(5) as i128),
                ))),
                3 => Some(TestTask::Recurrence(Recurrence::new("p", "q"))),
                _ => None,
            };
            tasks.push(t);
        }
        let coupling = if coupled {
            Some(1 + rng.below(3) as u32)
        } else {
            None
        };
        let inst = task_model(
            &format!("case{case}"),
            1.0,
            half,
            q(1),
            agents,
            tasks,
            coupling,
        );
        let r = check(&inst);
        if r.contains("no plan") {
            none += 1;
        } else {
            plans += 1;
            coupled_plans += usize::from(inst.coupling.is_some());
        }
    }
    // both verdicts are exercised
    assert!(
        plans >= 5 && none >= 3 && coupled_plans >= 3,
        "plans {plans} ({coupled_plans} coupled), none {none}"
    );
    let subsumed = SUBSUMED.with(|c| c.get());
    assert!(subsumed >= 5, "subsumption planned {subsumed} components");
}

/// The same comparison over the abstraction the ROCP decides, for two agents coupled by linear
/// consensus ẋ_i = 0.5 (x_j − x_i) + u_i with a small input bound and sensing radius, so that
/// some transitions are blocked by the input bound and some by connectivity, in context.
#[test]
fn rocp_abstractions_of_linear_consensus_match_brute_force() {
    let h = Hex::new;
    let cases = vec![
        (
            "consensus-F",
            vec![ev("p", 0, Some(6)), ev("r", 2, Some(8))],
        ),
        (
            "consensus-G-U",
            vec![
                Some(TestTask::Never(Never::new("p"))),
                Some(TestTask::Until(Until::new("s2", "r", q(8)))),
            ],
        ),
        (
            "consensus-GF",
            vec![Some(TestTask::Recurrence(Recurrence::new("p", "s"))), None],
        ),
    ];
    let build = |name: &str, tasks: Vec<Option<TestTask>>| {
        let mut inst = task_model(
            name,
            1.0,
            2.6,
            q(2),
            vec![
                AgentSpec::new("a", h(0, 0))
                    .prop("p", &[h(1, 0)])
                    .prop("s", &[h(0, 1)])
                    .neighbours(&[1]),
                AgentSpec::new("b", h(-1, 0))
                    .prop("r", &[h(-1, 1), h(-2, 1)])
                    .prop("s2", &[h(-1, 0), h(-1, -1)])
                    .neighbours(&[0]),
            ],
            tasks,
            None,
        );
        inst.model.timing.sample = q(1) / q(2);
        inst.model.timing.samples_per_step = 4;
        for ag in inst.model.agents.iter_mut() {
            ag.dynamics.coupling = mitlc::dynamics::build::consensus(&[0], 0.5);
            ag.umax = 1.4;
            ag.sensing = 3.2;
        }
        inst
    };
    // The transitions depend on the geometry and the dynamics only, so one memoized ROCP oracle
    // serves every case.
    let base = build("base", vec![None, None]);
    let compiled: Vec<mitlc::dynamics::Compiled> = base
        .model
        .agents
        .iter()
        .map(mitlc::dynamics::Compiled::for_agent)
        .collect();
    let oracle = Memo {
        inner: mitlc::synth::RocpOracle::new(&base.model, &compiled),
        cache: std::sync::Mutex::new(BTreeMap::new()),
    };
    for (name, tasks) in cases {
        let inst = build(name, tasks);
        let verdict = check_with(&inst, &oracle);
        let cache = oracle.cache.lock().expect("cache");
        let blocked = cache.values().filter(|e| !**e).count();
        // The ROCP abstraction differs from the geometric one: some moves are blocked in context.
        assert!(
            blocked > 0 && blocked < cache.len(),
            "{name}: {blocked} of {} blocked",
            cache.len()
        );
        eprintln!(
            "{verdict} ({} transitions decided by the ROCP so far, {blocked} blocked)",
            cache.len()
        );
    }
}

/// Decides each transition once (the brute force asks the same ones many times).
struct Memo<'m> {
    inner: mitlc::synth::RocpOracle<'m>,
    cache: std::sync::Mutex<BTreeMap<TransitionKey, bool>>,
}

impl TransitionOracle for Memo<'_> {
    fn decide(&self, key: &TransitionKey) -> mitlc::abstraction::TransitionResult {
        if let Some(e) = self.cache.lock().ok().and_then(|c| c.get(key).copied()) {
            return if e {
                mitlc::abstraction::TransitionResult::enabled(0.0)
            } else {
                mitlc::abstraction::TransitionResult::blocked("cached")
            };
        }
        let r = self.inner.decide(key);
        if let Ok(mut c) = self.cache.lock() {
            c.insert(key.clone(), r.enabled);
        }
        r
    }
}
