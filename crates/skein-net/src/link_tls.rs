//! Transport security between machines: QUIC links (TLS 1.3) with mutual authentication by the
//! team's own certificate authority (docs/network.md, "Security").
//!
//! `skein keys init` makes, beside the roster and the signing keys, a certificate authority for
//! the team and one certificate per process signed by it: `ca.pem` (public, for every process),
//! `<member>.tls.pem` and `<member>.tls.key` (0600). The authority's private key is not kept:
//! nobody can add a member to the team afterwards (make a new team instead). On `quic/`
//! endpoints every Zenoh link is TLS 1.3 with mutual authentication: both ends present a
//! certificate of the team's authority or the handshake fails, before any Zenoh message.
//! Names are not checked (`verify_name_on_connect = false`): the vehicles' addresses are not
//! known when the keys are made, and a certificate of the team's authority is what makes a
//! member. Which member sent a message is still decided by skein's signatures.
//!
//! Why QUIC and not Zenoh's `tls/` link: zenoh-link-tls 1.10 reads and writes one rustls
//! connection from two tasks through an `UnsafeCell` (eclipse-zenoh/zenoh#2557), which aborted
//! an agent here; zenoh-link-quic keeps the send and receive halves of each QUIC stream apart
//! (quinn's `SendStream`/`RecvStream`), so each is used by one task.

use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose,
};

use crate::security::{SecurityError, WORLD};

/// The certificate files of one process in a keys folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The team's certificate authority (`ca.pem`).
    pub ca: PathBuf,
    /// This process's certificate (`<member>.tls.pem`).
    pub cert: PathBuf,
    /// This process's private TLS key (`<member>.tls.key`, 0600).
    pub key: PathBuf,
}

fn member(id: u32) -> String {
    if id == WORLD {
        "world".to_string()
    } else {
        format!("agent-{id}")
    }
}

/// The certificate files of process `id` (0: the world) in `dir`, whether they exist or not.
pub fn files(dir: &Path, id: u32) -> TlsFiles {
    TlsFiles {
        ca: dir.join("ca.pem"),
        cert: dir.join(format!("{}.tls.pem", member(id))),
        key: dir.join(format!("{}.tls.key", member(id))),
    }
}

/// Every file [`write_certificates`] writes for a team of `n` agents.
pub fn all_files(dir: &Path, n: usize) -> Vec<PathBuf> {
    let mut v = vec![dir.join("ca.pem")];
    for id in 0..=n as u32 {
        let f = files(dir, id);
        v.extend([f.cert, f.key]);
    }
    v
}

fn cert_error(e: rcgen::Error) -> SecurityError {
    SecurityError::Certificate(e.to_string())
}

/// Writes the team's certificate authority and one certificate per process (the world and `n`
/// agents) into `dir`; private keys 0600, never replacing a file.
pub fn write_certificates(dir: &Path, team: &str, n: usize) -> Result<(), SecurityError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SecurityError::Io { path, source }
    };
    let ca_key = KeyPair::generate().map_err(cert_error)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(cert_error)?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.distinguished_name.push(DnType::CommonName, format!("skein team {team} CA"));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::DigitalSignature];
    let ca_cert = ca.self_signed(&ca_key).map_err(cert_error)?;
    let ca_path = dir.join("ca.pem");
    write_new(&ca_path, ca_cert.pem().as_bytes(), false).map_err(io(&ca_path))?;
    let issuer = Issuer::new(ca, ca_key);
    for id in 0..=n as u32 {
        let name = member(id);
        let key = KeyPair::generate().map_err(cert_error)?;
        let mut p =
            CertificateParams::new(vec![format!("skein-{name}"), "localhost".to_string()]).map_err(cert_error)?;
        p.distinguished_name.push(DnType::CommonName, format!("skein {team} {name}"));
        p.is_ca = IsCa::ExplicitNoCa;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
        let cert = p.signed_by(&key, &issuer).map_err(cert_error)?;
        let f = files(dir, id);
        write_new(&f.cert, cert.pem().as_bytes(), false).map_err(io(&f.cert))?;
        write_new(&f.key, key.serialize_pem().as_bytes(), true).map_err(io(&f.key))?;
    }
    Ok(())
}

/// Creates `path` (0600 when `private`) and writes `bytes`; never replaces a file.
fn write_new(path: &Path, bytes: &[u8], private: bool) -> std::io::Result<()> {
    use std::io::Write;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(if private { 0o600 } else { 0o644 });
    }
    o.open(path)?.write_all(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn certificates_are_written_once_with_private_keys_for_the_owner_only() {
        let dir = std::env::temp_dir().join(format!("skein-tls-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        write_certificates(&dir, "t", 2).unwrap();
        for p in all_files(&dir, 2) {
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(text.starts_with("-----BEGIN "), "{}", p.display());
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
                let private = p.extension().is_some_and(|e| e == "key");
                if private {
                    assert_eq!(mode, 0o600, "{}", p.display());
                } else {
                    assert_ne!(mode & 0o400, 0, "{}", p.display());
                }
            }
        }
        assert!(std::fs::read_to_string(files(&dir, 1).key).unwrap().contains("PRIVATE KEY"));
        // Never replaced.
        assert!(write_certificates(&dir, "t", 2).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
