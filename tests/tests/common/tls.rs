//! What the TLS tests share (access_control.rs, fleet_acl.rs): a scratch
//! directory, a CA with a router certificate for 127.0.0.1, client
//! certificates by common name (mTLS), per-test passwords, and the
//! endpoint a port-0 TLS listener got.

// Each test binary uses part of it.
#![allow(dead_code)]
use std::path::{Path, PathBuf};

use newheel_net::listening_locators;
use newheel_tests::net::within;
use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair};

/// A fresh directory for one test's certificates and dictionary.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("newheel-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `ca.pem`, `router.pem` and `router-key.pem` (for 127.0.0.1 and
/// localhost) into `dir`, and one `<cn>.pem` / `<cn>-key.pem` client
/// certificate for each of `clients`, all signed by that CA.
pub fn certificates(dir: &Path, clients: &[&str]) {
    let ca_key = KeyPair::generate().unwrap();
    let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name
        .push(DnType::CommonName, "newheel test CA");
    let ca_cert = ca.self_signed(&ca_key).unwrap();
    let issuer = Issuer::new(ca, ca_key);
    std::fs::write(dir.join("ca.pem"), ca_cert.pem()).unwrap();
    let sign = |name: &str, cn: &str, sans: Vec<String>| {
        let key = KeyPair::generate().unwrap();
        let mut params = CertificateParams::new(sans).unwrap();
        params.distinguished_name.push(DnType::CommonName, cn);
        let cert = params.signed_by(&key, &issuer).unwrap();
        std::fs::write(dir.join(format!("{name}.pem")), cert.pem()).unwrap();
        std::fs::write(dir.join(format!("{name}-key.pem")), key.serialize_pem()).unwrap();
    };
    sign(
        "router",
        "router",
        vec!["localhost".to_owned(), "127.0.0.1".to_owned()],
    );
    for cn in clients {
        sign(cn, cn, vec![(*cn).to_owned()]);
    }
}

/// The test's password of `user`.
pub fn pw(user: &str) -> String {
    format!("pw-{user}-{}", std::process::id())
}

/// A path as a JSON string, for a `--cfg`-style override.
pub fn json_path(dir: &Path, file: &str) -> String {
    serde_json::to_string(dir.join(file).to_str().unwrap()).unwrap()
}

/// The loopback TLS endpoint `session` listens on (it asked for port 0).
pub async fn tls_endpoint(session: &zenoh::Session) -> String {
    within("the listener's locators", listening_locators(session))
        .await
        .unwrap()
        .into_iter()
        .find(|l| l.starts_with("tls/127.0.0.1:"))
        .expect("a loopback tls locator")
}
