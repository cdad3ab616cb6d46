//! Which simulator each maze phase may ask for, checked when the preset loads, not hours later.

use super::super::target::EnvKind;
use super::Preset;
use crate::config::InvalidField;

impl Preset {
    /// Only the point maze has a lightweight simulator, and merged wall boxes are MuJoCo's
    /// construction (the light simulator has the layout's wall squares).
    pub(super) fn validate_simulators(&self) -> Result<(), InvalidField> {
        if self.env != EnvKind::Maze {
            for (field, physics) in [
                ("data.physics", self.data.physics),
                ("meta.maze.physics", self.meta.maze.physics),
                ("target.maze.physics", self.target.maze.physics),
            ] {
                if !physics.is_mujoco() {
                    return Err(InvalidField::new(
                        field,
                        format!(
                            "\"{physics}\": only the point maze has a lightweight simulator; the kitchen and the ant maze run in MuJoCo"
                        ),
                    ));
                }
            }
        }
        // The ant's dataset and controller are recorded on cell boxes (`ant_data` has no walls
        // setting), and merged boxes slow the ant down (docs/performance.md).
        if self.env == EnvKind::Ant {
            for (field, walls) in [
                ("meta.maze.walls", self.meta.maze.walls),
                ("target.maze.walls", self.target.maze.walls),
                ("skill_eval.walls", self.skill_eval.walls),
            ] {
                if !walls.is_cells() {
                    return Err(InvalidField::new(
                        field,
                        format!(
                            "\"{walls}\": the ant maze runs on cell boxes only (its dataset is recorded on them)"
                        ),
                    ));
                }
            }
        }
        // `[data]`'s own validation refuses the pair there.
        for (field, physics, walls) in [
            ("meta.maze", self.meta.maze.physics, self.meta.maze.walls),
            (
                "target.maze",
                self.target.maze.physics,
                self.target.maze.walls,
            ),
        ] {
            if !physics.is_mujoco() && !walls.is_cells() {
                return Err(InvalidField::new(
                    format!("{field}.walls"),
                    format!(
                        "\"{walls}\" applies to MuJoCo's maze only; {field}.physics \"{physics}\" has the layout's wall squares"
                    ),
                ));
            }
        }
        Ok(())
    }
}
