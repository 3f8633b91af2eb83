//! `up --tls DIR`: the flow's access rules, made from where its operators run, and this ground
//! station's identity (docs/security.md).

use std::{collections::BTreeMap, path::Path};

use hitl_launch::{
    security::{self, FlowAccess, Identity, Secured},
    spec::Dataflow,
};

/// The security of `dataflow` run by the ground station whose certificates are in `dir`.
pub fn flow_security(dataflow: &Dataflow, dir: &Path) -> anyhow::Result<Secured> {
    let identity = Identity::load(dir)?;
    let mut local = Vec::new();
    let mut agents: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for op in &dataflow.operators {
        let agent = op.machine.as_ref().and_then(|(machine, _)| {
            dataflow
                .machines
                .iter()
                .find(|m| &m.name == machine)
                .and_then(|m| m.agent.clone())
        });
        match agent {
            Some(agent) => agents.entry(agent).or_default().push(op.id.clone()),
            None => local.push(op.id.clone()),
        }
    }
    anyhow::ensure!(
        !agents.contains_key(&identity.name),
        "--tls {}: this ground station's certificate is for '{}', which flow '{}' names as an agent; \
         issue the ground station a certificate of its own name (`hitl-flow certs issue gcs`)",
        dir.display(),
        identity.name,
        dataflow.name
    );
    let access = FlowAccess {
        flow: dataflow.name.clone(),
        owner: identity.name.clone(),
        local,
        agents: agents.into_iter().collect(),
    };
    Ok(Secured {
        access_control: security::flow_rules(&access),
        identity,
    })
}
