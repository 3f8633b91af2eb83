//! The docs show code that CI builds and runs: the operator examples in docs/operators.md are the
//! files sdk/examples/doubler.rs, sdk/examples/events.rs and examples/python/events.py,
//! and the `hitl-flow` commands
//! in the docs exist.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::process::Command;

use hitl_flow_e2e::*;

#[test]
fn operator_guide_shows_the_example_that_ci_builds() {
    let guide = std::fs::read_to_string(repo().join("docs/operators.md")).unwrap();
    let example = std::fs::read_to_string(repo().join("sdk/examples/doubler.rs")).unwrap();
    assert!(
        guide.contains(example.trim()),
        "docs/operators.md must contain sdk/examples/doubler.rs verbatim"
    );
    let code_lines = example
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with("//"))
        .count();
    assert!(
        code_lines <= 22,
        "the example operator should stay about 20 lines, is {code_lines}"
    );
}

#[test]
fn operator_guide_shows_the_rust_event_loop_example_that_ci_builds() {
    let guide = std::fs::read_to_string(repo().join("docs/operators.md")).unwrap();
    let example = std::fs::read_to_string(repo().join("sdk/examples/events.rs")).unwrap();
    assert!(
        guide.contains(example.trim()),
        "docs/operators.md must contain sdk/examples/events.rs verbatim"
    );
}

#[test]
fn operator_guide_shows_the_rejects_example_that_the_doc_tests_run() {
    let guide = std::fs::read_to_string(repo().join("docs/operators.md")).unwrap();
    let source = std::fs::read_to_string(repo().join("sdk/src/rejects.rs")).unwrap();
    // The doc comment's example, without its `/// ` prefixes, indented as in the guide's list.
    let example: String = source
        .lines()
        .skip_while(|l| *l != "/// ```")
        .skip(1)
        .take_while(|l| *l != "/// ```")
        .map(|l| {
            let code = l.strip_prefix("///").unwrap_or(l);
            let code = code.strip_prefix(' ').unwrap_or(code);
            if code.is_empty() {
                "\n".to_owned()
            } else {
                format!("  {code}\n")
            }
        })
        .collect();
    assert!(
        guide.contains(&example),
        "docs/operators.md must show the example of sdk/src/rejects.rs:\n{example}"
    );
}

#[test]
fn operator_guide_shows_the_python_event_loop_example() {
    let guide = std::fs::read_to_string(repo().join("docs/operators.md")).unwrap();
    let example = std::fs::read_to_string(repo().join("examples/python/events.py")).unwrap();
    // The code after the module docstring, verbatim.
    let code = example.split_once("\"\"\"\n\n").unwrap().1.trim();
    assert!(
        guide.contains(code),
        "docs/operators.md must contain the code of examples/python/events.py verbatim"
    );
}

/// The subcommands `hitl-flow --help` lists.
fn subcommands() -> Vec<String> {
    let output = Command::new(bin()).arg("--help").output().unwrap();
    let help = String::from_utf8(output.stdout).unwrap();
    let listed = help
        .split("Commands:\n")
        .nth(1)
        .unwrap()
        .split("\n\n")
        .next()
        .unwrap();
    listed
        .lines()
        // A command's line starts with two spaces and its name; a wrapped summary with more.
        .filter(|line| line.starts_with("  ") && !line.starts_with("   "))
        .filter_map(|line| line.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_owned)
        .collect()
}

#[test]
fn every_subcommand_has_help_and_is_documented() {
    let subs = subcommands();
    assert!(subs.len() >= 10, "{subs:?}");
    let mut docs = std::fs::read_to_string(repo().join("README.md")).unwrap();
    for entry in std::fs::read_dir(repo().join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            docs.push_str(&std::fs::read_to_string(&path).unwrap());
        }
    }
    for sub in &subs {
        let output = Command::new(bin()).args([sub, "--help"]).output().unwrap();
        assert!(output.status.success(), "hitl-flow {sub} --help failed");
        assert!(
            docs.contains(&format!("hitl-flow {sub}")),
            "`hitl-flow {sub}` is in no page of docs/ nor in the README: document it"
        );
    }
}

#[test]
fn every_shipped_dataflow_checks() {
    // dataflows/devices/ holds flows of kinds built in only with a cargo feature (a camera);
    // each device's own test checks them with that build (tests/camera.rs).
    for entry in std::fs::read_dir(repo().join("dataflows")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "yaml") {
            let output = Command::new(bin())
                .arg("check")
                .arg(&path)
                .output()
                .unwrap();
            assert!(
                output.status.success(),
                "{}: {}",
                path.display(),
                String::from_utf8_lossy(&output.stderr)
            );
        }
    }
}

#[test]
fn published_dataflow_schema_is_current() {
    let output = Command::new(bin())
        .args(["schema", "dataflow"])
        .output()
        .unwrap();
    let published = std::fs::read_to_string(repo().join("docs/dataflow.schema.json")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&output.stdout).trim(),
        published.trim(),
        "docs/dataflow.schema.json is stale: run `hitl-flow schema dataflow > docs/dataflow.schema.json`"
    );
}

#[test]
fn graph_draws_every_edge() {
    let example = repo().join("dataflows/example.yaml");
    let mermaid = Command::new(bin())
        .arg("graph")
        .arg(&example)
        .output()
        .unwrap();
    let mermaid = String::from_utf8_lossy(&mermaid.stdout);
    assert!(
        mermaid.contains("ticker -- \"tick → tick\" --> relay"),
        "{mermaid}"
    );
    let dot = Command::new(bin())
        .arg("graph")
        .arg(&example)
        .args(["--format", "dot"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&dot.stdout).contains("\"relay\" -> \"sink\""));
}

#[test]
fn printing_tools_end_quietly_when_the_reader_goes_away() {
    // `hitl-flow op --list | head -0`: the reader is gone before the tool writes a byte (the pipe
    // is closed right after spawning, long before the process is up); no panic about it.
    for args in [
        &["op", "--list"][..],
        &["schema", "dataflow"][..],
        &["check", "dataflows/example.yaml"][..],
    ] {
        let mut child = Command::new(bin())
            .args(args)
            .current_dir(repo())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let output = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// The `no_run` doc example of `source` (under sdk/src), as the guide shows it.
fn doc_example(source: &str) -> String {
    let source = std::fs::read_to_string(repo().join("sdk/src").join(source)).unwrap();
    source
        .lines()
        .skip_while(|l| *l != "/// ```no_run")
        .skip(1)
        .take_while(|l| *l != "/// ```")
        .map(|l| {
            let code = l.strip_prefix("///").unwrap_or(l);
            format!("{}\n", code.strip_prefix(' ').unwrap_or(code))
        })
        .collect()
}

#[test]
fn operator_guide_shows_the_provenance_and_fresh_input_examples_the_doc_tests_build() {
    let guide = std::fs::read_to_string(repo().join("docs/operators.md")).unwrap();
    for (source, shows) in [("output.rs", "send_from"), ("fresh_input.rs", "admit")] {
        let example = doc_example(source);
        assert!(example.contains(shows), "{example}");
        assert!(
            guide.contains(&format!("```rust\n{example}```")),
            "docs/operators.md must show the example of sdk/src/{source}:\n{example}"
        );
    }
}
