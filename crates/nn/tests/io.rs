//! Checkpoint round trips: parameters and Adam state survive save/load bit for bit, names and
//! shapes are validated, and a resumed optimiser continues exactly like the original.

use pgl_nn::io::{
    load_checkpoint, read_safetensors, save_checkpoint, write_safetensors, NamedTensor,
};
use pgl_nn::reference::{ReferenceBatch, ReferenceDims, ReferenceHyper, ReferenceLearner};
use pgl_nn::NnError;

fn small() -> (ReferenceDims, ReferenceBatch) {
    let dims = ReferenceDims {
        n_agents: 2,
        obs: 4,
        hidden: 5,
        actions: 3,
    };
    (dims, ReferenceBatch::random(dims, 2, 5, 1))
}

#[test]
fn resume_from_checkpoint_continues_identically() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ckpt.safetensors");
    let (dims, batch) = small();
    let mut a = ReferenceLearner::new(dims, ReferenceHyper::default(), 3).unwrap();
    a.update(&batch).unwrap();
    a.update(&batch).unwrap();
    save_checkpoint(&path, &a.online, Some(&a.adam)).unwrap();

    let mut b = ReferenceLearner::new(dims, ReferenceHyper::default(), 99).unwrap();
    assert_ne!(a.online.values(), b.online.values());
    load_checkpoint(&path, &mut b.online, Some(&mut b.adam)).unwrap();
    b.target.copy_values_from(&a.target).unwrap();
    assert_eq!(a.online.values(), b.online.values());
    assert_eq!(
        (a.adam.step, &a.adam.m, &a.adam.v),
        (b.adam.step, &b.adam.m, &b.adam.v)
    );
    let (sa, sb) = (a.update(&batch).unwrap(), b.update(&batch).unwrap());
    assert_eq!(sa, sb);
    assert_eq!(a.online.values(), b.online.values());

    // PyTorch-compatible names are present.
    let (ts, _) = read_safetensors(&path).unwrap();
    for name in [
        "agent.fc1.weight",
        "agent.cell.weight_ih",
        "mixer.b.bias",
        "optim.exp_avg.agent.q.weight",
        "optim.step",
    ] {
        assert!(ts.iter().any(|t| t.name == name), "missing {name}");
    }
    assert!(!dir.path().join(".ckpt.safetensors.tmp").exists());
}

#[test]
fn wrong_shapes_and_missing_tensors_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.safetensors");
    let (dims, _) = small();
    let mut l = ReferenceLearner::new(dims, ReferenceHyper::default(), 0).unwrap();
    write_safetensors(
        &path,
        &[NamedTensor::f32("agent.fc1.weight", &[2, 2], vec![0.0; 4])],
        None,
    )
    .unwrap();
    assert!(matches!(
        load_checkpoint(&path, &mut l.online, None),
        Err(NnError::ParamShape { .. })
    ));
    write_safetensors(&path, &[NamedTensor::f32("other", &[1], vec![0.0])], None).unwrap();
    assert!(matches!(
        load_checkpoint(&path, &mut l.online, None),
        Err(NnError::MissingParam(_))
    ));
    std::fs::write(&path, b"not a safetensors file").unwrap();
    assert!(load_checkpoint(&path, &mut l.online, None).is_err());
    assert!(matches!(
        load_checkpoint(&dir.path().join("absent"), &mut l.online, None),
        Err(NnError::Io { .. })
    ));
}

#[test]
fn dump_update_writes_a_consistent_update() {
    use pgl_nn::reference::dump_update;
    let dir = tempfile::tempdir().unwrap();
    let (dims, _) = small();
    let s = dump_update(dir.path(), dims, 3, 4, 5).unwrap();
    let (w, _) = read_safetensors(&dir.path().join("weights.safetensors")).unwrap();
    let (b, meta) = read_safetensors(&dir.path().join("batch.safetensors")).unwrap();
    let (r, _) = read_safetensors(&dir.path().join("result.safetensors")).unwrap();
    assert!(meta["format"].starts_with("pgl-nn dump-update v1"));
    let get = |ts: &[NamedTensor], n: &str| ts.iter().find(|t| t.name == n).cloned().unwrap();
    assert_eq!(get(&b, "obs").shape, vec![5, 3 * dims.n_agents, dims.obs]);
    assert_eq!(get(&b, "actions").shape, vec![4, 3 * dims.n_agents]);
    assert_eq!(get(&r, "loss").as_f32().unwrap(), &[s.loss]);
    // Recompute the update from the dumped weights: same loss, gradients and step.
    let mut l = ReferenceLearner::new(dims, ReferenceHyper::default(), 77).unwrap();
    pgl_nn::io::load_params_from(&mut l.online, &w).unwrap();
    l.target.copy_values_from(&l.online).unwrap();
    let batch = ReferenceBatch::random(dims, 3, 4, 6);
    assert_eq!(batch.obs, get(&b, "obs").as_f32().unwrap());
    let stats = l.update(&batch).unwrap();
    assert_eq!(stats.loss, s.loss);
    for id in l.online.ids() {
        let after = get(&r, &format!("after.{}", l.online.name(id)));
        assert_eq!(l.online.value(id), after.as_f32().unwrap());
        assert_eq!(
            get(&r, &format!("grad.{}", l.online.name(id))).shape,
            l.online.shape(id)
        );
    }
}
