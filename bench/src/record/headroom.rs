//! Part 2 of `hitl-bench record`, the headroom: a flow of just a recorder (the shipped flow's, with
//! its params) and the synthetic load ([`super::load`]), which replays a stretch of a recording
//! of the nominal flow at k × its pace over real Zenoh; one window per k, stepping up until the
//! recorder loses something, then bisecting between the last clean k and the first lossy one.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_launch::spec::OperatorSpec;
use serde::Serialize;
use serde_json::{json, Map, Value};

use hitl_recording::runs;

use super::{
    load::LoadReport,
    sample::Sample,
    watch::{Usage, Watch},
};
use crate::flows::{self, Scratch, Up};

const LOAD: &str = "load";
const POLL: Duration = Duration::from_millis(500);
/// A step whose load published at less than this share of its k could not go faster.
const LOAD_KEPT_UP: f64 = 0.95;

/// How the steps go.
#[derive(Debug, Clone)]
pub struct Plan {
    pub factors: Vec<f64>,
    pub bisect: usize,
    pub window: Duration,
    pub port: u16,
    /// The disk's anchor (MB/s of a plain sequential write), to tell a slow disk from a busy CPU.
    pub disk_write_mb_s: f64,
    /// Keep each step's recording (`--keep`); else it is removed once counted, so that the
    /// steps at high k (a GB or more each) do not fill the disk.
    pub keep: bool,
}

#[derive(Debug, Serialize)]
pub struct Headroom {
    pub sample_file: PathBuf,
    pub span_s: f64,
    /// Per replayed channel: its type and rate at 1×.
    pub channels: BTreeMap<String, (String, f64)>,
    pub nominal_messages_per_s: f64,
    pub nominal_bytes_per_s: f64,
    /// Per type of the nominal flow (camera, IMU, control): its rate at 1× over the
    /// nominal rate. k × this is the step's multiple of the nominal flow for that stream.
    pub of_nominal: BTreeMap<String, f64>,
    pub steps: Vec<Step>,
    /// The highest multiple of the recorded pace (as achieved) with nothing lost.
    pub highest_zero_loss: Option<f64>,
    /// The same as a multiple of the nominal flow: the least over its streams.
    pub highest_zero_loss_nominal: Option<f64>,
    /// The first k that lost something, or that the load could not hold, and why.
    pub first_loss: Option<f64>,
    pub cause: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Step {
    pub factor: f64,
    /// What the load achieved: k × window / the time it took to send the window's messages.
    pub achieved: f64,
    pub seconds: f64,
    pub published: u64,
    pub written: u64,
    pub lost: u64,
    pub dropped: u64,
    /// Published but never seen by the recorder (before its first or after its last seq).
    pub unseen: u64,
    pub undecodable: u64,
    /// Whether the recorder finished in order (its last manifest says `complete`).
    pub complete: bool,
    pub late_max_ms: f64,
    pub recorder: Usage,
    pub load_cpu_pct: f64,
    pub zero_loss: bool,
    pub causes: Vec<String>,
    /// The machine's load average when the step ended.
    pub loadavg: String,
    pub run_dir: PathBuf,
    pub flow_file: PathBuf,
    pub inputs: BTreeMap<String, StepInput>,
}

#[derive(Debug, Clone, Serialize)]
pub struct StepInput {
    pub published: u64,
    pub received: u64,
    pub written: u64,
    pub lost: u64,
    pub dropped: u64,
    pub unseen: u64,
}

/// The file of `run_dir` to replay: the closed episode file with the most messages (the flow
/// flying), else any closed file with the most.
pub fn pick(run_dir: &Path) -> anyhow::Result<PathBuf> {
    let runs = runs::load(run_dir)?;
    let run = runs
        .last()
        .ok_or_else(|| anyhow::anyhow!("no run in {}", run_dir.display()))?;
    let messages = |f: &hitl_recording::manifest::FileEntry| -> u64 {
        f.written.iter().flatten().map(|(_, n)| n).sum()
    };
    let closed = run.manifest.files.iter().filter(|f| f.closed);
    let best = closed
        .max_by_key(|f| {
            let episode = f.role == hitl_recording::manifest::FileRole::Episode;
            (episode, messages(f))
        })
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no closed file to replay (a run the recorder finished: `complete: true`)",
                run.dir.display()
            )
        })?;
    Ok(run.dir.join(&best.name))
}

