//! What a `run:` operator may start on this agent. An agent starts programs for whoever reaches
//! it and owns a flow, so it starts only what its own command line allows (docs/security.md,
//! "The agent"): built-in kinds of its own hitl-flow always; other programs only when named by
//! `--allow-program`, found in an `--allow-dir`, or — for an `--allow-interpreter` — running a
//! script that lies under its root or an allowed directory. Every path is compared after
//! symlinks are resolved, so neither a link nor `..` leads anywhere else; relative programs
//! stay under the root, and nothing runs from the log directory, where files that came over
//! the network are kept.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

/// Why the agent's allow-list cannot be made (at start, from its command line).
#[derive(Debug, thiserror::Error)]
pub enum AllowError {
    #[error(
        "--allow-program {0}: no such executable (give its path, or a name on this agent's PATH)"
    )]
    NoProgram(String),
    #[error("--allow-interpreter {0}: no such executable (give its path, or a name on this agent's PATH)")]
    NoInterpreter(String),
    #[error("--allow-dir {0}: not a directory ({1})")]
    NoDir(PathBuf, std::io::Error),
}

/// The programs and directories an agent's command line allows, symlinks resolved.
#[derive(Debug, Clone, Default)]
pub struct Allowed {
    /// May run with any arguments.
    programs: Vec<PathBuf>,
    /// May run only `INTERPRETER SCRIPT ARGS…`, the script under the root or an allowed dir.
    interpreters: Vec<PathBuf>,
    /// Any executable under them may run, with any arguments.
    dirs: Vec<PathBuf>,
}

impl Allowed {
    /// Resolves each name (a path, or a name on the agent's PATH) and directory now, so a typo
    /// fails at start rather than at the first flow.
    pub fn new(
        programs: &[String],
        interpreters: &[String],
        dirs: &[PathBuf],
    ) -> Result<Allowed, AllowError> {
        let resolve = |name: &String| {
            let cwd = std::env::current_dir().unwrap_or_default();
            crate::spec::resolve_program(&cwd, name).and_then(|p| p.canonicalize().ok())
        };
        Ok(Allowed {
            programs: programs
                .iter()
                .map(|p| resolve(p).ok_or_else(|| AllowError::NoProgram(p.clone())))
                .collect::<Result<_, _>>()?,
            interpreters: interpreters
                .iter()
                .map(|p| resolve(p).ok_or_else(|| AllowError::NoInterpreter(p.clone())))
                .collect::<Result<_, _>>()?,
            dirs: dirs
                .iter()
                .map(|d| match d.canonicalize() {
                    Ok(real) if real.is_dir() => Ok(real),
                    Ok(_) => Err(AllowError::NoDir(
                        d.clone(),
                        std::io::Error::from(std::io::ErrorKind::NotADirectory),
                    )),
                    Err(e) => Err(AllowError::NoDir(d.clone(), e)),
                })
                .collect::<Result<_, _>>()?,
        })
    }

    /// What the agent's start line says it allows.
    pub fn describe(&self) -> String {
        let list = |paths: &[PathBuf]| {
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut parts = vec!["built-in kinds".to_owned()];
        if !self.programs.is_empty() {
            parts.push(format!("programs {}", list(&self.programs)));
        }
        if !self.interpreters.is_empty() {
            parts.push(format!("scripts by {}", list(&self.interpreters)));
        }
        if !self.dirs.is_empty() {
            parts.push(format!("programs in {}", list(&self.dirs)));
        }
        parts.join("; ")
    }
}

/// Where a `run:` operator is checked: the agent's root, log directory and own executable.
pub(crate) struct Place<'a> {
    pub agent: &'a str,
    pub root: &'a Path,
    pub log_root: &'a Path,
    pub exe: &'a Path,
    pub kinds: &'a [&'a str],
    pub allowed: &'a Allowed,
}

