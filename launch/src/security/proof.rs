//! Who sent a request, proved in the request: the sender signs the request's exact bytes with
//! its machine key and sends its certificate along; the receiver checks that the lab CA issued
//! that certificate and that the signature is by its key. No network lookup and no waiting —
//! the answer is known the moment the request arrives. The signed message names the verb and
//! the receiver, so a signature for one agent's start is no use on another agent or verb; a
//! nonce inside the request (refused when seen twice) keeps it from being replayed.
//!
//! Keys are those of `hitl-flow certs`: ECDSA, P-384 (rcgen's default) or P-256, PKCS#8.

use std::path::Path;

use base64::Engine as _;
use ring::{
    rand::SystemRandom,
    signature::{
        EcdsaKeyPair, EcdsaSigningAlgorithm, EcdsaVerificationAlgorithm, UnparsedPublicKey,
        ECDSA_P256_SHA256_ASN1, ECDSA_P256_SHA256_ASN1_SIGNING, ECDSA_P384_SHA384_ASN1,
        ECDSA_P384_SHA384_ASN1_SIGNING,
    },
};
use serde::{Deserialize, Serialize};
use x509_parser::{certificate::X509Certificate, pem::parse_x509_pem, prelude::FromDer};

use super::Identity;

/// What travels beside a request (as its Zenoh attachment): the sender's certificate and its
/// signature over the request.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct Proof {
    /// The sender's machine certificate, PEM.
    pub certificate: String,
    /// ECDSA (ASN.1 DER), base64, over [`message`].
    pub signature: String,
}

/// Why a proof cannot be made or does not hold.
#[derive(Debug, thiserror::Error)]
pub enum ProofError {
    #[error("cannot read {0}: {1}")]
    Read(String, String),
    #[error("{0} is not a PEM file: {1}")]
    NotPem(String, String),
    #[error("the key in {0} is not an ECDSA P-384 or P-256 key of `hitl-flow certs`: {1}")]
    BadKey(String, String),
    #[error("cannot sign: {0}")]
    Sign(String),
    #[error("its certificate cannot be read: {0}")]
    BadCert(String),
    #[error("its certificate '{0}' was not issued by this machine's lab CA")]
    NotOurCa(String),
    #[error("its certificate '{0}' is expired or not yet valid")]
    Expired(String),
    #[error("its signature is not by the key of certificate '{0}'")]
    BadSignature(String),
}

/// The bytes a proof signs: the verb, the receiver and the request, so that a signature is
/// valid for exactly one request to one receiver.
fn message(verb: &str, receiver: &str, payload: &[u8]) -> Vec<u8> {
    let mut message = format!("hitl-flow/{verb}\0{receiver}\0").into_bytes();
    message.extend_from_slice(payload);
    message
}

/// The curves `hitl-flow certs` may have made a key on, rcgen's default first.
const SIGNING: [&EcdsaSigningAlgorithm; 2] = [
    &ECDSA_P384_SHA384_ASN1_SIGNING,
    &ECDSA_P256_SHA256_ASN1_SIGNING,
];
const VERIFYING: [&EcdsaVerificationAlgorithm; 2] =
    [&ECDSA_P384_SHA384_ASN1, &ECDSA_P256_SHA256_ASN1];

fn read(path: &Path) -> Result<Vec<u8>, ProofError> {
    std::fs::read(path).map_err(|e| ProofError::Read(path.display().to_string(), e.to_string()))
}

fn der_of(path: &Path, pem: &[u8]) -> Result<Vec<u8>, ProofError> {
    parse_x509_pem(pem)
        .map(|(_, pem)| pem.contents)
        .map_err(|e| ProofError::NotPem(path.display().to_string(), e.to_string()))
}

/// Signs `payload`, a `verb` request to `receiver`, as `identity`.
pub fn sign(
    identity: &Identity,
    verb: &str,
    receiver: &str,
    payload: &[u8],
) -> Result<Proof, ProofError> {
    let key_der = der_of(&identity.key, &read(&identity.key)?)?;
    let rng = SystemRandom::new();
    let [first, second] = SIGNING;
    let key = EcdsaKeyPair::from_pkcs8(first, &key_der, &rng)
        .or_else(|_| EcdsaKeyPair::from_pkcs8(second, &key_der, &rng))
        .map_err(|e| ProofError::BadKey(identity.key.display().to_string(), e.to_string()))?;
    let signature = key
        .sign(&rng, &message(verb, receiver, payload))
        .map_err(|e| ProofError::Sign(e.to_string()))?;
    let certificate = String::from_utf8_lossy(&read(&identity.cert)?).into_owned();
    Ok(Proof {
        certificate,
        signature: base64::engine::general_purpose::STANDARD.encode(signature.as_ref()),
    })
}

