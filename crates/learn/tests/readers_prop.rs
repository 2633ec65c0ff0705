//! Property tests of the readers of outside input that a training run trusts: experiment TOML
//! (`TrainConfig::from_toml_str`), safetensors checkpoints (`pgl_nn::io::from_bytes` and
//! `load_params_from`), and the checkpoint state files (`state.json` through
//! `checkpoint::load_state`, `replay.bin` through `ReplayBuffer::read_from`). Thousands of
//! random and mutated inputs each: every one gives `Ok` or an error, never a panic, and no single
//! allocation exceeds [`ALLOC_BOUND`] (a header claiming a 100 GB tensor is an error, not an
//! allocation). The counting allocator below watches every allocation of this test binary.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Cursor;
use std::sync::atomic::{AtomicUsize, Ordering};

use pgl_learn::checkpoint::{self, RngState, TrainState, CHECKPOINT_VERSION};
use pgl_learn::{Episode, EpisodeShape, ReplayBuffer, TrainConfig};
use pgl_nn::io::{from_bytes, load_params_from, to_bytes, NamedTensor};
use pgl_nn::params::{Init, ParamStore};
use proptest::prelude::*;
use rand_chacha::rand_core::SeedableRng;

/// The largest single allocation any reader may make on these inputs (all under 64 KiB).
const ALLOC_BOUND: usize = 64 << 20;

/// `System`, recording the largest allocation requested.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to `System` unchanged; only records sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn assert_bounded() {
    let largest = LARGEST.load(Ordering::Relaxed);
    assert!(largest <= ALLOC_BOUND, "an allocation of {largest} bytes");
}

/// One edit of a byte string: flip, overwrite, insert, delete, truncate or splice.
#[derive(Clone, Debug)]
enum Edit {
    Set(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Truncate(usize),
    /// Overwrites 8 bytes with a little-endian u64 (a length or size field).
    Word(usize, u64),
}

fn edit() -> impl Strategy<Value = Edit> {
    let big = prop_oneof![
        any::<u64>(),
        Just(u64::MAX),
        Just(100_000_000_000u64),
        0u64..4096,
    ];
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, v)| Edit::Insert(i, v)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), big).prop_map(|(i, w)| Edit::Word(i, w)),
    ]
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        let n = bytes.len().max(1);
        match e {
            Edit::Set(i, b) => {
                if !bytes.is_empty() {
                    bytes[i % n] = *b;
                }
            }
            Edit::Insert(i, v) => {
                let at = i % (bytes.len() + 1);
                bytes.splice(at..at, v.iter().copied());
            }
            Edit::Delete(i, k) => {
                let at = i % n;
                let end = (at + k).min(bytes.len());
                if at < end {
                    bytes.drain(at..end);
                }
            }
            Edit::Truncate(i) => bytes.truncate(i % n),
            Edit::Word(i, w) => {
                if bytes.len() >= 8 {
                    let at = i % (bytes.len() - 7);
                    bytes[at..at + 8].copy_from_slice(&w.to_le_bytes());
                }
            }
        }
    }
    bytes
}

fn mutated(base: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(edit(), 1..6).prop_map(move |edits| apply(base.clone(), &edits))
}

/// A small experiment TOML touching nested tables, options and arrays of every kind.
const EXPERIMENT: &str = "algo = \"qmix\"\ngrid = 8\nseed = 4\ntotal_steps = 1_000\ngamma = 0.95\n\
lr = 1e-3\nlr_final = 1e-4\neval_interval = 100\n\n[env]\nmax_steps = 30\nd_lmax = 40.0\n\n\
[env.world.scenario]\nn_uavs = 2\nplacement = \"cross\"\n\n[env.reward]\nsuccess_bonus = 5.0\n";

fn tiny_replay() -> ReplayBuffer {
    let shape = EpisodeShape {
        n_agents: 2,
        obs_dim: 3,
        state_dim: 4,
    };
    let mut r = ReplayBuffer::new(8, shape);
    for t in 1..4 {
        r.push(Episode {
            len: t,
            obs: vec![0.5; (t + 1) * 2 * 3],
            state: vec![1.0; (t + 1) * 4],
            avail: vec![1; (t + 1) * 2 * 7],
            actions: vec![0; t * 2],
            reward: vec![0.25; t],
            terminated: t % 2 == 0,
        })
        .unwrap();
    }
    r
}

