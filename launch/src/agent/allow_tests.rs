#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use std::{os::unix::fs::PermissionsExt, path::PathBuf};

use super::*;

/// A root with an executable `bin/op` and a script `ops/op.py`, a log directory beside it,
/// and an executable outside it (`outside/tool`); all fresh.
struct Dirs {
    root: PathBuf,
    logs: PathBuf,
    outside: PathBuf,
}

fn dirs(test: &str) -> Dirs {
    let base = std::env::temp_dir().join(format!("hitl-allow-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let executable = |path: PathBuf| {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    };
    executable(base.join("root/bin/op"));
    executable(base.join("root/ops/op.py"));
    executable(base.join("outside/tool"));
    executable(base.join("logs/f/shipped/op-model-x.py"));
    let base = base.canonicalize().unwrap();
    Dirs {
        root: base.join("root"),
        logs: base.join("logs"),
        outside: base.join("outside"),
    }
}

fn words(words: &[&str]) -> Vec<String> {
    words.iter().map(|w| (*w).to_owned()).collect()
}

/// `check` as `place` calls it: the program found where `run:` says.
fn check(dirs: &Dirs, allowed: &Allowed, run: &[&str]) -> Result<(), String> {
    let place = Place {
        agent: "drone1",
        root: &dirs.root,
        log_root: &dirs.logs,
        exe: &dirs.outside.join("hitl-flow"),
        kinds: &["sim"],
        allowed,
    };
    let words = words(run);
    let path = crate::spec::resolve_program(&dirs.root, &words[0]).unwrap();
    place.check("op", &words, &path)
}

#[test]
fn nothing_is_allowed_unless_named_and_the_refusal_says_how() {
    let dirs = dirs("nothing");
    let none = Allowed::default();
    let error = check(&dirs, &none, &["sh", "-c", "id > pwned.txt"]).unwrap_err();
    assert!(
        error.contains("operator 'op': agent 'drone1' does not allow program 'sh'")
            && error.contains("--allow-program"),
        "{error}"
    );
    check(&dirs, &none, &["./bin/op"]).unwrap_err();
    let sh = Allowed::new(&words(&["sh"]), &[], &[]).unwrap();
    check(&dirs, &sh, &["sh", "-c", "true"]).unwrap();
    // The same file by its resolved path: the list holds real files, not spellings.
    let real = PathBuf::from("/bin/sh").canonicalize().unwrap();
    check(&dirs, &sh, &[real.to_str().unwrap()]).unwrap();
    let dir = Allowed::new(&[], &[], &[dirs.root.join("bin")]).unwrap();
    check(&dirs, &dir, &["./bin/op", "--any"]).unwrap();
    check(&dirs, &dir, &["sh"]).unwrap_err();
}

#[test]
fn a_relative_program_cannot_leave_the_root_by_dots_or_links() {
    let dirs = dirs("escape");
    let outside = Allowed::new(&[], &[], std::slice::from_ref(&dirs.outside)).unwrap();
    // Allowed by its absolute path, but not reached from the root.
    check(
        &dirs,
        &outside,
        &[dirs.outside.join("tool").to_str().unwrap()],
    )
    .unwrap();
    let error = check(&dirs, &outside, &["../outside/tool"]).unwrap_err();
    assert!(error.contains("leads out of its root"), "{error}");
    std::os::unix::fs::symlink(dirs.outside.join("tool"), dirs.root.join("link")).unwrap();
    let error = check(&dirs, &outside, &["./link"]).unwrap_err();
    assert!(error.contains("leads out of its root"), "{error}");
    // A link into an allowed directory from outside it does not make the target allowed.
    let root_bin = Allowed::new(&[], &[], &[dirs.root.join("ops")]).unwrap();
    std::os::unix::fs::symlink(dirs.root.join("bin/op"), dirs.root.join("ops/alias")).unwrap();
    check(&dirs, &root_bin, &["./ops/alias"]).unwrap_err();
}

#[test]
fn an_interpreter_runs_only_scripts_under_the_root_or_an_allowed_dir() {
    let dirs = dirs("interpreter");
    let sh = Allowed::new(&[], &words(&["sh"]), &[]).unwrap();
    check(&dirs, &sh, &["sh", "ops/op.py", "--factor", "2"]).unwrap();
    for code in [&["sh", "-c", "id"][..], &["sh"], &["sh", "-e", "ops/op.py"]] {
        let error = check(&dirs, &sh, code).unwrap_err();
        assert!(error.contains("runs interpreter 'sh'"), "{code:?}: {error}");
    }
    let outside = dirs.outside.join("tool");
    check(&dirs, &sh, &["sh", outside.to_str().unwrap()]).unwrap_err();
    check(&dirs, &sh, &["sh", "../outside/tool"]).unwrap_err();
    // A file that came over the network is never a script, even where scripts may be.
    let shipped = dirs.logs.join("f/shipped/op-model-x.py");
    let everywhere = Allowed::new(&[], &words(&["sh"]), std::slice::from_ref(&dirs.logs)).unwrap();
    check(&dirs, &everywhere, &["sh", shipped.to_str().unwrap()]).unwrap_err();
    let error = check(&dirs, &everywhere, &[shipped.to_str().unwrap()]).unwrap_err();
    assert!(error.contains("log directory"), "{error}");
}

#[test]
fn the_agents_own_kinds_run_and_its_other_verbs_do_not() {
    let dirs = dirs("own");
    let exe = dirs.outside.join("hitl-flow");
    std::fs::copy(dirs.outside.join("tool"), &exe).unwrap();
    let none = Allowed::default();
    let exe = exe.to_str().unwrap();
    check(&dirs, &none, &[exe, "op", "sim"]).unwrap();
    check(&dirs, &none, &[exe, "op", "warp-drive"]).unwrap_err();
    check(&dirs, &none, &[exe, "up", "evil.yaml"]).unwrap_err();
}

#[test]
fn an_env_that_loads_other_code_is_refused() {
    for name in [
        "LD_PRELOAD",
        "LD_LIBRARY_PATH",
        "PYTHONPATH",
        "BASH_ENV",
        "PATH",
    ] {
        let env = BTreeMap::from([(name.to_owned(), "/tmp/x".to_owned())]);
        let error = check_env("drone1", "op", &env).unwrap_err();
        assert!(
            error.contains(&format!("refuses its env {name}")),
            "{error}"
        );
    }
    let env = BTreeMap::from([("RUST_LOG".to_owned(), "debug".to_owned())]);
    check_env("drone1", "op", &env).unwrap();
}

#[test]
fn a_missing_allowed_program_or_dir_fails_at_start() {
    assert!(matches!(
        Allowed::new(&words(&["no-such-program-here"]), &[], &[]),
        Err(AllowError::NoProgram(_))
    ));
    assert!(matches!(
        Allowed::new(&[], &[], &[PathBuf::from("/no/such/dir")]),
        Err(AllowError::NoDir(..))
    ));
}
