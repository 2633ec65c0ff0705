//! Finite-difference checks of every layer's backward pass, through many timesteps, reset masks,
//! carried initial states and input gradients. Each test builds a random layer, defines the
//! scalar loss `L = Σ w ⊙ output` with fixed random weights `w` (so every output element
//! matters), and compares analytic with central-difference gradients.

use pgl_nn::gradcheck::{check_input, check_params, GradCheckConfig, GradCheckReport};
use pgl_nn::heads::{gather, gather_backward, td_loss};
use pgl_nn::{Activation, Gru, GruCache, Linear, Lstm, LstmCache, ParamStore, TdLoss};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn randn(rng: &mut ChaCha8Rng, n: usize, scale: f32) -> Vec<f32> {
    (0..n)
        .map(|_| rng.gen_range(-1.0f32..1.0) * scale)
        .collect()
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum()
}

fn assert_passed(what: &str, r: &GradCheckReport) {
    assert!(
        r.passed(),
        "{what}: {} of {} entries off (worst ratio {:.2}): {:?}",
        r.mismatches.len(),
        r.checked,
        r.worst_ratio,
        &r.mismatches[..r.mismatches.len().min(5)]
    );
}

#[test]
fn linear_with_every_activation() {
    let acts = [
        Activation::Identity,
        Activation::Relu,
        Activation::Tanh,
        Activation::Sigmoid,
        Activation::Softplus,
        Activation::Abs,
        Activation::Elu { alpha: 1.0 },
    ];
    for act in acts {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut ps = ParamStore::new();
        let (n, din, dout) = (6, 5, 4);
        let l = Linear::new(&mut ps, "fc", din, dout, true, &mut rng).unwrap();
        let mut x = randn(&mut rng, n * din, 1.0);
        let w = randn(&mut rng, n * dout, 1.0);
        let forward = |ps: &ParamStore, x: &[f32]| {
            let mut pre = vec![0.0; n * dout];
            l.forward(ps, n, x, &mut pre).unwrap();
            let mut y = vec![0.0; n * dout];
            act.forward(&pre, &mut y).unwrap();
            (pre, y)
        };
        let mut dx = vec![0.0; n * din];
        let report = check_params(&mut ps, GradCheckConfig::default(), |ps, bw| {
            let (pre, y) = forward(ps, &x);
            if bw {
                let mut g = w.clone();
                act.backward(&pre, &y, &mut g).unwrap();
                l.backward(ps, n, &x, &g, Some(&mut dx)).unwrap();
            }
            dot(&y, &w)
        });
        assert_passed(&format!("Linear+{act:?} params"), &report);
        let ps_ref = ps.clone();
        let r = check_input("x", &mut x, &dx.clone(), GradCheckConfig::default(), |x| {
            dot(&forward(&ps_ref, x).1, &w)
        });
        assert_passed(&format!("Linear+{act:?} input"), &r);
    }
}

/// State masks with resets in the middle of sequences, including at t = 0.
fn reset_mask(t_len: usize, b: usize) -> Vec<f32> {
    let mut m = vec![1.0; t_len * b];
    m[b] = 0.0; // batch row 0 resets at t = 1
    m[3 * b + 1] = 0.0; // row 1 resets at t = 3
    m[2] = 0.0; // row 2 drops its initial state
    m
}

/// Hidden 5 exercises the scalar kernels; hidden 16 with 17 rows the AVX-512 kernels and the
/// split of the recurrence over row blocks (uneven blocks).
#[test]
fn lstm_through_time_with_masks_initial_state_and_inputs() {
    for (b, h) in [(3, 5), (17, 16)] {
        lstm_case(b, h);
    }
}

