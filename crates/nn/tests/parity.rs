//! Parity with PyTorch: the fixture `tests/fixtures/reference_update.safetensors` was written
//! once by `scripts/torch_fixtures.py make` (PyTorch 2.15, CPU) and holds the initial weights,
//! one batch, the loss and every gradient of the first update of the torch_reference.py network,
//! and the weights after three updates (clip 10, Adam 5e-4). The reference model of this crate
//! must reproduce them; the test needs no PyTorch.

use std::path::Path;

use pgl_nn::io::{load_params_from, read_safetensors, NamedTensor, TensorData};
use pgl_nn::reference::{ReferenceBatch, ReferenceDims, ReferenceHyper, ReferenceLearner};

fn fixture() -> Vec<NamedTensor> {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/reference_update.safetensors");
    read_safetensors(&p).expect("fixture readable").0
}

fn get<'a>(ts: &'a [NamedTensor], name: &str) -> &'a NamedTensor {
    ts.iter()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("fixture lacks {name}"))
}

fn ints(t: &NamedTensor) -> Vec<i64> {
    match &t.data {
        TensorData::I64(v) => v.clone(),
        TensorData::F32(_) => panic!("{} is not I64", t.name),
    }
}

/// Renames `prefix.<param>` tensors to `<param>`.
fn strip(ts: &[NamedTensor], prefix: &str) -> Vec<NamedTensor> {
    ts.iter()
        .filter_map(|t| {
            t.name.strip_prefix(prefix).map(|n| NamedTensor {
                name: n.to_string(),
                ..t.clone()
            })
        })
        .collect()
}

fn max_rel(a: &[f32], b: &[f32]) -> f32 {
    let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-12);
    a.iter()
        .zip(b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn reference_update_matches_pytorch() {
    let ts = fixture();
    let d = ints(get(&ts, "dims"));
    let dims = ReferenceDims {
        n_agents: d[0] as usize,
        obs: d[1] as usize,
        hidden: d[2] as usize,
        actions: d[3] as usize,
    };
    let (b, t) = (d[4] as usize, d[5] as usize);
    let mut learner = ReferenceLearner::new(dims, ReferenceHyper::default(), 0).unwrap();
    let init = strip(&ts, "init.");
    load_params_from(&mut learner.online, &init).unwrap();
    load_params_from(&mut learner.target, &init).unwrap();
    let batch = ReferenceBatch {
        b,
        t,
        obs: get(&ts, "batch.obs").as_f32().unwrap().to_vec(),
        actions: ints(get(&ts, "batch.actions"))
            .iter()
            .map(|&a| a as usize)
            .collect(),
        rewards: get(&ts, "batch.rewards").as_f32().unwrap().to_vec(),
        mask: get(&ts, "batch.mask").as_f32().unwrap().to_vec(),
    };
    let losses = get(&ts, "losses").as_f32().unwrap().to_vec();
    let norms = get(&ts, "grad_norms").as_f32().unwrap().to_vec();

    // First update: loss and every gradient, before clipping.
    learner.online.zero_grad();
    let net = learner.net.clone();
    let loss = net
        .loss_and_grad(
            &mut learner.online,
            &learner.target,
            &batch,
            0.99,
            &mut learner.ws,
        )
        .unwrap();
    assert!(
        (loss - losses[0]).abs() <= 1e-5 * losses[0].abs().max(1.0),
        "loss {loss} vs torch {}",
        losses[0]
    );
    let grads = strip(&ts, "grad.");
    let mut worst = 0.0f32;
    for id in learner.online.ids() {
        let name = learner.online.name(id);
        let want = get(&grads, name).as_f32().unwrap();
        let e = max_rel(learner.online.grad(id), want);
        assert!(e < 1e-4, "gradient of {name}: max relative error {e:e}");
        worst = worst.max(e);
    }
    eprintln!(
        "parity: loss {loss} vs torch {}; worst gradient relative error {worst:e}",
        losses[0]
    );

    // Three full updates: losses, gradient norms, and the weights after Adam.
    let mut learner2 = ReferenceLearner::new(dims, ReferenceHyper::default(), 0).unwrap();
    load_params_from(&mut learner2.online, &init).unwrap();
    load_params_from(&mut learner2.target, &init).unwrap();
    for k in 0..3 {
        let s = learner2.update(&batch).unwrap();
        assert!(
            (s.loss - losses[k]).abs() <= 1e-5 * losses[k].abs().max(1.0),
            "update {k}: loss {} vs {}",
            s.loss,
            losses[k]
        );
        assert!(
            (s.grad_norm - norms[k]).abs() <= 1e-4 * norms[k],
            "update {k}: norm {} vs {}",
            s.grad_norm,
            norms[k]
        );
    }
    let after = strip(&ts, "after.");
    let mut worst = 0.0f32;
    for id in learner2.online.ids() {
        let name = learner2.online.name(id);
        let want = get(&after, name).as_f32().unwrap();
        let diff = learner2
            .online
            .value(id)
            .iter()
            .zip(want)
            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            diff < 2e-6,
            "weights {name} after 3 Adam steps: max abs diff {diff:e}"
        );
        worst = worst.max(diff);
    }
    eprintln!("parity: weights after 3 updates, worst abs diff {worst:e}");
}
