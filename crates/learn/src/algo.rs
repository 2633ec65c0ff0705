//! The learner family as one typed enum. Every difference between PGL-QMIX and its baselines and
//! ablations is decided here, in [`Algo::spec`], and nowhere else: the rollout, the replay, the
//! Q-learner and the evaluation only ever ask the [`AlgoSpec`] which agent network, which mixer
//! and whether the environment's prior features are switched on.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The methods this crate trains (the paper's Tables 2–4 rows): the value-decomposition
/// family, trained by the Q-learner, and MAPPO, trained by its own on-policy learner
/// ([`crate::mappo`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// Prior features + individual prior LSTM agent + system-level mixing LSTM (the paper's method).
    #[default]
    PglQmix,
    /// PGL-QMIX without the prior features (the environment's prior is switched off).
    NoPrior,
    /// PGL-QMIX whose agent has no recurrence (FC layers only).
    NoIlstm,
    /// PGL-QMIX whose mixer has no recurrence (an FC layer of the same width instead of LSTM_mix).
    NoSlstm,
    /// QMIX as in PyMARL: GRU agent, state-conditioned hypernetwork mixer.
    Qmix,
    /// VDN: Q_tot = Σ_i Q^i with the QMIX (GRU) agent.
    Vdn,
    /// Recurrent MAPPO (rMAPPO): shared GRU actor, centralised GRU critic, PPO.
    Mappo,
}

/// The agent network body between the input FC layer and the Q head.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum AgentKind {
    /// FC + ReLU → LSTM → FC + ReLU → Q (the individual prior LSTM).
    Lstm,
    /// FC + ReLU → FC + ReLU → FC + ReLU → Q (No-iLSTM: the LSTM replaced by an FC layer).
    Feedforward,
    /// FC + ReLU → GRU → Q (the PyMARL RNN agent).
    Gru,
}

/// How the per-agent utilities are combined into Q_tot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum MixerKind {
    /// Σ_i Q^i.
    Vdn,
    /// QMIX hypernetwork conditioned on the global state.
    Qmix,
    /// The system-level mixing LSTM on the concatenated agent hidden states.
    LstmMix,
    /// The mixing LSTM replaced by one FC + ReLU layer of the same width (No-sLSTM).
    FcMix,
    /// No mixer: MAPPO, whose centralised critic is not a mixer (the Q-learner rejects it).
    None,
}

/// What one [`Algo`] is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AlgoSpec {
    /// Whether the environment appends the prior features (Ω, ω) to every observation.
    pub prior: bool,
    pub agent: AgentKind,
    pub mixer: MixerKind,
}

impl Algo {
    /// The value-decomposition variants (the Q-learner's), in the order of the paper's tables.
    pub const ALL: [Algo; 6] = [
        Algo::PglQmix,
        Algo::NoPrior,
        Algo::NoIlstm,
        Algo::NoSlstm,
        Algo::Qmix,
        Algo::Vdn,
    ];

    /// Every algorithm: [`Algo::ALL`], then MAPPO.
    pub fn every() -> impl Iterator<Item = Algo> {
        Algo::ALL.into_iter().chain([Algo::Mappo])
    }

    /// The one place where a variant is wired to its parts. MAPPO's entry names its actor
    /// (FC → GRU, the cell set by `mappo.cell`) and no mixer; its prior default is off and
    /// `mappo.prior` decides it (`TrainConfig::env_config`).
    pub fn spec(self) -> AlgoSpec {
        use AgentKind as A;
        use MixerKind as M;
        let (prior, agent, mixer) = match self {
            Algo::PglQmix => (true, A::Lstm, M::LstmMix),
            Algo::NoPrior => (false, A::Lstm, M::LstmMix),
            Algo::NoIlstm => (true, A::Feedforward, M::LstmMix),
            Algo::NoSlstm => (true, A::Lstm, M::FcMix),
            Algo::Qmix => (false, A::Gru, M::Qmix),
            Algo::Vdn => (false, A::Gru, M::Vdn),
            Algo::Mappo => (false, A::Gru, M::None),
        };
        AlgoSpec {
            prior,
            agent,
            mixer,
        }
    }

    /// The command-line / TOML spelling (`pgl-qmix`, `no-prior`, …).
    pub fn name(self) -> &'static str {
        match self {
            Algo::PglQmix => "pgl-qmix",
            Algo::NoPrior => "no-prior",
            Algo::NoIlstm => "no-ilstm",
            Algo::NoSlstm => "no-slstm",
            Algo::Qmix => "qmix",
            Algo::Vdn => "vdn",
            Algo::Mappo => "mappo",
        }
    }

    /// The spelling used in the paper's tables.
    pub fn paper_name(self) -> &'static str {
        match self {
            Algo::PglQmix => "PGL-QMIX",
            Algo::NoPrior => "No-Prior",
            Algo::NoIlstm => "No-iLSTM",
            Algo::NoSlstm => "No-sLSTM",
            Algo::Qmix => "QMIX",
            Algo::Vdn => "VDN",
            Algo::Mappo => "MAPPO",
        }
    }
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error for an algorithm name that is not one of [`Algo::every`].
#[derive(Debug, thiserror::Error)]
#[error(
    "unknown algorithm `{0}` (expected one of: pgl-qmix, no-prior, no-ilstm, no-slstm, qmix, vdn, mappo)"
)]
pub struct UnknownAlgo(pub String);

impl FromStr for Algo {
    type Err = UnknownAlgo;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key = s.trim().to_ascii_lowercase().replace('_', "-");
        Algo::every()
            .find(|a| a.name() == key || a.paper_name().to_ascii_lowercase() == key)
            .ok_or_else(|| UnknownAlgo(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_fromstr_and_serde() {
        for a in Algo::every() {
            assert_eq!(a.name().parse::<Algo>().unwrap(), a);
            assert_eq!(a.paper_name().parse::<Algo>().unwrap(), a);
            let json = serde_json::to_string(&a).unwrap();
            assert_eq!(json, format!("\"{}\"", a.name()));
        }
        assert_eq!("MAPPO".parse::<Algo>().unwrap(), Algo::Mappo);
        assert!("ippo".parse::<Algo>().is_err());
    }

    #[test]
    fn ablations_differ_from_pgl_qmix_in_exactly_one_part() {
        let base = Algo::PglQmix.spec();
        let diffs = |s: AlgoSpec| {
            (s.prior != base.prior) as u8
                + (s.agent != base.agent) as u8
                + (s.mixer != base.mixer) as u8
        };
        assert_eq!(diffs(Algo::NoPrior.spec()), 1);
        assert!(!Algo::NoPrior.spec().prior);
        assert_eq!(diffs(Algo::NoIlstm.spec()), 1);
        assert_eq!(Algo::NoIlstm.spec().agent, AgentKind::Feedforward);
        assert_eq!(diffs(Algo::NoSlstm.spec()), 1);
        assert_eq!(Algo::NoSlstm.spec().mixer, MixerKind::FcMix);
        assert_eq!(Algo::Vdn.spec().agent, Algo::Qmix.spec().agent);
    }
}
