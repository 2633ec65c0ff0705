use super::*;
use crate::params::ParamStore;

fn naive(m: usize, k: usize, n: usize, a: &[f32], ta: Trans, b: &[f32], tb: Trans) -> Vec<f32> {
    let mut c = vec![0.0; m * n];
    for i in 0..m {
        for j in 0..n {
            let mut s = 0.0;
            for p in 0..k {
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
                s += av * bv;
            }
            c[i * n + j] = s;
        }
    }
    c
}

/// Shapes around every blocking edge: m across MR/MC multiples, n across the 16/32 column
/// masks and the narrow-output fallback, k across the depth block.
#[test]
fn every_path_matches_naive_product() {
    let shapes = [
        (5, 7, 3),
        (1, 1, 16),
        (13, 9, 17),
        (12, 256, 32),
        (25, 257, 33),
        (121, 300, 48),
        (130, 64, 512),
        (64, 520, 40),
        // A narrow weight gradient over a deep k (the single-threaded Aᵀ·B path).
        (7, 3001, 40),
        // Depths of 4q + 3 and 256 + 4q + 2: the in-place AVX-512 kernel's depth loop runs
        // four steps at a time, then the rest one by one.
        (24, 11, 40),
        (36, 262, 64),
    ];
    for &(m, k, n) in &shapes {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        for ta in [Trans::No, Trans::Yes] {
            for tb in [Trans::No, Trans::Yes] {
                let want = naive(m, k, n, &a, ta, &b, tb);
                let tol = 1e-5 * (k as f32).sqrt() * 4.0;
                for beta in [0.0f32, 0.5] {
                    let init: Vec<f32> = (0..m * n).map(|i| (i % 5) as f32).collect();
                    let mut c = init.clone();
                    sgemm(m, k, n, 1.5, &a, ta, &b, tb, beta, &mut c);
                    let mut cp = if beta == 0.0 {
                        vec![f32::NAN; m * n]
                    } else {
                        init.clone()
                    };
                    let mut pb = PackedB::default();
                    pb.pack(k, n, &b, tb);
                    sgemm_packed(m, 1.5, &a, ta, &pb, beta, &mut cp);
                    for i in 0..m * n {
                        let w = 1.5 * want[i] + beta * init[i];
                        assert!(
                            (c[i] - w).abs() < tol,
                            "{m}x{k}x{n} {ta:?} {tb:?}: {} vs {w}",
                            c[i]
                        );
                        assert!((cp[i] - w).abs() < tol, "packed {m}x{k}x{n} {ta:?} {tb:?}");
                    }
                }
            }
        }
    }
}

/// A row-major A's packed tail keeps stale values in the panel rows below it (no kernel
/// stores those rows): a product right after one that left NaN there (a tail of 11 rows) still
/// matches the naive product in every element (a tail of one row, then of five, across the
/// depth block), on the plain and the prepacked B.
#[test]
fn stale_rows_below_a_packed_tail_change_nothing() {
    let (k, n) = (300, 40);
    let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
    let mut pb = PackedB::default();
    pb.pack(k, n, &b, Trans::No);
    for m in [13, 17] {
        let poison = vec![f32::NAN; 23 * k];
        let mut c = vec![0.0; 23 * n];
        sgemm(
            23,
            k,
            n,
            1.0,
            &poison,
            Trans::No,
            &b,
            Trans::No,
            0.0,
            &mut c,
        );
        sgemm_packed(23, 1.0, &poison, Trans::No, &pb, 0.0, &mut c);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let want = naive(m, k, n, &a, Trans::No, &b, Trans::No);
        let tol = 1e-5 * (k as f32).sqrt() * 4.0;
        let mut c = vec![0.0; m * n];
        sgemm(m, k, n, 1.0, &a, Trans::No, &b, Trans::No, 0.0, &mut c);
        let mut cp = vec![0.0; m * n];
        sgemm_packed(m, 1.0, &a, Trans::No, &pb, 0.0, &mut cp);
        for i in 0..m * n {
            assert!(
                (c[i] - want[i]).abs() < tol,
                "{m} rows: {} vs {}",
                c[i],
                want[i]
            );
            assert!((cp[i] - want[i]).abs() < tol, "packed, {m} rows: {}", cp[i]);
        }
    }
}

