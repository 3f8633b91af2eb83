//! docs/arbiter.md and the code cannot drift: its transition table is `TRANSITIONS`, row for
//! row, and its state table names every state.

use hitl_op_arbiter::{State, Trigger, TRANSITIONS};

fn doc() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/arbiter.md");
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The body rows of the Markdown table whose header is exactly `header`, as trimmed cells
/// without backticks, with their line numbers.
fn table(doc: &str, header: &str) -> Vec<(usize, Vec<String>)> {
    let lines: Vec<&str> = doc.lines().collect();
    let start = lines
        .iter()
        .position(|l| l.trim() == header)
        .unwrap_or_else(|| panic!("docs/arbiter.md has no table `{header}`"));
    assert!(
        lines.get(start + 1).is_some_and(|l| l.starts_with("|--")),
        "`{header}` is not followed by a separator line"
    );
    lines[start + 2..]
        .iter()
        .enumerate()
        .take_while(|(_, l)| l.starts_with('|'))
        .map(|(i, l)| {
            let cells = l
                .trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().trim_matches('`').to_string())
                .collect();
            (start + 3 + i, cells)
        })
        .collect()
}

fn state(name: &str, line: usize) -> State {
    State::ALL
        .into_iter()
        .find(|s| s.name() == name)
        .unwrap_or_else(|| panic!("docs/arbiter.md:{line}: no state `{name}`"))
}

fn trigger(name: &str, line: usize) -> Trigger {
    Trigger::ALL
        .into_iter()
        .find(|t| t.name() == name)
        .unwrap_or_else(|| panic!("docs/arbiter.md:{line}: no trigger `{name}`"))
}

fn markdown(rows: &[(State, Trigger, State)]) -> String {
    rows.iter()
        .map(|(f, t, to)| format!("| {} | {} | {} |\n", f.name(), t.name(), to.name()))
        .collect()
}

#[test]
fn the_doc_lists_exactly_the_transitions() {
    let doc = doc();
    let rows: Vec<(State, Trigger, State)> = table(&doc, "| from | trigger | to |")
        .into_iter()
        .map(|(line, cells)| match cells.as_slice() {
            [from, why, to] => (state(from, line), trigger(why, line), state(to, line)),
            _ => panic!("docs/arbiter.md:{line}: not `| from | trigger | to |`"),
        })
        .collect();
    let missing: Vec<_> = TRANSITIONS.iter().filter(|r| !rows.contains(r)).collect();
    let extra: Vec<_> = rows.iter().filter(|r| !TRANSITIONS.contains(r)).collect();
    let fix = format!("the table should read:\n{}", markdown(TRANSITIONS));
    assert!(missing.is_empty(), "not in the doc: {missing:?}; {fix}");
    assert!(extra.is_empty(), "not in TRANSITIONS: {extra:?}; {fix}");
    assert_eq!(
        rows, TRANSITIONS,
        "same rows, another order (or twice); {fix}"
    );
}

#[test]
fn the_doc_describes_every_state_and_trigger() {
    let doc = doc();
    let states: Vec<State> = table(
        &doc,
        "| state | command (mode, source, velocity) | what happens |",
    )
    .into_iter()
    .map(|(line, cells)| state(&cells[0], line))
    .collect();
    assert_eq!(states, State::ALL);
    let triggers: Vec<Trigger> = table(&doc, "| trigger | condition |")
        .into_iter()
        .map(|(line, cells)| trigger(&cells[0], line))
        .collect();
    assert_eq!(triggers, Trigger::ALL);
}