fn lstm_case(b: usize, h: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (t_len, din) = (9, 4);
    let mut ps = ParamStore::new();
    let lstm = Lstm::new(&mut ps, "cell", din, h, &mut rng).unwrap();
    let mut x = randn(&mut rng, t_len * b * din, 1.0);
    let h0 = randn(&mut rng, b * h, 0.5);
    let c0 = randn(&mut rng, b * h, 0.5);
    let w = randn(&mut rng, t_len * b * h, 1.0);
    let mask = reset_mask(t_len, b);
    let mut cache = LstmCache::default();
    let (mut dx, mut dh0, mut dc0) = (vec![0.0; x.len()], vec![0.0; b * h], vec![0.0; b * h]);
    let report = check_params(&mut ps, GradCheckConfig::default(), |ps, bw| {
        lstm.forward_seq(ps, t_len, b, &x, Some((&h0, &c0)), Some(&mask), &mut cache)
            .unwrap();
        let l = dot(cache.h(), &w);
        if bw {
            lstm.backward_seq(
                ps,
                &x,
                &w,
                &mut cache,
                Some(&mut dx),
                Some((&mut dh0, &mut dc0)),
                Some(&mask),
            )
            .unwrap();
        }
        l
    });
    assert_passed("LSTM params", &report);
    let ps_ref = ps.clone();
    let run = |x: &[f32], h0: &[f32], c0: &[f32]| {
        let mut c = LstmCache::default();
        lstm.forward_seq(&ps_ref, t_len, b, x, Some((h0, c0)), Some(&mask), &mut c)
            .unwrap();
        dot(c.h(), &w)
    };
    let cfg = GradCheckConfig::default();
    assert_passed(
        "LSTM dx",
        &check_input("x", &mut x.clone(), &dx, cfg, |x| run(x, &h0, &c0)),
    );
    assert_passed(
        "LSTM dh0",
        &check_input("h0", &mut h0.clone(), &dh0, cfg, |v| run(&x, v, &c0)),
    );
    assert_passed(
        "LSTM dc0",
        &check_input("c0", &mut c0.clone(), &dc0, cfg, |v| run(&x, &h0, v)),
    );
    // Row 2 dropped its initial state at t = 0: no gradient may reach it.
    assert!(dh0[2 * h..3 * h]
        .iter()
        .chain(&dc0[2 * h..3 * h])
        .all(|&g| g == 0.0));
    let _ = &mut x;
}

#[test]
fn gru_through_time_with_masks_initial_state_and_inputs() {
    for (b, h) in [(3, 5), (17, 16)] {
        gru_case(b, h);
    }
}

fn gru_case(b: usize, h: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (t_len, din) = (8, 4);
    let mut ps = ParamStore::new();
    let gru = Gru::new(&mut ps, "cell", din, h, &mut rng).unwrap();
    let x = randn(&mut rng, t_len * b * din, 1.0);
    let h0 = randn(&mut rng, b * h, 0.5);
    let w = randn(&mut rng, t_len * b * h, 1.0);
    let mask = reset_mask(t_len, b);
    let mut cache = GruCache::default();
    let (mut dx, mut dh0) = (vec![0.0; x.len()], vec![0.0; b * h]);
    let report = check_params(&mut ps, GradCheckConfig::default(), |ps, bw| {
        gru.forward_seq(ps, t_len, b, &x, Some(&h0), Some(&mask), &mut cache)
            .unwrap();
        let l = dot(cache.h(), &w);
        if bw {
            gru.backward_seq(
                ps,
                &x,
                &w,
                &mut cache,
                Some(&mut dx),
                Some(&mut dh0),
                Some(&mask),
            )
            .unwrap();
        }
        l
    });
    assert_passed("GRU params", &report);
    let ps_ref = ps.clone();
    let run = |x: &[f32], h0: &[f32]| {
        let mut c = GruCache::default();
        gru.forward_seq(&ps_ref, t_len, b, x, Some(h0), Some(&mask), &mut c)
            .unwrap();
        dot(c.h(), &w)
    };
    let cfg = GradCheckConfig::default();
    assert_passed(
        "GRU dx",
        &check_input("x", &mut x.clone(), &dx, cfg, |v| run(v, &h0)),
    );
    assert_passed(
        "GRU dh0",
        &check_input("h0", &mut h0.clone(), &dh0, cfg, |v| run(&x, v)),
    );
    assert!(dh0[2 * h..3 * h].iter().all(|&g| g == 0.0));
}

#[test]
fn inference_steps_equal_training_forward() {
    // 130 rows split the inference step over threads (blocks of at least 64 rows).
    for (b, h) in [(4, 7), (19, 32), (130, 16)] {
        inference_case(b, h);
    }
}

fn inference_case(b: usize, h: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (t_len, din) = (6, 3);
    let mut ps = ParamStore::new();
    let lstm = Lstm::new(&mut ps, "l", din, h, &mut rng).unwrap();
    let gru = Gru::new(&mut ps, "g", din, h, &mut rng).unwrap();
    let x = randn(&mut rng, t_len * b * din, 1.0);
    let mut lc = LstmCache::default();
    lstm.forward_seq(&ps, t_len, b, &x, None, None, &mut lc)
        .unwrap();
    let mut gc = GruCache::default();
    gru.forward_seq(&ps, t_len, b, &x, None, None, &mut gc)
        .unwrap();
    let (mut hl, mut cl, mut hg, mut scratch) = (
        vec![0.0; b * h],
        vec![0.0; b * h],
        vec![0.0; b * h],
        Vec::new(),
    );
    for t in 0..t_len {
        let xt = &x[t * b * din..(t + 1) * b * din];
        lstm.step(&ps, b, xt, &mut hl, &mut cl, &mut scratch)
            .unwrap();
        gru.step(&ps, b, xt, &mut hg, &mut scratch).unwrap();
        let s = t * b * h..(t + 1) * b * h;
        for (a, e) in hl.iter().zip(&lc.h()[s.clone()]) {
            assert!((a - e).abs() < 1e-6);
        }
        for (a, e) in hg.iter().zip(&gc.h()[s]) {
            assert!((a - e).abs() < 1e-6);
        }
    }
}

