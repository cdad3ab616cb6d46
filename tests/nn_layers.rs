//! Network layers against closed forms and finite differences; checkpoints.

use std::collections::BTreeMap;

use simpl::nn::checkpoint::{CheckpointError, load_var_store, save_var_store};
use simpl::nn::{Adam, DiagGaussian, LstmEncoder, ReluMlp, SpirlMlp, TanhGaussian};
use tch::nn::{self, Module, ModuleT};
use tch::{Device, Kind, Tensor};

fn t(values: &[f64]) -> Tensor {
    Tensor::from_slice(values).to_kind(Kind::Double)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn gaussian_closed_forms() {
    // KL(N(0, 1) ‖ N(1, 2²)) = ln 2 + (1 + 1) / 8 − 1/2.
    let p = DiagGaussian::new(t(&[0.0]), &t(&[1.0]));
    let q = DiagGaussian::new(t(&[1.0]), &t(&[2.0]));
    assert!(close(
        p.kl(&q).double_value(&[]),
        2f64.ln() + 0.25 - 0.5,
        1e-12
    ));
    assert!(close(p.kl(&p).double_value(&[]), 0.0, 1e-12));
    // log N(x; μ, σ²) in two dimensions.
    let g = DiagGaussian::new(t(&[0.5, -1.0]), &t(&[0.3, 2.0]));
    let x = t(&[0.2, 1.0]);
    let lp = |x: f64, m: f64, s: f64| {
        -0.5 * ((x - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
    };
    assert!(close(
        g.log_prob(&x).double_value(&[]),
        lp(0.2, 0.5, 0.3) + lp(1.0, -1.0, 2.0),
        1e-12
    ));
    // Entropy ½ ln(2πe σ²) per dimension.
    let h = |s: f64| 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E * s * s).ln();
    assert!(close(g.entropy().double_value(&[]), h(0.3) + h(2.0), 1e-12));
    // log σ from network parameters is clamped to [−10, 2].
    let from = DiagGaussian::from_params(&t(&[0.0, 0.0, 50.0, -50.0]));
    assert_eq!(
        Vec::<f64>::try_from(from.log_std).unwrap(),
        vec![2.0, -10.0]
    );
    // Standard-normal KL is the closed form ½(σ² + μ² − 1) − ln σ.
    let std_kl = g.kl(&DiagGaussian::standard(&g.mean)).double_value(&[]);
    let e = |m: f64, s: f64| 0.5 * (s * s + m * m - 1.0) - s.ln();
    assert!(close(std_kl, e(0.5, 0.3) + e(-1.0, 2.0), 1e-12));
}

#[test]
fn tanh_gaussian_log_prob_has_the_jacobian_correction() {
    let base = DiagGaussian::new(t(&[0.1, -0.4]), &t(&[0.5, 1.5]));
    let u = t(&[0.3, -2.0]);
    let expected = base.log_prob(&u).double_value(&[])
        - [0.3f64, -2.0]
            .iter()
            .map(|v| (1.0 - v.tanh().powi(2)).ln())
            .sum::<f64>();
    let squashed = TanhGaussian { base };
    assert!(close(
        squashed.log_prob(&u).double_value(&[]),
        expected,
        1e-10
    ));
    // Stable far in the tails, where 1 − tanh² underflows.
    let far = squashed.log_prob(&t(&[30.0, -30.0])).double_value(&[]);
    assert!(far.is_finite());
    let (u, a) = squashed.rsample();
    assert!(
        Vec::<f64>::try_from(a.abs())
            .unwrap()
            .iter()
            .all(|&v| v < 1.0)
    );
    assert_eq!(u.size(), vec![2]);
}

/// Compares autograd gradients of f = Σ w ⊙ module(x) with central differences, for the
/// input and for every parameter entry sampled.
fn gradient_check(vs: &nn::VarStore, x: &Tensor, f: &dyn Fn(&Tensor) -> Tensor) {
    let x = x.set_requires_grad(true);
    let y = f(&x);
    let w = Tensor::linspace(-1.0, 1.0, y.numel() as i64, (Kind::Double, Device::Cpu))
        .reshape(y.size());
    let loss = (&y * &w).sum(Kind::Double);
    let mut targets: Vec<(String, Tensor)> = vs
        .trainable_variables()
        .into_iter()
        .enumerate()
        .map(|(i, t)| (format!("param{i}"), t))
        .collect();
    targets.push(("input".into(), x.shallow_clone()));
    for (_, t) in &mut targets {
        t.zero_grad();
    }
    loss.backward();
    let eps = 1e-6;
    for (name, target) in &targets {
        let grad = target.grad();
        let n = target.numel() as i64;
        for k in [0, n / 3, n - 1] {
            let flat = target.view(-1);
            let analytic = grad.view(-1).double_value(&[k]);
            let orig = flat.double_value(&[k]);
            let eval = |v: f64| {
                tch::no_grad(|| {
                    let _ = flat.get(k).fill_(v);
                    (f(&x) * &w).sum(Kind::Double).double_value(&[])
                })
            };
            let numeric = (eval(orig + eps) - eval(orig - eps)) / (2.0 * eps);
            tch::no_grad(|| {
                let _ = flat.get(k).fill_(orig);
            });
            assert!(
                (analytic - numeric).abs() <= 1e-5 * (1.0 + numeric.abs()),
                "{name}[{k}]: autograd {analytic} vs finite difference {numeric}"
            );
        }
    }
}

fn double_store() -> nn::VarStore {
    nn::VarStore::new(Device::Cpu)
}

#[test]
fn spirl_mlp_gradients_match_finite_differences() {
    tch::manual_seed(0);
    let mut vs = double_store();
    let mlp = SpirlMlp::new(&vs.root(), 5, 8, 3, 4);
    vs.double();
    let x = Tensor::randn([6, 5], (Kind::Double, Device::Cpu));
    gradient_check(&vs, &x, &|x| mlp.forward_t(x, true));
    // In eval mode BatchNorm uses running statistics: the output of a row does not depend on
    // the rest of the batch.
    let alone = mlp.forward_t(&x.narrow(0, 0, 1), false);
    let within = mlp.forward_t(&x, false).narrow(0, 0, 1);
    assert!(alone.allclose(&within, 1e-12, 1e-12, false));
}

#[test]
fn relu_mlp_and_lstm_gradients_match_finite_differences() {
    tch::manual_seed(1);
    let (mut vs_mlp, mut vs_lstm) = (double_store(), double_store());
    let mlp = ReluMlp::new(&vs_mlp.root(), 3, &[7, 7], 2);
    let lstm = LstmEncoder::new(&vs_lstm.root(), 3, 6, 5, 4);
    vs_mlp.double();
    vs_lstm.double();
    let x = Tensor::randn([4, 3], (Kind::Double, Device::Cpu));
    gradient_check(&vs_mlp, &x, &|x| mlp.forward(x));
    let seq = Tensor::randn([2, 5, 3], (Kind::Double, Device::Cpu));
    gradient_check(&vs_lstm, &seq, &|x| lstm.forward(x));
    assert_eq!(lstm.forward(&seq).size(), vec![2, 5, 4]);
    assert_eq!(lstm.last(&seq).size(), vec![2, 4]);
}

#[test]
fn lstm_forget_bias_is_one_in_both_biases() {
    let vs = nn::VarStore::new(Device::Cpu);
    let lstm = LstmEncoder::new(&vs.root(), 3, 8, 16, 4);
    let (bi, bh) = lstm.forget_bias();
    for b in [bi, bh] {
        assert_eq!(Vec::<f64>::try_from(b).unwrap(), vec![1.0; 16]);
    }
}

#[test]
fn save_load_round_trip_and_mismatch_errors() {
    tch::manual_seed(2);
    let vs = nn::VarStore::new(Device::Cpu);
    let mlp = SpirlMlp::new(&vs.root(), 4, 16, 3, 2);
    let x = Tensor::randn([8, 4], (Kind::Float, Device::Cpu));
    let _ = mlp.forward_t(&x, true); // updates BatchNorm running statistics
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mlp.safetensors");
    save_var_store(
        &vs,
        &path,
        &BTreeMap::from([("kind".into(), "spirl-mlp".into())]),
    )
    .unwrap();

    tch::manual_seed(99);
    let other = nn::VarStore::new(Device::Cpu);
    let copy = SpirlMlp::new(&other.root(), 4, 16, 3, 2);
    assert!(
        !copy
            .forward_t(&x, false)
            .allclose(&mlp.forward_t(&x, false), 1e-6, 1e-6, false)
    );
    let meta = load_var_store(&other, &path).unwrap();
    assert_eq!(meta["kind"], "spirl-mlp");
    assert!(copy.forward_t(&x, false).equal(&mlp.forward_t(&x, false)));

    let wrong = nn::VarStore::new(Device::Cpu);
    let _ = SpirlMlp::new(&wrong.root(), 4, 32, 3, 2);
    match load_var_store(&wrong, &path) {
        Err(CheckpointError::Shape {
            tensor,
            file,
            network,
            ..
        }) => {
            assert!(file != network);
            assert!(!tensor.is_empty());
        }
        other => panic!("expected a shape error, got {other:?}"),
    }
    let deeper = nn::VarStore::new(Device::Cpu);
    let _ = SpirlMlp::new(&deeper.root(), 4, 16, 4, 2);
    let err = load_var_store(&deeper, &path).unwrap_err();
    assert!(matches!(err, CheckpointError::Missing { .. }), "{err}");
    assert!(err.to_string().contains("block3"), "{err}");
    std::fs::write(dir.path().join("bad.safetensors"), b"garbage").unwrap();
    assert!(matches!(
        load_var_store(&vs, &dir.path().join("bad.safetensors")),
        Err(CheckpointError::Format { .. })
    ));
}

#[test]
fn radam_minimises_a_quadratic_and_its_state_round_trips() {
    let vs = nn::VarStore::new(Device::Cpu);
    let w = vs.root().var("w", &[3], nn::Init::Const(2.0));
    let target = Tensor::from_slice(&[1.0f32, -1.0, 0.5]);
    let mut opt = Adam::radam(&vs, 0.05);
    for _ in 0..400 {
        opt.zero_grad();
        (&w - &target).square().sum(Kind::Float).backward();
        opt.step();
    }
    let err = (&w - &target).abs().max().double_value(&[]);
    assert!(err < 1e-2, "RAdam did not converge: {err}");
    let state: BTreeMap<String, Tensor> = opt.state().into_iter().collect();
    let mut fresh = Adam::radam(&vs, 0.05);
    fresh.load_state(&state).unwrap();
    assert_eq!(fresh.steps(), 400);
}

#[test]
fn set_transformer_is_permutation_invariant_and_takes_any_set_size() {
    tch::manual_seed(5);
    let vs = nn::VarStore::new(Device::Cpu);
    let enc = simpl::nn::SetTransformer::new(&vs.root(), 20, 5);
    let set = Tensor::randn([2, 37, 20], (Kind::Float, Device::Cpu));
    let q = enc.encode(&set);
    assert_eq!(q.mean.size(), vec![2, 5]);
    assert!(
        Vec::<f32>::try_from(q.std().flatten(0, -1))
            .unwrap()
            .iter()
            .all(|&s| s > 0.001)
    );
    // Shuffling the elements of each set changes nothing.
    let perm = Tensor::randperm(37, (Kind::Int64, Device::Cpu));
    let shuffled = enc.encode(&set.index_select(1, &perm));
    assert!(q.mean.allclose(&shuffled.mean, 1e-5, 1e-5, false));
    assert!(q.log_std.allclose(&shuffled.log_std, 1e-5, 1e-5, false));
    // Sets of one, a handful and thousands of elements all encode; the sets are independent.
    for n in [1, 7, 2048] {
        let s = Tensor::randn([3, n, 20], (Kind::Float, Device::Cpu));
        let out = enc.encode(&s);
        assert_eq!(out.mean.size(), vec![3, 5]);
        let alone = enc.encode(&s.narrow(0, 1, 1));
        assert!(
            alone
                .mean
                .allclose(&out.mean.narrow(0, 1, 1), 1e-5, 1e-5, false)
        );
    }
    // Different contexts give different posteriors.
    let other = enc.encode(&(set.shallow_clone() * 3.0 + 1.0));
    assert!(!other.mean.allclose(&q.mean, 1e-3, 1e-3, false));
}

#[test]
fn set_transformer_gradients_match_finite_differences() {
    tch::manual_seed(6);
    let mut vs = double_store();
    let enc = simpl::nn::SetTransformer::with_sizes(&vs.root(), 3, 2, 8, 2, 4);
    vs.double();
    let set = Tensor::randn([2, 5, 3], (Kind::Double, Device::Cpu));
    gradient_check(&vs, &set, &|x| {
        let q = enc.encode(x);
        Tensor::cat(&[&q.mean, &q.log_std], -1)
    });
}

/// Every variable of a var store, checked against the initialisation its layer type must have
/// (PyTorch's `nn.Linear` / `nn.LSTMCell` bound, SPiRL's Xavier normal, BatchNorm's 1 and 0).
fn check_init(vs: &nn::VarStore, rule: &dyn Fn(&str) -> Init) {
    let vars = vs.variables();
    assert!(!vars.is_empty());
    for (name, t) in vars {
        let t = t.to_kind(Kind::Double);
        let max = t.abs().max().double_value(&[]);
        match rule(&name) {
            Init::TorchUniform(fan_in) => {
                let bound = 1.0 / (fan_in as f64).sqrt();
                assert!(
                    max <= bound + 1e-7,
                    "{name}: max |w| {max} above PyTorch's {bound}"
                );
                if t.numel() >= 256 {
                    assert!(
                        max > 0.9 * bound,
                        "{name}: max |w| {max}, PyTorch's bound {bound}"
                    );
                }
            }
            Init::XavierNormal(fan_in, fan_out) => {
                let want = (2.0 / (fan_in + fan_out) as f64).sqrt();
                let std = t.std(true).double_value(&[]);
                assert!(
                    (std / want - 1.0).abs() < 0.1,
                    "{name}: std {std}, Xavier {want}"
                );
            }
            Init::Const(c) => assert!(
                (t - c).abs().max().double_value(&[]) == 0.0,
                "{name}: not the constant {c}"
            ),
            Init::Skip => {}
        }
    }
}

enum Init {
    TorchUniform(i64),
    XavierNormal(i64, i64),
    Const(f64),
    Skip,
}

/// A weight's fan-in is its second dimension; a bias's is the matching weight's.
fn fan_in_of(vs: &nn::VarStore, name: &str) -> i64 {
    let w = name.replace(".bias", ".weight");
    vs.variables()[&w].size()[1]
}

#[test]
fn every_layer_starts_as_the_reference_initialises_it() {
    tch::manual_seed(11);
    // SiMPL's MLP (policies, critics): PyTorch's nn.Linear everywhere.
    let vs = nn::VarStore::new(Device::Cpu);
    let _mlp = ReluMlp::new(&vs.root(), 4, &[256, 256, 256], 20);
    check_init(&vs, &|n| Init::TorchUniform(fan_in_of(&vs, n)));

    // The skill model: LSTM embedding/output/head and cell as PyTorch; decoder and prior as
    // SPiRL's Predictor (Xavier normal, zero bias, BatchNorm scale 1).
    let model = simpl::skill::SkillModel::new(Default::default(), 4, 2, Device::Cpu);
    let vs = &model.vs;
    check_init(vs, &|n| {
        if n.contains("running_mean") || n.ends_with(".bias") && n.contains("norm") {
            Init::Const(0.0)
        } else if n.contains("running_var") || n.contains("norm.weight") {
            Init::Const(1.0)
        } else if n.starts_with("encoder.cell") {
            if n.ends_with("b_ih") || n.ends_with("b_hh") {
                Init::Skip // the forget slice is 1 (lstm_forget_bias_is_one_in_both_biases)
            } else {
                Init::TorchUniform(128)
            }
        } else if n.starts_with("encoder.") {
            Init::TorchUniform(fan_in_of(vs, n))
        } else if n.ends_with(".bias") {
            Init::Const(0.0)
        } else if n.ends_with(".weight") {
            let s = vs.variables()[n].size();
            Init::XavierNormal(s[1], s[0])
        } else {
            Init::Skip
        }
    });
    // The cell biases outside the forget slice are PyTorch's too.
    let cell = vs.variables();
    for b in ["encoder.cell.b_ih", "encoder.cell.b_hh"] {
        let t = &cell[b];
        let bound = 1.0 / 128f64.sqrt();
        for gate in [0, 2, 3] {
            let m = t.narrow(0, gate * 128, 128).abs().max().double_value(&[]);
            assert!(m <= bound + 1e-7 && m > 0.8 * bound, "{b} gate {gate}: {m}");
        }
    }

    // The Set Transformer: PyTorch's nn.Linear, Xavier-uniform inducing points and seeds.
    let vs = nn::VarStore::new(Device::Cpu);
    let _enc = simpl::nn::SetTransformer::new(&vs.root(), 20, 5);
    check_init(&vs, &|n| {
        if n.ends_with(".weight") || n.ends_with(".bias") {
            Init::TorchUniform(fan_in_of(&vs, n))
        } else {
            Init::Skip
        }
    });
    // Inducing points [1, 32, 128] and the PMA seed [1, 1, 128]: PyTorch's xavier_uniform_
    // (fan_in = 32·128, fan_out = 128; and 128, 128).
    for (name, bound) in [
        ("isab1.inducing", (6.0f64 / 4224.0).sqrt()),
        ("isab2.inducing", (6.0f64 / 4224.0).sqrt()),
        ("pma_seed", (6.0f64 / 256.0).sqrt()),
    ] {
        let t = &vs.variables()[name];
        let m = t.abs().max().double_value(&[]);
        let floor = if t.numel() > 1000 { 0.95 } else { 0.7 };
        assert!(
            m <= bound + 1e-7 && m > floor * bound,
            "{name}: max {m}, bound {bound}"
        );
    }
}

#[test]
fn the_same_tensors_and_metadata_write_byte_identical_files() {
    use simpl::nn::checkpoint::{load_tensors, save_tensors};
    let dir = tempfile::tempdir().unwrap();
    let tensors: Vec<(String, Tensor)> = (0..12)
        .map(|i| (format!("t{i}"), Tensor::from_slice(&[i as f32, 1.0])))
        .collect();
    let meta: BTreeMap<String, String> = (0..12)
        .map(|i| (format!("key{i}"), format!("value {i}")))
        .collect();
    // Each save hashes its metadata anew (safetensors keeps it in a HashMap).
    let files: Vec<Vec<u8>> = (0..4)
        .map(|i| {
            let path = dir.path().join(format!("{i}.safetensors"));
            save_tensors(&path, &tensors, &meta).unwrap();
            std::fs::read(&path).unwrap()
        })
        .collect();
    assert!(files.windows(2).all(|w| w[0] == w[1]));
    let (back, back_meta) = load_tensors(&dir.path().join("0.safetensors")).unwrap();
    assert_eq!(back_meta, meta);
    assert!(back["t7"].equal(&tensors[7].1));
}

#[test]
fn a_flipped_byte_anywhere_in_a_saved_file_fails_its_load() {
    use simpl::nn::checkpoint::{CHECKSUM_KEY, load_tensors, save_tensors};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.safetensors");
    let tensors = vec![
        (
            "w".to_string(),
            Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]),
        ),
        ("b".to_string(), Tensor::from_slice(&[0.5f64])),
    ];
    let meta: BTreeMap<String, String> = [("seed".to_string(), "17".to_string())].into();
    save_tensors(&path, &tensors, &meta).unwrap();
    let good = std::fs::read(&path).unwrap();
    let (_, back) = load_tensors(&path).unwrap();
    assert_eq!(
        back, meta,
        "the checksum is not part of the returned metadata"
    );
    assert!(String::from_utf8_lossy(&good).contains(CHECKSUM_KEY));
    let header_len = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
    let mut caught = 0;
    // Every byte of the data section, and every digit of the metadata's seed value.
    let seed_at = good.windows(4).position(|w| w == b"\"17\"").unwrap() + 1;
    // ... and every byte of the checksum's own key.
    let key_at = good
        .windows(CHECKSUM_KEY.len())
        .position(|w| w == CHECKSUM_KEY.as_bytes())
        .unwrap();
    let positions: Vec<usize> = (8 + header_len..good.len())
        .chain([seed_at])
        .chain(key_at..key_at + CHECKSUM_KEY.len())
        .collect();
    for &i in &positions {
        let mut bad = good.clone();
        bad[i] ^= 0x04;
        std::fs::write(&path, &bad).unwrap();
        match load_tensors(&path) {
            Err(CheckpointError::Checksum { .. }) => caught += 1,
            other => panic!("byte {i} flipped: {other:?}"),
        }
    }
    assert_eq!(caught, positions.len());
    // Tensors without metadata still carry (and check) a checksum.
    save_tensors(&path, &tensors, &BTreeMap::new()).unwrap();
    assert!(load_tensors(&path).unwrap().1.is_empty());
}

#[test]
fn files_written_before_checksums_still_load() {
    use simpl::nn::checkpoint::load_tensors;
    // A safetensors file as the safetensors crate writes it, without our checksum.
    let data: Vec<u8> = [1.0f32, 2.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut json =
        br#"{"__metadata__":{"k":"v"},"t":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}}"#
            .to_vec();
    json.resize(json.len().next_multiple_of(8), b' ');
    let mut bytes = (json.len() as u64).to_le_bytes().to_vec();
    bytes.extend_from_slice(&json);
    bytes.extend_from_slice(&data);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.safetensors");
    std::fs::write(&path, bytes).unwrap();
    let (t, meta) = load_tensors(&path).unwrap();
    assert_eq!(meta["k"], "v");
    assert_eq!(Vec::<f32>::try_from(&t["t"]).unwrap(), vec![1.0, 2.0]);
}
