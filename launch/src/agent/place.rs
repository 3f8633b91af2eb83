//! An operator the GCS sent, made runnable on this machine: its built-in kind from this
//! hitl-flow, its `run:` program and the files its params name resolved under the agent's root,
//! its Zenoh session pointed at the agent. Anything that cannot run here is refused before
//! anything starts, with the reason the GCS prints.

use std::path::{Path, PathBuf};

use crate::remote::protocol::{RemoteExec, RemoteOperator};
use hitl_sdk::BuiltinKind;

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
}

/// Resolves `op` on this machine, or says why it cannot run here. Files that travel with it
/// are written into `shipped` first and its params point there.
pub fn place(
    op: &RemoteOperator,
    kinds: &[BuiltinKind],
    site: &Site,
    shipped: &Path,
) -> Result<PlannedOperator, String> {
    let params = crate::remote::ship::unpack(op, shipped)?;
    let command = match &op.exec {
        RemoteExec::Builtin(kind) => {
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
            // The operator's own check, with its files resolved on this machine.
            (builtin.check_params)(&params, &site.root).map_err(|e| {
                format!(
                    "operator '{}' (kind '{kind}') cannot run on agent '{}': {e} (relative paths \
                     resolve under its root {})",
                    op.id,
                    site.agent,
                    site.root.display()
                )
            })?;
            vec![site.exe.display().to_string(), "op".into(), kind.clone()]
        }
        RemoteExec::Run(words) => {
            let mut words = words.clone();
            let Some(program) = words.first_mut() else {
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
            *program = path.display().to_string();
            if let Some(script) = missing_script(&site.root, &words[1..]) {
                return Err(format!(
                    "operator '{}': script '{script}' not found on agent '{}' under its root {}",
                    op.id,
                    site.agent,
                    site.root.display()
                ));
            }
            words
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
}
