//! Scenes mangled at random, as a slip of the keyboard or a generator's bug might leave them
//! (keys dropped, values replaced by extremes, NaN or infinities, values of the wrong type,
//! numbers scaled), go through what `wavesph check` and `wavesph run` do, in-process: parse,
//! validate, set up, and a few steps on the CPU backend. Every one is either refused with an
//! error or runs; none panics (the runner reports a panic as a failure, with the smallest
//! mutation that causes it).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::cell::RefCell;
use toml::{Table, Value};
use wavesph::backend::cpu::CpuBackend;
use wavesph::scene::Scene;
use wavesph::setup;
use wavesph::sim::Simulation;

/// The scenes mutated: one with every kind of table, and the command-line tests' dam break.
const BASES: [&str; 2] = [
    include_str!("scenes/tiny-every-feature.toml"),
    include_str!("scenes/small-dam-break.toml"),
];

/// Cases run.
const CASES: u32 = 10_000;

/// Steps run of a scene that sets up.
const STEPS: usize = 3;

/// The most fluid particles, neighbour cells, boundary particles and noise cells per axis of
/// a scene this test runs: a mutation can ask for millions (validation admits what fits in
/// memory), which would take the whole budget.
const RUN_LIMITS: (usize, f64, f64, u32) = (4000, 2e5, 2e4, 16);

/// One step into a TOML value: a table's key or an array's index.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// What a mutation does at the value it picks.
#[derive(Debug, Clone)]
enum Mutation {
    /// Remove it (a key from its table, an element from its array).
    Drop,
    /// Put another value in its place.
    Replace(Value),
    /// Multiply a number by a factor (other values stay).
    Scale(f64),
}

/// Every path below `v` (to tables, arrays and scalars alike), depth first.
fn paths(v: &Value, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    let children: Vec<(Step, &Value)> = match v {
        Value::Table(t) => t.iter().map(|(k, c)| (Step::Key(k.clone()), c)).collect(),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .map(|(i, c)| (Step::Index(i), c))
            .collect(),
        _ => return,
    };
    for (step, child) in children {
        at.push(step);
        out.push(at.clone());
        paths(child, at, out);
        at.pop();
    }
}

fn apply(root: &mut Value, path: &[Step], mutation: &Mutation) {
    let (last, parent) = path.split_last().expect("a path below the root");
    let mut v = root;
    for step in parent {
        v = match (v, step) {
            (Value::Table(t), Step::Key(k)) => t.get_mut(k).expect("a key on the path"),
            (Value::Array(a), Step::Index(i)) => &mut a[*i],
            _ => unreachable!("paths follow the value's structure"),
        };
    }
    let target = match (v, last) {
        (Value::Table(t), Step::Key(k)) => {
            if let Mutation::Drop = mutation {
                t.remove(k);
                return;
            }
            t.get_mut(k).expect("the path's key")
        }
        (Value::Array(a), Step::Index(i)) => {
            if let Mutation::Drop = mutation {
                a.remove(*i);
                return;
            }
            &mut a[*i]
        }
        _ => unreachable!("paths follow the value's structure"),
    };
    match mutation {
        Mutation::Drop => unreachable!("handled above"),
        Mutation::Replace(new) => *target = new.clone(),
        Mutation::Scale(f) => match target {
            Value::Float(x) => *x *= f,
            Value::Integer(n) => *n = (*n as f64 * f) as i64,
            _ => {}
        },
    }
}

fn replacement() -> impl Strategy<Value = Value> {
    let floats = [
        0.0,
        -0.0,
        -1.0,
        1e-30,
        -1e-30,
        1e-45,
        1e30,
        -1e30,
        3.4e38,
        1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ];
    let integers = [
        0,
        -1,
        1,
        2,
        255,
        65_536,
        i32::MAX as i64,
        i64::MAX,
        i64::MIN,
    ];
    prop_oneof![
        proptest::sample::select(floats.to_vec()).prop_map(Value::Float),
        proptest::sample::select(integers.to_vec()).prop_map(Value::Integer),
        (-1e3f64..1e3).prop_map(Value::Float),
        Just(Value::String("fine".into())),
        Just(Value::String(String::new())),
        Just(Value::Boolean(true)),
        Just(Value::Array(Vec::new())),
        Just(Value::Array(vec![Value::Float(1.0), Value::Float(2.0)])),
        Just(Value::Table(Table::new())),
    ]
}

