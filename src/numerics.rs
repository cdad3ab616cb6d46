//! The floating-point code paths every `simpl` process's networks run on.
//!
//! libtorch's CPU kernels choose their code by the machine: MKL's GEMM blocks by the caches'
//! sizes, ATen vectorises its element-wise ops and reductions at the widest ISA it finds, and
//! oneDNN (the LSTM) compiles for it. The same seed and binary then give different runs on
//! different machines: `reports/maze-quick`'s SPiRL task 0 seed 0 reached its goal at step 1084 in
//! episode 0 on the machine that made the report and failed on an AVX-512 AMD EPYC
//! (docs/reliability.md, "Numerics across machines"). Pinning all three to AVX2 (MKL's
//! conditional-numerical-reproducibility branch, which also fixes the cache sizes it blocks by)
//! takes the machine out of the choice, so that a run depends on its seed, thread counts and
//! binary on any x86-64 CPU with AVX2; that it does on a second CPU model is still to be
//! measured. GPU kernels are not covered. `SIMPL_NUMERICS=native` keeps each library's own
//! choice.
//!
//! The libraries read these variables once, when they load, so a process that lacks them
//! replaces itself by the same program with them set (`src/startup.rs`).

/// The variables and values of the pinned code paths.
pub const PINS: [(&str, &str); 3] = [
    ("MKL_CBWR", "AVX2"),
    ("ATEN_CPU_CAPABILITY", "avx2"),
    ("ONEDNN_MAX_CPU_ISA", "AVX2"),
];

/// The variable that turns the pinning off (`native`).
pub const OPT_OUT: &str = "SIMPL_NUMERICS";

/// The code paths of this process's networks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Numerics {
    /// Every variable of [`PINS`] holds its value.
    Pinned,
    /// `SIMPL_NUMERICS=native`, a CPU without AVX2, or a process not started through the
    /// re-execution, with no pin set: the libraries choose by the machine (named by its CPU).
    Native {
        /// The CPU's model name.
        cpu: String,
    },
    /// Some of [`PINS`]'s variables hold values of the user's own (they are kept; the others
    /// are pinned unless `SIMPL_NUMERICS=native`): what they leave to the libraries depends on
    /// the CPU, so the label names it.
    User {
        /// Every variable of [`PINS`] that is set, with its value.
        vars: Vec<(String, String)>,
        /// The CPU's model name.
        cpu: String,
    },
}

impl Numerics {
    /// One line for `config.toml`, checkpoints and `simpl info`: `avx2`, `native (<cpu>)` or
    /// `user (VAR=value, …; <cpu>)`. Runs under different labels do not compute alike.
    pub fn label(&self) -> String {
        match self {
            Numerics::Pinned => "avx2".into(),
            Numerics::Native { cpu } => format!("native ({cpu})"),
            Numerics::User { vars, cpu } => {
                let vars: Vec<String> = vars.iter().map(|(k, v)| format!("{k}={v}")).collect();
                format!("user ({}; {cpu})", vars.join(", "))
            }
        }
    }
}

/// The code paths given this process's environment.
pub fn current() -> Numerics {
    let vars: Vec<(String, Option<String>)> = PINS
        .iter()
        .map(|(k, _)| (k.to_string(), std::env::var(k).ok()))
        .collect();
    numerics_for(&vars, has_avx2(), cpu_model)
}

/// The label of [`current`], asked once per process.
pub fn label() -> String {
    static LABEL: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    LABEL.get_or_init(|| current().label()).clone()
}

/// Warns when the checkpoint at `path` was written under other numerics than this process's:
/// the run goes on, but from there on differs from one run through.
pub fn warn_if_written_under_another(path: &std::path::Path, written: Option<&String>) {
    let now = label();
    // Checkpoints from before the label was recorded ran each library's own code paths.
    let then = written.map_or("unrecorded (native, before the pinning)", String::as_str);
    if then != now {
        tracing::warn!(
            "{} was written under numerics {then} and resumes under {now}: from here on the run \
             differs from one run through (set SIMPL_NUMERICS or the pinned variables as they were)",
            path.display()
        );
    }
}

fn numerics_for(
    vars: &[(String, Option<String>)],
    avx2: bool,
    cpu: impl Fn() -> String,
) -> Numerics {
    // Without AVX2 the libraries fall back to their own paths whatever the variables say.
    if !avx2 {
        return Numerics::Native { cpu: cpu() };
    }
    let pinned = vars
        .iter()
        .zip(PINS)
        .all(|((_, v), (_, pin))| v.as_deref() == Some(pin));
    if pinned {
        return Numerics::Pinned;
    }
    let set: Vec<(String, String)> = vars
        .iter()
        .filter_map(|(k, v)| v.clone().map(|v| (k.clone(), v)))
        .collect();
    if set.is_empty() {
        Numerics::Native { cpu: cpu() }
    } else {
        Numerics::User {
            vars: set,
            cpu: cpu(),
        }
    }
}

/// The variables a re-executed process gets: those of [`PINS`] the user left unset, or none if
/// the user opted out or the CPU lacks AVX2 (then each library's own choice is all there is).
pub fn missing_pins() -> Vec<(&'static str, &'static str)> {
    let opted_out = std::env::var_os(OPT_OUT).is_some_and(|v| v == "native");
    if opted_out || !has_avx2() {
        return Vec::new();
    }
    PINS.into_iter()
        .filter(|(k, _)| std::env::var_os(k).is_none())
        .collect()
}

/// Whether this CPU can run the pinned code paths (x86-64 with AVX2 and FMA).
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The CPU's model name from `/proc/cpuinfo`, or `unknown CPU`.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("model name"))
                .and_then(|rest| rest.split_once(':'))
                .map(|(_, name)| name.trim().to_string())
        })
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| "unknown CPU".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(values: [Option<&str>; 3]) -> Vec<(String, Option<String>)> {
        PINS.iter()
            .zip(values)
            .map(|((k, _), v)| (k.to_string(), v.map(str::to_string)))
            .collect()
    }

    #[test]
    fn the_environment_names_the_code_paths() {
        let cpu = || "Test CPU".to_string();
        let pins = vars([Some("AVX2"), Some("avx2"), Some("AVX2")]);
        assert_eq!(numerics_for(&pins, true, cpu), Numerics::Pinned);
        assert_eq!(Numerics::Pinned.label(), "avx2");
        // Inherited pins on a CPU without AVX2 do not pin anything.
        assert_eq!(numerics_for(&pins, false, cpu).label(), "native (Test CPU)");
        let native = numerics_for(&vars([None, None, None]), true, cpu);
        assert_eq!(native.label(), "native (Test CPU)");
        let user = numerics_for(&vars([Some("COMPATIBLE"), None, None]), true, cpu);
        assert_eq!(user.label(), "user (MKL_CBWR=COMPATIBLE; Test CPU)");
        // One pin changed is not the pinned code path.
        let one_off = numerics_for(
            &vars([Some("AVX2"), Some("avx512"), Some("AVX2")]),
            true,
            cpu,
        );
        assert_eq!(
            one_off.label(),
            "user (MKL_CBWR=AVX2, ATEN_CPU_CAPABILITY=avx512, ONEDNN_MAX_CPU_ISA=AVX2; Test CPU)"
        );
    }
}
