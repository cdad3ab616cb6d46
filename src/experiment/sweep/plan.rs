//! A sweep plan: a preset and the axes to vary. It expands into cells (one preset each, the
//! base preset with the cell's values at their dotted paths) and into the shared units the
//! cells depend on: one phase-1 unit per distinct dataset-and-skills setting, one phase-2
//! unit per distinct meta-training setting on top of it, so that an axis which touches only
//! the target tasks reuses the same skills and meta-training.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::overrides::{sanitize, set_dotted, value_label};
use super::slurm::SlurmSettings;
use crate::experiment::preset::{Preset, PresetError, Stage};

/// Why a plan cannot be read or expanded.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The plan file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The plan.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The plan is not valid TOML of a plan's shape.
    #[error("{path}: {message}")]
    Parse {
        /// The plan.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The plan is not TOML of a plan's shape (an unknown key, a wrong type).
    #[error("{path}: {source}")]
    Toml {
        /// The plan.
        path: PathBuf,
        /// The parse error.
        #[source]
        source: toml::de::Error,
    },
    /// An axis's value cannot go to its dotted path (a value of another kind than the field's).
    #[error("{path}: axis {axis:?}: {source}")]
    Override {
        /// The plan.
        path: PathBuf,
        /// The axis.
        axis: String,
        /// Why.
        #[source]
        source: super::overrides::OverrideError,
    },
    /// An axis names no field of the preset, or gives a value of another type.
    #[error("{path}: axis {axis:?}: {problem}")]
    Axis {
        /// The plan.
        path: PathBuf,
        /// The axis (dotted path or `method`).
        axis: String,
        /// What is wrong.
        problem: String,
    },
    /// The base preset cannot be loaded, or a cell's preset is invalid.
    #[error("{path}: {context}: {source}")]
    Preset {
        /// The plan.
        path: PathBuf,
        /// Which preset (the base, or the cell's values).
        context: String,
        /// The preset's error.
        #[source]
        source: Box<PresetError>,
    },
}

/// A plan as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    name: String,
    preset: String,
    #[serde(default)]
    axes: toml::Table,
    #[serde(default)]
    slurm: SlurmSettings,
}

/// What kind of work a unit is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnitKind {
    /// The dataset and phase 1 (expert, data, skills, skill-eval as the preset has them).
    Skills,
    /// Phase 2 on a skills unit's artefact.
    Meta,
    /// The cell's target-task stages on its shared units' artefacts.
    Cell,
}

impl UnitKind {
    /// Its dependency level (Slurm runs one array per level).
    pub fn level(self) -> usize {
        self as usize
    }
}

/// One piece of work of a sweep: a preset run in `dir`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// The unit's name (its directory's).
    pub name: String,
    /// Skills, meta or a cell.
    pub kind: UnitKind,
    /// The preset it runs (its name is the unit's).
    pub preset: Preset,
    /// Its run directory.
    pub dir: PathBuf,
    /// The units whose artefacts it starts from: the skills unit, and for SiMPL the meta unit.
    pub skills_from: Option<String>,
    /// The meta unit SiMPL's target runs start from.
    pub meta_from: Option<String>,
    /// For a cell: its axis values, as written in the plan.
    pub values: Vec<(String, String)>,
}

/// An expanded plan.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The plan's name: `runs/<name>/`.
    pub name: String,
    /// The plan file.
    pub path: PathBuf,
    /// The sweep's root directory.
    pub root: PathBuf,
    /// The axes, in the plan's order of keys (sorted), with their values.
    pub axes: Vec<(String, Vec<toml::Value>)>,
    /// Slurm resources.
    pub slurm: SlurmSettings,
    /// Every unit, shared ones first (skills, meta), then the cells.
    pub units: Vec<Unit>,
}

const UPSTREAM: [Stage; 4] = [Stage::Expert, Stage::Data, Stage::Skills, Stage::SkillEval];
const TARGETS: [Stage; 3] = [Stage::Simpl, Stage::Spirl, Stage::Sac];

/// The pseudo-axis choosing the cell's target method (`simpl`, `spirl`, `sac`).
pub const METHOD_AXIS: &str = "method";

