//! The seven D4RL kitchen subtasks, SiMPL's task lists, and subtask crediting.

use serde::{Deserialize, Serialize};

/// D4RL's subtasks, numbered as SiMPL's `all_tasks`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Subtask {
    /// Turn the bottom burner's knob (qpos 11-12).
    BottomBurner = 0,
    /// Turn the top burner's knob (qpos 15-16).
    TopBurner = 1,
    /// Flip the light switch (qpos 17-18).
    LightSwitch = 2,
    /// Slide the sliding cabinet door open (qpos 19).
    SlideCabinet = 3,
    /// Swing the hinged cabinet door open (qpos 20-21).
    HingeCabinet = 4,
    /// Open the microwave door (qpos 22).
    Microwave = 5,
    /// Move the kettle onto the back-left burner (qpos 23-29: position and quaternion).
    Kettle = 6,
}

/// D4RL's completion threshold: L2 distance of the element's qpos slice to its goal.
pub const BONUS_THRESH: f64 = 0.3;

impl Subtask {
    /// Every subtask, in index order.
    pub const ALL: [Subtask; 7] = [
        Subtask::BottomBurner,
        Subtask::TopBurner,
        Subtask::LightSwitch,
        Subtask::SlideCabinet,
        Subtask::HingeCabinet,
        Subtask::Microwave,
        Subtask::Kettle,
    ];

    /// The subtask with SiMPL's index `i` (0-6), as in the task CSVs.
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }

    /// The subtask's name as D4RL writes it ("bottom burner"), used in `Info::completed`.
    pub fn name(self) -> &'static str {
        match self {
            Subtask::BottomBurner => "bottom burner",
            Subtask::TopBurner => "top burner",
            Subtask::LightSwitch => "light switch",
            Subtask::SlideCabinet => "slide cabinet",
            Subtask::HingeCabinet => "hinge cabinet",
            Subtask::Microwave => "microwave",
            Subtask::Kettle => "kettle",
        }
    }

    /// Indices into the 30-d qpos (D4RL's OBS_ELEMENT_INDICES).
    pub fn qpos_indices(self) -> &'static [usize] {
        match self {
            Subtask::BottomBurner => &[11, 12],
            Subtask::TopBurner => &[15, 16],
            Subtask::LightSwitch => &[17, 18],
            Subtask::SlideCabinet => &[19],
            Subtask::HingeCabinet => &[20, 21],
            Subtask::Microwave => &[22],
            Subtask::Kettle => &[23, 24, 25, 26, 27, 28, 29],
        }
    }

    /// Goal values of those indices (D4RL's OBS_ELEMENT_GOALS; the kettle's includes its
    /// quaternion).
    pub fn goal(self) -> &'static [f64] {
        match self {
            Subtask::BottomBurner => &[-0.88, -0.01],
            Subtask::TopBurner => &[-0.92, -0.01],
            Subtask::LightSwitch => &[-0.69, -0.05],
            Subtask::SlideCabinet => &[0.37],
            Subtask::HingeCabinet => &[0.0, 1.45],
            Subtask::Microwave => &[-0.75],
            Subtask::Kettle => &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06],
        }
    }

    /// The site the arm approaches for this subtask (the SPiRL fork's approach sites).
    pub fn approach_site(self) -> &'static str {
        match self {
            Subtask::BottomBurner => "knob2_site",
            Subtask::TopBurner => "knob4_site",
            Subtask::LightSwitch => "light_site",
            Subtask::SlideCabinet => "slide_site",
            Subtask::HingeCabinet => "hinge_site2",
            Subtask::Microwave => "microhandle_site",
            Subtask::Kettle => "kettle_site",
        }
    }

    /// Distance of the 30-d qpos to this subtask's goal.
    pub fn distance(self, qpos: &[f64]) -> f64 {
        self.qpos_indices()
            .iter()
            .zip(self.goal())
            .map(|(&i, g)| (qpos[i] - g).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// Whether the subtask's elements are within `BONUS_THRESH` of their goal in this 30-d qpos.
    pub fn is_done(self, qpos: &[f64]) -> bool {
        self.distance(qpos) < BONUS_THRESH
    }
}

/// An ordered list of subtasks (a row of SiMPL's task CSVs).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KitchenTask(pub Vec<Subtask>);

impl KitchenTask {
    /// D4RL kitchen-mixed's subtasks: the goal vector SiMPL always shows.
    pub fn mixed() -> Self {
        KitchenTask(vec![
            Subtask::Microwave,
            Subtask::Kettle,
            Subtask::BottomBurner,
            Subtask::LightSwitch,
        ])
    }

    /// The task a `label` spells (subtask names joined by " → "), or `None` if a name is unknown.
    pub fn from_label(label: &str) -> Option<Self> {
        label
            .split(" → ")
            .map(|name| Subtask::ALL.into_iter().find(|s| s.name() == name))
            .collect::<Option<Vec<_>>>()
            .map(KitchenTask)
    }

    /// The subtasks in order, joined by arrows ("microwave → kettle → …").
    pub fn label(&self) -> String {
        self.0
            .iter()
            .map(|s| s.name())
            .collect::<Vec<_>>()
            .join(" → ")
    }
}

/// SiMPL's task lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum TaskList {
    /// The 23 meta-training tasks.
    Train,
    /// The 10 target tasks.
    Target,
}

