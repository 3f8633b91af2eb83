//! An operator the GCS sent, made runnable on this machine: its built-in kind from this
//! hitl-flow, its `run:` program and the files its params name resolved under the agent's root,
//! its Zenoh session pointed at the agent. Anything that cannot run here — or that the agent
//! does not allow ([`super::allow`]) — is refused before anything starts, with the reason the
//! GCS prints.

use std::path::{Path, PathBuf};

use crate::remote::protocol::{RemoteExec, RemoteOperator};
use hitl_sdk::{keys, BuiltinKind};

use super::allow::{check_env, Allowed, Place};

use crate::{security::Identity, spec::PlannedOperator};

/// Where this agent runs its operators and how they reach the network.
#[derive(Debug, Clone)]
pub struct Site {
    pub agent: String,
    /// Relative paths (programs, params' files) resolve here; operators run here.
    pub root: PathBuf,
    /// The `hitl-flow` that runs built-in kinds (this agent's own executable).
    pub exe: PathBuf,
    /// The loopback endpoint of the agent's session, which its operators connect to.
    pub local_endpoint: String,
    /// A secured agent's certificate: its operators' links use it instead of the GCS's.
    pub identity: Option<Identity>,
    /// What `run:` operators may start here.
    pub allowed: Allowed,
    /// The agent's log directory: shipped files land there, so nothing runs from it.
    pub log_root: PathBuf,
}

/// Resolves `op` on this machine, or says why it cannot run here. Files that travel with it
/// are written into `shipped` first and its params point there.
pub fn place(
    op: &RemoteOperator,
    kinds: &[BuiltinKind],
    site: &Site,
    shipped: &Path,
) -> Result<PlannedOperator, String> {
    // The name becomes a log file's; from the network, it must not lead anywhere else.
    if !is_plain_name(&op.id) {
        return Err(format!(
            "agent '{}' refuses operator name '{}': letters, digits, '_', '-' and '.' only",
            site.agent, op.id
        ));
    }
    check_env(&site.agent, &op.id, &op.env)?;
    let unpack = || crate::remote::ship::unpack(op, shipped);
    // A program is checked before a shipped file is written: a refusal leaves nothing behind.
    let (command, params) = match &op.exec {
        RemoteExec::Run(words) => (run_command(op, words, kinds, site)?, unpack()?),
        RemoteExec::Builtin(kind) => {
            let params = unpack()?;
            (builtin_command(op, kind, kinds, site, &params)?, params)
        }
    };
    let mut wiring = op.wiring.clone();
    wiring.params = params;
    point_at(&mut wiring.zenoh, &site.local_endpoint);
    match (&site.identity, crate::security::is_secured(&wiring.zenoh)) {
        // The flow's rules stay as the owner made them; the certificate is this machine's.
        (Some(identity), true) => {
            crate::security::secure(&mut wiring.zenoh, identity).map_err(|e| e.to_string())?
        }
        (None, false) => {}
        (Some(_), false) => {
            return Err(format!(
                "operator '{}': agent '{}' is secured (--tls) and runs secured flows only;                  start `up` with --tls",
                op.id, site.agent
            ))
        }
        (None, true) => {
            return Err(format!(
                "operator '{}': the flow is secured (up --tls), but agent '{}' has no                  certificate; start it with --tls DIR --allow-gcs NAME",
                op.id, site.agent
            ))
        }
    }
    Ok(PlannedOperator {
        id: op.id.clone(),
        command,
        cwd: site.root.clone(),
        env: op.env.clone(),
        wiring,
        restart: op.restart.into(),
        critical: op.critical,
        realtime: op.realtime,
    })
}

/// `hitl-flow op KIND` of this agent's own executable, once the kind's own check passed with
/// its files resolved on this machine.
fn builtin_command(
    op: &RemoteOperator,
    kind: &str,
    kinds: &[BuiltinKind],
    site: &Site,
    params: &serde_json::Value,
) -> Result<Vec<String>, String> {
    let Some(builtin) = kinds.iter().find(|k| k.kind == kind) else {
        let known: Vec<&str> = kinds.iter().map(|k| k.kind).collect();
        return Err(format!(
            "operator '{}': kind '{kind}' is not built into the hitl-flow of agent '{}' \
             (it has: {}); install a hitl-flow built with the `{kind}` feature there",
            op.id,
            site.agent,
            known.join(", ")
        ));
    };
    (builtin.check_params)(params, &site.root).map_err(|e| {
        format!(
            "operator '{}' (kind '{kind}') cannot run on agent '{}': {e} (relative paths \
             resolve under its root {})",
            op.id,
            site.agent,
            site.root.display()
        )
    })?;
    Ok(vec![
        site.exe.display().to_string(),
        "op".into(),
        kind.to_owned(),
    ])
}