fn tiny_state() -> TrainState {
    let rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    TrainState {
        version: CHECKPOINT_VERSION,
        algo: "vdn".into(),
        env_steps: 400,
        episodes: 12,
        updates: 3,
        update_credit: 0.25,
        update_topup: 0.5,
        wall_s: 1.5,
        loss_sum: 0.5,
        loss_count: 2,
        rng: RngState::of(&rng),
        best_row: Some("200,6,1,0.7,0.9,0.1,1,1,0.5,0,0.5,4,6,0.1".into()),
        last_row: None,
        time_rollout_s: 0.5,
        time_update_s: 0.5,
        time_eval_s: 0.5,
    }
}

fn tiny_params() -> ParamStore {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut ps = ParamStore::new();
    ps.add("w", &[3, 2], Init::Zeros, &mut rng).unwrap();
    ps.add("b", &[2], Init::Zeros, &mut rng).unwrap();
    ps
}

fn tiny_safetensors() -> Vec<u8> {
    let tensors = vec![
        NamedTensor::f32("w", &[3, 2], vec![1.0; 6]),
        NamedTensor::f32("b", &[2], vec![2.0; 2]),
        NamedTensor::i64("optim.step", &[], vec![7]),
    ];
    to_bytes(&tensors, None).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn experiment_toml_never_panics(bytes in prop_oneof![
        mutated(EXPERIMENT.as_bytes().to_vec()),
        proptest::collection::vec(any::<u8>(), 0..256),
    ]) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(cfg) = TrainConfig::from_toml_str(&text, "fuzz.toml") {
            // What loads, round-trips.
            let back = TrainConfig::from_toml_str(&cfg.to_toml(), "round trip").unwrap();
            prop_assert_eq!(back, cfg);
        }
        assert_bounded();
    }

    #[test]
    fn safetensors_never_panic_nor_over_allocate(bytes in prop_oneof![
        mutated(tiny_safetensors()),
        proptest::collection::vec(any::<u8>(), 0..256),
    ]) {
        if let Ok((tensors, _)) = from_bytes(&bytes) {
            let mut ps = tiny_params();
            let _ = load_params_from(&mut ps, &tensors);
        }
        assert_bounded();
    }

    #[test]
    fn replay_files_never_panic_nor_over_allocate(bytes in {
        let mut base = Vec::new();
        tiny_replay().write_to(&mut base).unwrap();
        prop_oneof![mutated(base), proptest::collection::vec(any::<u8>(), 0..256)]
    }) {
        let _ = ReplayBuffer::read_from(&mut Cursor::new(&bytes));
        assert_bounded();
    }

    #[test]
    fn state_files_never_panic(bytes in prop_oneof![
        mutated(serde_json::to_vec_pretty(&tiny_state()).unwrap()),
        proptest::collection::vec(any::<u8>(), 0..256),
    ]) {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("state.json"), &bytes).unwrap();
        if let Ok(state) = checkpoint::load_state(tmp.path()) {
            let _ = state.rng.restore();
            let _ = (state.best(), state.last());
        }
        assert_bounded();
    }
}

/// The unmutated inputs load (so the mutations above start from valid files), and the headers
/// a hostile file would use are errors, not allocations.
#[test]
fn valid_inputs_load_and_huge_claims_are_errors() {
    TrainConfig::from_toml_str(EXPERIMENT, "x").unwrap();
    let (tensors, _) = from_bytes(&tiny_safetensors()).unwrap();
    load_params_from(&mut tiny_params(), &tensors).unwrap();
    let mut base = Vec::new();
    tiny_replay().write_to(&mut base).unwrap();
    assert_eq!(
        ReplayBuffer::read_from(&mut Cursor::new(&base))
            .unwrap()
            .len(),
        3
    );
    // A replay header claiming 2^40 agents of an episode, and a safetensors header claiming a
    // 100 GB tensor.
    let mut huge = base.clone();
    huge[8..16].copy_from_slice(&(1u64 << 40).to_le_bytes());
    assert!(ReplayBuffer::read_from(&mut Cursor::new(&huge)).is_err());
    let header = br#"{"w":{"dtype":"F32","shape":[25000000000],"data_offsets":[0,100000000000]}}"#;
    let mut st = (header.len() as u64).to_le_bytes().to_vec();
    st.extend_from_slice(header);
    st.extend_from_slice(&[0u8; 64]);
    assert!(from_bytes(&st).is_err());
    assert_bounded();
}
