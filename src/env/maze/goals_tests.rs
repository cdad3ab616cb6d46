//! Tests of the goal lists (`goals.rs`).

use super::*;

fn bundled(set: GoalSet) -> Vec<[f64; 2]> {
    set.goals().unwrap()
}

#[test]
fn goal_lists_match_reference() {
    assert_eq!(bundled(GoalSet::Train40).len(), 40);
    assert_eq!(
        bundled(GoalSet::Train20)[..10],
        bundled(GoalSet::Train10)[..]
    );
    let target = bundled(GoalSet::Target);
    assert_eq!(target.len(), 10);
    assert_eq!(target[0], [12.0, 7.0]);
    assert_eq!(target[9], [20.0, 16.0]);
    assert_eq!(bundled(GoalSet::NarrowBottomTarget)[5], [1.0, 1.0]);
}

#[test]
fn names_round_trip_and_paths_are_files() {
    for name in GOAL_SET_NAMES {
        let set: GoalSet = name.parse().unwrap();
        assert_eq!(set.to_string(), name);
        assert!(set.goals().is_ok(), "{name}");
    }
    assert_eq!(
        "my goals.csv".parse::<GoalSet>().unwrap(),
        GoalSet::File("my goals.csv".into())
    );
    assert_eq!(
        "dir/goals".parse::<GoalSet>().unwrap(),
        GoalSet::File("dir/goals".into())
    );
    let typo = "train30".parse::<GoalSet>().unwrap_err();
    assert!(typo.to_string().contains("train40"), "{typo}");
    // Through serde as presets spell them.
    #[derive(Deserialize, Serialize)]
    struct T {
        goals: GoalSet,
    }
    let t: T = toml::from_str("goals = \"narrow-train\"").unwrap();
    assert_eq!(t.goals, GoalSet::NarrowTrain);
    let t: T = toml::from_str("goals = \"goals/a.csv\"").unwrap();
    assert_eq!(t.goals, GoalSet::File("goals/a.csv".into()));
    assert_eq!(
        toml::to_string(&t).unwrap().trim(),
        "goals = \"goals/a.csv\""
    );
    assert!(toml::from_str::<T>("goals = \"trian20\"").is_err());
}

#[test]
fn a_goals_file_parses() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("goals.csv");
    std::fs::write(&path, "x,y\r\n12,7\n\n 1.5 , 19 \n20,16\n").unwrap();
    let goals = GoalSet::File(path).goals().unwrap();
    assert_eq!(goals, vec![[12.0, 7.0], [1.5, 19.0], [20.0, 16.0]]);
    let missing = GoalSet::File(dir.path().join("none.csv"))
        .goals()
        .unwrap_err();
    assert!(matches!(missing, GoalsError::Io { .. }), "{missing}");
    assert!(missing.to_string().contains("none.csv"), "{missing}");
}

/// The message of parsing `body` after the header, as file `g.csv`.
fn error(body: &str) -> (GoalsError, String) {
    let e = parse_goals("g.csv", &format!("x,y\n12,7\n{body}\n")).unwrap_err();
    let msg = e.to_string();
    (e, msg)
}

#[test]
fn unreachable_goals_are_errors_naming_line_and_cell() {
    // (13, 16) is free but walled off from the start (layout test: unreachable cells).
    let (e, msg) = error("13,16");
    assert!(matches!(
        e,
        GoalsError::Unusable {
            line: 3,
            index: 1,
            cell: (13, 16),
            problem: GoalProblem::Unreachable { .. },
            ..
        }
    ));
    assert!(msg.starts_with("g.csv line 3 (goal 1)"), "{msg}");
    assert!(msg.contains("cell (13, 16)"), "{msg}");
    assert!(msg.contains("no path"), "{msg}");
    // Rounding puts (15.2, 16.8) in the unreachable cell (15, 17).
    let (_, msg) = error("15.2,16.8");
    assert!(msg.contains("cell (15, 17)"), "{msg}");
}

#[test]
fn wall_and_outside_goals_are_errors_naming_line_and_cell() {
    let (e, msg) = error("0,5");
    assert!(
        matches!(
            e,
            GoalsError::Unusable {
                problem: GoalProblem::Wall,
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("line 3") && msg.contains("cell (0, 5), a wall"),
        "{msg}"
    );
    let (e, msg) = error("30,-2");
    assert!(
        matches!(
            e,
            GoalsError::Unusable {
                problem: GoalProblem::OutsideMaze { .. },
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("line 3") && msg.contains("cell (30, -2)"),
        "{msg}"
    );
    assert!(msg.contains("outside the 22 × 22 maze"), "{msg}");
}

#[test]
fn malformed_lines_are_errors_naming_line_and_text() {
    for bad in ["3;4", "3", "3,4,5", "x,4", "nan,4", "inf,2"] {
        let (e, msg) = error(bad);
        assert!(matches!(e, GoalsError::Malformed { line: 3, .. }), "{msg}");
        assert!(
            msg.starts_with("g.csv line 3") && msg.contains(bad),
            "{msg}"
        );
    }
    let header = parse_goals("g.csv", "\n12,7\n").unwrap_err();
    assert!(
        header
            .to_string()
            .starts_with("g.csv line 2: expected the header"),
        "{header}"
    );
    assert!(matches!(
        parse_goals("g.csv", "x,y\n\n"),
        Err(GoalsError::Empty { .. })
    ));
}
