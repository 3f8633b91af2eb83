//! No message is skipped after the first one a consumer receives, even while the flow's peers
//! are still linking up: several tickers at 500 Hz (on the control path, so on a machine that
//! allows real-time scheduling they crowd the recorder's threads the way the simulator does)
//! and a recorder of everything, started a few times; every recorded input must have `lost` 0.
//!
//! Before `sdk/src/settle.rs`, about one start in three lost a few ticks: a peer that linked just
//! before the recorder subscribed sent it some samples blindly, then none until the recorder's
//! subscription reached it (docs/dataflow.md, "Zenoh topology"). With the settle alone, about
//! one start in a hundred on a loaded machine still did (`21, 22, 23, 24, 28…`); the recorder's
//! gap-free inputs (`sdk/src/probation.rs`) close the rest.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, time::Duration};

use hitl_flow_e2e::*;

const TICKERS: usize = 5;
const STARTS: usize = 6;

fn flow(name: &str) -> String {
    let mut text = format!(
        "name: {name}\noperators:\n  recorder:\n    op: recorder\n    inputs: {{ all: \"**\" }}\n    params: {{ dir: rec }}\n"
    );
    for i in 0..TICKERS {
        text.push_str(&format!(
            "  t{i}: {{ op: ticker, control_path: true, params: {{ rate_hz: 500, wait_for_subscribers_s: 0 }} }}\n"
        ));
    }
    text
}

/// Per input of the one run recorded under `dir/rec`: (received, lost, first_seq).
fn recorded(dir: &Path) -> Vec<(String, u64, u64, Option<u64>)> {
    let runs: Vec<_> = std::fs::read_dir(dir.join("rec")).unwrap().collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    let manifest = runs[0].as_ref().unwrap().path().join("manifest.json");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    manifest["inputs"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(input, counts)| {
            (
                input.clone(),
                counts["received"].as_u64().unwrap(),
                counts["lost"].as_u64().unwrap(),
                counts["first_seq"].as_u64(),
            )
        })
        .collect()
}

#[test]
fn no_tick_is_skipped_after_the_first_one_recorded() {
    let mut failures = Vec::new();
    for start in 0..STARTS {
        let dir = temp_dir(&format!("startup-gaps-{start}"));
        let file = write(&dir, "flow.yaml", &flow(&format!("gaps-{start}")));
        let mut up = Running::start(&["up", file.to_str().unwrap(), "--timeout", "2"]);
        let status = up.wait_exit(Duration::from_secs(30));
        assert!(status.success(), "{}", up.output());
        let inputs = recorded(&dir);
        assert_eq!(inputs.len(), TICKERS, "{inputs:?}");
        for (input, received, lost, first_seq) in inputs {
            assert!(received > 0, "start {start}: nothing recorded from {input}");
            if lost > 0 {
                failures.push(format!(
                    "start {start}: {input} lost {lost} of {} after seq {first_seq:?}",
                    received + lost
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
