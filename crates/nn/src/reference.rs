//! The reference model: exactly the network and update of `shared/bench/torch_reference.py`,
//! composed from this crate's layers. It is the yardstick of the crate — the PyTorch parity test,
//! the criterion benchmarks and `pglqmix debug dump-update` all run it — and a worked example of
//! composing layers and their backward passes by hand.
//!
//! Network (defaults N = 4 agents, OBS = 32, H = 128, A = 7):
//! - agent (shared by all agents): `fc1` Linear(OBS→H) + ReLU → `cell` LSTMCell(H→H) → `q`
//!   Linear(H→A);
//! - mixer: `cell` LSTMCell(N·H→H) over the concatenated agent hidden states of one episode,
//!   `w` Linear(H→N) through softplus as mixing weights, `b` Linear(H→1) as bias:
//!   `Q_tot = Σ_n softplus(w(h))_n · Q_n + b(h)`.
//!
//! Update: a target network (same layout, no gradients) over T+1 steps gives
//! `y = r + 0.99 · Q_tot^target(max_a Q)[1:]`; the online network over T steps gives
//! `Q_tot(chosen Q)`; loss `Σ ((Q_tot − y)·mask)² / Σ mask`; clip the global gradient norm to 10;
//! Adam with lr 5e-4. Parameter names are the PyTorch `state_dict` keys (`agent.fc1.weight`,
//! `agent.cell.weight_ih`, ..., `mixer.b.bias`), registered in `parameters()` order.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{check_len, NnError, Result};
use crate::heads::{gather, gather_backward, masked_max, td_loss, TdLoss};
use crate::kernels::{sigmoid_approx, softplus};
use crate::optim::{Adam, AdamConfig};
use crate::{Activation, Linear, Lstm, LstmCache, ParamStore};

/// Sizes of the reference network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReferenceDims {
    /// Agents per episode N.
    pub n_agents: usize,
    /// Observation features.
    pub obs: usize,
    /// Hidden width H (agent and mixer).
    pub hidden: usize,
    /// Actions A.
    pub actions: usize,
}

impl Default for ReferenceDims {
    /// The sizes of `torch_reference.py`: N = 4, OBS = 32, H = 128, A = 7.
    fn default() -> Self {
        Self {
            n_agents: 4,
            obs: 32,
            hidden: 128,
            actions: 7,
        }
    }
}

/// Hyperparameters of the reference update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceHyper {
    /// Discount (0.99 in the script).
    pub gamma: f32,
    /// Global gradient-norm clip (10 in the script).
    pub clip: f32,
    /// Adam settings (lr 5e-4, PyTorch defaults otherwise).
    pub adam: AdamConfig,
}

impl Default for ReferenceHyper {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            clip: 10.0,
            adam: AdamConfig {
                lr: 5e-4,
                ..AdamConfig::default()
            },
        }
    }
}

/// One training batch of B episodes of T steps (time-major, agents of an episode contiguous).
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceBatch {
    /// Episodes B.
    pub b: usize,
    /// Steps T.
    pub t: usize,
    /// `[T+1, B·N, OBS]` observations (the last step only feeds the target).
    pub obs: Vec<f32>,
    /// `[T, B·N]` chosen actions.
    pub actions: Vec<usize>,
    /// `[T, B]` team rewards.
    pub rewards: Vec<f32>,
    /// `[T, B]` 1 for valid steps, 0 for padding.
    pub mask: Vec<f32>,
}