/// Runs the steps.
pub fn run(
    plan: &Plan,
    recorder: &OperatorSpec,
    sample: &Sample,
    span: Duration,
    scratch: &Scratch,
) -> anyhow::Result<Headroom> {
    let mut steps: Vec<Step> = Vec::new();
    let lossy = |step: &Step| !step.zero_loss || step.achieved < step.factor * LOAD_KEPT_UP;
    for &factor in &plan.factors {
        let step = step(plan, recorder, sample, span, factor, scratch)?;
        let stop = lossy(&step);
        steps.push(step);
        if stop {
            break;
        }
    }
    for _ in 0..plan.bisect {
        let good = steps
            .iter()
            .filter(|s| !lossy(s))
            .map(|s| s.factor)
            .fold(0.0, f64::max);
        let Some(bad) = steps
            .iter()
            .filter(|s| lossy(s) && s.factor > good)
            .map(|s| s.factor)
            .reduce(f64::min)
        else {
            break;
        };
        let mid = ((good + bad) / 2.0 * 10.0).round() / 10.0;
        if mid <= good || mid >= bad {
            break;
        }
        steps.push(step(plan, recorder, sample, span, mid, scratch)?);
    }
    steps.sort_by(|a, b| a.factor.total_cmp(&b.factor));
    let highest = steps
        .iter()
        .filter(|s| s.zero_loss)
        .map(|s| s.achieved)
        .reduce(f64::max);
    let first = steps.iter().find(|s| lossy(s));
    let of_nominal = of_nominal(sample);
    let least = of_nominal.values().copied().reduce(f64::min);
    Ok(Headroom {
        highest_zero_loss_nominal: highest.zip(least).map(|(k, least)| k * least),
        of_nominal,
        sample_file: sample.file.clone(),
        span_s: sample.span_ns as f64 / 1e9,
        channels: sample
            .channels
            .iter()
            .enumerate()
            .map(|(i, c)| (c.topic.clone(), (c.type_name.clone(), sample.rate_hz(i))))
            .collect(),
        nominal_messages_per_s: sample.messages_per_s(),
        nominal_bytes_per_s: sample.bytes_per_s(),
        highest_zero_loss: highest,
        first_loss: first.map(|s| s.factor),
        cause: first.map(|s| s.causes.join("; ")),
        steps,
    })
}

/// Per nominal stream present in the sample: its rate at 1× / the nominal rate.
fn of_nominal(sample: &Sample) -> BTreeMap<String, f64> {
    super::NOMINAL_HZ
        .iter()
        .filter_map(|(type_name, hz)| {
            let rate = (0..sample.channels.len())
                .filter(|&i| sample.channels[i].type_name == *type_name)
                .map(|i| sample.rate_hz(i))
                .reduce(f64::max)?;
            Some(((*type_name).to_owned(), rate / hz))
        })
        .collect()
}

/// The flow of one step: the load and the recorder on `"**"`.
fn flow(
    recorder: &OperatorSpec,
    sample: &Sample,
    span: Duration,
    factor: f64,
    window: Duration,
    dir: &Path,
    report: &Path,
) -> anyhow::Result<Value> {
    let outputs: Map<String, Value> = sample
        .channels
        .iter()
        .map(|c| (c.output.clone(), json!(c.type_name)))
        .collect();
    let load = json!({
        "run": [
            crate::exe::bench()?.display().to_string(),
            "record-load",
            "--sample", sample.file.display().to_string(),
            "--span-s", span.as_secs_f64().to_string(),
            "--factor", factor.to_string(),
            "--seconds", window.as_secs_f64().to_string(),
            "--report", report.display().to_string(),
        ],
        "outputs": outputs,
    });
    let (mode, queue) = recorder
        .inputs
        .first()
        .map_or((None, None), |i| (i.mode, i.queue));
    let mut params = recorder.params.clone();
    if !params.is_object() {
        params = json!({});
    }
    params["dir"] = json!(dir.display().to_string());
    let recorder = json!({
        "op": "recorder",
        "inputs": { "all": flows::input("**", mode, queue) },
        "params": params,
    });
    Ok(json!({
        "name": "bench-record",
        "operators": { LOAD: load, "recorder": recorder },
    }))
}

