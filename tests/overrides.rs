//! `--set`, `--params` and `--var` from the command line (docs/dataflow.md#overrides): checked
//! like the file, named as the command line in errors, applied to what runs, and kept with the
//! recording (read back by the independent Python `mcap` package).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command, time::Duration};

use hitl_flow_e2e::{events::UpEvents, *};

fn hitl_flow(args: &[&str]) -> (bool, String) {
    let output = Command::new(bin()).args(args).output().unwrap();
    (output.status.success(), output_text(&output))
}

#[test]
fn a_bad_model_from_the_command_line_is_df007_naming_the_command_line() {
    let flow = repo().join("dataflows/sim-goto-tag.yaml");
    let flow = flow.to_str().unwrap();
    let (ok, output) = hitl_flow(&["check", flow, "--local", "--set", "policy.model=nope.onnx"]);
    assert!(!ok, "{output}");
    assert!(output.contains("error[DF007]"), "{output}");
    assert!(
        output.contains("--> --set policy.model (command line)"),
        "{output}"
    );
    let (ok, output) = hitl_flow(&["check", flow, "--local", "--set", "polcy.model=x.onnx"]);
    assert!(!ok, "{output}");
    assert!(
        output.contains("error[DF016]: the flow has no operator 'polcy'"),
        "{output}"
    );
    assert!(output.contains("did you mean 'policy'?"), "{output}");
    // The same flow without the override is fine: the error was the override's.
    let (ok, output) = hitl_flow(&["check", flow, "--local", "--set", "sim.seed=3"]);
    assert!(ok, "{output}");
}

#[test]
fn vars_and_a_params_file_reach_the_operators_and_print_env_says_so() {
    let dir = temp_dir("overrides-vars");
    let flow = write(
        &dir,
        "flow.yaml",
        "name: vars-flow
vars:
  rate: 5
  label:
operators:
  ticker:
    op: ticker
    params: { rate_hz: '${rate}' }
  echo:
    run: [sh, -c, 'exit 0']
    params: { note: 'tick-${label}' }
",
    );
    let flow = flow.to_str().unwrap();
    // A variable without a default must be given.
    let (ok, output) = hitl_flow(&["check", flow, "--local"]);
    assert!(!ok && output.contains("error[DF017]"), "{output}");
    let params = write(&dir, "params.yaml", "ticker:\n  rate_hz: 8\n");
    let (ok, output) = hitl_flow(&[
        "up",
        flow,
        "--print-env",
        "--var",
        "label=a",
        "--params",
        params.to_str().unwrap(),
    ]);
    assert!(ok, "{output}");
    assert!(output.contains("# override: --var label=a"), "{output}");
    assert!(output.contains(r#""echo":{"note":"tick-a"}"#), "{output}");
    // The params file wins over the flow's `${rate}`, and it is listed.
    assert!(output.contains(r#""ticker":{"rate_hz":8}"#), "{output}");
    assert!(output.contains("HITL_FLOW_OVERRIDES="), "{output}");
}

#[test]
fn up_with_set_records_where_it_was_told_and_the_recording_says_why() {
    let dir = temp_dir("overrides-up");
    let runs = dir.join("runs");
    let runs_arg = runs.to_str().unwrap().to_owned();
    let flow = repo().join("dataflows/sim-goto-tag.yaml");
    let mut up = UpEvents::start(&[
        "up",
        flow.to_str().unwrap(),
        "--set",
        &format!("recorder.dir={runs_arg}"),
        "--set",
        "sim.seed=3",
        "--episodes",
        "1",
        "--timeout",
        "240",
    ]);
    let status = up.wait_exit(Duration::from_secs(270));
    let output = up.output();
    assert!(status.success(), "{output}");
    let run = only_run(&runs);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        manifest["overrides"],
        serde_json::json!([format!("--set recorder.dir={runs_arg}"), "--set sim.seed=3"]),
        "{manifest:#}"
    );
    let episode = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["role"] == "episode")
        .unwrap_or_else(|| panic!("no episode file: {manifest:#}"));
    let file = run.join(episode["name"].as_str().unwrap());
    let check = Command::new(python())
        .arg(repo().join("tests/python/overrides_check.py"))
        .args([file.to_str().unwrap(), &runs_arg, "3"])
        .output()
        .unwrap();
    assert!(check.status.success(), "{}", output_text(&check));
}

/// The one run directory `up` made under `runs`.
fn only_run(runs: &Path) -> std::path::PathBuf {
    let entries: Vec<_> = std::fs::read_dir(runs)
        .unwrap_or_else(|e| panic!("{runs:?}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(entries.len(), 1, "{entries:?}");
    entries.into_iter().next().unwrap()
}

/// The `hitl-flow` lines of a page's first ```sh block after `heading` (comments cut).
fn doc_commands(page: &str, heading: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(repo().join(page)).unwrap();
    let section = text
        .split(heading)
        .nth(1)
        .unwrap_or_else(|| panic!("{page}: no {heading}"));
    let block = section
        .split("```sh\n")
        .nth(1)
        .unwrap()
        .split("```")
        .next()
        .unwrap();
    block
        .lines()
        .map(|line| line.split('#').next().unwrap().trim())
        .filter(|line| line.starts_with("hitl-flow "))
        .map(|line| line.split_whitespace().skip(1).map(str::to_owned).collect())
        .collect()
}

#[test]
fn the_documented_examples_do_what_the_docs_say() {
    let run = |args: &[String]| {
        let output = Command::new(bin())
            .current_dir(repo())
            .args(args)
            .output()
            .unwrap();
        (output.status.success(), output_text(&output))
    };
    let working = doc_commands("docs/dataflow.md", "## Overrides");
    assert_eq!(working.len(), 3, "{working:?}");
    for args in working {
        let (ok, output) = run(&args);
        assert!(ok, "hitl-flow {}: {output}", args.join(" "));
    }
    let refused = doc_commands("docs/errors/DF016.md", "Examples that trigger it");
    assert_eq!(refused.len(), 4, "{refused:?}");
    for args in refused {
        let (ok, output) = run(&args);
        assert!(
            !ok && output.contains("error[DF016]"),
            "hitl-flow {}: {output}",
            args.join(" ")
        );
    }
}
