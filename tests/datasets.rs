//! The trajectory store and the maze dataset generator.

use std::collections::BTreeMap;
use std::path::Path;

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{
    DataError, Dataset, Episode, EpisodeMeta, EpisodeWriter, Manifest, StepLayout, StoreError,
    Target, Windows, generate, read_episodes,
};

fn target(transitions: usize) -> Target {
    Target {
        transitions: Some(transitions),
        episodes: None,
        shard_size: 16,
        max_indices: 100_000,
    }
}

fn small_maze(dir: &Path, transitions: usize, seed: u64, threads: usize) -> Dataset {
    let source = MazeSource::new(MazeDataConfig {
        seed,
        transitions,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| generate(dir, &source, target(transitions)))
        .unwrap();
    Dataset::load(dir).unwrap()
}

fn synthetic(index: u64, steps: usize) -> Episode {
    let layout = StepLayout {
        obs_dim: 3,
        action_dim: 2,
        nq: 2,
        nv: 1,
    };
    let meta = EpisodeMeta {
        index,
        env: "test".into(),
        task: "synthetic".into(),
        seed: 1,
        generator: "unit".into(),
        steps,
        subtask_completions: vec![("kettle".into(), 3)],
        extra: BTreeMap::new(),
        final_obs: vec![(index as f64).sqrt(), -1.0 / 3.0, f64::MIN_POSITIVE],
    };
    let mut ep = Episode::new(meta, layout);
    for t in 0..steps {
        let x = (index * 1000 + t as u64) as f64;
        // Values that do not survive a round trip through f32 or decimal text.
        let obs = [x.sqrt(), -x / 3.0, f64::MIN_POSITIVE * x];
        ep.push(
            &obs,
            &[(x * 0.1).sin(), 1.0 / 7.0],
            x * 1e-300,
            t + 1 == steps,
            false,
            &[x.ln_1p(), 0.1 + x],
            &[-x],
        );
    }
    ep
}

#[test]
fn mcap_round_trip_is_bit_identical() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episodes.mcap");
    let episodes: Vec<Episode> = (0..5).map(|i| synthetic(i, 20 + i as usize)).collect();
    let mut w = EpisodeWriter::create(
        &path,
        episodes[0].layout,
        &BTreeMap::from([("k".into(), "v".into())]),
    )
    .unwrap();
    for e in &episodes {
        w.write_episode(e).unwrap();
    }
    w.finish().unwrap();
    let read = read_episodes(&path).unwrap();
    assert!(read.damage.is_none(), "{:?}", read.damage);
    assert_eq!(read.dataset.get("k").map(String::as_str), Some("v"));
    assert_eq!(read.episodes.len(), 5);
    for (a, b) in episodes.iter().zip(&read.episodes) {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.obs), bits(&b.obs));
        assert_eq!(bits(&a.actions), bits(&b.actions));
        assert_eq!(bits(&a.rewards), bits(&b.rewards));
        assert_eq!(bits(&a.qpos), bits(&b.qpos));
        assert_eq!(bits(&a.qvel), bits(&b.qvel));
        assert_eq!((&a.terminals, &a.timeouts), (&b.terminals, &b.timeouts));
        assert_eq!(a.meta, b.meta);
    }
}

