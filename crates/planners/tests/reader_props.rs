//! Property tests of the readers of outside JSON (issue 15, "Fuzzing"), on stable: the suite
//! reader (`SuiteFile` parse + `to_instances`, every import invariant) and the trajectory
//! reader (`TrajectoryFile::from_json`, then the validator against the suite). Thousands of
//! inputs per reader — byte flips, truncations, insertions of deep nesting and of huge
//! numbers, value-level edits of numbers in a valid file (extremes of every integer type,
//! negatives, floats), and random bytes — each must end in `Ok` or a one-line `Err`, never in
//! a panic or a hang. Seeded ChaCha8 streams, so a failure is reproducible from its case
//! number; the same readers have cargo-fuzz targets in `fuzz/`.

use std::time::Instant;

use pgl_env::{Suite, SuiteFile, TrajectoryFile};
use pgl_planners::{plan_suite, validate, Planner, ValidateConfig, DEFAULT_MAX_STEPS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

/// Cases per reader.
const CASES: usize = 3000;

/// Numbers that break naive readers.
const HUGE: &[&str] = &[
    "1e999999",
    "-1e999999",
    "18446744073709551616",
    "18446744073709551615",
    "-9223372036854775809",
    "4294967296",
    "4294967295",
    "2147483648",
    "-2147483649",
    "2147483647",
    "-2147483648",
    "0",
    "-1",
    "1.5",
    "1e30",
    "99999999999999999999999999999999999999",
];

/// Every number leaf of `v`, as a mutable reference.
fn numbers(v: &mut Value) -> Vec<&mut Value> {
    match v {
        Value::Number(_) => vec![v],
        Value::Array(a) => a.iter_mut().flat_map(numbers).collect(),
        Value::Object(o) => o.values_mut().flat_map(numbers).collect(),
        _ => Vec::new(),
    }
}

/// One mutated (or random) input derived from the valid `seed` document.
fn mutate(rng: &mut ChaCha8Rng, seed: &[u8], doc: &Value) -> Vec<u8> {
    let mut b = seed.to_vec();
    match rng.gen_range(0..7) {
        0 => {
            for _ in 0..rng.gen_range(1..8) {
                let i = rng.gen_range(0..b.len());
                b[i] ^= 1 << rng.gen_range(0..8);
            }
        }
        1 => b.truncate(rng.gen_range(0..b.len())),
        2 => {
            let depth = rng.gen_range(100..20_000);
            let open = if rng.gen_bool(0.5) { "[" } else { "{\"a\":" };
            let i = rng.gen_range(0..b.len());
            b.splice(i..i, open.repeat(depth).into_bytes());
        }
        3 => {
            let i = rng.gen_range(0..b.len());
            let n = HUGE[rng.gen_range(0..HUGE.len())];
            b.splice(i..i, n.bytes());
        }
        4 | 5 => {
            // Value-level: the document stays valid JSON, so the checks behind the parser run.
            let mut d = doc.clone();
            for _ in 0..rng.gen_range(1..4) {
                let mut ns = numbers(&mut d);
                if ns.is_empty() {
                    break;
                }
                let k = rng.gen_range(0..ns.len());
                let n: Value =
                    serde_json::from_str(HUGE[rng.gen_range(0..HUGE.len())]).unwrap_or(Value::Null);
                *ns[k] = n;
            }
            b = serde_json::to_vec(&d).unwrap();
        }
        _ => {
            let len = rng.gen_range(0..512);
            b = (0..len).map(|_| rng.gen()).collect();
        }
    }
    b
}

/// Runs `read` on `CASES` inputs; every error must be one non-empty line.
fn hammer<E: std::fmt::Display>(
    name: &str,
    seed: &[u8],
    mut read: impl FnMut(&[u8]) -> Result<(), E>,
) {
    let doc: Value = serde_json::from_slice(seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let clock = Instant::now();
    let (mut ok, mut err) = (0, 0);
    for case in 0..CASES {
        let input = mutate(&mut rng, seed, &doc);
        match read(&input) {
            Ok(()) => ok += 1,
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    !msg.is_empty() && !msg.contains('\n'),
                    "{name} case {case}: not a one-line error: {msg:?}"
                );
                err += 1;
            }
        }
    }
    assert_eq!(ok + err, CASES);
    assert!(
        err > CASES / 2,
        "{name}: most mutations must be rejected ({err})"
    );
    // Generous: a hang or a quadratic blow-up shows as minutes, the loop takes about a second.
    assert!(
        clock.elapsed().as_secs() < 60,
        "{name}: {:?}",
        clock.elapsed()
    );
}

fn small_suite() -> SuiteFile {
    SuiteFile::generate(&Suite::new(6, 2, 3)).unwrap()
}

#[test]
fn the_suite_reader_never_panics_on_mutated_input() {
    let seed = serde_json::to_vec(&small_suite()).unwrap();
    hammer("suite", &seed, |b| {
        let f: SuiteFile = serde_json::from_slice(b)?;
        f.to_instances()?;
        Ok::<(), pgl_env::EnvError>(())
    });
}

#[test]
fn the_trajectory_reader_and_the_validator_never_panic_on_mutated_input() {
    let suite = small_suite();
    let instances = suite.to_instances().unwrap();
    let (traj, _) =
        plan_suite(&suite, &instances, None, &Planner::Astar, DEFAULT_MAX_STEPS).unwrap();
    let seed = traj.to_json().unwrap().into_bytes();
    let cfg = ValidateConfig::default();
    let mut checked = 0;
    hammer("trajectory", &seed, |b| {
        let text = std::str::from_utf8(b).map_err(|e| e.to_string())?;
        let t = TrajectoryFile::from_json(text).map_err(|e| e.to_string())?;
        // Parsed: the validator must answer every such file without panicking.
        let report = validate(&suite, &instances, &t, &cfg);
        checked += 1;
        match report.violations.first() {
            None => Ok(()),
            Some(v) => Err(v.to_string()),
        }
    });
    assert!(
        checked > 100,
        "too few parsed files reached the validator: {checked}"
    );
}