/// Each output row is the same k-ordered sum whether it is computed in a full 12-row tile
/// or in a 4- or 8-row tail tile: the first rows of a product over 1..=25 rows have the
/// bits of those rows in a product over 36 rows (row-major A read in place, its packed
/// tail, a prepacked B; k below and across the depth block).
/// The weight gradients `dYᵀ·X` left matrixmultiply for our kernel; both sum each element
/// over the same KC-deep blocks with one FMA chain per block, so training runs keep their bits.
#[cfg(all(target_arch = "x86_64", feature = "mm-avx512"))]
#[test]
fn weight_gradients_have_matrixmultiplys_bits() {
    if !uses_avx512() {
        eprintln!("skipped: no AVX-512 on this CPU, the weight gradients run matrixmultiply");
        return;
    }
    // Row and column tails of every kind, one to many depth blocks; depths whose last block
    // is not a multiple of four (the transposed A is packed four depths at a time, then the
    // rest one by one).
    for &(m, k, n) in &[
        (16, 5, 16),
        (29, 700, 47),
        (40, 515, 33),
        (36, 258, 64),
        (128, 3264, 80),
        (512, 1100, 128),
    ] {
        let a: Vec<f32> = (0..k * m).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let init: Vec<f32> = (0..m * n).map(|i| (i % 7) as f32 * 0.3 - 1.0).collect();
        for beta in [0.0f32, 1.0] {
            let mut ours = init.clone();
            sgemm(m, k, n, 1.0, &a, Trans::Yes, &b, Trans::No, beta, &mut ours);
            let mut theirs = init.clone();
            mm_sgemm(
                m,
                k,
                n,
                1.0,
                &a,
                Trans::Yes,
                &b,
                Trans::No,
                beta,
                &mut theirs,
            );
            let same = ours
                .iter()
                .zip(&theirs)
                .all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(
                same,
                "{m}x{k}x{n} beta {beta}: bits differ from matrixmultiply"
            );
        }
    }
}

#[test]
fn rows_have_the_same_bits_whatever_the_row_count() {
    for &(k, n) in &[(9, 17), (128, 512), (300, 48)] {
        let big = 36;
        let a: Vec<f32> = (0..big * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let mut pb = PackedB::default();
        pb.pack(k, n, &b, Trans::Yes);
        let mut full = vec![0.0; big * n];
        sgemm(
            big,
            k,
            n,
            1.0,
            &a,
            Trans::No,
            &b,
            Trans::Yes,
            0.0,
            &mut full,
        );
        let mut full_packed = vec![0.0; big * n];
        sgemm_packed(big, 1.0, &a, Trans::No, &pb, 0.0, &mut full_packed);
        assert_eq!(full, full_packed);
        for m in 1..=25 {
            let mut c = vec![0.0; m * n];
            sgemm(
                m,
                k,
                n,
                1.0,
                &a[..m * k],
                Trans::No,
                &b,
                Trans::Yes,
                0.0,
                &mut c,
            );
            assert_eq!(c, full[..m * n], "{m} rows, k = {k}, n = {n}");
            let mut cp = vec![0.0; m * n];
            sgemm_packed(m, 1.0, &a[..m * k], Trans::No, &pb, 0.0, &mut cp);
            assert_eq!(cp, full[..m * n], "packed, {m} rows, k = {k}, n = {n}");
        }
    }
}

/// A parameter packed with [`PackedB::pack_param`] is packed again after any write to its
/// store, and a clone of the store never shares the packs of the original.
#[test]
fn packed_parameters_follow_every_write() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let mut ps = ParamStore::new();
    let (k, n) = (40, 64);
    let w = ps
        .add("w", &[n, k], crate::Init::Uniform(1.0), &mut rng)
        .unwrap();
    let x: Vec<f32> = (0..5 * k).map(|i| (i as f32 * 0.3).sin()).collect();
    let product = |ps: &ParamStore, pb: &mut PackedB| {
        pb.pack_param(ps, w, k, n, Trans::Yes);
        let mut c = vec![0.0; 5 * n];
        sgemm_packed(5, 1.0, &x, Trans::No, pb, 0.0, &mut c);
        c
    };
    let fresh = |ps: &ParamStore| {
        let mut c = vec![0.0; 5 * n];
        sgemm(
            5,
            k,
            n,
            1.0,
            &x,
            Trans::No,
            ps.value(w),
            Trans::Yes,
            0.0,
            &mut c,
        );
        c
    };
    let mut pb = PackedB::default();
    assert_eq!(product(&ps, &mut pb), fresh(&ps));
    let before = ps.stamp();
    ps.grad_mut(w).fill(1.0);
    ps.zero_grad();
    assert_eq!(ps.stamp(), before, "gradients do not move the stamp");
    assert!(pb.holds(&ps, w, Trans::Yes));
    let writes: [&dyn Fn(&mut ParamStore); 5] = [
        &|p| p.value_mut(w)[0] += 1.0,
        &|p| p.values_mut()[3] -= 2.0,
        &|p| p.values_and_grads_mut().0[7] *= 0.5,
        &|p| {
            let mut other = p.clone();
            other.values_mut().iter_mut().for_each(|v| *v *= 0.9);
            p.soft_update_from(&other, 0.5).unwrap();
        },
        &|p| {
            let mut other = p.clone();
            other.values_mut().iter_mut().for_each(|v| *v += 0.25);
            p.copy_values_from(&other).unwrap();
        },
    ];
    for write in writes {
        let before = ps.stamp();
        write(&mut ps);
        assert_ne!(ps.stamp(), before);
        assert!(!pb.holds(&ps, w, Trans::Yes));
        assert_eq!(product(&ps, &mut pb), fresh(&ps));
    }
    let mut copy = ps.clone();
    assert_ne!(copy.stamp(), ps.stamp());
    assert!(!pb.holds(&copy, w, Trans::Yes));
    copy.value_mut(w).fill(0.5);
    assert_eq!(product(&copy, &mut pb), fresh(&copy));
    assert_eq!(product(&ps, &mut pb), fresh(&ps));
    // A plain pack forgets the parameter it held.
    pb.pack(k, n, copy.value(w), Trans::Yes);
    assert!(!pb.holds(&copy, w, Trans::Yes));
}