#[test]
fn gather_and_td_losses() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (n, a) = (10, 7);
    let mut q = randn(&mut rng, n * a, 2.0);
    let actions: Vec<usize> = (0..n).map(|i| (i * 3) % a).collect();
    let y = randn(&mut rng, n, 2.0);
    let mask: Vec<f32> = (0..n).map(|i| if i % 4 == 3 { 0.0 } else { 1.0 }).collect();
    for kind in [TdLoss::Mse, TdLoss::Huber { delta: 0.7 }] {
        let loss = |q: &[f32]| {
            let mut chosen = vec![0.0; n];
            gather(q, a, &actions, &mut chosen).unwrap();
            td_loss(kind, &chosen, &y, &mask, None).unwrap() as f64
        };
        let mut chosen = vec![0.0; n];
        gather(&q, a, &actions, &mut chosen).unwrap();
        let mut dchosen = vec![0.0; n];
        td_loss(kind, &chosen, &y, &mask, Some(&mut dchosen)).unwrap();
        let mut dq = vec![0.0; n * a];
        gather_backward(&dchosen, a, &actions, &mut dq).unwrap();
        let r = check_input("q", &mut q, &dq, GradCheckConfig::default(), loss);
        assert_passed(&format!("{kind:?}"), &r);
    }
}

/// The whole reference update (target pass, agents, LSTM mixer, softplus mixing, masked TD
/// loss) against finite differences on a small network.
#[test]
fn full_reference_loss() {
    use pgl_nn::reference::{ReferenceBatch, ReferenceDims, ReferenceHyper, ReferenceLearner};
    let dims = ReferenceDims {
        n_agents: 3,
        obs: 5,
        hidden: 6,
        actions: 4,
    };
    let batch = ReferenceBatch::random(dims, 3, 7, 21);
    assert!(
        batch.mask.contains(&0.0) || batch.t / 2 == batch.t,
        "want padding in the batch"
    );
    let mut l = ReferenceLearner::new(dims, ReferenceHyper::default(), 4).unwrap();
    // A target that differs from the online net, as after some training.
    l.target.values_mut().iter_mut().for_each(|v| *v *= 0.9);
    let (net, target, mut ws) = (l.net.clone(), l.target.clone(), l.ws.clone());
    let cfg = GradCheckConfig {
        max_per_tensor: 12,
        ..GradCheckConfig::default()
    };
    let report = check_params(&mut l.online, cfg, |ps, bw| {
        if bw {
            net.loss_and_grad(ps, &target, &batch, 0.99, &mut ws)
                .unwrap() as f64
        } else {
            // Evaluate the loss only: gradients go to a throwaway copy.
            let mut tmp = ps.clone();
            net.loss_and_grad(&mut tmp, &target, &batch, 0.99, &mut ws)
                .unwrap() as f64
        }
    });
    assert_passed("reference loss", &report);
}

