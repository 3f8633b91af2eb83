//! `hitl-flow certs`: a lab CA and one certificate per machine, for secured flows
//! (docs/security.md). The CA's key signs machine certificates and stays where they are made;
//! each machine gets a directory with the CA's certificate and its own certificate and key,
//! which `up --tls`, `agent --tls` and the tools read.

use std::{
    io::Write,
    path::{Path, PathBuf},
    process::ExitCode,
};

use anyhow::Context;
use hitl_launch::security;
use hitl_sdk::keys;
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};

/// Make the lab CA and machine certificates for secured flows (mutual TLS, access control).
///
/// Every machine of a secured flow — the ground station and each drone's agent — proves who
/// it is with a certificate of one lab CA; access control gives each machine's certificate only
/// what its operators need, and only the ground station that owns a flow may command its
/// vehicle. A certificate's name is the machine's name: the agent's --name, and for a ground
/// station any name its operators' flows do not give an agent.
///
/// Keep the CA directory (it holds ca.key) off the drones and the network; copy each machine
/// its own directory. To revoke a certificate (a lost laptop), make a new CA and issue every
/// machine a new certificate: a flow trusts exactly one CA.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow certs init                       # lab-certs/ca.pem, lab-certs/ca.key\n  \
    hitl-flow certs issue gcs drone1           # lab-certs/gcs/, lab-certs/drone1/\n  \
    scp -r lab-certs/drone1 drone1:/etc/hitl-flow/tls\n  \
    hitl-flow agent --name drone1 --tls /etc/hitl-flow/tls --allow-gcs gcs   # on the drone\n  \
    hitl-flow up field.yaml --tls lab-certs/gcs --connect tcp/192.168.1.20:7451")]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Make the lab CA: DIR/ca.pem (every machine trusts it) and DIR/ca.key (keep it here).
    Init {
        /// Where the CA goes.
        #[arg(long, value_name = "DIR", default_value = "lab-certs")]
        dir: PathBuf,
        /// Replace an existing CA (every certificate it issued stops working).
        #[arg(long)]
        force: bool,
    },
    /// Issue machine certificates: DIR/NAME/ with ca.pem, NAME.pem and NAME.key for each NAME.
    Issue {
        /// Machine names: agent names (`agent: drone1` in a flow) and ground stations.
        #[arg(required = true, value_name = "NAME")]
        names: Vec<String>,
        /// The CA's directory (from `certs init`); each machine's directory goes inside it.
        #[arg(long, value_name = "DIR", default_value = "lab-certs")]
        dir: PathBuf,
        /// Replace a machine's existing certificate.
        #[arg(long)]
        force: bool,
    },
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.command {
        Command::Init { dir, force } => init(&dir, force)?,
        Command::Issue { names, dir, force } => {
            for name in &names {
                issue(&dir, name, force)?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn init(dir: &Path, force: bool) -> anyhow::Result<()> {
    let (cert_path, key_path) = (dir.join(security::CA_CERT), dir.join(security::CA_KEY));
    anyhow::ensure!(
        force || !cert_path.exists(),
        "{} exists: a lab has one CA (issue machine certificates from it with `hitl-flow certs issue NAME --dir {}`); --force replaces it and invalidates every certificate it issued",
        cert_path.display(),
        dir.display()
    );
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let key = KeyPair::generate().context("cannot generate the CA's key")?;
    let cert = ca_params()
        .self_signed(&key)
        .context("cannot sign the CA's certificate")?;
    write(&cert_path, &cert.pem(), false)?;
    write(&key_path, &key.serialize_pem(), true)?;
    println!(
        "lab CA: {} (copy to every machine with its certificate) and {} (keep it here, off the drones)",
        cert_path.display(),
        key_path.display()
    );
    Ok(())
}

fn ca_params() -> CertificateParams {
    let mut params = CertificateParams::default();
    params
        .distinguished_name
        .push(DnType::CommonName, "hitl-flow lab CA");
    params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    params
}

fn issue(dir: &Path, name: &str, force: bool) -> anyhow::Result<()> {
    anyhow::ensure!(
        keys::is_valid_name(name),
        "machine name '{name}' cannot be a key chunk: use letters, digits, '_', '-' and '.'"
    );
    let read = |file: &str| {
        let path = dir.join(file);
        std::fs::read_to_string(&path).with_context(|| {
            format!(
                "cannot read {} (make the lab CA first: `hitl-flow certs init --dir {}`)",
                path.display(),
                dir.display()
            )
        })
    };
    let (ca_pem, ca_key_pem) = (read(security::CA_CERT)?, read(security::CA_KEY)?);
    let ca_key = KeyPair::from_pem(&ca_key_pem).with_context(|| {
        format!(
            "{}: not a private key",
            dir.join(security::CA_KEY).display()
        )
    })?;
    let issuer = Issuer::from_ca_cert_pem(&ca_pem, ca_key).with_context(|| {
        format!(
            "{}: not a CA certificate",
            dir.join(security::CA_CERT).display()
        )
    })?;
    let out = dir.join(name);
    let cert_path = out.join(format!("{name}.pem"));
    anyhow::ensure!(
        force || !cert_path.exists(),
        "{} exists; --force issues a new one (the old one keeps working until the CA is replaced)",
        cert_path.display()
    );
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let key = KeyPair::generate().context("cannot generate the machine's key")?;
    let mut params = CertificateParams::new(vec![name.to_owned()])
        .with_context(|| format!("'{name}' cannot be a certificate's name"))?;
    params.distinguished_name = DistinguishedName::new();
    params.distinguished_name.push(DnType::CommonName, name);
    params.key_usages = vec![
        KeyUsagePurpose::DigitalSignature,
        KeyUsagePurpose::KeyEncipherment,
    ];
    // Every machine both listens and connects: a server and a client certificate in one.
    params.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    let cert = params
        .signed_by(&key, &issuer)
        .context("cannot sign the machine's certificate")?;
    write(&out.join(security::CA_CERT), &ca_pem, false)?;
    write(&cert_path, &cert.pem(), false)?;
    write(&out.join(format!("{name}.key")), &key.serialize_pem(), true)?;
    // What the machine will load: proves the directory is complete and consistent.
    security::Identity::load(&out)?;
    println!(
        "{name}: {} (copy this directory to the machine; `--tls DIR` there)",
        out.display()
    );
    Ok(())
}

/// Writes `text` to `path`; a private key readable by its owner only.
fn write(path: &Path, text: &str, private: bool) -> anyhow::Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    if private {
        options.mode(0o600);
    }
    let mut file = options
        .open(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    file.write_all(text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}