#[test]
fn all_transpose_combinations_match_naive_product() {
    let (m, k, n) = (5, 7, 3);
    let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
    for ta in [Trans::No, Trans::Yes] {
        for tb in [Trans::No, Trans::Yes] {
            let want = naive(m, k, n, &a, ta, &b, tb);
            let mut c = vec![1.0; m * n];
            sgemm(m, k, n, 1.0, &a, ta, &b, tb, 0.5, &mut c);
            for (x, w) in c.iter().zip(&want) {
                assert!((x - (w + 0.5)).abs() < 1e-5, "{ta:?} {tb:?}: {x} vs {w}");
            }
        }
    }
}

/// matrixmultiply's products (every product on CPUs without AVX-512) split over row blocks of C
/// on our threads: each row has the bits of the one-thread product, whatever the split.
#[test]
fn matrixmultiply_rows_have_the_same_bits_over_any_thread_count() {
    // Large enough that two, three and five threads really split them (≥ 4 MFLOP per thread).
    for &(m, k, n) in &[(37, 1200, 450), (130, 512, 512), (200, 2200, 47)] {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        for (ta, tb) in [
            (Trans::No, Trans::No),
            (Trans::No, Trans::Yes),
            (Trans::Yes, Trans::No),
            (Trans::Yes, Trans::Yes),
        ] {
            let init: Vec<f32> = (0..m * n).map(|i| (i % 5) as f32 - 2.0).collect();
            let product = |threads: usize| {
                let mut c = init.clone();
                crate::gemm::with_threads(threads, || {
                    mm_sgemm(m, k, n, 1.0, &a, ta, &b, tb, 1.0, &mut c)
                });
                c
            };
            let one = product(1);
            let want = naive(m, k, n, &a, ta, &b, tb);
            let tol = 1e-5 * (k as f32).sqrt() * 4.0;
            for i in 0..m * n {
                assert!(
                    (one[i] - want[i] - init[i]).abs() < tol,
                    "{m}x{k}x{n} {ta:?} {tb:?}"
                );
            }
            for threads in [2, 3, 5] {
                let split = product(threads);
                let same = one
                    .iter()
                    .zip(&split)
                    .all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{m}x{k}x{n} {ta:?} {tb:?}: {threads} threads differ");
            }
        }
    }
}

/// Whether this CPU runs the AVX2 + FMA kernel (`gemm_avx2`).
#[cfg(target_arch = "x86_64")]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// The product on kernel family `K`, plain and with a prepacked B.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
fn on_kernel<K: avx::Kernel>(
    family: Family,
    (m, k, n): (usize, usize, usize),
    alpha: f32,
    a: &[f32],
    ta: Trans,
    b: &[f32],
    tb: Trans,
    beta: f32,
    init: &[f32],
) -> (Vec<f32>, Vec<f32>) {
    let mut c = init.to_vec();
    tiled::<K>(m, k, n, alpha, a, ta, b, tb, beta, &mut c);
    let mut pb = PackedB::default();
    pb.pack_for(family, k, n, b, tb);
    let mut cp = init.to_vec();
    sgemm_packed(m, alpha, a, ta, &pb, beta, &mut cp);
    (c, cp)
}

