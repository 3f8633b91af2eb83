//! The dataflow as a diagram: Mermaid (renders in GitHub and most Markdown viewers) or Graphviz DOT.

use super::model::{Dataflow, Exec};

fn label(exec: &Exec) -> String {
    match exec {
        Exec::Builtin(kind) => format!("op: {kind}"),
        Exec::Run(words) => format!("run: {}", words.first().map_or("", String::as_str)),
    }
}

pub fn to_mermaid(dataflow: &Dataflow) -> String {
    let mut out = format!("%% dataflow {}\nflowchart LR\n", dataflow.name);
    for op in &dataflow.operators {
        let shape = if op.critical {
            ("{{", "}}")
        } else {
            ("[", "]")
        };
        out += &format!(
            "  {}{}\"{}<br/><small>{}</small>\"{}\n",
            op.id,
            shape.0,
            op.id,
            label(&op.exec),
            shape.1
        );
    }
    for op in &dataflow.operators {
        for input in &op.inputs {
            out += &format!(
                "  {} -- \"{} → {}\" --> {}\n",
                input.from_operator, input.from_output, input.name, op.id
            );
        }
    }
    out
}

pub fn to_dot(dataflow: &Dataflow) -> String {
    let mut out = format!(
        "digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box];\n",
        dataflow.name
    );
    for op in &dataflow.operators {
        let style = if op.critical {
            ", style=bold, peripheries=2"
        } else {
            ""
        };
        out += &format!(
            "  \"{}\" [label=\"{}\\n{}\"{style}];\n",
            op.id,
            op.id,
            label(&op.exec)
        );
    }
    for op in &dataflow.operators {
        for input in &op.inputs {
            out += &format!(
                "  \"{}\" -> \"{}\" [label=\"{} → {}\"];\n",
                input.from_operator, op.id, input.from_output, input.name
            );
        }
    }
    out + "}\n"
}