fn short_hash(text: &str) -> String {
    Sha256::digest(text.as_bytes())[..4]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The preset's sections that decide a unit's work, as canonical TOML (the unit's key).
fn key_of(table: &toml::Table, sections: &[&str]) -> String {
    let mut t = toml::Table::new();
    for s in sections {
        if let Some(v) = table.get(*s) {
            t.insert((*s).to_string(), v.clone());
        }
    }
    toml::to_string(&t).expect("a table serialises")
}

impl Plan {
    /// Reads and expands the plan at `path`; the sweep's root is `out/<name>/`.
    pub fn load(path: &Path, out: &Path) -> Result<Self, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path, out)
    }

    /// Expands plan `text` (`path` names it in errors).
    pub fn parse(text: &str, path: &Path, out: &Path) -> Result<Self, PlanError> {
        let parse = |message: String| PlanError::Parse {
            path: path.to_path_buf(),
            message,
        };
        let file: PlanFile = toml::from_str(text).map_err(|source| PlanError::Toml {
            path: path.to_path_buf(),
            source,
        })?;
        let plain = |c: char| c.is_ascii_alphanumeric() || "._-".contains(c);
        if file.name.is_empty() || !file.name.chars().all(plain) || file.name.starts_with('.') {
            return Err(parse(format!(
                "name {:?} must be a folder name of letters, digits, `.`, `_` and `-` (it names Slurm jobs and log files too)",
                file.name
            )));
        }
        if file.slurm.cpus_per_task == 0 {
            return Err(parse("slurm.cpus_per_task must be at least 1".into()));
        }
        let preset_err = |context: String| {
            move |source| PlanError::Preset {
                path: path.to_path_buf(),
                context,
                source: Box::new(source),
            }
        };
        let base =
            Preset::load(&file.preset).map_err(preset_err(format!("preset {}", file.preset)))?;
        let base_table: toml::Table = toml::from_str(&base.to_toml().expect("a preset serialises"))
            .expect("a preset's TOML parses");
        let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
        for (axis, values) in &file.axes {
            let axis_err = |problem: String| PlanError::Axis {
                path: path.to_path_buf(),
                axis: axis.clone(),
                problem,
            };
            let values = match values {
                toml::Value::Array(v) if !v.is_empty() => v.clone(),
                _ => return Err(axis_err("must be a non-empty list of values".into())),
            };
            if axis == METHOD_AXIS {
                for v in &values {
                    let ok = v
                        .as_str()
                        .is_some_and(|m| ["simpl", "spirl", "sac"].contains(&m));
                    if !ok {
                        return Err(axis_err(format!(
                            "{v} is not a method: simpl, spirl or sac"
                        )));
                    }
                }
            } else if axis == "name" || axis == "stages" {
                return Err(axis_err(
                    "is the sweep's to set (a cell's name and stages)".into(),
                ));
            } else {
                for v in &values {
                    let mut t = base_table.clone();
                    set_dotted(&mut t, axis, v).map_err(|source| PlanError::Override {
                        path: path.to_path_buf(),
                        axis: axis.clone(),
                        source,
                    })?;
                    // The preset's own parser names a field it does not have.
                    let text = toml::to_string(&t).expect("a table serialises");
                    if let Err(e) = Preset::parse(&text, path) {
                        let unknown = e.to_string();
                        if unknown.contains("unknown field") {
                            return Err(axis_err(format!("{v}: {unknown}")));
                        }
                    }
                }
            }
            axes.push((axis.clone(), values));
        }
        let root = out.join(&file.name);
        let mut plan = Plan {
            name: file.name.clone(),
            path: path.to_path_buf(),
            root,
            axes,
            slurm: file.slurm,
            units: Vec::new(),
        };
        plan.expand(&base, &base_table)?;
        Ok(plan)
    }

    /// Every combination of the axes' values, in order (the last axis fastest).
    fn combinations(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new()];
        for (_, values) in &self.axes {
            out = out
                .into_iter()
                .flat_map(|c| {
                    (0..values.len()).map(move |i| {
                        let mut c = c.clone();
                        c.push(i);
                        c
                    })
                })
                .collect();
        }
        out
    }

    fn expand(&mut self, base: &Preset, base_table: &toml::Table) -> Result<(), PlanError> {
        let target_stages: Vec<Stage> = base
            .stages
            .iter()
            .copied()
            .filter(|s| TARGETS.contains(s))
            .collect();
        let mut shared: BTreeMap<String, Unit> = BTreeMap::new();
        let mut cells = Vec::new();
        for combo in self.combinations() {
            let mut table = base_table.clone();
            let mut stages = target_stages.clone();
            let mut values = Vec::new();
            let mut label = Vec::new();
            for ((axis, vals), &i) in self.axes.iter().zip(&combo) {
                if axis == METHOD_AXIS {
                    stages = vec![vals[i].clone().try_into().expect("checked when parsed")];
                }
            }
            for ((axis, vals), &i) in self.axes.iter().zip(&combo) {
                let v = &vals[i];
                // Only SiMPL's target runs read phase 2: a baseline's cell is the same run
                // whatever `[meta]` says, so it is neither set nor named, and runs once.
                let reads = axis != "meta" && !axis.starts_with("meta.");
                if axis != METHOD_AXIS && !reads && !stages.contains(&Stage::Simpl) {
                    continue;
                }
                if axis != METHOD_AXIS {
                    set_dotted(&mut table, axis, v).expect("checked when parsed");
                }
                values.push((axis.clone(), v.to_string()));
                let leaf = axis.rsplit('.').next().unwrap_or(axis);
                label.push(format!("{leaf}-{}", value_label(v)));
            }
            let cell_name = if label.is_empty() {
                "all".to_string()
            } else {
                sanitize(&label.join("_"))
            };
            let preset_of = |table: &toml::Table, name: &str, stages: &[Stage]| {
                let mut t = table.clone();
                t.insert("name".into(), toml::Value::String(name.into()));
                t.insert(
                    "stages".into(),
                    toml::Value::try_from(stages).expect("stages serialise"),
                );
                let text = toml::to_string(&t).expect("a table serialises");
                Preset::parse(&text, &self.path).map_err(|source| PlanError::Preset {
                    path: self.path.clone(),
                    context: format!("cell {cell_name}"),
                    source: Box::new(source),
                })
            };
            let upstream: Vec<Stage> = base
                .stages
                .iter()
                .copied()
                .filter(|s| UPSTREAM.contains(s))
                .collect();
            // Everything the phase-1 unit's stages read (its expert check and skill evaluation
            // included: an axis over them makes units of their own), and only its env's data.
            let data_section = match base.env {
                crate::env::EnvKind::Maze => "data",
                crate::env::EnvKind::Kitchen => "kitchen_data",
                crate::env::EnvKind::Ant => "ant_data",
            };
            let skills_key = key_of(
                &table,
                &[
                    "seed",
                    "env",
                    "expert",
                    data_section,
                    "skills",
                    "skill_eval",
                ],
            ) + &format!("{upstream:?}");
            let skills_name = format!("skills-{}", short_hash(&skills_key));
            if stages.contains(&Stage::Simpl) && !base.stages.contains(&Stage::Meta) {
                return Err(PlanError::Parse {
                    path: self.path.clone(),
                    message: format!(
                        "cell {cell_name} runs SiMPL, whose target runs need meta-training: add `meta` to the preset's stages"
                    ),
                });
            }
            let needs_skills = stages.iter().any(|s| *s != Stage::Sac);
            let skills_from = if needs_skills && !upstream.is_empty() {
                if !shared.contains_key(&skills_name) {
                    let preset = preset_of(&table, &skills_name, &upstream)?;
                    shared.insert(
                        skills_name.clone(),
                        self.unit(&skills_name, UnitKind::Skills, preset, None, None),
                    );
                }
                Some(skills_name.clone())
            } else {
                None
            };
            let meta_from = if stages.contains(&Stage::Simpl) && base.stages.contains(&Stage::Meta)
            {
                let meta_key = skills_key.clone() + &key_of(&table, &["meta"]);
                let meta_name = format!("meta-{}", short_hash(&meta_key));
                if !shared.contains_key(&meta_name) {
                    let preset = preset_of(&table, &meta_name, &[Stage::Meta])?;
                    let unit = self.unit(
                        &meta_name,
                        UnitKind::Meta,
                        preset,
                        skills_from.clone(),
                        None,
                    );
                    shared.insert(meta_name.clone(), unit);
                }
                Some(meta_name)
            } else {
                None
            };
            let preset = preset_of(&table, &cell_name, &stages)?;
            let mut cell = self.unit(&cell_name, UnitKind::Cell, preset, skills_from, meta_from);
            cell.values = values;
            cells.push(cell);
        }
        let mut units: Vec<Unit> = shared.into_values().collect();
        units.sort_by(|a, b| (a.kind, &a.name).cmp(&(b.kind, &b.name)));
        let mut seen: BTreeMap<String, Preset> = BTreeMap::new();
        cells.retain(|c| match seen.get(&c.name) {
            Some(p) => p != &c.preset,
            None => {
                seen.insert(c.name.clone(), c.preset.clone());
                true
            }
        });
        let mut seen = std::collections::BTreeSet::new();
        for c in &cells {
            if !seen.insert(c.name.clone()) {
                return Err(PlanError::Parse {
                    path: self.path.clone(),
                    message: format!(
                        "two cells are both named {:?}: give the axes values that read apart",
                        c.name
                    ),
                });
            }
        }
        units.extend(cells);
        self.units = units;
        Ok(())
    }

    fn unit(
        &self,
        name: &str,
        kind: UnitKind,
        preset: Preset,
        skills_from: Option<String>,
        meta_from: Option<String>,
    ) -> Unit {
        let folder = match kind {
            UnitKind::Cell => "cells",
            _ => "shared",
        };
        Unit {
            name: name.to_string(),
            kind,
            preset,
            dir: self.root.join(folder).join(name),
            skills_from,
            meta_from,
            values: Vec::new(),
        }
    }

    /// The unit called `name`.
    pub fn unit_named(&self, name: &str) -> Option<&Unit> {
        self.units.iter().find(|u| u.name == name)
    }

    /// The units a unit waits for.
    pub fn dependencies<'a>(&'a self, unit: &'a Unit) -> impl Iterator<Item = &'a Unit> + 'a {
        [&unit.skills_from, &unit.meta_from]
            .into_iter()
            .flatten()
            .filter_map(|n| self.unit_named(n))
    }

    /// The cells.
    pub fn cells(&self) -> impl Iterator<Item = &Unit> {
        self.units.iter().filter(|u| u.kind == UnitKind::Cell)
    }
}

#[cfg(test)]
#[path = "plan_tests.rs"]
mod tests;