fn same_bits(x: &[f32], y: &[f32]) -> bool {
    x.len() == y.len() && x.iter().zip(y).all(|(a, b)| a.to_bits() == b.to_bits())
}

/// The AVX2 kernel (what CPUs without AVX-512 run) on shapes around its edges: rows across
/// its 6-row tile, its 2- and 4-row tails and the 120-row block, columns across the 8- and
/// 16-lane masks, depth across the 256-deep block; every transpose, β = 0 and β ≠ 0.
#[cfg(target_arch = "x86_64")]
#[test]
fn the_avx2_kernel_matches_the_naive_product() {
    if !has_avx2_fma() {
        eprintln!("skipped: no AVX2 + FMA on this CPU");
        return;
    }
    let shapes = [
        (1, 1, 16),
        (2, 5, 9),
        (5, 7, 3),
        (6, 256, 16),
        (13, 9, 17),
        (25, 257, 33),
        (121, 300, 48),
        (130, 64, 512),
        (64, 520, 40),
        // Depths of 4q + 3 and 256 + 4q + 2, as in the AVX-512 test.
        (12, 11, 24),
        (18, 262, 32),
    ];
    for &(m, k, n) in &shapes {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let tol = 1e-5 * (k as f32).sqrt() * 4.0;
        for ta in [Trans::No, Trans::Yes] {
            for tb in [Trans::No, Trans::Yes] {
                let want = naive(m, k, n, &a, ta, &b, tb);
                for beta in [0.0f32, 0.5] {
                    let init: Vec<f32> = (0..m * n).map(|i| (i % 5) as f32).collect();
                    let start = if beta == 0.0 {
                        vec![f32::NAN; m * n]
                    } else {
                        init.clone()
                    };
                    let (c, cp) = on_kernel::<avx::Avx2>(
                        Family::Avx2,
                        (m, k, n),
                        1.5,
                        &a,
                        ta,
                        &b,
                        tb,
                        beta,
                        &start,
                    );
                    for i in 0..m * n {
                        let w = 1.5 * want[i] + beta * init[i];
                        assert!((c[i] - w).abs() < tol, "{m}x{k}x{n} {ta:?} {tb:?} {beta}");
                        assert!((cp[i] - w).abs() < tol, "packed {m}x{k}x{n} {ta:?} {tb:?}");
                    }
                }
            }
        }
    }
}

/// The AVX2 kernel computes every element as the AVX-512 kernel does (one FMA chain per
/// 256-deep block, the same epilogue), so the two give the same bits, at any thread count.
#[cfg(target_arch = "x86_64")]
#[test]
fn the_avx2_kernel_has_the_avx512_kernels_bits() {
    if !(has_avx2_fma() && std::arch::is_x86_feature_detected!("avx512f")) {
        eprintln!("skipped: this CPU lacks AVX-512F or AVX2 + FMA");
        return;
    }
    for &(m, k, n) in &[
        (7, 300, 20),
        (37, 1200, 450),
        (130, 512, 512),
        (200, 2200, 47),
    ] {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let init: Vec<f32> = (0..m * n).map(|i| (i % 7) as f32 * 0.3 - 1.0).collect();
        for (ta, tb) in [
            (Trans::No, Trans::No),
            (Trans::No, Trans::Yes),
            (Trans::Yes, Trans::No),
            (Trans::Yes, Trans::Yes),
        ] {
            for (alpha, beta) in [(1.0f32, 0.0f32), (1.0, 1.0), (1.5, 0.5)] {
                let shape = (m, k, n);
                let wide = on_kernel::<avx::Avx512>(
                    Family::Avx512,
                    shape,
                    alpha,
                    &a,
                    ta,
                    &b,
                    tb,
                    beta,
                    &init,
                );
                for threads in [1, 2, 3] {
                    let narrow = crate::gemm::with_threads(threads, || {
                        on_kernel::<avx::Avx2>(
                            Family::Avx2,
                            shape,
                            alpha,
                            &a,
                            ta,
                            &b,
                            tb,
                            beta,
                            &init,
                        )
                    });
                    let what =
                        format!("{m}x{k}x{n} {ta:?} {tb:?} α {alpha} β {beta}, {threads} threads");
                    assert!(same_bits(&narrow.0, &wide.0), "{what}");
                    assert!(same_bits(&narrow.1, &wide.1), "packed {what}");
                }
            }
        }
    }
}