impl TaskList {
    /// The list's tasks, parsed from the embedded CSV in its order.
    pub fn tasks(self) -> Vec<KitchenTask> {
        let (name, csv) = match self {
            TaskList::Train => (
                "bundled train list",
                include_str!("data/kitchen_train_tasks.csv"),
            ),
            TaskList::Target => (
                "bundled target list",
                include_str!("data/kitchen_target_tasks.csv"),
            ),
        };
        super::task_file::parse_tasks(name, csv).expect("the bundled lists are valid")
    }
}

/// How completed subtasks are credited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Crediting {
    /// SiMPL / SPiRL fork: a subtask counts only while every earlier remaining subtask is
    /// also within threshold at that step.
    #[default]
    Ordered,
    /// D4RL and gymnasium: any remaining subtask within threshold counts.
    AnyOrder,
}

/// Tracks which subtasks of a task remain.
#[derive(Debug, Clone)]
pub struct Progress {
    remaining: Vec<Subtask>,
    completed: Vec<(&'static str, usize)>,
    crediting: Crediting,
}

impl Progress {
    /// A fresh tracker for `task`: every subtask remaining.
    pub fn new(task: &KitchenTask, crediting: Crediting) -> Self {
        Progress {
            remaining: task.0.clone(),
            completed: Vec::new(),
            crediting,
        }
    }

    /// Credits the subtasks completed in `qpos` at `step`; returns how many.
    pub fn update(&mut self, qpos: &[f64], step: usize) -> usize {
        let mut newly = Vec::new();
        match self.crediting {
            Crediting::AnyOrder => {
                newly.extend(self.remaining.iter().copied().filter(|s| s.is_done(qpos)))
            }
            Crediting::Ordered => {
                for &s in &self.remaining {
                    if !s.is_done(qpos) {
                        break;
                    }
                    newly.push(s);
                }
            }
        }
        self.remaining.retain(|s| !newly.contains(s));
        self.completed
            .extend(newly.iter().map(|s| (s.name(), step)));
        newly.len()
    }

    /// Whether every subtask of the task has been credited.
    pub fn all_done(&self) -> bool {
        self.remaining.is_empty()
    }

    /// The subtasks credited so far, with the step each was credited at.
    pub fn completed(&self) -> &[(&'static str, usize)] {
        &self.completed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_label_parses_back_and_an_unknown_name_is_refused() {
        for task in TaskList::Train.tasks() {
            assert_eq!(KitchenTask::from_label(&task.label()), Some(task));
        }
        assert_eq!(KitchenTask::from_label("microwave → toaster"), None);
    }

    #[test]
    fn task_lists_match_reference() {
        let train = TaskList::Train.tasks();
        let target = TaskList::Target.tasks();
        assert_eq!((train.len(), target.len()), (23, 10));
        assert_eq!(
            target[0].0,
            vec![
                Subtask::Microwave,
                Subtask::BottomBurner,
                Subtask::LightSwitch,
                Subtask::TopBurner
            ]
        );
        assert_eq!(
            train[22].0,
            vec![
                Subtask::BottomBurner,
                Subtask::TopBurner,
                Subtask::LightSwitch,
                Subtask::SlideCabinet
            ]
        );
    }

    fn with(done: &[Subtask]) -> Vec<f64> {
        let mut q = vec![0.0; 30];
        q[26] = 1.0; // kettle quaternion w at its init value
        for s in done {
            for (&i, &g) in s.qpos_indices().iter().zip(s.goal()) {
                q[i] = g;
            }
        }
        q
    }

    #[test]
    fn ordered_and_any_order_differ_exactly_as_specified() {
        let task = KitchenTask(vec![
            Subtask::Microwave,
            Subtask::Kettle,
            Subtask::LightSwitch,
        ]);
        let sequence = [
            with(&[]),
            with(&[Subtask::Kettle]),
            with(&[Subtask::Kettle, Subtask::Microwave]),
            with(&[Subtask::Kettle, Subtask::Microwave, Subtask::LightSwitch]),
        ];
        let run = |c| {
            let mut p = Progress::new(&task, c);
            let rewards: Vec<usize> = sequence
                .iter()
                .enumerate()
                .map(|(t, q)| p.update(q, t))
                .collect();
            (rewards, p.completed().to_vec(), p.all_done())
        };
        let (any, any_done, any_all) = run(Crediting::AnyOrder);
        assert_eq!(any, vec![0, 1, 1, 1]);
        assert_eq!(
            any_done,
            vec![("kettle", 1), ("microwave", 2), ("light switch", 3)]
        );
        let (ord, ord_done, ord_all) = run(Crediting::Ordered);
        // The kettle alone is not credited before the microwave; once both hold, both count.
        assert_eq!(ord, vec![0, 0, 2, 1]);
        assert_eq!(
            ord_done,
            vec![("microwave", 2), ("kettle", 2), ("light switch", 3)]
        );
        assert!(any_all && ord_all);
        // An undone earlier subtask blocks later ones even if they were done before.
        let mut p = Progress::new(&task, Crediting::Ordered);
        assert_eq!(p.update(&with(&[Subtask::LightSwitch]), 0), 0);
    }

    #[test]
    fn every_goal_completes_its_subtask_only() {
        for s in Subtask::ALL {
            let q = with(&[s]);
            for other in Subtask::ALL {
                assert_eq!(other.is_done(&q), other == s, "{s:?} goal vs {other:?}");
            }
        }
    }
}