impl ReferenceBatch {
    /// A random batch shaped like the script's (standard-normal observations, uniform actions
    /// and rewards, episode lengths uniform in [T/2, T]), drawn from ChaCha8 with `seed`.
    pub fn random(dims: ReferenceDims, b: usize, t: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bn = b * dims.n_agents;
        let obs = (0..(t + 1) * bn * dims.obs)
            .map(|_| {
                // Box–Muller: the script uses randn.
                let u1: f32 = rng.gen_range(f32::EPSILON..1.0);
                let u2: f32 = rng.gen();
                (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
            })
            .collect();
        let actions = (0..t * bn)
            .map(|_| rng.gen_range(0..dims.actions))
            .collect();
        let rewards = (0..t * b).map(|_| rng.gen()).collect();
        let lens: Vec<usize> = (0..b).map(|_| rng.gen_range(t / 2..=t)).collect();
        let mask = (0..t * b)
            .map(|i| if i / b < lens[i % b] { 1.0 } else { 0.0 })
            .collect();
        Self {
            b,
            t,
            obs,
            actions,
            rewards,
            mask,
        }
    }

    fn validate(&self, dims: ReferenceDims) -> Result<()> {
        let bn = self.b * dims.n_agents;
        check_len(
            "ReferenceBatch obs",
            (self.t + 1) * bn * dims.obs,
            self.obs.len(),
        )?;
        check_len("ReferenceBatch actions", self.t * bn, self.actions.len())?;
        check_len(
            "ReferenceBatch rewards",
            self.t * self.b,
            self.rewards.len(),
        )?;
        check_len("ReferenceBatch mask", self.t * self.b, self.mask.len())?;
        if self.t == 0 || self.b == 0 {
            return Err(NnError::InvalidArgument("empty reference batch".into()));
        }
        Ok(())
    }
}

/// The layers of the reference network (parameters in a [`ParamStore`]).
#[derive(Clone, Debug)]
pub struct ReferenceNet {
    /// Sizes.
    pub dims: ReferenceDims,
    fc1: Linear,
    cell: Lstm,
    q: Linear,
    mix_cell: Lstm,
    mix_w: Linear,
    mix_b: Linear,
}

/// Activations of one forward over T steps (reused between calls).
#[derive(Clone, Debug, Default)]
struct PassBuffers {
    /// `[T, B·N, H]` ReLU(fc1(obs)).
    a1: Vec<f32>,
    agent: LstmCache,
    /// `[T, B·N, A]` all Q values.
    qs: Vec<f32>,
    /// `[T, B·N]` chosen (online) or max (target) Q values.
    qsel: Vec<f32>,
    mixer: LstmCache,
    /// `[T, B, N]` mixing-weight pre-activations.
    wpre: Vec<f32>,
    /// `[T, B]` mixer bias.
    bias: Vec<f32>,
    /// `[T, B]` Q_tot.
    qtot: Vec<f32>,
    /// Target pass (no backward): `[T, B·N, H]` agent and `[T, B, H]` mixer outputs and the
    /// scratch of [`Lstm::infer_seq`].
    h_agent: Vec<f32>,
    h_mix: Vec<f32>,
    infer_scratch: Vec<f32>,
}

/// Buffers of the whole update, grown once and reused.
#[derive(Clone, Debug, Default)]
pub struct ReferenceWorkspace {
    online: PassBuffers,
    target: PassBuffers,
    argmax: Vec<usize>,
    y: Vec<f32>,
    dqtot: Vec<f32>,
    dwpre: Vec<f32>,
    dqsel: Vec<f32>,
    dhm: Vec<f32>,
    dhm2: Vec<f32>,
    dhs: Vec<f32>,
    dhs_mix: Vec<f32>,
    dqs: Vec<f32>,
    da1: Vec<f32>,
    /// Inference scratch for [`ReferenceNet::act`].
    act_a1: Vec<f32>,
    act_q: Vec<f32>,
    act_max: Vec<f32>,
    act_scratch: Vec<f32>,
}

fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() != n {
        v.resize(n, 0.0);
    }
}

impl ReferenceNet {
    /// Registers all parameters in `ps` (PyTorch names and init), drawing from `rng`.
    pub fn new(ps: &mut ParamStore, dims: ReferenceDims, rng: &mut ChaCha8Rng) -> Result<Self> {
        let ReferenceDims {
            n_agents: n,
            obs,
            hidden: h,
            actions: a,
        } = dims;
        Ok(Self {
            dims,
            fc1: Linear::new(ps, "agent.fc1", obs, h, true, rng)?,
            cell: Lstm::new(ps, "agent.cell", h, h, rng)?,
            q: Linear::new(ps, "agent.q", h, a, true, rng)?,
            mix_cell: Lstm::new(ps, "mixer.cell", n * h, h, rng)?,
            mix_w: Linear::new(ps, "mixer.w", h, n, true, rng)?,
            mix_b: Linear::new(ps, "mixer.b", h, 1, true, rng)?,
        })
    }

