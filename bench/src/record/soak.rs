//! Part 1 of `hitl-bench record`, the soak: the shipped flow as it is — its recorder included,
//! recording into the benchmark's scratch directory instead of the flow's `recordings/` — for
//! the whole duration; then the run's manifest says what arrived, what went missing and what was
//! dropped, per input, and `/proc` what the recorder cost.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
    time::{Duration, Instant},
};

use hitl_launch::spec::{Dataflow, InputSpec};
use hitl_recording::runs;
use serde::Serialize;
use serde_json::{json, Map, Value};

use super::watch::{self, Usage, Watch};
use crate::flows::{self, Up};

/// Seconds after the recorder starts that its CPU is not counted (opening its first file,
/// reading the models it attaches).
const SETTLE: Duration = Duration::from_secs(2);
/// How often the recorder is looked at.
const POLL: Duration = Duration::from_millis(500);

/// What the soak measured.
#[derive(Debug, Serialize)]
pub struct Soak {
    pub flow: PathBuf,
    /// The generated flow file and the run directory (kept with `--keep`).
    pub flow_file: PathBuf,
    pub run_dir: PathBuf,
    /// From the manifest's start to its last message.
    pub seconds: f64,
    pub inputs: BTreeMap<String, SoakInput>,
    pub undecodable: u64,
    pub files: usize,
    pub episodes: usize,
    pub complete: bool,
    pub messages_per_s: f64,
    pub bytes: u64,
    /// The recorder's CPU and the growth of its run directory, over the run.
    pub recorder: Usage,
    pub zero_loss: bool,
}

/// One recorded input.
#[derive(Debug, Serialize)]
pub struct SoakInput {
    pub r#type: String,
    pub received: u64,
    /// Written into the files (all files of the run).
    pub written: u64,
    pub lost: u64,
    pub dropped: u64,
    pub restarts: u64,
    pub rate_hz: f64,
}

/// The shipped flow with its recorder writing under `rec_dir`.
pub fn flow(shipped: &Dataflow, recorder: &str, rec_dir: &Path) -> anyhow::Result<Value> {
    let base = shipped.base_dir();
    let mut operators = Map::new();
    for op in &shipped.operators {
        let value = if op.id == recorder {
            recorder_op(op, &base, rec_dir)
        } else {
            flows::operator(op, &base, |_| true)
        };
        operators.insert(op.id.clone(), value);
    }
    let name = format!("{}-soak", shipped.name);
    let mut flow = json!({ "name": name, "operators": operators });
    if let Some(zenoh) = &shipped.zenoh {
        flow["zenoh"] = zenoh.clone();
    }
    Ok(flow)
}

/// The recorder as written, but for its `dir`; its `"**"` input (expanded on load into inputs
/// named `operator/output`, a name no input can be given by hand) written as `"**"` again.
fn recorder_op(op: &hitl_launch::spec::OperatorSpec, base: &Path, rec_dir: &Path) -> Value {
    let expanded = |i: &InputSpec| i.name.contains('/');
    let mut value = flows::operator(op, base, |i| !expanded(i));
    if let Some(all) = op.inputs.iter().find(|i| expanded(i)) {
        value["inputs"]["all"] = flows::input("**", all.mode, all.queue);
    }
    value["params"]["dir"] = json!(rec_dir.display().to_string());
    value
}

/// Runs `file` (written by [`flow`]) for `duration` and reads what its recorder says.
pub fn run(
    flow_path: &Path,
    file: &Path,
    recorder: &str,
    rec_dir: &Path,
    duration: Duration,
    port: u16,
) -> anyhow::Result<Soak> {
    let startup = Duration::from_secs(30);
    let timeout = duration + Duration::from_secs(3);
    let mut up = Up::start_with_grace(file, port, recorder, timeout, super::GRACE_S)?;
    let pid = up.pid_of(recorder, startup)?;
    let started_ns = hitl_sdk::now_ns();
    let mut watch = Watch::new(pid, rec_dir);
    let begun = Instant::now();
    let mut progress = Duration::from_secs(60);
    let budget = duration + startup + Duration::from_secs(60);
    while up.exited()?.is_none() {
        watch.poll();
        if begun.elapsed() >= progress {
            let usage = watch.usage(started_ns, u64::MAX);
            eprintln!(
                "soak: {:.0} of {:.0} s, {:.0} MB recorded, recorder {:.0} % of a core",
                begun.elapsed().as_secs_f64(),
                duration.as_secs_f64(),
                watch.samples.last().map_or(0, |s| s.bytes) as f64 / 1e6,
                usage.cpu_pct
            );
            progress += Duration::from_secs(60);
        }
        anyhow::ensure!(
            begun.elapsed() < budget,
            "the flow did not stop within {budget:?}; the end of its log:\n{}",
            up.tail()
        );
        std::thread::sleep(POLL);
    }
    up.wait(Duration::ZERO)?;
    let runs = runs::load(rec_dir)?;
    anyhow::ensure!(
        runs.len() == 1,
        "{} runs in {}: the recorder restarted (see the log: {})",
        runs.len(),
        rec_dir.display(),
        file.with_extension("log").display()
    );
    let run = &runs[0];
    let manifest = &run.manifest;
    let seconds = manifest.updated_ns.saturating_sub(manifest.started_ns) as f64 / 1e9;
    let mut written: BTreeMap<&str, u64> = BTreeMap::new();
    for entry in &manifest.files {
        for (input, n) in entry.written.iter().flatten() {
            *written.entry(input.as_str()).or_default() += n;
        }
    }
    let inputs: BTreeMap<String, SoakInput> = manifest
        .inputs
        .iter()
        .map(|(name, i)| {
            let input = SoakInput {
                r#type: i.r#type.clone(),
                received: i.seqs.received,
                written: written.get(name.as_str()).copied().unwrap_or(0),
                lost: i.seqs.lost,
                dropped: i.dropped,
                restarts: i.seqs.restarts,
                rate_hz: i.seqs.received as f64 / seconds.max(1e-9),
            };
            (name.clone(), input)
        })
        .collect();
    let received: u64 = inputs.values().map(|i| i.received).sum();
    let zero_loss = manifest.complete
        && manifest.undecodable == 0
        && inputs
            .values()
            .all(|i| i.lost == 0 && i.dropped == 0 && i.written == i.received);
    Ok(Soak {
        flow: flow_path.to_owned(),
        flow_file: file.to_owned(),
        run_dir: run.dir.clone(),
        seconds,
        undecodable: manifest.undecodable,
        files: manifest.files.len(),
        episodes: manifest.episodes.len(),
        complete: manifest.complete,
        messages_per_s: received as f64 / seconds.max(1e-9),
        bytes: watch::dir_bytes(&run.dir),
        // Up to the last message: not the stop, which is not recording.
        recorder: watch.usage(started_ns + SETTLE.as_nanos() as u64, manifest.updated_ns),
        inputs,
        zero_loss,
    })
}
