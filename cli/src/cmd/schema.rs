use std::process::ExitCode;

/// Print JSON Schemas: of the dataflow file (for editor completion) or of a message type.
///
/// `hitl-flow schema dataflow > docs/dataflow.schema.json`; `hitl-flow schema Tick`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// `dataflow`, or a message type name (`hitl-flow schema --list`).
    #[arg(required_unless_present = "list")]
    what: Option<String>,
    /// List the message types.
    #[arg(long)]
    list: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if args.list {
        for name in hitl_schemas::registry::names() {
            println!("{name}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    let what = args.what.unwrap_or_default();
    let schema = if what == "dataflow" {
        hitl_launch::spec::dataflow_json_schema()
    } else {
        hitl_schemas::registry::lookup(&what)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "unknown message type '{what}'; `hitl-flow schema --list` lists them"
                )
            })?
            .json_schema()
    };
    println!("{}", serde_json::to_string_pretty(&schema)?);
    Ok(ExitCode::SUCCESS)
}
