//! One bad dataflow per validation error (tests/fixtures/invalid): `hitl-flow check` must report
//! exactly the errors each file's `# expect: CODE LINE "text"` comments announce — code, line and
//! message — all in one run.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command};

use hitl_flow_e2e::*;

struct Expected {
    code: String,
    line: usize,
    text: String,
}

fn expectations(text: &str) -> Vec<Expected> {
    text.lines()
        .filter_map(|line| line.strip_prefix("# expect: "))
        .map(|rest| {
            let (code, rest) = rest.split_once(' ').unwrap();
            let (line, quoted) = rest.split_once(' ').unwrap();
            Expected {
                code: code.into(),
                line: line.parse().unwrap(),
                text: quoted.trim_matches('"').into(),
            }
        })
        .collect()
}

fn check(path: &Path) -> (bool, String) {
    let output = Command::new(bin()).arg("check").arg(path).output().unwrap();
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn every_invalid_fixture_reports_exactly_its_expected_errors() {
    let dir = repo().join("tests/fixtures/invalid");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 15, "fixtures missing in {}", dir.display());
    let mut codes = std::collections::BTreeSet::new();
    for file in &files {
        let expected = expectations(&std::fs::read_to_string(file).unwrap());
        assert!(
            !expected.is_empty(),
            "{}: no `# expect:` line",
            file.display()
        );
        let (ok, report) = check(file);
        assert!(!ok, "{} passed check", file.display());
        let headers: Vec<(&str, &str)> = report
            .lines()
            .zip(report.lines().skip(1))
            .filter(|(line, _)| line.starts_with("error["))
            .collect();
        assert_eq!(
            headers.len(),
            expected.len(),
            "{}: expected {} errors, got:\n{report}",
            file.display(),
            expected.len()
        );
        for want in &expected {
            let found = headers.iter().any(|(header, location)| {
                header.starts_with(&format!("error[{}]", want.code))
                    && header.contains(&want.text)
                    && location.contains(&format!("{}:{}:", file.display(), want.line))
            });
            assert!(
                found,
                "{}: no {} at line {} containing {:?} in:\n{report}",
                file.display(),
                want.code,
                want.line,
                want.text
            );
            codes.insert(want.code.clone());
        }
        assert!(report.contains("= see: docs/errors/"), "{report}");
    }
    for code in (1..=15).map(|n| format!("DF{n:03}")) {
        assert!(codes.contains(&code), "no fixture covers {code}");
        assert!(
            repo().join(format!("docs/errors/{code}.md")).is_file(),
            "docs/errors/{code}.md missing"
        );
    }
}

#[test]
fn hints_suggest_the_likely_fix() {
    let dir = repo().join("tests/fixtures/invalid");
    let (_, report) = check(&dir.join("df003_input_names_no_output.yaml"));
    assert!(
        report.contains("hint: did you mean 'ticker/tick'?"),
        "{report}"
    );
    let (_, report) = check(&dir.join("df006_unknown_kind.yaml"));
    assert!(report.contains("hint: did you mean 'ticker'?"), "{report}");
    let (_, report) = check(&dir.join("df007_unknown_param.yaml"));
    assert!(
        report.contains("known: count, payload_bytes, rate_hz, wait_for_subscribers_s"),
        "{report}"
    );
}

#[test]
fn shipped_dataflows_are_valid() {
    for entry in std::fs::read_dir(repo().join("dataflows")).unwrap() {
        let path = entry.unwrap().path();
        // The flows beside them record into dataflows/recordings/ (and replays leave nothing).
        if path.extension().is_none_or(|e| e != "yaml") {
            continue;
        }
        let (ok, report) = check(&path);
        assert!(ok, "{}:\n{report}", path.display());
        let first = std::fs::read_to_string(&path).unwrap();
        assert!(
            first.starts_with("# "),
            "{}: must open with a one-line comment saying what it shows",
            path.display()
        );
    }
}
