//! What every `simpl` process needs before anything allocates or loads libtorch: glibc's malloc
//! thresholds ([`crate::malloc`]) and the networks' pinned code paths ([`crate::numerics`]).
//! glibc, MKL, ATen and oneDNN each read their variable once, at start-up, so a process that
//! lacks any replaces itself by the same program and arguments with them set.

use std::ffi::OsString;

/// Replaces this process by the same program with the missing settings, unless none is missing
/// (the re-executed process finds them all set, so it never re-executes again). Returns only if nothing needed doing or the replacement
/// failed (then with why: the process goes on with the libraries' defaults).
pub fn reexec_with_settings() -> Option<std::io::Error> {
    let mut vars: Vec<(&str, String)> = crate::numerics::missing_pins()
        .into_iter()
        .map(|(k, v)| (k, v.to_string()))
        .collect();
    if let Some(tunables) = crate::malloc::missing_tunables() {
        vars.push(("GLIBC_TUNABLES", tunables));
    }
    if vars.is_empty() {
        return None;
    }
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(e) => return Some(e),
    };
    let args: Vec<OsString> = std::env::args_os().collect();
    exec(exe, &args, &vars)
}

#[cfg(unix)]
fn exec(
    exe: std::path::PathBuf,
    args: &[OsString],
    vars: &[(&str, String)],
) -> Option<std::io::Error> {
    use std::os::unix::process::CommandExt;
    let mut command = std::process::Command::new(exe);
    if let Some(arg0) = args.first() {
        command.arg0(arg0);
    }
    Some(
        command
            .args(args.iter().skip(1))
            .envs(vars.iter().map(|(k, v)| (k, v)))
            .exec(),
    )
}

#[cfg(not(unix))]
fn exec(_: std::path::PathBuf, _: &[OsString], _: &[(&str, String)]) -> Option<std::io::Error> {
    None
}
