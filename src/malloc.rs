//! The C allocator's settings every `simpl` process runs with.
//!
//! libtorch allocates each activation and gradient with glibc's `malloc`, which serves blocks of
//! 128 KiB and more by `mmap` and returns them to the kernel on `free`: every network step then
//! page-faults its activations back in (13 % of a phase-1 step was kernel time, most of it page
//! faults and page clearing). Raising the mmap threshold to its maximum (32 MiB) and the trim
//! threshold to 1 GiB keeps freed blocks in the heap for the next step; results are unchanged,
//! only where memory comes from (docs/performance.md, "The allocator").
//!
//! glibc reads these settings (`GLIBC_TUNABLES`) once, before `main`, so a process that lacks
//! them replaces itself by the same program with them set (`src/startup.rs`).
//! `SIMPL_MALLOC=system` keeps glibc's defaults.

/// The tunables: the largest mmap threshold glibc accepts, and a trim threshold of 1 GiB.
pub const TUNABLES: &str =
    "glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=1073741824";

/// The variable that turns the tuning off (`system`).
pub const OPT_OUT: &str = "SIMPL_MALLOC";

/// What the allocator of this process runs with, for `simpl info` and run reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MallocSettings {
    /// [`TUNABLES`] are in effect.
    Tuned,
    /// `SIMPL_MALLOC=system`: glibc's defaults.
    OptedOut,
    /// The user's own `GLIBC_TUNABLES` already set malloc thresholds; they are kept.
    User(String),
    /// glibc's defaults (the process was not started through the re-execution of
    /// `src/startup.rs`).
    Default,
}

/// The settings given this process's environment.
pub fn current() -> MallocSettings {
    settings_for(
        std::env::var_os(OPT_OUT).as_deref(),
        std::env::var("GLIBC_TUNABLES").ok().as_deref(),
    )
}

fn settings_for(opt_out: Option<&std::ffi::OsStr>, tunables: Option<&str>) -> MallocSettings {
    if opt_out.is_some_and(|v| v == "system") {
        return MallocSettings::OptedOut;
    }
    match tunables {
        Some(t) if t.split(':').any(|s| TUNABLES.split(':').any(|o| o == s)) => {
            MallocSettings::Tuned
        }
        Some(t) if t.contains("glibc.malloc.") => MallocSettings::User(t.to_string()),
        _ => MallocSettings::Default,
    }
}

/// The `GLIBC_TUNABLES` value a re-executed process gets: the user's tunables (if any) followed
/// by ours.
pub fn tuned_value(existing: Option<&str>) -> String {
    match existing {
        Some(e) if !e.is_empty() => format!("{e}:{TUNABLES}"),
        _ => TUNABLES.to_string(),
    }
}

/// The `GLIBC_TUNABLES` value this process should be re-executed with: `None` if [`TUNABLES`]
/// are in effect, the user chose malloc settings of their own, `SIMPL_MALLOC=system`, or glibc
/// is not the C library.
pub fn missing_tunables() -> Option<String> {
    if current() != MallocSettings::Default || !cfg!(all(target_os = "linux", target_env = "gnu")) {
        return None;
    }
    Some(tuned_value(std::env::var("GLIBC_TUNABLES").ok().as_deref()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_follow_the_environment() {
        use std::ffi::OsStr;
        assert_eq!(settings_for(None, None), MallocSettings::Default);
        assert_eq!(
            settings_for(Some(OsStr::new("system")), Some(TUNABLES)),
            MallocSettings::OptedOut
        );
        assert_eq!(settings_for(None, Some(TUNABLES)), MallocSettings::Tuned);
        assert_eq!(
            settings_for(None, Some(&tuned_value(Some("glibc.cpu.x86_ibt=on")))),
            MallocSettings::Tuned
        );
        assert_eq!(
            settings_for(None, Some("glibc.malloc.arena_max=2")),
            MallocSettings::User("glibc.malloc.arena_max=2".into())
        );
        assert_eq!(
            settings_for(None, Some("glibc.cpu.x86_ibt=on")),
            MallocSettings::Default
        );
        assert_eq!(tuned_value(None), TUNABLES);
        assert_eq!(tuned_value(Some("")), TUNABLES);
        assert_eq!(
            tuned_value(Some("glibc.cpu.x86_ibt=on")),
            format!("glibc.cpu.x86_ibt=on:{TUNABLES}")
        );
    }
}
