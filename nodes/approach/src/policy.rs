//! Trained policies on disk (JSON) and the one interface the node uses.
use crate::lspi::LspiPolicy;
use crate::mdp::{Action, Mdp};
use crate::qlearning::QTable;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    Q,
    Lspi,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Learned {
    Q(QTable),
    Lspi(LspiPolicy),
}

/// A trained policy with the MDP it was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Policy {
    pub format: String,
    pub mdp: Mdp,
    pub learned: Learned,
    pub train_seconds: f64,
}

pub const FORMAT: &str = "pincer-approach-policy-1";

impl Policy {
    pub fn kind(&self) -> PolicyKind {
        match self.learned {
            Learned::Q(_) => PolicyKind::Q,
            Learned::Lspi(_) => PolicyKind::Lspi,
        }
    }
    pub fn act(&self, s: (f64, f64)) -> Action {
        match &self.learned {
            Learned::Q(t) => t.greedy(s),
            Learned::Lspi(l) => l.greedy(s),
        }
    }
    /// The state's value under the original (unshaped) reward: the learned, shaped value plus Phi(s).
    pub fn value(&self, s: (f64, f64)) -> f64 {
        let v = match &self.learned {
            Learned::Q(t) => t.value(s),
            Learned::Lspi(l) => l.value(s),
        };
        v + self.mdp.potential(s)
    }
    pub fn save(&self, path: &Path) -> Result<()> {
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d).ok();
        }
        std::fs::write(path, serde_json::to_vec(self)?).with_context(|| format!("write {}", path.display()))
    }
    pub fn load(path: &Path) -> Result<Policy> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read policy file {} (train one with pincer_approach_train)", path.display()))?;
        let p: Policy = serde_json::from_slice(&bytes).with_context(|| format!("{} is not a Pincer approach policy", path.display()))?;
        if p.format != FORMAT {
            bail!("{}: format '{}', expected '{FORMAT}'", path.display(), p.format);
        }
        Ok(p)
    }
}
