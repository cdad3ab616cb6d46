//! The safe MuJoCo layer: loading errors, engine errors, warnings, threads.

use std::sync::Arc;

use simpl::mujoco::{Data, Model, MujocoError, ObjKind, Warning};

const PENDULUM: &str = r#"
<mujoco model="pendulum">
  <option timestep="0.002"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>
      <site name="tip" pos="0.5 0 0"/>
    </body>
  </worldbody>
  <actuator><motor name="torque" joint="hinge" ctrllimited="true" ctrlrange="-1 1"/></actuator>
  <keyframe><key name="up" qpos="1.2"/></keyframe>
</mujoco>
"#;

#[test]
fn malformed_xml_reports_mujoco_message_with_line_and_source() {
    let bad = "<mujoco>\n  <worldbody>\n    <body><geom type=\"sphere\" size=\"x\"/></body>\n  </worldbody>\n</mujoco>";
    let err = Model::from_xml_str_with_assets("broken.xml", bad, &[]).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, MujocoError::Compile { .. }), "{text}");
    assert!(text.contains("broken.xml"), "{text}");
    assert!(text.to_lowercase().contains("line"), "{text}");

    let unclosed = Model::from_xml_str("<mujoco><worldbody></mujoco>").unwrap_err();
    assert!(
        matches!(unclosed, MujocoError::Compile { .. }),
        "{unclosed}"
    );
}

#[test]
fn missing_file_is_named() {
    let err = Model::from_xml_path("/no/such/dir/model.xml").unwrap_err();
    assert!(matches!(err, MujocoError::FileNotFound { .. }));
    assert!(err.to_string().contains("/no/such/dir/model.xml"));
}

#[test]
fn file_and_string_loading_agree() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pendulum.xml");
    std::fs::write(&path, PENDULUM).unwrap();
    let from_file = Model::from_xml_path(&path).unwrap();
    let from_str = Model::from_xml_str(PENDULUM).unwrap();
    assert_eq!(from_file.nq(), 1);
    assert_eq!(from_file.body_mass(), from_str.body_mass());
    assert!(from_file.source().ends_with("pendulum.xml"));
}

#[test]
fn names_resolve_once_and_unknown_names_are_errors() {
    let model = Model::from_xml_str(PENDULUM).unwrap();
    assert_eq!(model.id(ObjKind::Joint, "hinge").unwrap(), 0);
    assert_eq!(model.id(ObjKind::Site, "tip").unwrap(), 0);
    assert_eq!(model.name(ObjKind::Body, 1).as_deref(), Some("arm"));
    let err = model.id(ObjKind::Body, "leg").unwrap_err();
    assert!(
        err.to_string().contains("leg") && err.to_string().contains("body"),
        "{err}"
    );
}

#[test]
fn keyframe_reset_and_range_check() {
    let mut data = Data::new(Arc::new(Model::from_xml_str(PENDULUM).unwrap())).unwrap();
    data.reset_keyframe(0).unwrap();
    assert_eq!(data.qpos(), &[1.2]);
    assert!(matches!(
        data.reset_keyframe(3),
        Err(MujocoError::Keyframe { .. })
    ));
    data.forward().unwrap();
    let tip = data.site_xpos()[0];
    assert!((tip[0] - 0.5 * 1.2f64.cos()).abs() < 1e-9, "{tip:?}");
}

#[test]
fn engine_error_becomes_a_value_not_an_exit() {
    // A box dropped onto the floor: compiling (no contacts at qpos0) fits in a stack of 150
    // numbers, a step with four contacts does not. MuJoCo raises mju_error, which without
    // our hook would print and exit the process.
    let xml = r#"<mujoco><size nstack="150"/><worldbody><geom type="plane" size="5 5 .1"/>
        <body pos="0 0 3"><freejoint/><geom type="box" size=".1 .1 .1"/></body></worldbody>
        <keyframe><key qpos="0 0 -2.95 1 0 0 0"/></keyframe></mujoco>"#;
    let mut data = Data::new(Arc::new(Model::from_xml_str(xml).unwrap())).unwrap();
    data.reset_keyframe(0).unwrap();
    let err = data.step().unwrap_err();
    assert!(matches!(err, MujocoError::Engine(_)), "{err}");
    assert!(err.to_string().to_lowercase().contains("stack"), "{err}");
    // The state is unusable until reset.
    assert!(matches!(data.step(), Err(MujocoError::Poisoned)));
    data.reset();
    data.step().unwrap();
}

