//! Secured flows (docs/security.md): mutual TLS (Zenoh's QUIC link) between every pair of sessions with
//! certificates of one lab CA, and access control, deny by default, that lets only the owning
//! ground station command the vehicle.

mod acl;
mod identity;
pub mod proof;
mod tls;

use std::path::PathBuf;

pub use acl::{agent_rules, flow_rules, FlowAccess};
pub use identity::{Identity, CA_CERT, CA_KEY};
pub use tls::{is_secured, secure, secure_endpoint};

/// Why a secured session cannot be configured.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error("--tls {0}: {1} (make one with `hitl-flow certs issue NAME`)")]
    Dir(PathBuf, String),
    #[error("cannot read {0}: {1} (make the files with `hitl-flow certs`)")]
    Read(PathBuf, String),
    #[error("{0}: not a PEM certificate: {1}")]
    BadCert(PathBuf, String),
    #[error("{0} holds no machine certificate besides ca.pem; copy NAME.pem and NAME.key there from `hitl-flow certs issue NAME`")]
    NoMachineCert(PathBuf),
    #[error("{0} holds several machine certificates ({1}); give each machine a directory with its own only")]
    SeveralMachineCerts(PathBuf, String),
    #[error("{0} is missing: a machine certificate needs its key beside it")]
    MissingKey(PathBuf),
    #[error("{} names '{common_name}', but its file is called {name}.pem; access control goes by the name inside, so issue a certificate for '{name}' instead of renaming one", cert.display())]
    NameMismatch {
        cert: PathBuf,
        common_name: String,
        name: String,
    },
    #[error("{} was not issued by the lab CA {}; issue it with `hitl-flow certs issue` from that CA", cert.display(), ca.display())]
    NotIssuedBy { cert: PathBuf, ca: PathBuf },
    #[error("endpoint '{0}' cannot carry a certificate: a secured flow uses quic/HOST:PORT (or tcp/HOST:PORT, made quic/ on the same port number, UDP)")]
    NotSecurable(String),
    #[error("a whole Zenoh configuration file (--zenoh-config) cannot be secured by --tls; put the TLS and access_control sections in it yourself, or drop one of the two")]
    WholeConfigFile,
    #[error("the certificate in --tls is for '{found}', but this agent is called '{name}'; give it the directory of `hitl-flow certs issue {name}`")]
    NotThisAgent { found: String, name: String },
}

/// What makes a session of a secured flow: this machine's identity and the flow's rules.
#[derive(Debug, Clone)]
pub struct Secured {
    pub identity: Identity,
    pub access_control: serde_json::Value,
}

impl Secured {
    /// Secures `config` (TLS on every endpoint, this identity) and gives it the rules.
    pub fn apply(&self, config: &mut serde_json::Value) -> Result<(), SecurityError> {
        secure(config, &self.identity)?;
        config["access_control"] = self.access_control.clone();
        Ok(())
    }
}
