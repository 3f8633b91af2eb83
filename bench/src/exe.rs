//! The two executables the benchmarks start: `hitl-bench` itself (peers, probes and the load,
//! under hidden subcommands) and the real `hitl-flow` (`up` for the flows, `certs` for `link`),
//! which is no longer the same binary.

use std::{
    path::{Path, PathBuf},
    sync::OnceLock,
};

use anyhow::Context;

const HITL_FLOW: &str = "hitl-flow";
/// Names the `hitl-flow` to use; the same variable hitl-train reads (training/hitl_train).
const ENV: &str = "HITL_FLOW_BIN";

/// This executable, to run as a peer or as a flow's `run:` operator.
pub fn bench() -> anyhow::Result<PathBuf> {
    std::env::current_exe().context("cannot find the hitl-bench executable")
}

/// The `hitl-flow` binary, found once (and said on stderr which): `$HITL_FLOW_BIN`, else beside
/// this executable — the same target directory, so the same build profile and commit — else on
/// PATH.
pub fn hitl_flow() -> anyhow::Result<PathBuf> {
    static FOUND: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    FOUND
        .get_or_init(|| {
            let (path, how) = find().map_err(|e| format!("{e:#}"))?;
            eprintln!("using {} ({how})", path.display());
            Ok(path)
        })
        .clone()
        .map_err(anyhow::Error::msg)
}

fn find() -> anyhow::Result<(PathBuf, &'static str)> {
    if let Some(explicit) = std::env::var_os(ENV) {
        let path = PathBuf::from(&explicit);
        anyhow::ensure!(
            is_executable(&path),
            "{ENV}={} is not an executable file",
            path.display()
        );
        return Ok((path, "$HITL_FLOW_BIN"));
    }
    let this = bench()?;
    let dir = this.parent().unwrap_or(Path::new("."));
    let beside = dir.join(HITL_FLOW);
    if is_executable(&beside) {
        return Ok((beside, "beside hitl-bench"));
    }
    let path_dirs = std::env::var_os("PATH").unwrap_or_default();
    let mut on_path = std::env::split_paths(&path_dirs).map(|dir| dir.join(HITL_FLOW));
    if let Some(path) = on_path.find(|p| is_executable(p)) {
        return Ok((path, "on PATH"));
    }
    // Built with the same profile, it lands beside this executable.
    let release = if cfg!(debug_assertions) {
        ""
    } else {
        " --release"
    };
    anyhow::bail!(
        "this benchmark runs the hitl-flow binary, and none is beside {} nor on PATH: build it \
         (`cargo build{release} -p hitl-flow`), or set {ENV} to it",
        dir.display()
    )
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}
