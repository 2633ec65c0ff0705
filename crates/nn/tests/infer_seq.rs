//! `Lstm::infer_seq` (the target pass's sequence forward, which keeps nothing for a backward
//! pass) and `Lstm::step` (the acting step) give exactly the outputs of `Lstm::forward_seq`
//! from a zero state: same bits, for every thread count and for shapes around the GEMM's row and column blocking. Its own test
//! binary, because the thread count is process-wide.

use pgl_nn::gemm::set_threads;
use pgl_nn::{Lstm, LstmCache, ParamStore};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn check(input: usize, hidden: usize, batch: usize, t_len: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ps = ParamStore::new();
    let cell = Lstm::new(&mut ps, "cell", input, hidden, &mut rng).unwrap();
    let x: Vec<f32> = (0..t_len * batch * input)
        .map(|_| rng.gen_range(-2.0f32..2.0))
        .collect();
    let mut cache = LstmCache::default();
    cell.forward_seq(&ps, t_len, batch, &x, None, None, &mut cache)
        .unwrap();
    let mut h = vec![f32::NAN; t_len * batch * hidden];
    let mut scratch = Vec::new();
    // The acting step, carried from a zero state, gives the same bits as well.
    let (mut hs, mut cs) = (vec![0.0; batch * hidden], vec![0.0; batch * hidden]);
    for t in 0..t_len {
        let xt = &x[t * batch * input..(t + 1) * batch * input];
        cell.step(&ps, batch, xt, &mut hs, &mut cs, &mut scratch)
            .unwrap();
        let want = &cache.h()[t * batch * hidden..(t + 1) * batch * hidden];
        assert!(
            hs.iter().zip(want).all(|(a, b)| a.to_bits() == b.to_bits()),
            "in {input}, H {hidden}, B {batch}: step {t} differs from forward_seq"
        );
    }
    for round in 0..2 {
        // The second round reuses the grown scratch.
        cell.infer_seq(&ps, t_len, batch, &x, &mut h, &mut scratch)
            .unwrap();
        let same = h
            .iter()
            .zip(cache.h())
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(
            same,
            "in {input}, H {hidden}, B {batch}, T {t_len}, round {round}: outputs differ"
        );
    }
}

#[test]
fn infer_seq_gives_the_bits_of_forward_seq() {
    for threads in [1, 2, 3] {
        set_threads(threads);
        for &(input, hidden, batch, t_len) in &[
            (5, 16, 1, 1),
            (32, 128, 40, 6),
            (128, 128, 130, 4),
            (17, 20, 9, 5),
            (512, 128, 24, 3),
            (6, 2, 13, 4),
            (9, 3, 30, 3),
            (300, 64, 64, 7),
        ] {
            check(input, hidden, batch, t_len, (input * 31 + batch) as u64);
        }
    }
}

#[test]
fn infer_seq_refuses_bad_lengths() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut ps = ParamStore::new();
    let cell = Lstm::new(&mut ps, "cell", 4, 16, &mut rng).unwrap();
    let mut scratch = Vec::new();
    let mut h = vec![0.0; 2 * 3 * 16];
    let e = cell
        .infer_seq(&ps, 2, 3, &[0.0; 23], &mut h, &mut scratch)
        .unwrap_err();
    assert!(e.to_string().contains("infer_seq x"), "{e}");
    let e = cell
        .infer_seq(&ps, 2, 3, &[0.0; 24], &mut h[..95], &mut scratch)
        .unwrap_err();
    assert!(e.to_string().contains("infer_seq h_out"), "{e}");
    assert!(cell
        .infer_seq(&ps, 0, 3, &[], &mut [], &mut scratch)
        .is_err());
}
