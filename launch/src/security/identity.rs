//! A machine's identity on a secured flow: the lab CA every machine trusts and this machine's
//! own certificate and key, read from one directory (what `hitl-flow certs issue` writes).
//! The certificate's common name is the machine's name — the GCS's, or the agent's `--name` —
//! and it is what access control matches, so a name that disagrees with it is refused here
//! instead of surfacing later as messages silently denied.

use std::path::{Path, PathBuf};

use super::SecurityError;

/// The file every machine's directory holds: the lab CA's certificate (never its key).
pub const CA_CERT: &str = "ca.pem";
/// The lab CA's private key, kept only where certificates are issued.
pub const CA_KEY: &str = "ca.key";

/// One machine's TLS identity.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// The certificate's common name: the machine's name on the flow.
    pub name: String,
    /// Absolute paths: operators run in other directories and get these in their wiring.
    pub ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}

impl Identity {
    /// Reads `dir`: `ca.pem` and exactly one machine certificate `NAME.pem` with its key
    /// `NAME.key`, issued by that CA, whose common name is `NAME`.
    pub fn load(dir: &Path) -> Result<Identity, SecurityError> {
        let dir = dir
            .canonicalize()
            .map_err(|e| SecurityError::Dir(dir.to_owned(), e.to_string()))?;
        let ca = dir.join(CA_CERT);
        let ca_pem = read(&ca)?;
        let names = machine_certs(&dir)?;
        let name = match names.as_slice() {
            [name] => name.clone(),
            [] => return Err(SecurityError::NoMachineCert(dir)),
            several => return Err(SecurityError::SeveralMachineCerts(dir, several.join(", "))),
        };
        let cert = dir.join(format!("{name}.pem"));
        let key = dir.join(format!("{name}.key"));
        if !key.is_file() {
            return Err(SecurityError::MissingKey(key));
        }
        let cert_pem = read(&cert)?;
        let (common_name, _, issuer) = names_of(&cert, &cert_pem)?;
        let (_, ca_subject, _) = names_of(&ca, &ca_pem)?;
        if common_name != name {
            return Err(SecurityError::NameMismatch {
                cert,
                common_name,
                name,
            });
        }
        if issuer != ca_subject {
            return Err(SecurityError::NotIssuedBy { cert, ca });
        }
        Ok(Identity {
            name,
            ca,
            cert,
            key,
        })
    }
}

/// The stems of `*.pem` files other than the CA's.
fn machine_certs(dir: &Path) -> Result<Vec<String>, SecurityError> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| SecurityError::Dir(dir.to_owned(), e.to_string()))?;
    let mut names: Vec<String> = entries
        .filter_map(Result::ok)
        .filter_map(|entry| {
            let path = entry.path();
            let stem = path.file_stem()?.to_str()?.to_owned();
            (path.extension()? == "pem" && path.file_name()? != CA_CERT).then_some(stem)
        })
        .collect();
    names.sort();
    Ok(names)
}

fn read(path: &Path) -> Result<Vec<u8>, SecurityError> {
    std::fs::read(path).map_err(|e| SecurityError::Read(path.to_owned(), e.to_string()))
}

/// The certificate's subject common name, its subject and its issuer (distinguished names).
fn names_of(path: &Path, pem: &[u8]) -> Result<(String, String, String), SecurityError> {
    let bad = |why: String| SecurityError::BadCert(path.to_owned(), why);
    let (_, pem) = x509_parser::pem::parse_x509_pem(pem).map_err(|e| bad(e.to_string()))?;
    let cert = pem.parse_x509().map_err(|e| bad(e.to_string()))?;
    let common_name = cert
        .subject()
        .iter_common_name()
        .next()
        .and_then(|cn| cn.as_str().ok())
        .ok_or_else(|| bad("it has no common name".into()))?
        .to_owned();
    Ok((
        common_name,
        cert.subject().to_string(),
        cert.issuer().to_string(),
    ))
}