/// The common name of the certificate that signed `payload` (a `verb` request to `receiver`),
/// if the lab CA in `ca` issued it, it is valid now, and the signature holds.
pub fn verify(
    ca: &Path,
    proof: &Proof,
    verb: &str,
    receiver: &str,
    payload: &[u8],
) -> Result<String, ProofError> {
    let ca_der = der_of(ca, &read(ca)?)?;
    let (_, ca_cert) =
        X509Certificate::from_der(&ca_der).map_err(|e| ProofError::BadCert(e.to_string()))?;
    let (_, pem) = parse_x509_pem(proof.certificate.as_bytes())
        .map_err(|e| ProofError::BadCert(e.to_string()))?;
    let (_, cert) =
        X509Certificate::from_der(&pem.contents).map_err(|e| ProofError::BadCert(e.to_string()))?;
    let name = cert
        .subject()
        .iter_common_name()
        .next()
        .and_then(|cn| cn.as_str().ok())
        .unwrap_or_default()
        .to_owned();
    if cert.issuer() != ca_cert.subject()
        || cert.verify_signature(Some(ca_cert.public_key())).is_err()
    {
        return Err(ProofError::NotOurCa(name));
    }
    if !cert.validity().is_valid() {
        return Err(ProofError::Expired(name));
    }
    let signature = base64::engine::general_purpose::STANDARD
        .decode(&proof.signature)
        .map_err(|_| ProofError::BadSignature(name.clone()))?;
    let key = &cert.public_key().subject_public_key.data;
    let signed = message(verb, receiver, payload);
    let holds = VERIFYING.into_iter().any(|algorithm| {
        UnparsedPublicKey::new(algorithm, key.as_ref())
            .verify(&signed, &signature)
            .is_ok()
    });
    match holds {
        true => Ok(name),
        false => Err(ProofError::BadSignature(name)),
    }
}

/// A fresh random nonce, hex (16 bytes): a request's, refused when seen again.
pub fn nonce() -> String {
    let mut bytes = [0u8; 16];
    // The system's random source failing leaves zeros: the request is then refused as a
    // replay by an agent that saw such a one, never accepted twice.
    let _ = ring::rand::SecureRandom::fill(&SystemRandom::new(), &mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;
    use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair};

    /// A lab CA in `dir/ca.pem` and machine `name`'s identity issued by it.
    fn lab(dir: &Path, name: &str) -> Identity {
        std::fs::create_dir_all(dir).unwrap();
        let ca_key = KeyPair::generate().unwrap();
        let mut params = CertificateParams::default();
        params.distinguished_name.push(DnType::CommonName, "lab CA");
        params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        let ca = params.self_signed(&ca_key).unwrap();
        let issuer = Issuer::from_ca_cert_pem(&ca.pem(), ca_key).unwrap();
        let key = KeyPair::generate().unwrap();
        let mut params = CertificateParams::new(vec![name.to_owned()]).unwrap();
        params.distinguished_name = rcgen::DistinguishedName::new();
        params.distinguished_name.push(DnType::CommonName, name);
        let cert = params.signed_by(&key, &issuer).unwrap();
        let identity = Identity {
            name: name.to_owned(),
            ca: dir.join("ca.pem"),
            cert: dir.join(format!("{name}.pem")),
            key: dir.join(format!("{name}.key")),
        };
        std::fs::write(&identity.ca, ca.pem()).unwrap();
        std::fs::write(&identity.cert, cert.pem()).unwrap();
        std::fs::write(&identity.key, key.serialize_pem()).unwrap();
        identity
    }

    #[test]
    fn a_signed_request_names_its_sender_and_nothing_else_verifies() {
        let dir = std::env::temp_dir().join(format!("hitl-proof-{}", std::process::id()));
        let gcs = lab(&dir.join("lab"), "gcs");
        let stranger = lab(&dir.join("other"), "gcs");
        let proof = sign(&gcs, "start", "drone1", b"{\"flow\":\"f\"}").unwrap();
        let check = |proof: &Proof, receiver: &str, payload: &[u8]| {
            verify(&gcs.ca, proof, "start", receiver, payload)
        };
        assert_eq!(check(&proof, "drone1", b"{\"flow\":\"f\"}").unwrap(), "gcs");
        // Another request, another agent, another verb: the signature does not carry over.
        assert!(matches!(
            check(&proof, "drone1", b"{\"flow\":\"g\"}"),
            Err(ProofError::BadSignature(_))
        ));
        assert!(matches!(
            check(&proof, "drone2", b"{\"flow\":\"f\"}"),
            Err(ProofError::BadSignature(_))
        ));
        assert!(verify(&gcs.ca, &proof, "stop", "drone1", b"{\"flow\":\"f\"}").is_err());
        // A certificate of the same name from another CA.
        let forged = sign(&stranger, "start", "drone1", b"{\"flow\":\"f\"}").unwrap();
        assert!(matches!(
            check(&forged, "drone1", b"{\"flow\":\"f\"}"),
            Err(ProofError::NotOurCa(_))
        ));
        // Our certificate with a signature by another key.
        let borrowed = Proof {
            certificate: proof.certificate.clone(),
            signature: forged.signature,
        };
        assert!(matches!(
            check(&borrowed, "drone1", b"{\"flow\":\"f\"}"),
            Err(ProofError::BadSignature(_))
        ));
        assert_ne!(nonce(), nonce());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
