//! Prints the greedy Q-values of one UAV along one evaluation episode of a checkpoint's suite
//! (a debugging aid; docs/LEARN.md, "What made it learn"):
//!
//! ```text
//! cargo run --release -p pgl-learn --example qtrace -- <checkpoint dir> <map> <uav> [from_step]
//! ```
//!
//! One line per step from `from_step` on (16 steps): position, chosen action, the seven Q values
//! (action order +x, −x, +y, −y, +z, −z, stay), the available actions and the first prior entry.

use std::path::Path;

use pgl_learn::checkpoint;
use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::replay::N_ACTIONS;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: qtrace <checkpoint dir> <map> <uav> [from_step]".into());
    }
    let dir = Path::new(&args[1]);
    let inst: usize = args[2].parse()?;
    let uav: usize = args[3].parse()?;
    let from: usize = args.get(4).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let cfg = checkpoint::load_config(dir)?;
    let env_cfg = cfg.env_config();
    let suite = pgl_env::Suite::with_world(
        cfg.grid,
        cfg.eval_seed,
        cfg.eval_count,
        env_cfg.world.clone(),
    );
    let instances = suite.instances()?;
    let Some(instance) = instances.get(inst) else {
        return Err(format!("map {inst} is not in the {}-map suite", instances.len()).into());
    };
    let mut env = pgl_env::BatchEnv::new_eval(&env_cfg, vec![instance.clone()])?;
    if uav >= env.n_agents() {
        return Err(format!("uav {uav}: the suite has {} UAVs", env.n_agents()).into());
    }
    let l = *env.layout();
    let dims = NetDims {
        n_agents: env.n_agents(),
        obs_dim: env.obs_dim(),
        state_dim: env.state_dim(),
    };
    let mut learner = QLearner::new(cfg.algo.spec(), dims, &cfg, cfg.seed)?;
    checkpoint::load_weights(dir, &mut learner)?;
    env.reset()?;
    let (n, od) = (env.n_agents(), env.obs_dim());
    let mut st = learner.initial_state(n);
    let mut scratch = Vec::new();
    for t in 0..200 {
        let obs = env.obs()[..n * od].to_vec();
        let avail = env.avail()[..n * N_ACTIONS].to_vec();
        let q = learner.act_q(&obs, &mut st, &mut scratch)?;
        let mut acts = vec![6u8; n];
        for i in 0..n {
            let (qr, ar) = (&q[i * 7..i * 7 + 7], &avail[i * 7..i * 7 + 7]);
            acts[i] = pgl_learn::rollout::greedy(qr, ar) as u8;
        }
        if t >= from {
            let o = &obs[uav * od..(uav + 1) * od];
            let first: Vec<f32> = o[l.prior..(l.prior + 5).min(od)]
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect();
            let qr: Vec<f32> = q[uav * 7..uav * 7 + 7]
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect();
            println!(
                "t {t} pos {:?} a {} q {:?} avail {:?} prior0 {:?}",
                env.envs()[0].positions()[uav],
                acts[uav],
                qr,
                &avail[uav * 7..uav * 7 + 7],
                first
            );
        }
        env.step(&acts)?;
        if env.envs()[0].is_done() || t > from + 15 {
            break;
        }
    }
    Ok(())
}