fn corrupt(path: &Path, at_fraction: f64, truncate: bool) {
    let mut bytes = std::fs::read(path).unwrap();
    let at = (bytes.len() as f64 * at_fraction) as usize;
    if truncate {
        bytes.truncate(at);
    } else {
        for b in &mut bytes[at..at + 64] {
            *b ^= 0xA5;
        }
    }
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn truncated_and_corrupt_shards_are_reported_with_what_was_lost() {
    for truncate in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let full = small_maze(dir.path(), 12_000, 3, 2);
        let expected = full.episodes.len();
        let manifest = Manifest::load(dir.path()).unwrap();
        assert!(
            manifest.shards.len() >= 2,
            "need two shards, got {}",
            manifest.shards.len()
        );
        let victim = dir.path().join(&manifest.shards[1].file);
        corrupt(&victim, 0.6, truncate);
        match Dataset::load(dir.path()) {
            Err(DataError::Damaged {
                damage,
                recovered,
                lost,
                expected: e,
                ..
            }) => {
                assert_eq!(e, expected);
                assert_eq!(recovered + lost, expected);
                assert!(
                    lost > 0 && lost < manifest.shards[1].episodes + 1,
                    "lost {lost}"
                );
                assert_eq!(damage.len(), 1);
                assert!(damage[0].file.ends_with(&manifest.shards[1].file));
                let text = DataError::Damaged {
                    damage: damage.clone(),
                    recovered,
                    lost,
                    expected,
                    dir: dir.path().into(),
                }
                .to_string();
                assert!(
                    text.contains("shard-00001.mcap") && text.contains("lost"),
                    "{text}"
                );
            }
            other => panic!(
                "expected a damage error, got {:?}",
                other.map(|d| d.episodes.len())
            ),
        }
        // Explicitly partial loading keeps everything before the damage, identical.
        let (partial, damage) = Dataset::load_partial(dir.path()).unwrap();
        assert_eq!(damage.len(), 1);
        assert!(partial.episodes.len() < expected);
        for (a, b) in partial.episodes.iter().zip(&full.episodes) {
            assert_eq!(a, b);
        }
    }
}

#[test]
fn wrong_schema_and_missing_manifest_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.mcap");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::Writer::new(file).unwrap();
        let s = w.add_schema("pose", "jsonschema", b"{}").unwrap();
        let c = w.add_channel(s, "/pose", "json", &BTreeMap::new()).unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&h, b"{}").unwrap();
        w.finish().unwrap();
    }
    let err = read_episodes(&path).unwrap_err();
    assert!(matches!(err, StoreError::Schema { .. }), "{err}");
    assert!(
        err.to_string().contains("other.mcap") && err.to_string().contains("/pose"),
        "{err}"
    );
    std::fs::write(dir.path().join("junk.mcap"), b"not an mcap file").unwrap();
    let junk = read_episodes(&dir.path().join("junk.mcap")).unwrap_err();
    assert!(junk.to_string().contains("magic"), "{junk}");
    let none = Dataset::load(&dir.path().join("nothing")).unwrap_err();
    assert!(none.to_string().contains("manifest.json"), "{none}");
}

#[test]
fn same_seed_same_dataset_with_one_and_two_threads() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let one = small_maze(a.path(), 8_000, 11, 1);
    let two = small_maze(b.path(), 8_000, 11, 2);
    assert_eq!(one.episodes, two.episodes);
    assert_eq!(one.manifest, two.manifest);
    let c = tempfile::tempdir().unwrap();
    let other = small_maze(c.path(), 8_000, 12, 2);
    assert_ne!(one.episodes, other.episodes);
}

#[test]
fn every_kept_maze_episode_reaches_its_goal() {
    let dir = tempfile::tempdir().unwrap();
    let d = small_maze(dir.path(), 15_000, 5, 2);
    assert!(d.transitions() >= 15_000);
    for ep in &d.episodes {
        assert!(ep.len() > 20, "short episodes are dropped");
        let goal = [
            ep.meta.extra["goal_x"].parse::<f64>().unwrap(),
            ep.meta.extra["goal_y"].parse::<f64>().unwrap(),
        ];
        let last = ep.obs_at(ep.len() - 1);
        let dist = (last[0] - goal[0]).hypot(last[1] - goal[1]);
        assert!(
            *ep.terminals.last().unwrap() && dist < 0.1,
            "episode {} ends {dist} from its goal",
            ep.meta.index
        );
        assert_eq!(ep.terminals.iter().filter(|&&t| t).count(), 1);
        assert!(
            ep.rewards.iter().all(|&r| r == 0.0),
            "no reward labels are stored"
        );
        assert!(ep.actions.iter().all(|a| (-1.0..=1.0).contains(a)));
        // The stored physics state is the observed state.
        assert_eq!(&ep.obs_at(3)[..2], ep.qpos_at(3));
    }
}

