//! PEARL: the product of Gaussians, learning on a toy pair of tasks, resumption, settings.

use super::*;
use tch::Kind;

#[test]
fn the_product_of_gaussians_is_the_closed_form() {
    let mean = Tensor::from_slice(&[1.0f32, -2.0, 3.0, 0.5]).reshape([1, 2, 2]);
    let var = Tensor::from_slice(&[0.5f32, 2.0, 1.5, 0.25]).reshape([1, 2, 2]);
    let (m, v) = product_of_gaussians(&mean, &var);
    let (m, v) = (
        Vec::<f32>::try_from(m.flatten(0, -1)).unwrap(),
        Vec::<f32>::try_from(v.flatten(0, -1)).unwrap(),
    );
    // Per dimension: σ² = 1 / (1/σ₁² + 1/σ₂²), μ = σ² (μ₁/σ₁² + μ₂/σ₂²).
    let expect = |m1: f32, v1: f32, m2: f32, v2: f32| {
        let var = 1.0 / (1.0 / v1 + 1.0 / v2);
        (var * (m1 / v1 + m2 / v2), var)
    };
    for (d, (m1, v1, m2, v2)) in [(1.0, 0.5, 3.0, 1.5), (-2.0, 2.0, 0.5, 0.25)]
        .into_iter()
        .enumerate()
    {
        let (em, ev) = expect(m1, v1, m2, v2);
        assert!(
            (m[d] - em).abs() < 1e-6 && (v[d] - ev).abs() < 1e-6,
            "{d}: {m:?} {v:?}"
        );
    }
    // One factor is itself; the order of the factors does not matter.
    let (m1, v1) = product_of_gaussians(&mean.narrow(1, 0, 1), &var.narrow(1, 0, 1));
    assert!(m1.allclose(&mean.get(0).get(0).unsqueeze(0), 1e-6, 1e-6, false));
    assert!(v1.allclose(&var.get(0).get(0).unsqueeze(0), 1e-6, 1e-6, false));
    let (ms, vs) = product_of_gaussians(&mean.flip([1]), &var.flip([1]));
    let (m0, v0) = product_of_gaussians(&mean, &var);
    assert!(ms.allclose(&m0, 1e-6, 1e-6, false) && vs.allclose(&v0, 1e-6, 1e-6, false));
    // More evidence narrows the posterior.
    let many = product_of_gaussians(
        &var.ones_like().repeat([1, 8, 1]),
        &var.ones_like().repeat([1, 8, 1]),
    )
    .1;
    assert!(many.allclose(
        &(var.ones_like().narrow(1, 0, 1).squeeze_dim(1) / 16.0),
        1e-6,
        1e-6,
        false
    ));
    let _ = Kind::Float;
}

fn toy_rows(rng: &mut Rng, tasks: usize, n: i64) -> (Tensor, Vec<Batch>) {
    let rows: Vec<Batch> = (0..tasks)
        .map(|t| Batch {
            s: standard_normal(&[n, 2], rng, Device::Cpu),
            a: standard_normal(&[n, 1], rng, Device::Cpu).tanh(),
            r: Tensor::full([n, 1], 5.0 * t as f64, (Kind::Float, Device::Cpu)),
            done: Tensor::zeros([n, 1], (Kind::Float, Device::Cpu)),
            s2: standard_normal(&[n, 2], rng, Device::Cpu),
        })
        .collect();
    let contexts = Tensor::stack(
        &rows
            .iter()
            .map(|b| context_of(b, false))
            .collect::<Vec<_>>(),
        0,
    );
    (contexts, rows)
}

#[test]
fn updates_fit_the_critic_and_teach_the_encoder_to_tell_tasks_apart() {
    let mut rng = crate::rng::stream(0, "pearl-test", 0);
    let config = PearlConfig {
        hidden: vec![32, 32],
        encoder_hidden: vec![32, 32],
        batch: 32,
        context: 32,
        meta_batch: 2,
        gamma: 0.0,
        lr: 3e-3,
        ..PearlConfig::default()
    };
    let mut agent = crate::nn::seeding::seeded(1, || PearlAgent::new(2, 1, config, Device::Cpu));
    // Two tasks whose rewards are 0 and 5 everywhere (PEARL's reward scale), told apart only by
    // their contexts.
    let (contexts, rows) = toy_rows(&mut rng, 2, 32);
    let before = agent.encoder.vs.trainable_variables()[0].copy();
    let first = agent.update(&contexts, &rows, &mut rng);
    assert!(
        !agent.encoder.vs.trainable_variables()[0].equal(&before),
        "the TD error and the KL reach the encoder"
    );
    let mut last = first;
    for _ in 0..500 {
        last = agent.update(&contexts, &rows, &mut rng);
    }
    assert!(
        last.critic_loss < 0.2 * first.critic_loss,
        "{first:?} → {last:?}"
    );
    // With γ = 0 the critic answers each task's reward given its own z.
    let z = agent.posterior_mean(&contexts);
    let x = Tensor::cat(
        &[
            &Tensor::zeros([2, 2], (Kind::Float, Device::Cpu)),
            &z,
            &Tensor::zeros([2, 1], (Kind::Float, Device::Cpu)),
        ],
        -1,
    );
    let q = Vec::<f32>::try_from(tch::no_grad(|| agent.critic.min(&x)).flatten(0, -1)).unwrap();
    assert!(q[1] - q[0] > 3.0, "Q per task {q:?}");
}

