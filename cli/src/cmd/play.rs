//! `hitl-flow play RUN_DIR --replace OP...`: a recorded run replayed into its own flow — each
//! replaced operator stands in as a `player` of what it recorded, everything else runs live —
//! so a detector or a policy is re-run on what really flew (docs/recording.md).

mod source;
mod yaml;

use std::{
    path::{Path, PathBuf},
    process::ExitCode,
};

use anyhow::Context;
use clap::{Args as _, FromArgMatches as _};
use hitl_launch::spec::{self, Dataflow, Exec, OperatorSpec, OutputDecl};
use serde_json::json;

/// Replay a recorded run into its flow: the replaced operators play back what they recorded.
///
/// Takes the run's own flow (the dataflow.yaml the recorder attached, or --flow FILE) and puts a
/// `player` in the place of each --replace OPERATOR: it publishes that operator's recorded
/// outputs (types from the recording's channels) at their recorded pace, stamps moved to now,
/// while every other operator runs for real on them. The flow is named `<name>-replay`, so it
/// never meets a live flow, and is written as a hidden file beside the original flow file (its
/// relative paths still resolve), run with `up --until` the first player, and removed.
///
/// Arguments after `--` go to `up` (`-- --timeout 60 --port 7460`).
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow play dataflows/recordings/RUN --replace sim --replace expert   # re-run the detector, the policy, the arbiter\n  \
    hitl-flow play RUN --replace sim --episodes 2,3 --speed 2\n  \
    hitl-flow play RUN --replace sim --set apriltag.quad_decimate=1   # re-run the detector with another param\n  \
    hitl-flow play RUN --replace sim --flow my-detector-test.yaml --dry-run  # print the flow it would run")]
pub struct Args {
    /// The recorded run: a directory with a manifest.json and its .mcap files.
    #[arg(value_name = "RUN_DIR")]
    run: PathBuf,
    /// An operator of the flow to stand in for with a player of its recorded outputs. Repeatable.
    #[arg(long, value_name = "OPERATOR", required = true)]
    replace: Vec<String>,
    /// The flow to replay into instead of the one inside the recording; relative paths in it
    /// resolve against its directory.
    #[arg(long, value_name = "FILE")]
    flow: Option<PathBuf>,
    /// Replay speed, in (0, 100]: 2 plays twice as fast.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    speed: f64,
    /// Only these episodes' files, in the manifest's order (e.g. 2,3).
    #[arg(long, value_name = "N,M", value_delimiter = ',')]
    episodes: Vec<u64>,
    /// Print the flow that would run, and run nothing.
    #[arg(long)]
    dry_run: bool,
    /// `--set`, `--params`, `--var`: change the flow replayed into (a detector's threshold, the
    /// model) before the players are put in.
    #[command(flatten)]
    overrides: super::overrides::OverrideArgs,
    /// Options for `up` (after `--`).
    #[arg(last = true, value_name = "UP_OPTIONS")]
    up: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.speed > 0.0 && args.speed <= 100.0,
        "--speed {}: must be in (0, 100]",
        args.speed
    );
    let episodes = (!args.episodes.is_empty()).then_some(args.episodes.as_slice());
    let files =
        hitl_recording::read::files(&args.run, episodes).map_err(|e| anyhow::anyhow!("{e}"))?;
    let topics = hitl_recording::read::topics(&files).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (text, original) = match &args.flow {
        Some(file) => (
            std::fs::read_to_string(file)
                .with_context(|| format!("--flow {}: cannot read it", file.display()))?,
            file.clone(),
        ),
        None => source::recorded_flow(&files)?,
    };
    let overrides = args
        .overrides
        .overrides(&original)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut dataflow = spec::parse_str_with(&original, &text, &overrides)
        .map_err(|e| anyhow::anyhow!("the flow to replay into does not parse:\n{e}"))?;
    let run = std::path::absolute(&args.run).unwrap_or_else(|_| args.run.clone());
    for id in &args.replace {
        replace(&mut dataflow, id, &topics, &run, args.speed, episodes)?;
    }
    dataflow.name = format!("{}-replay", dataflow.name);
    let text = yaml::to_yaml(&yaml::flow_value(&dataflow));
    let text = format!(
        "# {} replayed from {}: {} stand(s) in as player(s) (hitl-flow play)\n{text}",
        dataflow.name.trim_end_matches("-replay"),
        run.display(),
        args.replace.join(", ")
    );
    if args.dry_run {
        print!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    let dir = match original.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
        _ => PathBuf::from("."),
    };
    anyhow::ensure!(
        dir.is_dir(),
        "the flow was recorded at {}, whose directory is gone: give the flow with --flow FILE",
        original.display()
    );
    let file = Hidden::write(&dir, &dataflow.name, &text)?;
    let mut argv: Vec<String> = vec!["up".into(), file.0.display().to_string()];
    if !args
        .up
        .iter()
        .any(|a| a == "--until" || a.starts_with("--until="))
    {
        argv.extend(["--until".into(), args.replace[0].clone()]);
    }
    argv.extend(args.up.iter().cloned());
    let command = super::up::Args::augment_args(clap::Command::new("up"));
    let matches = command
        .try_get_matches_from(&argv)
        .map_err(|e| anyhow::anyhow!("options after `--` are `up`'s: {e}"))?;
    let up = super::up::Args::from_arg_matches(&matches).map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!(
        "replaying {} into {} ({} file(s), speed {})",
        run.display(),
        dataflow.name,
        files.len(),
        args.speed
    );
    super::up::run(up)
}

