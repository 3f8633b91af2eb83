//! `check` asks each agent the flow names whether its operators could run there: the kind is
//! built into its hitl-flow, its `run:` programs and the files params name exist under its
//! root, the params check there. Nothing starts. An agent that cannot be reached is said so,
//! and its operators stay checked on this machine only.

use std::{path::Path, time::Duration};

use hitl_launch::{
    remote::{check_on, protocol::PROTOCOL, Remote},
    spec::{self, Dataflow},
};

use super::super::{
    up::{self, placement, secure},
    RemoteArg,
};

/// How long an agent may take to be found, and to answer.
const AGENT_WAIT: Duration = Duration::from_secs(3);

/// Asks every agent of `dataflow` (from `file`); false when one refuses its operators.
pub fn ask(file: &Path, dataflow: &Dataflow, remote: &RemoteArg) -> anyhow::Result<bool> {
    let security = match &remote.tls {
        Some(dir) => Some(secure::flow_security(dataflow, dir)?),
        None => None,
    };
    // What `up` would give the operators, so the agent checks what it would be sent.
    let zenoh = up::operator_config(dataflow, remote.port.port, true, security.as_ref())?;
    let exe = std::env::current_exe()?;
    let kinds = crate::builtins::all();
    let planned = spec::plan(dataflow, &kinds, &exe, &zenoh);
    let machines = placement::remote_machines(dataflow, &planned);
    if machines.is_empty() {
        return Ok(true);
    }
    let session = match super::super::remote_session(remote) {
        Ok(session) => session,
        Err(_) => {
            println!(
                "{}: agents not asked (nothing answers at {}); their operators were checked on \
                 this machine only. Reach them with --connect tcp/DRONE:7451, or while `up` runs",
                file.display(),
                remote.describe()
            );
            return Ok(true);
        }
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let mut all_ok = true;
    for machine in &machines {
        let Some(info) = runtime.block_on(Remote::find(&session, &machine.agent, AGENT_WAIT))
        else {
            println!(
                "{}: agent '{}' (machine '{}') did not answer within {} s; its operators were \
                 checked on this machine only",
                file.display(),
                machine.agent,
                machine.name,
                AGENT_WAIT.as_secs()
            );
            continue;
        };
        anyhow::ensure!(
            info.protocol == PROTOCOL,
            "agent '{}' speaks protocol {} (hitl-flow {}), this check protocol {PROTOCOL}: \
             install the same hitl-flow on both machines",
            machine.agent,
            info.protocol,
            info.version
        );
        let operators = placement::remote_operators(dataflow, &planned, machine)?;
        let asked = check_on(
            &session,
            &machine.agent,
            &dataflow.name,
            operators,
            AGENT_WAIT,
        );
        match runtime.block_on(asked) {
            Some(Ok(message)) => {
                println!("{}: machine '{}': {message}", file.display(), machine.name)
            }
            Some(Err(message)) => {
                eprintln!(
                    "error: {}: machine '{}' (agent '{}'): {message}",
                    file.display(),
                    machine.name,
                    machine.agent
                );
                all_ok = false;
            }
            None => println!(
                "{}: agent '{}' did not answer its check within {} s; its operators were \
                 checked on this machine only",
                file.display(),
                machine.agent,
                AGENT_WAIT.as_secs()
            ),
        }
    }
    Ok(all_ok)
}