impl Place<'_> {
    /// Refuses `words[0]` (found at `path`, as `run:` gave it) unless this agent allows it with
    /// `words[1..]`; the refusal names the operator, the program and how to allow it.
    pub fn check(&self, operator: &str, words: &[String], path: &Path) -> Result<(), String> {
        let program = words.first().map_or("", String::as_str);
        let refuse = |why: String| format!("operator '{operator}': agent '{}' {why}", self.agent);
        let real = path
            .canonicalize()
            .map_err(|e| refuse(format!("cannot resolve program '{program}' ({e})")))?;
        // A relative path is the root's: `..` or a link out of it is refused, allowed or not.
        if program.contains('/') && !Path::new(program).is_absolute() && !self.inside_root(&real) {
            return Err(refuse(format!(
                "refuses program '{program}': it leads out of its root {} (to {}); operators \
                 cannot leave it",
                self.root.display(),
                real.display()
            )));
        }
        if self.in_logs(&real) {
            return Err(refuse(format!(
                "refuses program '{program}' ({}): it is in the agent's log directory, where \
                 files sent over the network are kept",
                real.display()
            )));
        }
        if self.is_builtin(&real, &words[1..]) {
            return Ok(());
        }
        let allowed = &self.allowed;
        if allowed.programs.contains(&real) || allowed.dirs.iter().any(|d| real.starts_with(d)) {
            return Ok(());
        }
        if allowed.interpreters.contains(&real) {
            return self.check_script(&words[1..]).map_err(|why| {
                refuse(format!(
                    "runs interpreter '{program}' ({}) only as `run: [{program}, SCRIPT, ...]` \
                     with SCRIPT a file under its root {} or an --allow-dir: {why}",
                    real.display(),
                    self.root.display()
                ))
            });
        }
        Err(refuse(format!(
            "does not allow program '{program}' ({}): allow it on that machine with `hitl-flow \
             agent ... --allow-program {}` (or --allow-dir DIR holding it, --allow-interpreter \
             for a script's interpreter; docs/security.md)",
            real.display(),
            path.display()
        )))
    }

    fn inside_root(&self, real: &Path) -> bool {
        real.starts_with(self.root)
    }

    fn in_logs(&self, real: &Path) -> bool {
        let logs = self
            .log_root
            .canonicalize()
            .unwrap_or_else(|_| self.log_root.to_owned());
        real.starts_with(logs)
    }

    /// `run: [<this hitl-flow>, op, KIND]`: what `op: KIND` runs anyway.
    fn is_builtin(&self, real: &Path, args: &[String]) -> bool {
        let exe = self
            .exe
            .canonicalize()
            .unwrap_or_else(|_| self.exe.to_owned());
        matches!(args, [op, kind] if op == "op" && self.kinds.contains(&kind.as_str()))
            && *real == exe
    }

    /// The interpreter's first argument is a script file under the root or an allowed
    /// directory (outside the log directory); an option first (`-c CODE`, `-m MODULE`) is code
    /// from the request, and refused.
    fn check_script(&self, args: &[String]) -> Result<(), String> {
        let Some(script) = args.first() else {
            return Err("no script given".into());
        };
        if script.starts_with('-') {
            return Err(format!("'{script}' comes before any script"));
        }
        let real = self
            .root
            .join(script)
            .canonicalize()
            .map_err(|e| format!("script '{script}': {e}"))?;
        let under =
            self.inside_root(&real) || self.allowed.dirs.iter().any(|d| real.starts_with(d));
        if !real.is_file() || !under || self.in_logs(&real) {
            return Err(format!("script '{script}' is {}", real.display()));
        }
        Ok(())
    }
}

/// Variables that make a program load or run other code than its own (the dynamic loader's,
/// interpreters' start-up and module paths): a flow's `env:` comes from the network, and with
/// one of them an allowed program — or a built-in kind — would run a file the request names.
const CODE_LOADING: &[&str] = &[
    "BASH_ENV",
    "ENV",
    "GCONV_PATH",
    "NODE_OPTIONS",
    "NODE_PATH",
    "PATH",
    "PERL5LIB",
    "PERL5OPT",
    "PYTHONHOME",
    "PYTHONINSPECT",
    "PYTHONPATH",
    "PYTHONSTARTUP",
    "PYTHONUSERBASE",
    "RUBYLIB",
    "RUBYOPT",
    "SHELLOPTS",
];

/// Refuses an operator's `env:` that sets a [`CODE_LOADING`] variable or one of the loader's
/// (`LD_*`).
pub(crate) fn check_env(
    agent: &str,
    operator: &str,
    env: &BTreeMap<String, String>,
) -> Result<(), String> {
    match env
        .keys()
        .find(|k| k.starts_with("LD_") || CODE_LOADING.contains(&k.as_str()))
    {
        Some(name) => Err(format!(
            "operator '{operator}': agent '{agent}' refuses its env {name}: it would make the \
             program load code the request chooses; set it in the agent's own environment \
             instead"
        )),
        None => Ok(()),
    }
}

#[cfg(test)]
#[path = "allow_tests.rs"]
mod tests;
