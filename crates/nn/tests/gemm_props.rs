//! Property tests of the matrix product every layer stands on: for random shapes (across the
//! kernel's 12-row, 32-column and 16-lane edges), transposes, α and β, `sgemm` and the
//! pre-packed `sgemm_packed` agree with a naive f64 triple loop.

use pgl_nn::gemm::{sgemm, sgemm_packed, PackedB, Trans};
use proptest::prelude::*;

fn naive(m: usize, k: usize, n: usize, a: &[f32], ta: Trans, b: &[f32], tb: Trans) -> Vec<f64> {
    let mut c = vec![0.0; m * n];
    for i in 0..m {
        for j in 0..n {
            c[i * n + j] = (0..k)
                .map(|p| {
                    let av = if ta == Trans::No {
                        a[i * k + p]
                    } else {
                        a[p * m + i]
                    };
                    let bv = if tb == Trans::No {
                        b[p * n + j]
                    } else {
                        b[j * k + p]
                    };
                    av as f64 * bv as f64
                })
                .sum();
        }
    }
    c
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn products_match_naive(
        m in 1usize..40, k in 1usize..300, n in 1usize..70,
        ta in any::<bool>(), tb in any::<bool>(),
        alpha in -2.0f32..2.0, beta in prop_oneof![Just(0.0f32), -1.0f32..1.0],
        seed in any::<u32>(),
    ) {
        let (ta, tb) = (if ta { Trans::Yes } else { Trans::No }, if tb { Trans::Yes } else { Trans::No });
        let val = |i: usize, s: u32| (((i as u32).wrapping_mul(2_654_435_761) ^ s) % 2001) as f32 / 1000.0 - 1.0;
        let a: Vec<f32> = (0..m * k).map(|i| val(i, seed)).collect();
        let b: Vec<f32> = (0..k * n).map(|i| val(i, seed.rotate_left(7))).collect();
        let c0: Vec<f32> = (0..m * n).map(|i| val(i, seed.rotate_left(13))).collect();
        let want = naive(m, k, n, &a, ta, &b, tb);
        let mut c = c0.clone();
        sgemm(m, k, n, alpha, &a, ta, &b, tb, beta, &mut c);
        let mut pb = PackedB::default();
        pb.pack(k, n, &b, tb);
        let mut cp = c0.clone();
        sgemm_packed(m, alpha, &a, ta, &pb, beta, &mut cp);
        let tol = 1e-5 * (k as f64) + 1e-5;
        for i in 0..m * n {
            let w = alpha as f64 * want[i] + beta as f64 * c0[i] as f64;
            prop_assert!((c[i] as f64 - w).abs() <= tol, "sgemm {}: {} vs {}", i, c[i], w);
            prop_assert!((cp[i] as f64 - w).abs() <= tol, "packed {}: {} vs {}", i, cp[i], w);
        }
    }
}