/// A `run:` command resolved on this machine — its program found, allowed and under the root,
/// its scripts there — or why not.
fn run_command(
    op: &RemoteOperator,
    words: &[String],
    kinds: &[BuiltinKind],
    site: &Site,
) -> Result<Vec<String>, String> {
    let mut words = words.to_vec();
    let Some(program) = words.first() else {
        return Err(format!("operator '{}': `run:` is empty", op.id));
    };
    let Some(path) = crate::spec::resolve_program(&site.root, program) else {
        return Err(format!(
            "operator '{}': program '{program}' not found on agent '{}' ({})",
            op.id,
            site.agent,
            if program.contains('/') {
                format!("relative to its root {}", site.root.display())
            } else {
                "not on its PATH".to_owned()
            }
        ));
    };
    let kinds: Vec<&str> = kinds.iter().map(|k| k.kind).collect();
    let place = Place {
        agent: &site.agent,
        root: &site.root,
        log_root: &site.log_root,
        exe: &site.exe,
        kinds: &kinds,
        allowed: &site.allowed,
    };
    place.check(&op.id, &words, &path)?;
    if let Some(script) = missing_script(&site.root, &words[1..]) {
        return Err(format!(
            "operator '{}': script '{script}' not found on agent '{}' under its root {}",
            op.id,
            site.agent,
            site.root.display()
        ));
    }
    words[0] = path.display().to_string();
    Ok(words)
}

/// A name from the network that may be a file or directory name: a key chunk, not `.`/`..`.
pub(crate) fn is_plain_name(name: &str) -> bool {
    keys::is_valid_name(name) && name != "." && name != ".."
}

/// The first argument that looks like a script and is not a file under `root`.
fn missing_script<'a>(root: &Path, args: &'a [String]) -> Option<&'a str> {
    args.iter()
        .map(String::as_str)
        .filter(|a| !a.starts_with('-'))
        .filter(|a| {
            [".py", ".sh", ".js", ".rb"]
                .iter()
                .any(|ext| a.ends_with(ext))
        })
        .find(|a| !root.join(a).is_file())
}

/// The GCS's operator configuration connects to the GCS's loopback router; here the
/// operator connects to this agent instead. A whole configuration file (`--zenoh-config`, a
/// JSON5 string) is the user's own and passes unchanged.
fn point_at(zenoh: &mut serde_json::Value, endpoint: &str) {
    if let Some(config) = zenoh.as_object_mut() {
        config.insert(
            "connect".into(),
            serde_json::json!({ "endpoints": [endpoint] }),
        );
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use std::collections::BTreeMap;

    use super::*;
    use hitl_sdk::wiring::Wiring;

    use crate::remote::protocol::RemoteRestart;

    fn site() -> Site {
        Site {
            agent: "drone1".into(),
            root: std::env::temp_dir(),
            exe: PathBuf::from("/opt/hitl-flow"),
            local_endpoint: "tcp/127.0.0.1:7450".into(),
            identity: None,
            allowed: Allowed::new(&["sh".into()], &[], &[]).unwrap(),
            log_root: std::env::temp_dir().join("hitl-place-test-logs"),
        }
    }

    fn op(exec: RemoteExec) -> RemoteOperator {
        RemoteOperator {
            id: "cam".into(),
            exec,
            env: BTreeMap::new(),
            wiring: Wiring {
                flow: "f".into(),
                operator: "cam".into(),
                inputs: BTreeMap::new(),
                outputs: BTreeMap::new(),
                params: serde_json::json!({}),
                zenoh: serde_json::json!({ "connect": { "endpoints": ["tcp/127.0.0.1:9"] } }),
            },
            restart: crate::spec::Restart::default().into(),
            critical: false,
            realtime: false,
            files: BTreeMap::new(),
        }
    }

    fn shipped() -> PathBuf {
        std::env::temp_dir().join("hitl-place-test-shipped")
    }

    #[test]
    fn an_unknown_kind_and_a_missing_program_are_refused_naming_the_agent() {
        let error = place(
            &op(RemoteExec::Builtin("camera".into())),
            &[],
            &site(),
            &shipped(),
        )
        .unwrap_err();
        assert!(
            error.contains("kind 'camera' is not built into the hitl-flow of agent 'drone1'"),
            "{error}"
        );
        let error = place(
            &op(RemoteExec::Run(vec!["./nope".into()])),
            &[],
            &site(),
            &shipped(),
        )
        .unwrap_err();
        assert!(
            error.contains("program './nope' not found on agent 'drone1'"),
            "{error}"
        );
    }

    #[test]
    fn a_program_resolves_under_the_root_and_connects_to_the_agent() {
        let placed = place(
            &op(RemoteExec::Run(vec![
                "sh".into(),
                "-c".into(),
                "true".into(),
            ])),
            &[],
            &site(),
            &shipped(),
        )
        .unwrap();
        assert!(placed.command[0].ends_with("/sh"), "{:?}", placed.command);
        assert_eq!(placed.cwd, std::env::temp_dir());
        assert_eq!(
            placed.wiring.zenoh["connect"]["endpoints"][0],
            "tcp/127.0.0.1:7450"
        );
        let _: RemoteRestart = crate::spec::Restart::default().into();
    }

    #[test]
    fn a_refused_program_or_name_leaves_no_shipped_file() {
        let shipped =
            std::env::temp_dir().join(format!("hitl-place-refused-{}", std::process::id()));
        let mut refused = op(RemoteExec::Run(vec!["cat".into()]));
        refused.files.insert(
            "model".into(),
            crate::remote::protocol::ShippedFile {
                name: "m.onnx".into(),
                base64: "AAAA".into(),
            },
        );
        let error = place(&refused, &[], &site(), &shipped).unwrap_err();
        assert!(error.contains("does not allow program 'cat'"), "{error}");
        refused.id = "../cam".into();
        let error = place(&refused, &[], &site(), &shipped).unwrap_err();
        assert!(error.contains("refuses operator name '../cam'"), "{error}");
        assert!(!shipped.exists(), "a refused operator wrote its files");
    }
}
