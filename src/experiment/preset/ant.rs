//! What an ant-maze preset must hold beyond its sections' own checks.

use super::{Preset, Stage};
use crate::config::InvalidField;
use crate::data::ant::AntDataError;

impl Preset {
    /// The ant dataset's settings, every phase in the dataset's maze (a section left at its
    /// point-maze default would run the ant in SiMPL's maze), and only stages that run there.
    pub(super) fn validate_ant(&self) -> Result<(), InvalidField> {
        self.ant_data.checked_layout().map_err(|e| match e {
            AntDataError::Invalid(field) => field.within("ant_data"),
            other => InvalidField::new("ant_data", other.to_string()),
        })?;
        let data_layout = &self.ant_data.layout;
        for (field, layout) in [
            ("meta.maze.layout", &self.meta.maze.layout),
            ("target.maze.layout", &self.target.maze.layout),
            ("skill_eval.layout", &self.skill_eval.layout),
        ] {
            if layout != data_layout {
                return Err(InvalidField::new(
                    field,
                    format!("{layout:?} is not the ant dataset's layout {data_layout:?}"),
                ));
            }
        }
        let unsupported = |s: &&Stage| {
            matches!(
                s,
                Stage::Expert
                    | Stage::PearlMeta
                    | Stage::Pearl
                    | Stage::PearlFt
                    | Stage::BcPearlMeta
                    | Stage::BcPearl
            )
        };
        if let Some(stage) = self.stages.iter().find(unsupported) {
            return Err(InvalidField::new(
                "stages",
                format!(
                    "{stage:?} does not run on the ant maze (the expert stage is the point maze's; `simpl expert --env ant` drives the ant controller; PEARL is not ported)"
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ant_preset_keeps_every_phase_in_its_maze_and_refuses_pearl() {
        let base = Preset::load("ant-quick").unwrap();
        let mut p = base.clone();
        p.meta.maze = crate::env::maze::MazeSite::default();
        let err = p.validate_ant().unwrap_err().to_string();
        assert!(err.contains("meta.maze.layout"), "{err}");
        let mut p = base.clone();
        p.stages.push(Stage::Pearl);
        let err = p.validate_ant().unwrap_err().to_string();
        assert!(err.contains("stages") && err.contains("Pearl"), "{err}");
        let mut p = base;
        p.ant_data.action_noise = f64::NAN;
        let err = p.validate_ant().unwrap_err().to_string();
        assert!(err.contains("ant_data.action_noise"), "{err}");
    }
}