/// Puts a player of `id`'s recorded outputs in the place of operator `id`.
fn replace(
    dataflow: &mut Dataflow,
    id: &str,
    topics: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
    run: &Path,
    speed: f64,
    episodes: Option<&[u64]>,
) -> anyhow::Result<()> {
    let ids: Vec<String> = dataflow.operators.iter().map(|o| o.id.clone()).collect();
    let Some(op) = dataflow.operators.iter_mut().find(|o| o.id == id) else {
        anyhow::bail!(
            "--replace {id}: the flow has no operator '{id}' (its operators: {})",
            ids.join(", ")
        );
    };
    let prefix = format!("/{id}/");
    let outputs: Vec<OutputDecl> = topics
        .iter()
        .filter_map(|(topic, types)| {
            let name = topic.strip_prefix(&prefix).filter(|n| !n.contains('/'))?;
            // A topic recorded as two types cannot be one output; the player would refuse it.
            let ty = (types.len() == 1)
                .then(|| types.iter().next().cloned())
                .flatten()?;
            Some(OutputDecl {
                name: name.to_owned(),
                r#type: Some(ty),
                loc: op.loc,
            })
        })
        .collect();
    anyhow::ensure!(
        !outputs.is_empty(),
        "--replace {id}: the recording has nothing of '{id}' (no {prefix}... topics; it has: {})",
        hitl_recording::read::describe(topics)
    );
    let mut params = json!({ "recording": run.display().to_string(), "speed": speed });
    if let Some(episodes) = episodes {
        params["episodes"] = json!(episodes);
    }
    *op = OperatorSpec {
        exec: Exec::Builtin("player".into()),
        inputs: Vec::new(),
        outputs,
        params,
        restart: Default::default(),
        critical: false,
        control_path: None,
        self_check: false,
        env: Default::default(),
        ..op.clone()
    };
    Ok(())
}

/// The flow file `play` writes and removes when it is done (also on an error).
struct Hidden(PathBuf);

impl Hidden {
    fn write(dir: &Path, name: &str, text: &str) -> anyhow::Result<Self> {
        let path = dir.join(format!(".{name}.{}.yaml", std::process::id()));
        std::fs::write(&path, text)
            .with_context(|| format!("cannot write the replay's flow to {}", path.display()))?;
        Ok(Hidden(path))
    }
}

impl Drop for Hidden {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}