/// With α = 1 and β ∈ {0, 1} (every product of the networks) the AVX2 kernel has the bits
/// of matrixmultiply, which CPUs without AVX-512 ran before it: the same 256-deep blocks and
/// FMA chains, so their training runs keep their numbers.
#[cfg(target_arch = "x86_64")]
#[test]
fn the_avx2_kernel_has_matrixmultiplys_bits() {
    if !has_avx2_fma() {
        eprintln!("skipped: no AVX2 + FMA on this CPU");
        return;
    }
    for &(m, k, n) in &[(16, 5, 16), (29, 700, 47), (128, 3264, 80), (130, 512, 512)] {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let init: Vec<f32> = (0..m * n).map(|i| (i % 7) as f32 * 0.3 - 1.0).collect();
        for (ta, tb) in [
            (Trans::No, Trans::No),
            (Trans::No, Trans::Yes),
            (Trans::Yes, Trans::No),
            (Trans::Yes, Trans::Yes),
        ] {
            for beta in [0.0f32, 1.0] {
                let (ours, _) = on_kernel::<avx::Avx2>(
                    Family::Avx2,
                    (m, k, n),
                    1.0,
                    &a,
                    ta,
                    &b,
                    tb,
                    beta,
                    &init,
                );
                let mut theirs = init.clone();
                mm_sgemm(m, k, n, 1.0, &a, ta, &b, tb, beta, &mut theirs);
                assert!(
                    same_bits(&ours, &theirs),
                    "{m}x{k}x{n} {ta:?} {tb:?} β {beta}: bits differ from matrixmultiply"
                );
            }
        }
    }
}

/// The narrow products `A·Wᵀ` (n < 16: Q heads, mixer weights) on AVX2 have the lanes and
/// the reduction of the AVX-512 dot products, so their bits; both match the naive product.
#[cfg(target_arch = "x86_64")]
#[test]
fn narrow_products_have_the_same_bits_on_avx2_and_avx512() {
    if !has_avx2_fma() {
        eprintln!("skipped: no AVX2 + FMA on this CPU");
        return;
    }
    let wide = std::arch::is_x86_feature_detected!("avx512f");
    for &m in &[1usize, 5, 33] {
        for &k in &[1usize, 7, 8, 9, 16, 17, 23, 40, 128, 300] {
            for &n in &[1usize, 3, 7, 15] {
                let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
                let w: Vec<f32> = (0..n * k).map(|i| (i as f32 * 0.11).cos()).collect();
                let init: Vec<f32> = (0..m * n).map(|i| (i % 5) as f32 - 2.0).collect();
                let want = naive(m, k, n, &a, Trans::No, &w, Trans::Yes);
                for (alpha, beta) in [(1.0f32, 0.0f32), (1.0, 1.0), (1.5, 0.5)] {
                    let mut narrow = init.clone();
                    let (ap, wp) = (a.as_ptr(), w.as_ptr());
                    // SAFETY: AVX2 + FMA detected; A is m×k, W is n×k, C is m×n.
                    unsafe {
                        crate::gemm_avx2::narrow_abt(
                            m,
                            k,
                            n,
                            alpha,
                            ap,
                            wp,
                            beta,
                            narrow.as_mut_ptr(),
                        )
                    };
                    let tol = 1e-5 * (k as f32).sqrt() * 4.0;
                    for i in 0..m * n {
                        let x = alpha * want[i] + beta * init[i];
                        assert!(
                            (narrow[i] - x).abs() < tol,
                            "{m}x{k}x{n}: {} vs {x}",
                            narrow[i]
                        );
                    }
                    if wide {
                        let mut c512 = init.clone();
                        // SAFETY: AVX-512F detected; the same lengths.
                        unsafe {
                            crate::gemm_avx512::narrow_abt(
                                m,
                                k,
                                n,
                                alpha,
                                ap,
                                wp,
                                beta,
                                c512.as_mut_ptr(),
                            )
                        };
                        assert!(same_bits(&narrow, &c512), "{m}x{k}x{n} α {alpha} β {beta}");
                    }
                }
            }
        }
    }
}
