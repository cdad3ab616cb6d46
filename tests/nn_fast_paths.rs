//! The faster formulations of network pieces give bit for bit what the plain ones give:
//! values and gradients (docs/performance.md, "Phase 1"); the command line runs with the tuned
//! allocator.

use simpl::nn::LstmEncoder;
use simpl::nn::mlp::leaky_relu_02;
use tch::nn;
use tch::{Device, Kind, Tensor};

/// Every element equal, compared as bits (so −0 ≠ +0 and no tolerance).
fn bits_equal(a: &Tensor, b: &Tensor) -> bool {
    let (a, b): (Vec<f32>, Vec<f32>) = (
        Vec::try_from(a.flatten(0, -1)).unwrap(),
        Vec::try_from(b.flatten(0, -1)).unwrap(),
    );
    a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn leaky_relu_under_autograd_matches_the_maximum_form_in_values_and_gradients() {
    tch::manual_seed(3);
    let x0 = Tensor::randn([257, 33], (Kind::Float, Device::Cpu)) * 3.0;
    let upstream = Tensor::randn([257, 33], (Kind::Float, Device::Cpu));
    let run = |f: &dyn Fn(&Tensor) -> Tensor| {
        let x = x0.copy().set_requires_grad(true);
        let y = f(&x);
        (&y * &upstream).sum(Kind::Float).backward();
        (y.detach(), x.grad())
    };
    let (y_fast, g_fast) = run(&|x| leaky_relu_02(x));
    let (y_plain, g_plain) = run(&|x| x.maximum(&(x * 0.2)));
    assert!(bits_equal(&y_fast, &y_plain), "values differ");
    assert!(bits_equal(&g_fast, &g_plain), "gradients differ");
    // Negative inputs really are scaled by 0.2 and positive ones kept.
    let probe = leaky_relu_02(&Tensor::from_slice(&[-5.0f32, 2.0]).set_requires_grad(true));
    assert_eq!(Vec::<f32>::try_from(probe.detach()).unwrap(), [-1.0, 2.0]);
    // Without autograd the plain form runs, with the same values.
    let y_nograd = tch::no_grad(|| leaky_relu_02(&x0));
    assert!(bits_equal(&y_nograd, &y_plain));
}

#[test]
fn lstm_last_step_output_is_the_last_row_of_every_step_output_with_the_same_gradients() {
    tch::manual_seed(5);
    let vs = nn::VarStore::new(Device::Cpu);
    let lstm = LstmEncoder::new(&vs.root(), 7, 16, 12, 9);
    let x = Tensor::randn([11, 6, 7], (Kind::Float, Device::Cpu));
    let grads = |out: Tensor| {
        (out.square().sum(Kind::Float)).backward();
        vs.variables()
            .into_iter()
            .map(|(name, v)| {
                let mut grad = v.grad();
                let kept = grad.copy();
                let _ = grad.zero_();
                (name, kept)
            })
            .collect::<Vec<(String, Tensor)>>()
    };
    let last = lstm.last(&x);
    let from_all = lstm.forward(&x).select(1, 5);
    assert!(bits_equal(&last, &from_all));
    let mut g_last = grads(last);
    let mut g_all = grads(lstm.forward(&x).select(1, 5));
    g_last.sort_by(|a, b| a.0.cmp(&b.0));
    g_all.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(g_last.len(), g_all.len());
    for ((name, a), (_, b)) in g_last.iter().zip(&g_all) {
        assert!(bits_equal(a, b), "gradient of {name} differs");
    }
    assert_eq!(lstm.forward(&x).size(), [11, 6, 9]);
}

fn simpl_info(env: &[(&str, &str)]) -> String {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_simpl"));
    command
        .arg("info")
        .env_remove("GLIBC_TUNABLES")
        .env_remove("SIMPL_MALLOC")
        .env_remove("SIMPL_NUMERICS");
    for (k, _) in simpl::numerics::PINS {
        command.env_remove(k);
    }
    for (k, v) in env {
        command.env(k, v);
    }
    let out = command.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn the_command_line_runs_with_the_tuned_allocator_unless_told_not_to() {
    let tuned = simpl_info(&[]);
    assert!(
        tuned.contains(&format!("malloc: tuned ({})", simpl::malloc::TUNABLES)),
        "{tuned}"
    );
    let system = simpl_info(&[("SIMPL_MALLOC", "system")]);
    assert!(
        system.contains("malloc: glibc's defaults (SIMPL_MALLOC=system)"),
        "{system}"
    );
    let user = simpl_info(&[("GLIBC_TUNABLES", "glibc.malloc.arena_max=2")]);
    assert!(
        user.contains("malloc: the user's GLIBC_TUNABLES (glibc.malloc.arena_max=2)"),
        "{user}"
    );
}