    /// Forward of the agents and the mixer over `t` steps of `obs [t(+1), B·N, OBS]`.
    /// `actions = Some` selects the chosen Q values (online pass); `None` takes the max over
    /// actions (target pass). Fills `pb` (Q_tot in `pb.qtot [t, B]`).
    #[allow(clippy::too_many_arguments)]
    fn forward(
        &self,
        ps: &ParamStore,
        b: usize,
        t: usize,
        obs: &[f32],
        actions: Option<&[usize]>,
        pb: &mut PassBuffers,
        argmax: &mut Vec<usize>,
    ) -> Result<()> {
        let ReferenceDims {
            n_agents: n,
            obs: od,
            hidden: h,
            actions: na,
        } = self.dims;
        let bn = b * n;
        let rows = t * bn;
        grow(&mut pb.a1, rows * h);
        grow(&mut pb.qs, rows * na);
        grow(&mut pb.qsel, rows);
        grow(&mut pb.wpre, t * b * n);
        grow(&mut pb.bias, t * b);
        grow(&mut pb.qtot, t * b);
        // Agents: all timesteps of fc1 and the Q head are single GEMMs over T·B·N rows.
        self.fc1.forward(ps, rows, &obs[..rows * od], &mut pb.a1)?;
        Activation::Relu.forward_inplace(&mut pb.a1);
        // The target pass (no actions) keeps nothing for a backward pass.
        let train = actions.is_some();
        if train {
            self.cell
                .forward_seq(ps, t, bn, &pb.a1, None, None, &mut pb.agent)?;
        } else {
            grow(&mut pb.h_agent, rows * h);
            self.cell
                .infer_seq(ps, t, bn, &pb.a1, &mut pb.h_agent, &mut pb.infer_scratch)?;
        }
        let ha = if train { pb.agent.h() } else { &pb.h_agent }; // [T, B·N, H]
        self.q.forward(ps, rows, ha, &mut pb.qs)?; // [T, B·N, A]
        match actions {
            Some(act) => gather(&pb.qs, na, act, &mut pb.qsel)?,
            None => {
                argmax.resize(rows, 0);
                masked_max(&pb.qs, na, None, &mut pb.qsel, argmax)?;
            }
        }
        // Mixer: [T, B·N, H] is [T, B, N·H] because the agents of an episode are contiguous.
        if train {
            self.mix_cell
                .forward_seq(ps, t, b, pb.agent.h(), None, None, &mut pb.mixer)?;
        } else {
            grow(&mut pb.h_mix, t * b * h);
            self.mix_cell
                .infer_seq(ps, t, b, &pb.h_agent, &mut pb.h_mix, &mut pb.infer_scratch)?;
        }
        let hm = if train { pb.mixer.h() } else { &pb.h_mix }; // [T, B, H]
        self.mix_w.forward(ps, t * b, hm, &mut pb.wpre)?; // [T, B, N]
        self.mix_b.forward(ps, t * b, hm, &mut pb.bias)?; // [T, B]
        for i in 0..t * b {
            let w = &pb.wpre[i * n..(i + 1) * n];
            let q = &pb.qsel[i * n..(i + 1) * n];
            pb.qtot[i] = w.iter().zip(q).map(|(&w, &q)| softplus(w) * q).sum::<f32>() + pb.bias[i];
        }
        Ok(())
    }