#[test]
fn random_layout_episodes_each_run_in_their_own_maze_and_reach_their_goal() {
    let config = MazeDataConfig {
        layout: "random20".into(),
        seed: 3,
        transitions: 6_000,
        max_steps: 500,
        ..MazeDataConfig::default()
    };
    let run = |dir: &Path, threads: usize| {
        let source = MazeSource::new(config.clone()).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| generate(dir, &source, target(6_000)))
            .unwrap();
        Dataset::load(dir).unwrap()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (one, two) = (run(a.path(), 1), run(b.path(), 2));
    assert_eq!(
        one.episodes, two.episodes,
        "deterministic whatever the threads"
    );
    let mut layouts = std::collections::BTreeSet::new();
    for ep in &one.episodes {
        let name = &ep.meta.extra["layout"];
        let layout = simpl::env::maze::Layout::named(name).unwrap();
        assert_eq!((layout.rows(), layout.cols()), (22, 22), "{name}");
        assert!(ep.meta.task.starts_with(name.as_str()), "{}", ep.meta.task);
        // Every recorded position is in a free cell of the episode's own maze, and the goal
        // is reached.
        for t in 0..ep.len() {
            let p = ep.obs_at(t);
            // qpos + 1.2 is the world point; cell r spans world r + 1 ± 0.5.
            let (r, c) = ((p[0] + 0.2).round() as i64, (p[1] + 0.2).round() as i64);
            assert!(
                layout.is_free(r, c),
                "{name}: step {t} at {p:?} is in a wall"
            );
        }
        let goal = [
            ep.meta.extra["goal_x"].parse::<f64>().unwrap(),
            ep.meta.extra["goal_y"].parse::<f64>().unwrap(),
        ];
        let last = ep.obs_at(ep.len() - 1);
        assert!(
            (last[0] - goal[0]).hypot(last[1] - goal[1]) < 0.1 || ep.len() == 500,
            "{name}: ends away from its goal before the step limit"
        );
        layouts.insert(name.clone());
    }
    assert!(one.episodes.len() > 5, "{} episodes", one.episodes.len());
    assert_eq!(layouts.len(), one.episodes.len(), "one maze per episode");
    // A size the sampler refuses is an error naming the layout, before anything is generated.
    let bad = MazeDataConfig {
        layout: "random3".into(),
        ..config.clone()
    };
    let e = MazeSource::new(bad).err().unwrap().to_string();
    assert!(e.contains("random3-s0") && e.contains("6..=200"), "{e}");
}

#[test]
fn killed_generation_resumes_to_the_uninterrupted_result() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let whole = small_maze(a.path(), 10_000, 9, 2);
    let _ = small_maze(b.path(), 10_000, 9, 2);
    // What a kill after the first shard leaves behind: one shard, an incomplete manifest and a
    // half-written temporary file.
    let mut m = Manifest::load(b.path()).unwrap();
    assert!(m.shards.len() >= 2);
    for s in &m.shards[1..] {
        std::fs::remove_file(b.path().join(&s.file)).unwrap();
    }
    m.shards.truncate(1);
    m.complete = false;
    m.save(b.path()).unwrap();
    std::fs::write(b.path().join("shard-00001.mcap.tmp"), b"partial").unwrap();
    assert!(matches!(
        Dataset::load(b.path()),
        Err(DataError::Incomplete { .. })
    ));
    let resumed = small_maze(b.path(), 10_000, 9, 1);
    assert_eq!(resumed.episodes, whole.episodes);
    assert_eq!(resumed.manifest, whole.manifest);
    // A different config in the same folder is refused rather than mixed in.
    let source = MazeSource::new(MazeDataConfig {
        seed: 10,
        transitions: 10_000,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let err = generate(b.path(), &source, target(10_000)).unwrap_err();
    assert!(err.to_string().contains("different config"), "{err}");
}

#[test]
fn a_dataset_recorded_under_other_physics_is_refused_and_one_without_a_digest_is_taken() {
    let dir = tempfile::tempdir().unwrap();
    let first = small_maze(dir.path(), 3_000, 9, 1);
    // the manifest records the maze model's digest
    let digest = first.manifest.physics.clone().expect("a digest");
    assert_eq!(digest.len(), 16, "{digest}");
    let source = MazeSource::new(MazeDataConfig {
        seed: 9,
        transitions: 3_000,
        ..MazeDataConfig::default()
    })
    .unwrap();
    // the same physics again: reused as it is
    generate(dir.path(), &source, target(3_000)).unwrap();
    // a manifest from other physics is refused, naming the folder and both digests
    let mut m = Manifest::load(dir.path()).unwrap();
    m.physics = Some("0123456789abcdef".into());
    m.save(dir.path()).unwrap();
    let err = generate(dir.path(), &source, target(3_000))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&dir.path().display().to_string())
            && err.contains("0123456789abcdef")
            && err.contains(&digest),
        "{err}"
    );
    // a manifest written before digests were recorded is taken as it is
    m.physics = None;
    m.save(dir.path()).unwrap();
    generate(dir.path(), &source, target(3_000)).unwrap();
}