fn mutation() -> impl Strategy<Value = (usize, Mutation)> {
    let what = prop_oneof![
        1 => Just(Mutation::Drop),
        2 => replacement().prop_map(Mutation::Replace),
        3 => proptest::sample::select(vec![0.0, -1.0, 0.1, 0.5, 1.5, 3.0, 30.0, 1e4])
            .prop_map(Mutation::Scale),
    ];
    (any::<usize>(), what)
}

/// A base scene and one to three mutations, each at a path picked by its number.
fn mangled() -> impl Strategy<Value = (usize, Vec<(usize, Mutation)>)> {
    (0..BASES.len(), proptest::collection::vec(mutation(), 1..=3))
}

/// How a mangled scene fared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// Not TOML, or a key or type the format does not have.
    Unparsed,
    /// A value validation refuses.
    Invalid,
    /// Valid, but more than this test runs.
    TooLarge,
    /// Valid, but setting it up or stepping it failed with an error.
    Failed,
    /// Set up and ran its steps.
    Ran,
}

fn outcome(text: &str) -> Result<Outcome, TestCaseError> {
    let mut scene = match Scene::parse(text, "mangled.toml") {
        Ok(s) => s,
        Err(e) => {
            prop_assert!(!e.problem.is_empty() && !e.key.is_empty(), "{e}");
            return Ok(Outcome::Unparsed);
        }
    };
    scene.base_dir = "tests/scenes".into();
    if let Err(e) = scene.validate("mangled.toml") {
        prop_assert!(!e.problem.is_empty() && !e.key.is_empty(), "{e}");
        return Ok(Outcome::Invalid);
    }
    let (particles, cells, walls, tile) = RUN_LIMITS;
    let h = scene.support_radius() as f64;
    let grid: f64 = (0..3)
        .map(|k| ((scene.domain.max[k] - scene.domain.min[k]) as f64 / h).ceil())
        .product();
    if scene.capacity(scene.initial_fluid_count()) > particles
        || grid > cells
        || scene.boundary_particle_bound() > walls
        || scene
            .turbulence
            .as_ref()
            .is_some_and(|t| t.tile_size > tile)
    {
        return Ok(Outcome::TooLarge);
    }
    if let Err(e) = setup::build(&scene) {
        prop_assert!(!e.to_string().is_empty());
        return Ok(Outcome::Failed);
    }
    let mut sim = match Simulation::new(CpuBackend, scene) {
        Ok(sim) => sim,
        Err(e) => {
            prop_assert!(!e.to_string().is_empty());
            return Ok(Outcome::Failed);
        }
    };
    for _ in 0..STEPS {
        if let Err(e) = sim.step() {
            prop_assert!(!e.to_string().is_empty());
            return Ok(Outcome::Failed);
        }
    }
    Ok(Outcome::Ran)
}

#[test]
fn mangled_scenes_are_refused_or_run_and_never_panic() {
    let bases: Vec<Value> = BASES
        .iter()
        .map(|t| Value::Table(t.parse::<Table>().expect("the base scenes are TOML")))
        .collect();
    let config = Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let seen = RefCell::new(Vec::new());
    let result = runner.run(&mangled(), |(base, mutations)| {
        let mut scene = bases[base].clone();
        for (pick, m) in &mutations {
            let mut all = Vec::new();
            paths(&scene, &mut Vec::new(), &mut all);
            if all.is_empty() {
                break;
            }
            apply(&mut scene, &all[pick % all.len()], m);
        }
        let text = toml::to_string(&scene).expect("a TOML value serialises");
        seen.borrow_mut().push(outcome(&text)?);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let seen = seen.into_inner();
    let count = |o: Outcome| seen.iter().filter(|&&s| s == o).count();
    let counts = [
        Outcome::Unparsed,
        Outcome::Invalid,
        Outcome::TooLarge,
        Outcome::Failed,
        Outcome::Ran,
    ]
    .map(|o| (o, count(o)));
    eprintln!("{} cases: {counts:?}", seen.len());
    assert_eq!(seen.len(), CASES as usize);
    for (o, n) in counts {
        assert!(n > 0, "no case ended {o:?}: {counts:?}");
    }
}
