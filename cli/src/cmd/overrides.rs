//! `--set`, `--params` and `--var`: the flow changed from the command line, for `up`, `check`,
//! `graph` and `play` alike (docs/dataflow.md#overrides).

use std::path::{Path, PathBuf};

use hitl_launch::spec::{Diagnostic, Diagnostics, Overrides};

/// The override flags every command that reads a flow takes.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct OverrideArgs {
    /// Set an operator's param, OP.PARAM=VALUE (a field inside it: OP.PARAM.FIELD=VALUE). The
    /// value is YAML, as in the file: `--set policy.model=new.onnx --set sim.seed=2`. Applied
    /// after --params, in order; every check of the file applies. Relative paths resolve against
    /// the flow file's directory, as in the file. Repeatable.
    #[arg(long = "set", value_name = "OP.PARAM=VALUE")]
    pub set: Vec<String>,
    /// A YAML file of params, `OPERATOR: { PARAM: VALUE }`, merged over the flow's field by field
    /// (`hitl-flow param dump` writes one). Repeatable; later files win.
    #[arg(long = "params", value_name = "FILE")]
    pub params: Vec<PathBuf>,
    /// Give one of the flow's `vars:` a value, NAME=VALUE (YAML); `${NAME}` in the flow takes
    /// it. Repeatable.
    #[arg(long = "var", value_name = "NAME=VALUE")]
    pub vars: Vec<String>,
}

impl OverrideArgs {
    /// The overrides, or every mistake in them (each names the flag it is in).
    pub fn overrides(&self, flow: &Path) -> Result<Overrides, Diagnostics> {
        let mut overrides = Overrides::none();
        let mut errors: Vec<Diagnostic> = Vec::new();
        for file in &self.params {
            errors.extend(overrides.params_file(file).err());
        }
        for set in &self.set {
            errors.extend(overrides.set(set).err());
        }
        for var in &self.vars {
            errors.extend(overrides.var(var).err());
        }
        match errors.is_empty() {
            true => Ok(overrides),
            false => Err(Diagnostics::new(flow, "", errors)),
        }
    }
}
