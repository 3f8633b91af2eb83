//! What a running flow declares: every operator's ports (`hitl/<flow>/@ports/<op>`, answered by
//! the SDK), joined into one entry per key with its type, publishers and subscribers.

use std::{collections::BTreeMap, time::Duration};

use hitl_sdk::keys::intersects;
use hitl_sdk::ports::Ports;
use zenoh::{Session, Wait};

/// How long the operators have to answer: they answer from Zenoh's thread, so a live one does so
/// in milliseconds; this bounds only a dead or unreachable one.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(3);

/// One key of the flow, as its operators declare it.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Topic {
    /// Without the `hitl/` prefix, as the tools take it: `flow/operator/output`.
    pub key: String,
    pub r#type: Option<String>,
    /// `operator/output` of each declared publisher.
    pub publishers: Vec<String>,
    /// `operator/input` of each declared subscriber.
    pub subscribers: Vec<String>,
    /// Messages per second measured over the sampling window (`None`: not measured).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
}

/// Every operator of `flow` that answers, with its ports.
pub fn ports(session: &Session, flow: &str) -> anyhow::Result<BTreeMap<String, Ports>> {
    let replies = session
        .get(hitl_sdk::keys::ports(flow, "*"))
        .timeout(ANSWER_TIMEOUT)
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot ask flow '{flow}' for its ports: {e}"))?;
    let mut found = BTreeMap::new();
    while let Ok(reply) = replies.recv() {
        let Ok(sample) = reply.result() else { continue };
        let Some(operator) = sample.key_expr().as_str().rsplit('/').next() else {
            continue;
        };
        // An answer that does not parse is someone else's: left out, never fatal.
        if let Ok(ports) = serde_json::from_slice::<Ports>(&sample.payload().to_bytes()) {
            found.insert(operator.to_owned(), ports);
        }
    }
    Ok(found)
}

/// One entry per key that some operator publishes or subscribes to, sorted by key.
pub fn topics(ports: &BTreeMap<String, Ports>) -> Vec<Topic> {
    let mut by_key: BTreeMap<String, Topic> = BTreeMap::new();
    for (operator, declared) in ports {
        for (output, port) in &declared.outputs {
            let topic = by_key.entry(port.key.clone()).or_default();
            topic.publishers.push(format!("{operator}/{output}"));
            if topic.r#type.is_none() {
                topic.r#type.clone_from(&port.r#type);
            }
        }
    }
    for (operator, declared) in ports {
        for (input, port) in &declared.inputs {
            let subscriber = format!("{operator}/{input}");
            let matching: Vec<String> = by_key
                .keys()
                .filter(|key| intersects(key, &port.key))
                .cloned()
                .collect();
            if matching.is_empty() {
                let topic = by_key.entry(port.key.clone()).or_default();
                topic.r#type = topic.r#type.take().or_else(|| port.r#type.clone());
                topic.subscribers.push(subscriber);
                continue;
            }
            for key in matching {
                if let Some(topic) = by_key.get_mut(&key) {
                    topic.subscribers.push(subscriber.clone());
                }
            }
        }
    }
    by_key
        .into_iter()
        .map(|(key, mut topic)| {
            topic.key = key.strip_prefix("hitl/").unwrap_or(&key).to_owned();
            topic
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use hitl_sdk::ports::{PortKey, Ports};

    use super::*;

    fn port(key: &str, ty: &str) -> PortKey {
        PortKey {
            key: key.into(),
            r#type: Some(ty.into()),
        }
    }

    #[test]
    fn each_key_names_who_publishes_and_who_subscribes() {
        let mut ports = BTreeMap::new();
        ports.insert(
            "ticker".to_owned(),
            Ports {
                outputs: [("tick".to_owned(), port("hitl/f/ticker/tick", "Tick"))].into(),
                ..Ports::default()
            },
        );
        ports.insert(
            "sink".to_owned(),
            Ports {
                inputs: [
                    ("input".to_owned(), port("hitl/f/ticker/tick", "Tick")),
                    ("outside".to_owned(), port("hitl/f/tool/pose", "Pose")),
                ]
                .into(),
                ..Ports::default()
            },
        );
        let topics = topics(&ports);
        assert_eq!(topics.len(), 2, "{topics:?}");
        assert_eq!(topics[0].key, "f/ticker/tick");
        assert_eq!(topics[0].publishers, ["ticker/tick"]);
        assert_eq!(topics[0].subscribers, ["sink/input"]);
        // A key only subscribed to (fed from outside the flow) is listed with its type.
        assert_eq!(topics[1].key, "f/tool/pose");
        assert!(topics[1].publishers.is_empty());
        assert_eq!(topics[1].r#type.as_deref(), Some("Pose"));
    }
}