fn step(
    plan: &Plan,
    recorder: &OperatorSpec,
    sample: &Sample,
    span: Duration,
    factor: f64,
    scratch: &Scratch,
) -> anyhow::Result<Step> {
    let name = format!("headroom-{factor}x");
    let dir = scratch.path(&name);
    let report_path = scratch.path(&format!("{name}.json"));
    let file = scratch.path(&format!("{name}.yaml"));
    let window = plan.window;
    flows::write(
        &file,
        &flow(recorder, sample, span, factor, window, &dir, &report_path)?,
    )?;
    eprintln!("headroom: {factor}× for {:.0} s…", window.as_secs_f64());
    let budget = window + Duration::from_secs(90);
    let mut up = Up::start_with_grace(&file, plan.port, LOAD, budget, super::GRACE_S)?;
    let recorder_pid = up.pid_of("recorder", Duration::from_secs(30))?;
    let load_pid = up.pid_of(LOAD, Duration::from_secs(30))?;
    let mut recorder_watch = Watch::new(recorder_pid, &dir);
    let mut load_watch = Watch::new(load_pid, &scratch.path("nothing"));
    let begun = Instant::now();
    while up.exited()?.is_none() {
        recorder_watch.poll();
        load_watch.poll();
        anyhow::ensure!(
            begun.elapsed() < budget + Duration::from_secs(30),
            "the step did not end; the end of its log:\n{}",
            up.tail()
        );
        std::thread::sleep(POLL);
    }
    up.wait(Duration::ZERO)?;
    let text = std::fs::read_to_string(&report_path).with_context(|| {
        format!(
            "the load wrote no report; the end of the log:\n{}",
            up.tail()
        )
    })?;
    let load: LoadReport = serde_json::from_str(&text)
        .with_context(|| format!("bad report in {}", report_path.display()))?;
    let runs = runs::load(&dir)?;
    anyhow::ensure!(
        runs.len() == 1,
        "{} runs in {}: the recorder restarted",
        runs.len(),
        dir.display()
    );
    let manifest = &runs[0].manifest;
    let mut written: BTreeMap<&str, u64> = BTreeMap::new();
    for entry in &manifest.files {
        for (input, n) in entry.written.iter().flatten() {
            *written.entry(input.as_str()).or_default() += n;
        }
    }
    let inputs: BTreeMap<String, StepInput> = load
        .published
        .iter()
        .map(|(output, &published)| {
            let input = format!("{LOAD}/{output}");
            let seen = manifest.inputs.get(&input).cloned().unwrap_or_default();
            let received = seen.seqs.received;
            let step = StepInput {
                published,
                received,
                written: written.get(input.as_str()).copied().unwrap_or(0),
                lost: seen.seqs.lost,
                dropped: seen.dropped,
                unseen: published.saturating_sub(received.saturating_add(seen.seqs.lost)),
            };
            (input, step)
        })
        .collect();
    let sum = |f: fn(&StepInput) -> u64| inputs.values().map(f).sum::<u64>();
    let (published, written) = (sum(|i| i.published), sum(|i| i.written));
    let seconds = load.ended_ns.saturating_sub(load.started_ns) as f64 / 1e9;
    let achieved = factor * window.as_secs_f64() / seconds.max(1e-9);
    let usage = recorder_watch.usage(load.started_ns, load.ended_ns);
    let load_cpu_pct = load_watch.usage(load.started_ns, load.ended_ns).cpu_pct;
    let zero_loss =
        manifest.complete && manifest.undecodable == 0 && published > 0 && written == published;
    let mut step = Step {
        factor,
        achieved,
        seconds,
        published,
        written,
        lost: sum(|i| i.lost),
        dropped: sum(|i| i.dropped),
        unseen: sum(|i| i.unseen),
        undecodable: manifest.undecodable,
        complete: manifest.complete,
        late_max_ms: load.late_max_ms,
        recorder: usage,
        load_cpu_pct,
        zero_loss,
        causes: Vec::new(),
        loadavg: super::watch::loadavg(),
        run_dir: runs[0].dir.clone(),
        flow_file: file.clone(),
        inputs,
    };
    step.causes = causes(
        plan,
        &step,
        &std::fs::read_to_string(file.with_extension("log")).unwrap_or_default(),
    );
    if !plan.keep {
        let _ = std::fs::remove_dir_all(&dir);
    }
    eprintln!(
        "headroom: {factor}× (achieved {achieved:.2}×): {published} published, {written} written, \
         {} lost, {} dropped, {} unseen; recorder {:.0} % CPU (loop {:.0} %, writer {:.0} %), load \
         {:.0} %; load average {}{}",
        step.lost,
        step.dropped,
        step.unseen,
        usage.cpu_pct,
        usage.main_pct,
        usage.writer_pct,
        load_cpu_pct,
        step.loadavg,
        if step.causes.is_empty() {
            String::new()
        } else {
            format!(" — {}", step.causes.join("; "))
        }
    );
    Ok(step)
}