    /// The TD loss of `batch` for the online store `online` and target store `target`, with
    /// the gradient accumulated into `online` (call `zero_grad` first). No clipping, no step.
    pub fn loss_and_grad(
        &self,
        online: &mut ParamStore,
        target: &ParamStore,
        batch: &ReferenceBatch,
        gamma: f32,
        ws: &mut ReferenceWorkspace,
    ) -> Result<f32> {
        batch.validate(self.dims)?;
        let ReferenceDims {
            n_agents: n,
            obs: od,
            hidden: h,
            actions: na,
        } = self.dims;
        let (b, t) = (batch.b, batch.t);
        let (bn, tb) = (b * n, t * b);
        let rows = t * bn;
        // Target: T+1 steps, greedy Q; online: T steps, chosen Q. The two passes share
        // nothing, so with two threads they run side by side, one thread each
        // ([`crate::par::join`]; the larger online pass on the calling thread): no split
        // overheads, and the same numbers as in turn.
        let obs_t = &batch.obs[..rows * od];
        let (online_pass, target_pass) = crate::par::join(
            || {
                self.forward(
                    online,
                    b,
                    t,
                    obs_t,
                    Some(&batch.actions),
                    &mut ws.online,
                    &mut Vec::new(),
                )
            },
            || {
                self.forward(
                    target,
                    b,
                    t + 1,
                    &batch.obs,
                    None,
                    &mut ws.target,
                    &mut ws.argmax,
                )
            },
        );
        target_pass?;
        online_pass?;
        // y = r + γ·Q_tot^target[1:].
        grow(&mut ws.y, tb);
        for i in 0..tb {
            ws.y[i] = batch.rewards[i] + gamma * ws.target.qtot[b + i];
        }
        grow(&mut ws.dqtot, tb);
        let pb = &ws.online;
        let loss = td_loss(
            TdLoss::Mse,
            &pb.qtot,
            &ws.y,
            &batch.mask,
            Some(&mut ws.dqtot),
        )?;

        // Mixer head: Q_tot = Σ softplus(w)·q + b.
        grow(&mut ws.dwpre, tb * n);
        grow(&mut ws.dqsel, rows);
        for i in 0..tb {
            let g = ws.dqtot[i];
            for k in 0..n {
                let (w, q) = (pb.wpre[i * n + k], pb.qsel[i * n + k]);
                ws.dwpre[i * n + k] = g * q * sigmoid_approx(w);
                ws.dqsel[i * n + k] = g * softplus(w);
            }
        }
        grow(&mut ws.dhm, tb * h);
        grow(&mut ws.dhm2, tb * h);
        let hm = pb.mixer.h();
        self.mix_w
            .backward(online, tb, hm, &ws.dwpre, Some(&mut ws.dhm))?;
        self.mix_b
            .backward(online, tb, hm, &ws.dqtot, Some(&mut ws.dhm2))?;
        for (a, b) in ws.dhm.iter_mut().zip(&ws.dhm2) {
            *a += *b;
        }
        // Mixer LSTM back to the agent hidden states [T, B, N·H].
        grow(&mut ws.dhs_mix, rows * h);
        let pb = &mut ws.online;
        self.mix_cell.backward_seq(
            online,
            pb.agent.h(),
            &ws.dhm,
            &mut pb.mixer,
            Some(&mut ws.dhs_mix),
            None,
            None,
        )?;
        // Q head: chosen Q → all Q → hidden states.
        grow(&mut ws.dqs, rows * na);
        gather_backward(&ws.dqsel, na, &batch.actions, &mut ws.dqs)?;
        grow(&mut ws.dhs, rows * h);
        self.q
            .backward(online, rows, pb.agent.h(), &ws.dqs, Some(&mut ws.dhs))?;
        for (a, b) in ws.dhs.iter_mut().zip(&ws.dhs_mix) {
            *a += *b;
        }
        // Agent LSTM, ReLU (its output is positive exactly where its input is), fc1.
        grow(&mut ws.da1, rows * h);
        self.cell.backward_seq(
            online,
            &pb.a1,
            &ws.dhs,
            &mut pb.agent,
            Some(&mut ws.da1),
            None,
            None,
        )?;
        Activation::Relu.backward(&pb.a1, &pb.a1, &mut ws.da1)?;
        self.fc1.backward(online, rows, obs_t, &ws.da1, None)?;
        Ok(loss)
    }

    /// Acting step for `m` agent rows: `obs [m, OBS]`, carried `h, c [m, H]` updated in place,
    /// greedy actions written to `actions [m]`. No gradient buffers, no allocation after the
    /// first call with a given `m`.
    #[allow(clippy::too_many_arguments)]
    pub fn act(
        &self,
        ps: &ParamStore,
        m: usize,
        obs: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        actions: &mut [usize],
        ws: &mut ReferenceWorkspace,
    ) -> Result<()> {
        let (hd, na) = (self.dims.hidden, self.dims.actions);
        grow(&mut ws.act_a1, m * hd);
        grow(&mut ws.act_q, m * na);
        grow(&mut ws.act_max, m);
        self.fc1.forward(ps, m, obs, &mut ws.act_a1)?;
        Activation::Relu.forward_inplace(&mut ws.act_a1);
        self.cell
            .step(ps, m, &ws.act_a1, h, c, &mut ws.act_scratch)?;
        self.q.forward(ps, m, h, &mut ws.act_q)?;
        masked_max(&ws.act_q, na, None, &mut ws.act_max, actions)
    }
}

/// Statistics of one reference update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateStats {
    /// TD loss before the step.
    pub loss: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
}

/// The reference learner: online and target stores, Adam, workspace — `update` is one call of
/// the script's `update()`.
#[derive(Clone, Debug)]
pub struct ReferenceLearner {
    /// The layers.
    pub net: ReferenceNet,
    /// Trained parameters.
    pub online: ParamStore,
    /// Target parameters (a copy of the online ones at construction, like `load_state_dict`).
    pub target: ParamStore,
    /// Optimiser state.
    pub adam: Adam,
    /// Hyperparameters.
    pub hyper: ReferenceHyper,
    /// Reused buffers.
    pub ws: ReferenceWorkspace,
}