/// PPO pieces: log-softmax (with unavailable actions), entropy bonus, clipped surrogate and
/// clipped value loss, composed as a MAPPO-style loss of the logits and values.
#[test]
fn policy_losses() {
    use pgl_nn::policy::{
        categorical_entropy, clipped_value_loss, masked_log_softmax, masked_log_softmax_backward,
        ppo_clip_loss,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let (n, a) = (12, 5);
    let mut logits = randn(&mut rng, n * a, 1.5);
    let avail: Vec<bool> = (0..n * a).map(|i| i % 7 != 3).collect();
    let actions: Vec<usize> = (0..n)
        .map(|i| {
            (0..a)
                .find(|&k| avail[i * a + (k + i) % a])
                .map(|k| (k + i) % a)
                .unwrap()
        })
        .collect();
    let old = randn(&mut rng, n, 0.1)
        .iter()
        .map(|v| v - 1.6)
        .collect::<Vec<_>>();
    let adv = randn(&mut rng, n, 1.0);
    let mask: Vec<f32> = (0..n).map(|i| if i == 5 { 0.0 } else { 1.0 }).collect();
    let policy_loss = |z: &[f32]| {
        let mut lp = vec![0.0; n * a];
        masked_log_softmax(z, a, Some(&avail), &mut lp).unwrap();
        let mut chosen = vec![0.0; n];
        gather(&lp, a, &actions, &mut chosen).unwrap();
        let mut d = vec![0.0; n];
        let (l, _) = ppo_clip_loss(&chosen, &old, &adv, &mask, 0.2, &mut d).unwrap();
        let mut h = vec![0.0; n];
        categorical_entropy(&lp, a, &mut h, None).unwrap();
        l as f64 - 0.01 * h.iter().map(|&v| v as f64).sum::<f64>()
    };
    // Analytic: surrogate through gather and log-softmax, entropy bonus directly on the logits.
    let mut lp = vec![0.0; n * a];
    masked_log_softmax(&logits, a, Some(&avail), &mut lp).unwrap();
    let mut chosen = vec![0.0; n];
    gather(&lp, a, &actions, &mut chosen).unwrap();
    let mut dchosen = vec![0.0; n];
    ppo_clip_loss(&chosen, &old, &adv, &mask, 0.2, &mut dchosen).unwrap();
    let mut dlp = vec![0.0; n * a];
    gather_backward(&dchosen, a, &actions, &mut dlp).unwrap();
    let mut dz = vec![0.0; n * a];
    masked_log_softmax_backward(&lp, a, &dlp, &mut dz).unwrap();
    let mut h = vec![0.0; n];
    categorical_entropy(&lp, a, &mut h, Some((&vec![-0.01; n], &mut dz))).unwrap();
    let cfg = GradCheckConfig {
        eps: 2e-3,
        ..GradCheckConfig::default()
    };
    assert_passed(
        "PPO policy loss",
        &check_input("logits", &mut logits, &dz, cfg, policy_loss),
    );

    let v_old = randn(&mut rng, n, 1.0);
    let ret = randn(&mut rng, n, 1.0);
    let mut v: Vec<f32> = v_old
        .iter()
        .zip(randn(&mut rng, n, 0.5))
        .map(|(a, b)| a + b)
        .collect();
    let mut dv = vec![0.0; n];
    clipped_value_loss(&v, &v_old, &ret, &mask, 0.2, &mut dv).unwrap();
    let r = check_input("value", &mut v, &dv, cfg, |v| {
        let mut d = vec![0.0; n];
        clipped_value_loss(v, &v_old, &ret, &mask, 0.2, &mut d).unwrap() as f64
    });
    assert_passed("clipped value loss", &r);

    // The Huber variant, with δ small enough that some errors are beyond it.
    let ret: Vec<f32> = ret.iter().map(|r| 3.0 * r).collect();
    let mut dv = vec![0.0; n];
    pgl_nn::policy::clipped_huber_value_loss(&v, &v_old, &ret, &mask, 0.2, 1.0, &mut dv).unwrap();
    assert!(dv.iter().all(|d| d.abs() <= 1.0 / 11.0 + 1e-6), "{dv:?}");
    let r = check_input("value", &mut v, &dv, cfg, |v| {
        let mut d = vec![0.0; n];
        pgl_nn::policy::clipped_huber_value_loss(v, &v_old, &ret, &mask, 0.2, 1.0, &mut d).unwrap()
            as f64
    });
    assert_passed("clipped Huber value loss", &r);
}

#[test]
fn layer_norm_parameters_and_inputs() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut ps = ParamStore::new();
    let (n, f) = (5, 6);
    let ln = pgl_nn::LayerNorm::new(&mut ps, "ln", f, &mut rng).unwrap();
    // Non-trivial γ, β so that their gradients and the input path all matter.
    let g = randn(&mut rng, f, 1.0);
    ps.value_mut(ln.weight).copy_from_slice(&g);
    let b = randn(&mut rng, f, 1.0);
    ps.value_mut(ln.bias).copy_from_slice(&b);
    let mut x = randn(&mut rng, n * f, 2.0);
    let w = randn(&mut rng, n * f, 1.0);
    let mut dx = vec![0.0; n * f];
    let report = check_params(&mut ps, GradCheckConfig::default(), |ps, bw| {
        let mut y = vec![0.0; n * f];
        ln.forward(ps, n, &x, &mut y).unwrap();
        if bw {
            ln.backward(ps, n, &x, &w, Some(&mut dx)).unwrap();
        }
        dot(&y, &w)
    });
    assert_passed("LayerNorm parameters", &report);
    let ps2 = ps.clone();
    let r = check_input("x", &mut x, &dx, GradCheckConfig::default(), |x| {
        let mut y = vec![0.0; n * f];
        ln.forward(&ps2, n, x, &mut y).unwrap();
        dot(&y, &w)
    });
    assert_passed("LayerNorm input", &r);
}