/// Why a step lost what it lost, from its counts, its CPU figures against the machine's cores,
/// its write rate against the disk's anchor, and the warnings the recorder and the SDK logged
/// (operators/recorder/src/shell.rs, sdk/src/events.rs).
fn causes(plan: &Plan, step: &Step, log: &str) -> Vec<String> {
    let lines = |needle: &str| log.lines().filter(|l| l.contains(needle)).count();
    // The three inputs that lost the most, and how many inputs lost anything.
    let which = |count: fn(&StepInput) -> u64| -> String {
        let mut named: Vec<(&String, u64)> = step
            .inputs
            .iter()
            .map(|(name, i)| (name, count(i)))
            .filter(|(_, n)| *n > 0)
            .collect();
        named.sort_by_key(|(_, n)| std::cmp::Reverse(*n));
        let total: u64 = named.iter().map(|(_, n)| n).sum();
        let top: Vec<String> = named
            .iter()
            .take(3)
            .map(|(name, n)| format!("{name} {n}"))
            .collect();
        let more = if named.len() > 3 { ", …" } else { "" };
        format!(
            "{total} from {} inputs ({}{more})",
            named.len(),
            top.join(", ")
        )
    };
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let r = &step.recorder;
    let mut causes = Vec::new();
    if !step.complete {
        causes.push(format!(
            "the recorder did not finish writing within {} s of the stop (killed): the counts \
             are its last manifest's",
            super::GRACE_S
        ));
    }
    if step.achieved < step.factor * LOAD_KEPT_UP {
        causes.push(format!(
            "the load could not publish faster than {:.2}× (it used {:.0} % of a core)",
            step.achieved, step.load_cpu_pct
        ));
    }
    if step.dropped > 0 {
        let why = if r.writer_pct >= 85.0 {
            "the writer is CPU-bound (JSON, base64 and zstd of every message)".to_owned()
        } else {
            format!(
                "the writer (with zstd's workers) got {:.0} % of a core: the {cores} cores were taken (recorder \
                 {:.0} %, load {:.0} %, load average {})",
                r.writer_pct, r.cpu_pct, step.load_cpu_pct, step.loadavg
            )
        };
        causes.push(format!(
            "the writer's queue was full, {} dropped: {why}; the disk took {:.1} MB/s of the \
             {:.0} MB/s it can",
            which(|i| i.dropped),
            r.bytes_per_s / 1e6,
            plan.disk_write_mb_s
        ));
    }
    if step.lost > 0 {
        if lines("queue full, dropped") > 0 {
            causes.push(format!(
                "the recorder's input queues overflowed, {} lost: its loop fell behind (loop \
                 {:.0} %, recorder {:.0} %, load {:.0} % of a core, on {cores} cores)",
                which(|i| i.lost),
                r.main_pct,
                r.cpu_pct,
                step.load_cpu_pct,
            ));
        } else {
            causes.push(format!(
                "{} lost before the recorder's queues: Zenoh dropped them (images are droppable: \
                 congestion control drops a frame the link has no room for; load average {})",
                which(|i| i.lost),
                step.loadavg
            ));
        }
    }
    if step.unseen > 0 {
        causes.push(format!(
            "{} never seen (before the recorder's first message or after its last)",
            step.unseen
        ));
    }
    if lines("writing failed") > 0 {
        causes.push("a write failed (disk full?)".into());
    }
    if step.undecodable > 0 {
        causes.push(format!("{} undecodable", step.undecodable));
    }
    causes
}