#[test]
fn bad_state_surfaces_as_a_warning_error() {
    let mut data = Data::new(Arc::new(Model::from_xml_str(PENDULUM).unwrap())).unwrap();
    data.qvel_mut()[0] = f64::NAN;
    match data.step() {
        Err(MujocoError::Warning { warning, .. }) => {
            assert_eq!(warning, Warning::BadQvel);
            assert!(warning.is_instability());
        }
        other => panic!("expected a bad-qvel warning, got {other:?}"),
    }
    // MuJoCo reset the state; the next step is clean again.
    data.step().unwrap();
    assert!(data.qvel()[0].is_finite());
}

fn swing(data: &mut Data, steps: usize) -> Vec<f64> {
    data.reset_keyframe(0).unwrap();
    let mut trace = Vec::with_capacity(steps);
    for i in 0..steps {
        data.ctrl_mut()[0] = ((i as f64) * 0.01).sin();
        data.step().unwrap();
        trace.push(data.qpos()[0]);
    }
    trace
}

#[test]
fn one_model_two_threads_match_sequential() {
    let model = Arc::new(Model::from_xml_str(PENDULUM).unwrap());
    let sequential = {
        let mut a = Data::new(model.clone()).unwrap();
        let mut b = Data::new(model.clone()).unwrap();
        (swing(&mut a, 3000), swing(&mut b, 3000))
    };
    let threaded = std::thread::scope(|s| {
        let ha = s.spawn(|| swing(&mut Data::new(model.clone()).unwrap(), 3000));
        let hb = s.spawn(|| swing(&mut Data::new(model.clone()).unwrap(), 3000));
        (ha.join().unwrap(), hb.join().unwrap())
    });
    assert_eq!(sequential, threaded);
    assert_ne!(sequential.0[0], sequential.0[2999], "the pendulum moved");
}

#[test]
fn cloned_data_continues_identically() {
    let model = Arc::new(Model::from_xml_str(PENDULUM).unwrap());
    let mut a = Data::new(model).unwrap();
    swing(&mut a, 100);
    let mut b = a.clone();
    for _ in 0..100 {
        a.step().unwrap();
        b.step().unwrap();
    }
    assert_eq!(a.qpos(), b.qpos());
    assert_eq!(a.time(), b.time());
}

#[test]
fn empty_models_and_directories_are_errors_and_the_process_lives_on() {
    for xml in ["", "  \n\t"] {
        let e = Model::from_xml_str(xml).err().unwrap();
        assert!(matches!(e, MujocoError::EmptyInput { .. }), "{e}");
    }
    let good = r#"<mujoco><worldbody><geom size="1"/></worldbody></mujoco>"#;
    let e = Model::from_xml_str_with_assets("m.xml", good, &[("part.xml", b"")])
        .err()
        .unwrap();
    assert!(e.to_string().contains("part.xml"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let e = Model::from_xml_path(dir.path()).err().unwrap();
    assert!(e.to_string().contains("is a directory"), "{e}");
    let empty = dir.path().join("empty.xml");
    std::fs::write(&empty, "").unwrap();
    let e = Model::from_xml_path(&empty).err().unwrap();
    assert!(matches!(e, MujocoError::EmptyInput { .. }), "{e}");
    // MuJoCo still works afterwards, and left no log file behind.
    assert!(Model::from_xml_str(good).is_ok());
    assert!(!std::path::Path::new("MUJOCO_LOG.TXT").exists());
}

#[test]
fn a_model_without_a_usable_timestep_is_refused() {
    for dt in ["0", "-0.01", "nan", "inf", "-inf"] {
        let xml = format!(
            r#"<mujoco><option timestep="{dt}"/><worldbody><geom size="1"/></worldbody></mujoco>"#
        );
        match Model::from_xml_str(&xml) {
            Err(MujocoError::Compile { message, .. }) => {
                assert!(message.contains("timestep"), "{dt}: {message}")
            }
            Err(other) => assert!(other.to_string().contains("timestep"), "{dt}: {other}"),
            Ok(_) => panic!("timestep {dt} was accepted"),
        }
    }
}

#[test]
fn an_xml_parse_error_says_where_and_what() {
    let e = Model::from_xml_str("<mujoco>\n  <worldbody>\n    <geom size=\"1\">\n</mujoco>")
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("XML_ERROR_MISMATCHED_ELEMENT") && e.contains("Line number=3"),
        "{e}"
    );
    assert!(!e.contains('\n'), "one line: {e}");
}
