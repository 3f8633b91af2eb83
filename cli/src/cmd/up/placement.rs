//! Placement: the operators a flow puts on a machine with `agent: NAME` are started by that
//! agent, found by name over Zenoh. `up` fails loudly — naming the agent, or the operators — when
//! an agent does not answer, refuses, or a remote operator's liveliness does not appear.

use std::{collections::BTreeMap, sync::Arc, time::Duration};

use hitl_launch::{
    remote::{
        protocol::{RemoteOperator, PROTOCOL, VERSION},
        remote_operator, wait_alive, Remote, Remotes,
    },
    security::Identity,
    spec::{Dataflow, PlannedOperator},
    supervise::Logs,
};
use zenoh::Session;

/// How long an agent may take to answer (the link to its machine may still be coming up).
pub const AGENT_WAIT: Duration = Duration::from_secs(5);
/// How long a started remote operator may take to announce itself.
pub const ALIVE_WAIT: Duration = Duration::from_secs(10);

/// One machine run by an agent, and the operators the flow places there.
#[derive(Debug, Clone)]
pub struct Machine {
    pub name: String,
    pub agent: String,
    /// Dependency order (producers first).
    pub operators: Vec<String>,
}

/// The flow's machines that have an agent and at least one operator, by agent name.
pub fn remote_machines(dataflow: &Dataflow, planned: &[PlannedOperator]) -> Vec<Machine> {
    let mut machines: BTreeMap<String, Machine> = BTreeMap::new();
    for op in planned {
        let Some((machine, _)) = dataflow.operator(&op.id).and_then(|o| o.machine.as_ref()) else {
            continue;
        };
        let Some(agent) = dataflow
            .machines
            .iter()
            .find(|m| &m.name == machine)
            .and_then(|m| m.agent.clone())
        else {
            continue;
        };
        machines
            .entry(agent.clone())
            .or_insert_with(|| Machine {
                name: machine.clone(),
                agent,
                operators: Vec::new(),
            })
            .operators
            .push(op.id.clone());
    }
    machines.into_values().collect()
}

/// What `machine`'s agent is sent of the flow: its operators as the file says, with the files
/// that travel with them.
pub fn remote_operators(
    dataflow: &Dataflow,
    planned: &[PlannedOperator],
    machine: &Machine,
) -> anyhow::Result<Vec<RemoteOperator>> {
    let kinds = crate::builtins::all();
    planned
        .iter()
        .filter(|op| machine.operators.contains(&op.id))
        .filter_map(|op| {
            let spec = dataflow.operator(&op.id)?;
            Some(remote_operator(spec, op, &kinds, &dataflow.base_dir()))
        })
        .collect::<Result<Vec<_>, String>>()
        .map_err(|e| anyhow::anyhow!("machine '{}': {e}", machine.name))
}

/// Waits for every machine's agent; errors name the one that did not answer, speaks another
/// protocol, or already runs `flow` for another `up` (which the owner token says too, but an
/// agent knows it for certain the moment it answers).
pub async fn find_agents(
    session: &Session,
    flow: &str,
    machines: &[Machine],
) -> anyhow::Result<()> {
    for machine in machines {
        let Some(info) = Remote::find(session, &machine.agent, AGENT_WAIT).await else {
            anyhow::bail!(
                "machine '{}': agent '{}' did not answer within {} s ({} would run there). Is \
                 `hitl-flow agent --name {}` running on that machine, and does one side connect \
                 to the other (`up --connect tcp/ADDRESS:7451`, or the agent's --connect)? See \
                 docs/machines.md",
                machine.name,
                machine.agent,
                AGENT_WAIT.as_secs(),
                machine.operators.join(", "),
                machine.agent
            );
        };
        anyhow::ensure!(
            info.protocol == PROTOCOL,
            "machine '{}': agent '{}' on host '{}' speaks protocol {} (hitl-flow {}), this up \
             protocol {PROTOCOL} (hitl-flow {VERSION}): install the same hitl-flow on both machines",
            machine.name,
            machine.agent,
            info.host,
            info.protocol,
            info.version
        );
        if let Some(running) = info.flows.iter().find(|f| f.flow == flow) {
            let owner = match running.owner.rsplit_once('-') {
                Some((host, pid)) => format!("`hitl-flow up` on host '{host}', pid {pid}"),
                None => format!("`hitl-flow up` '{}'", running.owner),
            };
            let operators: Vec<&str> = running.operators.keys().map(String::as_str).collect();
            anyhow::bail!(
                "flow '{flow}' is already running: {owner} (operators alive on agent '{}': {}). \
                 One flow has one owner: stop that one first (Ctrl-C in its terminal), or give \
                 this file another `name:` to run both",
                machine.agent,
                operators.join(", ")
            );
        }
    }
    Ok(())
}

/// Has each agent start its machine's operators and waits until all of them are alive on the
/// network. On any failure, what was started is stopped again. `owner` signs as `identity` in a
/// secured flow.
#[allow(
    clippy::too_many_arguments,
    reason = "up's one call, every part of the flow named"
)]
pub async fn start(
    session: &Session,
    dataflow: &Dataflow,
    planned: &[PlannedOperator],
    machines: &[Machine],
    owner: &str,
    identity: Option<&Identity>,
    logs: &Logs,
    grace: Duration,
) -> anyhow::Result<Remotes> {
    let mut remotes = Remotes::new();
    let mut started: Vec<Arc<Remote>> = Vec::new();
    let result = async {
        for machine in machines {
            let remote = Remote::connect(
                session,
                &machine.agent,
                &machine.name,
                &dataflow.name,
                owner,
                identity,
                &machine.operators,
                logs,
            )
            .await
            .map_err(|e| anyhow::anyhow!("cannot follow agent '{}': {e}", machine.agent))?;
            let operators = remote_operators(dataflow, planned, machine)?;
            let remote = Arc::new(remote);
            let message = remote.start(operators, grace).await.map_err(|refusal| {
                anyhow::anyhow!(
                    "machine '{}' (agent '{}') cannot run its operators: {refusal}",
                    machine.name,
                    machine.agent
                )
            })?;
            logs.launcher(&format!("agent '{}': {message}", machine.agent));
            started.push(Arc::clone(&remote));
            for op in &machine.operators {
                remotes.insert(op.clone(), Arc::clone(&remote));
            }
        }
        for machine in machines {
            if let Err(missing) =
                wait_alive(session, &dataflow.name, &machine.operators, ALIVE_WAIT).await
            {
                anyhow::bail!(
                    "machine '{}' (agent '{}'): {} did not appear on the network within {} s of \
                     starting; the data would not arrive. Its log lines above (`{}/OPERATOR`) say \
                     why, or the two machines do not reach each other's operators directly (a \
                     firewall between them?)",
                    machine.name,
                    machine.agent,
                    missing.join(", "),
                    ALIVE_WAIT.as_secs(),
                    machine.agent
                );
            }
        }
        Ok(())
    }
    .await;
    match result {
        Ok(()) => Ok(remotes),
        Err(error) => {
            for remote in &started {
                let _ = remote.stop(None).await;
            }
            Err(error)
        }
    }
}