#[test]
fn windows_and_episode_split() {
    let dir = tempfile::tempdir().unwrap();
    let d = small_maze(dir.path(), 6_000, 2, 2);
    let (train, val) = d.split(0.2, 0);
    assert_eq!(train.len() + val.len(), d.episodes.len());
    assert!(!val.is_empty());
    for v in &val {
        assert!(
            train.iter().all(|t| t.meta.index != v.meta.index),
            "split is by episode"
        );
    }
    let windows = Windows::new(train.clone(), 10);
    let expected: usize = train.iter().map(|e| e.len() - 9).sum();
    assert_eq!(windows.len(), expected);
    let (obs, actions) = windows.window(0);
    assert_eq!((obs.len(), actions.len()), (10, 10));
    assert_eq!(obs[1], train[0].obs_at(1));
    let batch = windows.sample(32, &mut simpl::rng::stream(0, "test", 0));
    assert_eq!(batch.obs.len(), 32 * 10 * 4);
    assert_eq!(batch.actions.len(), 32 * 10 * 2);
}

/// A generator that rejects every episode (the settings of issue 25's hang).
struct DropsEverything;

impl simpl::data::EpisodeSource for DropsEverything {
    type Config = ();
    type Error = std::convert::Infallible;
    fn env_name(&self) -> &str {
        "maze"
    }
    fn generator_name(&self) -> &str {
        "drops-everything"
    }
    fn config(&self) -> &() {
        &()
    }
    fn layout(&self) -> StepLayout {
        synthetic(0, 1).layout
    }
    fn episode(&self, _: u64) -> Result<Option<Episode>, Self::Error> {
        Ok(None)
    }
}

#[test]
fn a_generator_that_drops_every_episode_stops_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let t = Target {
        max_indices: u64::MAX,
        ..target(1000)
    };
    let e = generate(dir.path(), &DropsEverything, t).unwrap_err();
    assert!(
        matches!(
            e,
            simpl::data::GenerateError::AllDropped { dropped: 1000, .. }
        ),
        "{e}"
    );
    // The maze config that did this is refused before any episode runs.
    let all_dropped = MazeDataConfig {
        max_steps: 20,
        drop_at_most: 20,
        ..MazeDataConfig::default()
    };
    let e = MazeSource::new(all_dropped).err().unwrap().to_string();
    assert!(e.contains("drop_at_most") && e.contains("max_steps"), "{e}");
}

#[test]
fn a_failed_export_leaves_the_previous_npz_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let d = small_maze(&dir.path().join("d"), 2000, 1, 1);
    let npz = dir.path().join("d.npz");
    simpl::data::export_npz(&d, &npz).unwrap();
    let before = std::fs::read(&npz).unwrap();
    assert!(before.starts_with(b"PK"), "a zip archive");
    // The temporary file cannot be created: the export fails and the good file survives.
    std::fs::create_dir(dir.path().join("d.npz.tmp")).unwrap();
    assert!(simpl::data::export_npz(&d, &npz).is_err());
    assert_eq!(std::fs::read(&npz).unwrap(), before);
}