#[test]
fn an_agent_restored_from_its_state_goes_on_exactly_as_the_original() {
    let config = PearlConfig {
        hidden: vec![16, 16],
        encoder_hidden: vec![16],
        batch: 16,
        context: 16,
        meta_batch: 2,
        ..PearlConfig::default()
    };
    let mut rng = crate::rng::stream(0, "pearl-test", 1);
    let (contexts, rows) = toy_rows(&mut rng, 2, 16);
    let build = |seed| {
        crate::nn::seeding::seeded(seed, || PearlAgent::new(2, 1, config.clone(), Device::Cpu))
    };
    let mut original = build(1);
    for _ in 0..5 {
        original.update(&contexts, &rows, &mut rng);
    }
    let (t, meta) = original.state();
    let t: BTreeMap<String, Tensor> = t.into_iter().map(|(k, v)| (k, v.copy())).collect();
    let mut restored = build(2);
    restored.load_state(&t, &meta).unwrap();
    let (mut r1, mut r2) = (rng.clone(), rng.clone());
    for _ in 0..3 {
        let a = original.update(&contexts, &rows, &mut r1);
        let b = restored.update(&contexts, &rows, &mut r2);
        assert_eq!(a, b);
    }
    let sorted = |a: &mut PearlAgent| a.state().0.into_iter().collect::<BTreeMap<_, _>>();
    let (ta, tb) = (sorted(&mut original), sorted(&mut restored));
    assert_eq!(ta.keys().collect::<Vec<_>>(), tb.keys().collect::<Vec<_>>());
    for (k, v) in &ta {
        assert!(v.equal(&tb[k]), "{k} differs after resuming");
    }
    let missing: BTreeMap<String, Tensor> = t
        .iter()
        .filter(|(k, _)| !k.starts_with("encoder/"))
        .map(|(k, v)| (k.clone(), v.copy()))
        .collect();
    let e = build(3)
        .load_state(&missing, &meta)
        .unwrap_err()
        .to_string();
    assert!(e.contains("encoder"), "{e}");
}

#[test]
fn settings_out_of_range_name_their_field() {
    assert!(PearlConfig::default().validate().is_ok());
    let zero = PearlConfig {
        context: 0,
        ..PearlConfig::default()
    };
    assert_eq!(zero.validate().unwrap_err().field, "context");
    let lr = PearlConfig {
        lr: -1.0,
        ..PearlConfig::default()
    };
    assert_eq!(lr.validate().unwrap_err().field, "lr");
}

#[test]
fn every_network_starts_as_rlkits_do() {
    let agent = crate::nn::seeding::seeded(0, || {
        PearlAgent::new(4, 2, PearlConfig::default(), Device::Cpu)
    });
    let check = |layers: Vec<(Tensor, Option<Tensor>)>, last_bound: f64, what: &str| {
        let last = layers.len() - 1;
        for (i, (w, b)) in layers.into_iter().enumerate() {
            let b = b.expect("every layer has a bias");
            let max_w = w.abs().max().double_value(&[]);
            if i < last {
                // rlkit's fanin_init reads size(0) of the [out, in] weight.
                let bound = 1.0 / (w.size()[0] as f64).sqrt();
                assert!(
                    max_w <= bound + 1e-7 && max_w > 0.8 * bound,
                    "{what} {i}: {max_w} vs {bound}"
                );
                assert!(
                    b.eq(0.1).all().int64_value(&[]) == 1,
                    "{what} {i}: bias not 0.1"
                );
            } else {
                let max_b = b.abs().max().double_value(&[]);
                assert!(
                    max_w <= last_bound && max_w > 0.5 * last_bound,
                    "{what} out: {max_w}"
                );
                assert!(max_b <= last_bound, "{what} out bias: {max_b}");
            }
        }
    };
    check(agent.policy.layer_tensors(), 1e-3, "policy");
    let [q1, q2] = agent.critic.layer_tensors();
    check(q1, 3e-3, "q1");
    check(q2, 3e-3, "q2");
    check(agent.encoder.layer_tensors(), 3e-3, "encoder");
    // The first hidden layer of the policy (300 wide): its bound is 1/√300, not PyTorch's
    // 1/√fan_in = 1/√9.
    let first = &agent.policy.layer_tensors()[0].0;
    assert_eq!(first.size(), [300, 4 + 5]);
}
