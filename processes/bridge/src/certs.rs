//! `qc-bridge certs --out DIR`: a certificate authority of its own and two pairs signed by it,
//! one for the host (its certificate names the addresses the local halves connect to) and one
//! for the local half (a client certificate). The CA's private key is never written: nobody can
//! sign another pair with it, and running `certs` again makes a new authority (revoking the old
//! pairs is replacing them).

use crate::link::{CA_FILE, CLIENT_CERT, CLIENT_KEY, HOST_CERT, HOST_KEY};
use crate::BridgeError;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The names a host certificate holds when none is given: this machine by loopback.
pub const DEFAULT_HOST_NAMES: [&str; 3] = ["localhost", "127.0.0.1", "::1"];

/// The PEM texts of one `certs` run.
pub struct Made {
    pub ca: String,
    pub host_cert: String,
    pub host_key: String,
    pub client_cert: String,
    pub client_key: String,
}

fn err(what: &str) -> impl Fn(rcgen::Error) -> BridgeError + '_ {
    move |e| BridgeError::Certs(format!("cannot make the {what}: {e}"))
}

/// A CA, a host pair for `host_names` (DNS names or IP addresses, as the local half's
/// `--connect` names the host) and a client pair.
pub fn make(host_names: &[String]) -> Result<Made, BridgeError> {
    if host_names.is_empty() {
        return Err(BridgeError::Certs(
            "a host certificate needs at least one name (--host-name)".into(),
        ));
    }
    let ca_key = KeyPair::generate().map_err(err("CA's key"))?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(err("CA"))?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.distinguished_name
        .push(DnType::CommonName, "qcbench bridge CA");
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca = CertifiedIssuer::self_signed(ca, ca_key).map_err(err("CA"))?;

    let leaf = |names: Vec<String>, cn: &str, usage: ExtendedKeyUsagePurpose| {
        let key = KeyPair::generate().map_err(err("key"))?;
        let mut p = CertificateParams::new(names).map_err(err(cn))?;
        p.distinguished_name.push(DnType::CommonName, cn);
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![usage];
        let cert = p.signed_by(&key, &ca).map_err(err(cn))?;
        Ok::<_, BridgeError>((cert.pem(), key.serialize_pem()))
    };
    let (host_cert, host_key) = leaf(
        host_names.to_vec(),
        "qc-bridge host",
        ExtendedKeyUsagePurpose::ServerAuth,
    )?;
    let (client_cert, client_key) = leaf(
        vec!["qc-bridge-client".into()],
        "qc-bridge local half",
        ExtendedKeyUsagePurpose::ClientAuth,
    )?;
    Ok(Made {
        ca: ca.pem(),
        host_cert,
        host_key,
        client_cert,
        client_key,
    })
}

/// Writes a `make` into `dir` (created 0700 if it does not exist): the certificates 0644, the
/// private keys 0600. An existing file is never overwritten. Returns the files written.
pub fn write(dir: &Path, host_names: &[String]) -> Result<Vec<PathBuf>, BridgeError> {
    let files = [CA_FILE, HOST_CERT, HOST_KEY, CLIENT_CERT, CLIENT_KEY];
    if let Some(f) = files.iter().map(|f| dir.join(f)).find(|p| p.exists()) {
        return Err(BridgeError::Certs(format!(
            "{} exists: `certs` never overwrites a certificate or a key (remove the folder's \
             files to make new ones)",
            f.display()
        )));
    }
    let m = make(host_names)?;
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|e| BridgeError::Certs(format!("{}: cannot create: {e}", dir.display())))?;
    let texts = [
        (&m.ca, 0o644),
        (&m.host_cert, 0o644),
        (&m.host_key, 0o600),
        (&m.client_cert, 0o644),
        (&m.client_key, 0o600),
    ];
    let mut written = Vec::new();
    for (name, (text, mode)) in files.iter().zip(texts) {
        let p = dir.join(name);
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .open(&p)
            .map_err(|e| BridgeError::Certs(format!("{}: cannot create: {e}", p.display())))?;
        f.write_all(text.as_bytes())
            .map_err(|e| BridgeError::Certs(format!("{}: cannot write: {e}", p.display())))?;
        written.push(p);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn certs_writes_the_ca_and_two_pairs_keys_private_and_never_overwrites() {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("certs");
        let names: Vec<String> = DEFAULT_HOST_NAMES.iter().map(|s| s.to_string()).collect();
        let files = write(&dir, &names).unwrap();
        assert_eq!(files.len(), 5);
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&dir), 0o700);
        assert_eq!(mode(&dir.join(HOST_KEY)), 0o600);
        assert_eq!(mode(&dir.join(CLIENT_KEY)), 0o600);
        let ca = std::fs::read_to_string(dir.join(CA_FILE)).unwrap();
        assert!(ca.starts_with("-----BEGIN CERTIFICATE-----"), "{ca}");
        let key = std::fs::read_to_string(dir.join(HOST_KEY)).unwrap();
        assert!(key.contains("PRIVATE KEY"), "{key}");
        let e = write(&dir, &names).unwrap_err();
        assert!(matches!(e, BridgeError::Certs(_)), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("never overwrites"), "{e}");
        assert!(write(&t.path().join("none"), &[]).is_err());
    }
}