#[test]
fn a_manifest_that_contradicts_itself_is_refused_naming_the_shard() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d");
    let _ = small_maze(&data, 3000, 2, 1);
    let original = std::fs::read_to_string(data.join("manifest.json")).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut m: serde_json::Value = serde_json::from_str(&original).unwrap();
        f(&mut m);
        std::fs::write(data.join("manifest.json"), m.to_string()).unwrap();
        Dataset::load(&data).err().map(|e| e.to_string())
    };
    assert!(edit(&|_| {}).is_none(), "the untouched manifest loads");
    let twice = edit(&|m| {
        let first = m["shards"][0].clone();
        m["shards"].as_array_mut().unwrap().push(first);
    })
    .unwrap();
    assert!(twice.contains("listed twice"), "{twice}");
    let outside = edit(&|m| m["shards"][0]["file"] = "../elsewhere.mcap".into()).unwrap();
    assert!(outside.contains("not a file name inside"), "{outside}");
    let counts = edit(&|m| m["shards"][0]["episodes"] = 1_000_000.into()).unwrap();
    assert!(counts.contains("claims"), "{counts}");
    // A shard holding more episodes than the manifest says: damage, and no underflow.
    let under = edit(&|m| {
        let n = m["shards"][0]["episodes"].as_u64().unwrap();
        m["shards"][0]["episodes"] = (n - 1).into();
    })
    .unwrap();
    assert!(
        under.contains(" 0 lost") && !under.contains("18446744073709551615"),
        "{under}"
    );
    // The generator's config in the manifest must be the one the shards record.
    let config = edit(&|m| m["config"]["seed"] = 99.into()).unwrap();
    assert!(
        config.contains("shard-00000.mcap was written with config"),
        "{config}"
    );
    // Absurd counts are damage (or refused), never an allocation of their size.
    for huge in [1_000_000_000_000_000u64, 1 << 62] {
        let e = edit(&|m| {
            m["shards"][0]["episodes"] = huge.into();
            m["shards"][0]["transitions"] = huge.into();
            m["shards"][0]["end_index"] = huge.saturating_mul(10).into();
        });
        assert!(e.is_some(), "{huge} episodes accepted");
    }
}

#[test]
fn a_step_schema_whose_sizes_overflow_is_refused_not_allocated() {
    use simpl::data::{STEP_MESSAGE_ENCODING, STEP_SCHEMA, STEP_TOPIC};
    // obs_dim = 2^61 + 4 makes an unchecked step size wrap to 102 bytes, so a 102-byte message
    // would pass the length check and be decoded into 2^61 floats.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("crafted.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new().create(file).unwrap();
    let schema = format!(
        r#"{{"fields":[],"layout":{{"obs_dim":{},"action_dim":2,"nq":2,"nv":2}}}}"#,
        (1u64 << 61) + 4
    );
    let sid = w
        .add_schema(STEP_SCHEMA, "simpl-step-layout+json", schema.as_bytes())
        .unwrap();
    let ch = w
        .add_channel(sid, STEP_TOPIC, STEP_MESSAGE_ENCODING, &BTreeMap::new())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: ch,
        sequence: 0,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(&header, &[0u8; 102]).unwrap();
    w.finish().unwrap();
    drop(w);
    let e = read_episodes(&path).unwrap_err();
    assert!(
        matches!(e, StoreError::Schema { .. }) && e.to_string().contains("65536 values"),
        "{e}"
    );
}

#[test]
fn an_output_folder_that_cannot_be_made_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let source = MazeSource::new(MazeDataConfig {
        transitions: 100,
        ..MazeDataConfig::default()
    })
    .unwrap();
    let e = generate(&file.join("data"), &source, target(100))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot write") && e.contains("a-file"), "{e}");
}
