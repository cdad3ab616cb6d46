//! The merged-walls preset and where merged walls are refused.

use super::*;

#[test]
fn the_merged_walls_preset_is_maze_quick_with_merged_walls_everywhere() {
    use crate::env::maze::{MazeSite, WallGeometry::Merged};
    let quick = Preset::load("maze-quick").unwrap();
    let merged = Preset::load("maze-quick-merged").unwrap();
    let walls = [
        merged.expert.walls,
        merged.data.walls,
        merged.skill_eval.walls,
        merged.meta.maze.walls,
        merged.target.maze.walls,
    ];
    assert_eq!(walls, [Merged; 5]);
    let mut back = merged.clone();
    back.name = quick.name.clone();
    (back.expert.walls, back.data.walls, back.skill_eval.walls) = Default::default();
    (back.meta.maze, back.target.maze) = (MazeSite::default(), MazeSite::default());
    assert_eq!(back, quick);
    use crate::experiment::pipeline::dataset_dir;
    assert!(
        dataset_dir(&merged.data)
            .to_string_lossy()
            .ends_with("-merged")
    );
    // Merged boxes are MuJoCo's: asking for them in the light maze is refused, naming the field.
    let mut light = Preset::load("maze-sim2sim-quick").unwrap();
    light.meta.maze.walls = Merged;
    let e = light.validate(Path::new("p.toml")).unwrap_err().to_string();
    assert!(e.contains("meta.maze.walls") && e.contains("light"), "{e}");
    // The ant's data is recorded on cell boxes: merged ones for its later phases are refused.
    let mut ant = Preset::load("ant-quick").unwrap();
    ant.target.maze.walls = Merged;
    let e = ant.validate(Path::new("p.toml")).unwrap_err().to_string();
    assert!(e.contains("target.maze.walls") && e.contains("ant"), "{e}");
}
