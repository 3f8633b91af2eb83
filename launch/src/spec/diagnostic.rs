use std::{fmt, path::Path};

/// Stable error codes; each has a page `docs/errors/<CODE>.md` with an example and the fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Code {
    /// The file could not be read.
    Io,
    YamlSyntax,
    DuplicateKey,
    UnknownSource,
    TypeMismatch,
    UnknownField,
    UnknownKind,
    InvalidParams,
    ExecutableNotFound,
    UnknownMachine,
    InvalidValue,
    MissingInput,
    UnknownInput,
    UnknownType,
    /// A vehicle command input is fed by something other than an arbiter (DESIGN §6).
    CommandBypassesArbiter,
    /// A machine's `agent:` is not a name an agent can have (it is found by name on the network).
    BadAgentName,
    /// A `--set`, `--params` or `--var` is malformed or names nothing in the flow.
    BadOverride,
    /// A `${name}` in the flow names no variable of its `vars:`, or one without a value.
    UnknownVariable,
    /// `clock: sim` with what cannot run on flow time (no simulator, a device, a program).
    ClockUnsupported,
}

impl Code {
    pub fn as_str(self) -> &'static str {
        match self {
            Code::Io => "DF000",
            Code::YamlSyntax => "DF001",
            Code::DuplicateKey => "DF002",
            Code::UnknownSource => "DF003",
            Code::TypeMismatch => "DF004",
            Code::UnknownField => "DF005",
            Code::UnknownKind => "DF006",
            Code::InvalidParams => "DF007",
            Code::ExecutableNotFound => "DF008",
            Code::UnknownMachine => "DF009",
            Code::InvalidValue => "DF010",
            Code::MissingInput => "DF011",
            Code::UnknownInput => "DF012",
            Code::UnknownType => "DF013",
            Code::CommandBypassesArbiter => "DF014",
            Code::BadAgentName => "DF015",
            Code::BadOverride => "DF016",
            Code::UnknownVariable => "DF017",
            Code::ClockUnsupported => "DF018",
        }
    }
}

/// A position in the dataflow file, 1-based (0 when unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Loc {
    pub line: usize,
    pub column: usize,
}

/// One mistake in a dataflow file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    pub code: Code,
    pub loc: Loc,
    pub message: String,
    pub hint: Option<String>,
    /// Where the mistake was written when it is not in the flow file: `--set policy.model
    /// (command line)`, a `--params` file's line. Shown instead of `loc`.
    pub origin: Option<String>,
}

impl Diagnostic {
    pub fn new(code: Code, loc: Loc, message: impl Into<String>) -> Self {
        Diagnostic {
            code,
            loc,
            message: message.into(),
            hint: None,
            origin: None,
        }
    }

    /// The mistake was written at `origin`, not in the flow file.
    pub fn at_origin(mut self, origin: impl fmt::Display) -> Self {
        self.origin = Some(origin.to_string());
        self
    }

    /// The mistake is in the command line's arguments.
    pub fn from_command_line(self) -> Self {
        self.at_origin("the command line")
    }

    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }

    pub fn hint_opt(mut self, hint: Option<String>) -> Self {
        self.hint = hint;
        self
    }
}

/// All the mistakes in one file, sorted by position, with the text to quote them from.
#[derive(Debug, Clone, thiserror::Error)]
pub struct Diagnostics {
    pub path: String,
    text: String,
    pub errors: Vec<Diagnostic>,
}

impl Diagnostics {
    pub fn new(path: &Path, text: &str, mut errors: Vec<Diagnostic>) -> Self {
        errors.sort_by_key(|d| (d.loc, d.code));
        errors.dedup();
        Diagnostics {
            path: path.display().to_string(),
            text: text.into(),
            errors,
        }
    }

    pub fn single(path: &Path, text: &str, error: Diagnostic) -> Self {
        Self::new(path, text, vec![error])
    }
}

impl fmt::Display for Diagnostics {
    /// rustc-style: code, message, `--> file:line:column`, the line with a caret, hint, doc page.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, error) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            writeln!(f, "error[{}]: {}", error.code.as_str(), error.message)?;
            if let Some(origin) = &error.origin {
                writeln!(f, "  --> {origin}")?;
                if let Some(hint) = &error.hint {
                    writeln!(f, "  = hint: {hint}")?;
                }
                writeln!(f, "  = see: docs/errors/{}.md", error.code.as_str())?;
                continue;
            }
            writeln!(
                f,
                "  --> {}:{}:{}",
                self.path, error.loc.line, error.loc.column
            )?;
            if let Some(line) = error
                .loc
                .line
                .checked_sub(1)
                .and_then(|i| self.text.lines().nth(i))
            {
                let number = error.loc.line.to_string();
                let pad = " ".repeat(number.len());
                writeln!(f, "{pad} |")?;
                writeln!(f, "{number} | {line}")?;
                writeln!(
                    f,
                    "{pad} | {}^",
                    " ".repeat(error.loc.column.saturating_sub(1))
                )?;
            }
            if let Some(hint) = &error.hint {
                writeln!(f, "  = hint: {hint}")?;
            }
            writeln!(f, "  = see: docs/errors/{}.md", error.code.as_str())?;
        }
        let n = self.errors.len();
        write!(
            f,
            "{n} error{} in {}",
            if n == 1 { "" } else { "s" },
            self.path
        )
    }
}

/// "did you mean 'x'?" for the closest candidate, if it is close enough to be a typo.
pub(crate) fn did_you_mean<'a>(
    wrong: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<String> {
    candidates
        .into_iter()
        .map(|c| (strsim::damerau_levenshtein(wrong, c), c))
        .filter(|(distance, c)| *distance <= (c.len() / 3).max(2))
        .min_by_key(|(distance, _)| *distance)
        .map(|(_, c)| format!("did you mean '{c}'?"))
}