impl ReferenceLearner {
    /// A learner with PyTorch-style random init from `seed` and the target equal to the online net.
    pub fn new(dims: ReferenceDims, hyper: ReferenceHyper, seed: u64) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut online = ParamStore::new();
        let net = ReferenceNet::new(&mut online, dims, &mut rng)?;
        let target = online.clone();
        let adam = Adam::new(&online, hyper.adam)?;
        Ok(Self {
            net,
            online,
            target,
            adam,
            hyper,
            ws: ReferenceWorkspace::default(),
        })
    }

    /// Zero grads, loss and backward, global-norm clip, Adam step.
    pub fn update(&mut self, batch: &ReferenceBatch) -> Result<UpdateStats> {
        self.online.zero_grad();
        let loss = self.net.loss_and_grad(
            &mut self.online,
            &self.target,
            batch,
            self.hyper.gamma,
            &mut self.ws,
        )?;
        let grad_norm = self.online.clip_grad_norm(self.hyper.clip)?;
        self.adam.step(&mut self.online)?;
        Ok(UpdateStats { loss, grad_norm })
    }
}

/// What [`dump_update`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct DumpSummary {
    /// Loss of the update.
    pub loss: f32,
    /// Gradient norm before clipping.
    pub grad_norm: f32,
    /// Files written, relative to the folder.
    pub files: Vec<&'static str>,
}

/// Runs one reference update from seeded weights and batch and writes it to `dir` as
/// safetensors (the format of docs/NN.md, checked by `scripts/torch_fixtures.py check DIR`):
///
/// - `weights.safetensors`: the weights before the update (online = target), PyTorch names;
/// - `batch.safetensors`: `obs [T+1, B·N, OBS]`, `actions [T, B·N]` (I64), `rewards [T, B]`,
///   `mask [T, B]`;
/// - `result.safetensors`: `loss []`, `grad_norm []` (before clipping), `grad.<name>` (before
///   clipping) and `after.<name>` (weights after clip + Adam).
pub fn dump_update(
    dir: &std::path::Path,
    dims: ReferenceDims,
    b: usize,
    t: usize,
    seed: u64,
) -> Result<DumpSummary> {
    use crate::io::{param_tensors, write_safetensors, NamedTensor};
    std::fs::create_dir_all(dir).map_err(|source| NnError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let batch = ReferenceBatch::random(dims, b, t, seed.wrapping_add(1));
    let mut learner = ReferenceLearner::new(dims, ReferenceHyper::default(), seed)?;
    let weights = param_tensors(&learner.online, false);
    learner.online.zero_grad();
    let loss = learner.net.loss_and_grad(
        &mut learner.online,
        &learner.target,
        &batch,
        learner.hyper.gamma,
        &mut learner.ws,
    )?;
    let mut result = vec![
        NamedTensor::f32("loss", &[], vec![loss]),
        NamedTensor::f32("grad_norm", &[], vec![learner.online.grad_norm()]),
    ];
    for mut g in param_tensors(&learner.online, true) {
        g.name = format!("grad.{}", g.name);
        result.push(g);
    }
    let grad_norm = learner.online.clip_grad_norm(learner.hyper.clip)?;
    learner.adam.step(&mut learner.online)?;
    for mut a in param_tensors(&learner.online, false) {
        a.name = format!("after.{}", a.name);
        result.push(a);
    }
    let bn = b * dims.n_agents;
    let batch_tensors = vec![
        NamedTensor::f32("obs", &[t + 1, bn, dims.obs], batch.obs.clone()),
        NamedTensor::i64(
            "actions",
            &[t, bn],
            batch.actions.iter().map(|&a| a as i64).collect(),
        ),
        NamedTensor::f32("rewards", &[t, b], batch.rewards.clone()),
        NamedTensor::f32("mask", &[t, b], batch.mask.clone()),
    ];
    // One metadata key: safetensors stores metadata from a HashMap, whose order would make the
    // file bytes differ between runs with several keys.
    let meta = |kind: &str| {
        let mut m = std::collections::HashMap::new();
        m.insert(
            "format".to_string(),
            format!(
                "pgl-nn dump-update v1: {kind}; seed {seed}; gamma 0.99, clip 10, \
                 adam(lr 5e-4, betas (0.9, 0.999), eps 1e-8)"
            ),
        );
        Some(m)
    };
    write_safetensors(&dir.join("weights.safetensors"), &weights, meta("weights"))?;
    write_safetensors(
        &dir.join("batch.safetensors"),
        &batch_tensors,
        meta("batch"),
    )?;
    write_safetensors(&dir.join("result.safetensors"), &result, meta("result"))?;
    Ok(DumpSummary {
        loss,
        grad_norm,
        files: vec![
            "weights.safetensors",
            "batch.safetensors",
            "result.safetensors",
        ],
    })
}
