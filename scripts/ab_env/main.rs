//! The environment of an older commit (`old`, the package pgl-env-old) against the working
//! tree's (`new`), in one process, taking turns (built and run by `scripts/ab_env.sh`, which
//! documents the lines).
//!
//!   ab-env LINE ROUNDS MS
//!
//! Per round, `old` and `new` each run LINE for MS milliseconds (old first in even rounds, new
//! first in odd ones, so that neither always follows the other); the program prints both
//! times and new ÷ old per round, then the median ratio with its range. Only the two
//! environments differ: the policies below are one piece of code, instantiated for each.
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Batch size of the stepping lines (as `pglqmix_env.VecEnv(128)` and `env_timing`).
const B: usize = 128;

/// One side's workload, written once for both crates.
macro_rules! side {
    ($krate:ident, $name:ident) => {
        mod $name {
            use super::*;
            use $krate as pe;

            /// A training batch of `B` environments and its policy.
            pub struct Stepper {
                env: pe::BatchEnv,
                rng: ChaCha8Rng,
                actions: Vec<u8>,
                guided: bool,
            }

            impl Stepper {
                pub fn new(size: usize, guided: bool) -> Self {
                    let env = pe::BatchEnv::new_train(&pe::EnvConfig::cube(size), B, 1)
                        .expect("a default training batch");
                    let actions = vec![6; B * env.n_agents()];
                    let rng = ChaCha8Rng::seed_from_u64(7);
                    Self {
                        env,
                        rng,
                        actions,
                        guided,
                    }
                }

                pub fn step(&mut self) {
                    let n = self.env.n_agents();
                    if self.guided {
                        // The reference path's next node with probability 0.9.
                        for (k, e) in self.env.envs().iter().enumerate() {
                            for (i, &p) in e.positions().iter().enumerate() {
                                let path = e.reference_path(i);
                                let j = path.iter().position(|&q| q == p);
                                let next = j.and_then(|j| path.get(j + 1)).copied().unwrap_or(p);
                                let a = pe::Action::between(p, next).map_or(6, |a| a as u8);
                                self.actions[k * n + i] = if self.rng.gen_bool(0.9) {
                                    a
                                } else {
                                    self.rng.gen_range(0..7)
                                };
                            }
                        }
                    } else {
                        // Uniformly among the available actions.
                        let avail = self.env.avail().chunks_exact(7);
                        for (a, m) in self.actions.iter_mut().zip(avail) {
                            let count = m.iter().filter(|&&x| x > 0.5).count();
                            let mut r = self.rng.gen_range(0..count.max(1));
                            *a = 6;
                            for (k, &x) in m.iter().enumerate() {
                                if x > 0.5 {
                                    if r == 0 {
                                        *a = k as u8;
                                        break;
                                    }
                                    r -= 1;
                                }
                            }
                        }
                    }
                    self.env.step(&self.actions).expect("a valid step");
                }
            }

            /// One fresh instance of the default world on `size`³.
            pub fn instance(size: usize, seed: u64) {
                let world = pe::WorldConfig::cube(size);
                std::hint::black_box(pe::make_instance(&world, seed).expect("an instance"));
            }
        }
    };
}

side!(old, old_side);
side!(new, new_side);

fn median(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[0], v[v.len() - 1])
}

/// Runs `op` for `ms` milliseconds; µs per call.
fn turn(ms: u128, mut op: impl FnMut()) -> f64 {
    let t0 = Instant::now();
    let mut calls = 0u32;
    while t0.elapsed().as_millis() < ms {
        op();
        calls += 1;
    }
    t0.elapsed().as_secs_f64() / f64::from(calls) * 1e6
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: ab-env LINE ROUNDS MS (LINE: randomS, guidedS or instS)";
    let line = args.get(1).expect(usage).clone();
    let number = |i: usize| -> usize {
        let s = args.get(i).expect(usage);
        s.parse()
            .unwrap_or_else(|_| panic!("argument {i}: {s:?} is not a whole number; {usage}"))
    };
    let (rounds, ms) = (number(2).max(1), number(3) as u128);
    let kind = line.trim_end_matches(|c: char| c.is_ascii_digit());
    let size: usize = line[kind.len()..].parse().expect(usage);
    let mut ratios = Vec::with_capacity(rounds);
    let mut report = |r: usize, old: f64, new: f64| {
        println!(
            "  round {r:>2}: old {old:>9.1} µs  new {new:>9.1} µs  new/old {:.3}",
            new / old
        );
        ratios.push(new / old);
    };
    match kind {
        "inst" => {
            // Fresh seeds for every call of either side.
            let seed = std::cell::Cell::new(0u64);
            let next = || {
                seed.set(seed.get() + 1);
                seed.get()
            };
            let old = || turn(ms, || old_side::instance(size, next()));
            let new = || turn(ms, || new_side::instance(size, next()));
            for r in 0..rounds {
                let (o, n) = if r % 2 == 0 {
                    let o = old();
                    (o, new())
                } else {
                    let n = new();
                    (old(), n)
                };
                report(r, o, n);
            }
        }
        "random" | "guided" => {
            let guided = kind == "guided";
            let (mut o, mut n) = (
                old_side::Stepper::new(size, guided),
                new_side::Stepper::new(size, guided),
            );
            // Past the first steps, whose pools are still fresh.
            for _ in 0..20 {
                o.step();
                n.step();
            }
            for r in 0..rounds {
                let (old, new) = if r % 2 == 0 {
                    let old = turn(ms, || o.step());
                    (old, turn(ms, || n.step()))
                } else {
                    let new = turn(ms, || n.step());
                    (turn(ms, || o.step()), new)
                };
                report(r, old, new);
            }
        }
        _ => panic!("{usage}"),
    }
    let (m, lo, hi) = median(ratios);
    println!(
        "{line}: new/old median {m:.3} (range {lo:.3}–{hi:.3}) over {rounds} rounds of {ms} ms"
    );
}
