//! The kitchen generator's settings: how many trajectories, how hard to retry an index, the
//! env they are recorded in and the operator's style; read from TOML and checked field by field.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{KitchenDataError, STREAMS};
use crate::config::InvalidField;
use crate::env::kitchen::KitchenConfig;
use crate::planner::kitchen::TeleopStyle;

/// Settings of the kitchen dataset generator; defaults make SiMPL-sized data (600 trajectories).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KitchenDataConfig {
    /// Dataset seed: fixes the order blocks and every attempt's random stream.
    pub seed: u64,
    /// Trajectories to keep.
    pub episodes: usize,
    /// Attempts per index before the generator gives up with an error naming the order
    /// (every index must succeed, to keep the per-order quota).
    pub max_attempts: u32,
    /// Episode indices per shard file.
    pub shard_size: u64,
    /// The env as the data is recorded (horizon long enough for four subtasks, like
    /// Minari's 450 for kitchen-mixed).
    pub env: KitchenConfig,
    /// How the simulated operator moves and varies.
    pub teleop: TeleopStyle,
}

impl Default for KitchenDataConfig {
    fn default() -> Self {
        KitchenDataConfig {
            seed: 0,
            episodes: 600,
            max_attempts: 400,
            shard_size: 20,
            env: KitchenConfig {
                horizon: 450,
                ..KitchenConfig::default()
            },
            teleop: TeleopStyle::default(),
        }
    }
}

impl KitchenDataConfig {
    /// Reads a TOML config (any field left out keeps its default) and checks its values;
    /// errors name the file and the field.
    pub fn from_toml_file(path: &Path) -> Result<Self, KitchenDataError> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(source) => {
                return Err(KitchenDataError::Read {
                    path: path.to_path_buf(),
                    source,
                });
            }
        };
        Self::parse(&text, path)
    }

    /// Parses and checks config text; `path` is what errors call it.
    pub fn parse(text: &str, path: &Path) -> Result<Self, KitchenDataError> {
        let path = path.to_path_buf();
        let config: KitchenDataConfig = match toml::from_str(text) {
            Ok(config) => config,
            Err(source) => return Err(KitchenDataError::Parse { path, source }),
        };
        match config.validate() {
            Ok(()) => Ok(config),
            Err(source) => Err(KitchenDataError::Field { path, source }),
        }
    }

    /// The first out-of-range field, named.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if self.max_attempts == 0 || self.max_attempts as u64 > STREAMS {
            return Err(InvalidField::new(
                "max_attempts",
                format!("must be in 1..={STREAMS}, found {}", self.max_attempts),
            ));
        }
        if self.shard_size == 0 {
            return Err(InvalidField::new("shard_size", "must be at least 1"));
        }
        if self.episodes == 0 {
            return Err(InvalidField::new("episodes", "must be at least 1"));
        }
        self.env.validate().map_err(|e| e.within("env"))?;
        self.teleop.validate().map_err(|e| e.within("teleop"))
    }
}

#[cfg(test)]
mod env_tests {
    use super::*;

    #[test]
    fn env_settings_are_checked_with_the_file_and_the_field_named() {
        let path = Path::new("mine.toml");
        for (text, field) in [
            ("[env]\nhorizon = 0\n", "env.horizon"),
            ("[env]\nnoise_ratio = nan\n", "env.noise_ratio"),
            ("[env]\nnoise_ratio = -0.1\n", "env.noise_ratio"),
        ] {
            let e = KitchenDataConfig::parse(text, path)
                .unwrap_err()
                .to_string();
            assert!(e.contains("mine.toml") && e.contains(field), "{text}: {e}");
        }
        assert!(KitchenDataConfig::parse("[env]\nhorizon = 450\n", path).is_ok());
    }
}
