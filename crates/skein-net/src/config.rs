//! Zenoh session configuration: explicit endpoints, no scouting (docs/network.md).
//!
//! Zenoh's defaults listen on every interface and scout the LAN by multicast; a swarm (and a
//! test) must say exactly whom it talks to. Every session here is a `peer` with explicit
//! `listen` and `connect` endpoints, multicast and gossip scouting off, and a connect timeout
//! with exit on failure, so a missing peer is an error instead of a hang.

use std::path::PathBuf;

use crate::link_tls::TlsFiles;
use crate::NetError;

/// Where one process listens and whom it dials.
#[derive(Debug, Clone, PartialEq)]
pub struct NetConfig {
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7600`.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// How long opening the session waits for every `connect` endpoint, ms.
    pub connect_timeout_ms: u64,
    /// A Zenoh configuration file (JSON5) to start from instead of the defaults; the
    /// endpoints above, when given, and the scouting settings still override it.
    pub file: Option<PathBuf>,
    /// Where to listen when neither `listen` nor the file says (this process's loopback
    /// endpoint).
    pub fallback_listen: Vec<String>,
    /// This process's certificates for `quic/` links (mutual TLS with the team's authority;
    /// [`crate::link_tls`]). Required by any `quic/` endpoint.
    pub tls: Option<TlsFiles>,
}

/// Process index on a loopback mesh: 0 is the world, 1..=N the agents.
pub fn loopback_endpoint(base_port: u16, process: u32) -> String {
    format!("tcp/127.0.0.1:{}", u32::from(base_port) + process)
}

impl NetConfig {
    /// Process `me` of a loopback mesh of the world and `n` agents on ports
    /// `base_port..=base_port + n`: it listens on its own port and dials every process with a
    /// lower index (each link is dialled once; a restarted agent dials everyone, `dial_all`).
    pub fn loopback(base_port: u16, me: u32, n: u32, dial_all: bool) -> Self {
        let connect =
            (0..=n).filter(|&p| p != me && (dial_all || p < me)).map(|p| loopback_endpoint(base_port, p)).collect();
        let here = vec![loopback_endpoint(base_port, me)];
        Self { listen: here.clone(), connect, connect_timeout_ms: 15_000, file: None, fallback_listen: here, tls: None }
    }

    /// The Zenoh configuration. A file's `mode` is honoured (`peer` or `client`; `router` is
    /// refused), a file without listen endpoints listens on this process's loopback endpoint
    /// (never Zenoh's default of every interface), and sections this build would ignore (an
    /// `auth` section: the authentication features are not built) are an error, not silence.
    pub fn zenoh(&self) -> Result<zenoh::Config, NetError> {
        let mut c = match &self.file {
            Some(f) => zenoh::Config::from_file(f).map_err(|e| NetError::Config(format!("{}: {e}", f.display())))?,
            None => zenoh::Config::default(),
        };
        let name = self.file.as_ref().map_or_else(String::new, |f| format!("{}: ", f.display()));
        if let Some(f) = &self.file {
            let text = std::fs::read_to_string(f).map_err(|e| NetError::Config(format!("{}: {e}", f.display())))?;
            check_file(&name, &text, &c)?;
        }
        // TCP and QUIC (TLS 1.3) links are built: say so for any other protocol instead of
        // failing later, and a QUIC link needs the team's certificates.
        let mut quic = false;
        for e in self
            .listen
            .iter()
            .chain(&self.connect)
            .cloned()
            .chain([endpoints(&c, "listen/endpoints"), endpoints(&c, "connect/endpoints")].into_iter().flatten())
        {
            match e.split_once('/').map_or("", |(p, _)| p) {
                "tcp" => {}
                "quic" => quic = true,
                "tls" => {
                    return Err(NetError::Config(format!(
                        "{name}endpoint {e}: Zenoh's tls/ link is not built (zenoh-link-tls 1.10 is unsound, eclipse-zenoh/zenoh#2557); use quic/ for TLS 1.3 with mutual authentication between machines (docs/network.md, \"Security\")"
                    )))
                }
                _ => {
                    return Err(NetError::Config(format!(
                        "{name}endpoint {e}: only tcp/ and quic/ endpoints are built into skein's Zenoh (docs/network.md, \"Security\")"
                    )))
                }
            }
        }
        if let Some(t) = &self.tls {
            if self.file.is_some() && c.get_json("transport/link/tls/root_ca_certificate").is_ok_and(|v| v != "null") {
                return Err(NetError::Config(format!(
                    "{name}transport.link.tls gives certificates and so do the team's keys (--keys): remove one"
                )));
            }
            if quic {
                for f in [&t.ca, &t.cert, &t.key] {
                    if !f.is_file() {
                        return Err(NetError::Config(format!(
                            "{}: missing; quic/ links need the team's certificates (made by `skein keys init`)",
                            f.display()
                        )));
                    }
                }
                let path = |p: &std::path::Path| format!("\"{}\"", p.display().to_string().replace('"', ""));
                for (k, v) in [
                    ("transport/link/tls/root_ca_certificate", path(&t.ca)),
                    ("transport/link/tls/listen_certificate", path(&t.cert)),
                    ("transport/link/tls/listen_private_key", path(&t.key)),
                    ("transport/link/tls/connect_certificate", path(&t.cert)),
                    ("transport/link/tls/connect_private_key", path(&t.key)),
                    ("transport/link/tls/enable_mtls", "true".to_string()),
                    ("transport/link/tls/verify_name_on_connect", "false".to_string()),
                ] {
                    c.insert_json5(k, &v).map_err(|e| NetError::Config(format!("{k}: {e}")))?;
                }
            }
        } else if quic && c.get_json("transport/link/tls/root_ca_certificate").map_or(true, |v| v == "null") {
            return Err(NetError::Config(format!(
                "{name}quic/ endpoints need the team's certificates: pass --keys DIR (made by `skein keys init`)"
            )));
        }
        let json = |v: &[String]| serde_json_list(v);
        // Zenoh fills in its defaults (every interface) where the file says nothing: the file
        // has listen endpoints of its own only if they differ from those.
        let default_listen = zenoh::Config::default().get_json("listen/endpoints").unwrap_or_default();
        let file_listen = self.file.is_some()
            && !endpoints(&c, "listen/endpoints").is_empty()
            && c.get_json("listen/endpoints").unwrap_or_default() != default_listen;
        let mut set = |k: &str, v: String| c.insert_json5(k, &v).map_err(|e| NetError::Config(format!("{k}: {e}")));
        if self.file.is_none() {
            set("mode", "\"peer\"".into())?;
        }
        if !self.listen.is_empty() || !file_listen {
            let listen = if self.listen.is_empty() { self.fallback_listen.clone() } else { self.listen.clone() };
            set("listen/endpoints", json(&listen))?;
        }
        if self.file.is_none() || !self.connect.is_empty() {
            set("connect/endpoints", json(&self.connect))?;
        }
        set("connect/timeout_ms", self.connect_timeout_ms.to_string())?;
        set("connect/exit_on_failure", "true".into())?;
        // Re-dial a lost peer quickly (a restarted agent), not after seconds.
        set("connect/retry", "{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }".into())?;
        set("scouting/multicast/enabled", "false".into())?;
        set("scouting/gossip/enabled", "false".into())?;
        Ok(c)
    }

    /// The endpoints this process will listen on that are not loopback (to be said at start-up).
    pub fn exposed(&self) -> Vec<String> {
        let c = match self.zenoh() {
            Ok(c) => c,
            Err(_) => return Vec::new(),
        };
        endpoints(&c, "listen/endpoints").into_iter().filter(|e| !is_loopback(e)).collect()
    }
}

/// Endpoints listed under `key` of a configuration (whatever their JSON shape: a list, or a
/// map of mode to list).
fn endpoints(c: &zenoh::Config, key: &str) -> Vec<String> {
    let Ok(text) = c.get_json(key) else { return Vec::new() };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return Vec::new() };
    let mut out = Vec::new();
    let mut walk = vec![v];
    while let Some(v) = walk.pop() {
        match v {
            serde_json::Value::String(s) => out.push(s),
            serde_json::Value::Array(a) => walk.extend(a),
            serde_json::Value::Object(o) => walk.extend(o.into_iter().map(|(_, v)| v)),
            _ => {}
        }
    }
    out
}

/// Whether an endpoint such as `tcp/127.0.0.1:7600` or `tcp/[::1]:7600` is on loopback.
pub fn is_loopback(endpoint: &str) -> bool {
    let addr = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let addr = addr.split('#').next().unwrap_or(addr);
    let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h).trim_start_matches('[').trim_end_matches(']');
    host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// What a user's Zenoh file may not say to skein: a router mode, or sections this build
/// would silently ignore.
fn check_file(name: &str, text: &str, c: &zenoh::Config) -> Result<(), NetError> {
    let mode = c.get_json("mode").unwrap_or_default();
    if mode.contains("router") {
        return Err(NetError::Config(format!(
            "{name}mode \"router\": a skein process is a peer or a client (run a Zenoh router separately and connect to it)"
        )));
    }
    for (section, why) in [
        ("usrpwd", "user-password authentication (transport.auth.usrpwd) is not built into skein's Zenoh; skein authenticates every message with the team's keys (--keys)"),
        ("pubkey", "public-key authentication (transport.auth.pubkey) is not built into skein's Zenoh; skein authenticates every message with the team's keys (--keys)"),
        ("access_control", "access control is not built into skein's Zenoh"),
    ] {
        if text.contains(section) {
            return Err(NetError::Config(format!("{name}{why}; remove that section")));
        }
    }
    Ok(())
}

/// Where a process's endpoints come from (the command-line flags of `skein agent`, `skein world`
/// and `skein-agent`): a loopback mesh on `port_base`, explicit endpoints, or a Zenoh
/// configuration file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Endpoints {
    /// Loopback mesh: the world listens on 127.0.0.1:`port_base`, agent i on `port_base` + i.
    pub port_base: u16,
    /// Listen on these instead of the mesh.
    pub listen: Vec<String>,
    /// Dial these instead of the mesh.
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from.
    pub zenoh_config: Option<PathBuf>,
    /// How long opening a session waits for its peers, ms.
    pub connect_timeout_ms: u64,
    /// The loopback mesh over QUIC (TLS 1.3, mutual authentication) instead of TCP.
    pub quic: bool,
    /// The team's keys folder: its certificates are used on `quic/` links.
    pub keys: Option<PathBuf>,
}

impl Endpoints {
    /// The configuration of process `me` (0: the world) of a team of `n` (`dial_all`: a
    /// restarted agent dials everyone on the mesh).
    pub fn config(&self, me: u32, n: u32, dial_all: bool) -> NetConfig {
        let mut c = NetConfig::loopback(self.port_base, me, n, dial_all);
        if self.quic {
            let q = |v: &mut Vec<String>| v.iter_mut().for_each(|e| *e = e.replacen("tcp/", "quic/", 1));
            q(&mut c.listen);
            q(&mut c.connect);
            q(&mut c.fallback_listen);
        }
        c.tls = self.keys.as_deref().map(|k| crate::link_tls::files(k, me));
        if !self.listen.is_empty() {
            c.listen = self.listen.clone();
        }
        if !self.connect.is_empty() {
            c.connect = self.connect.clone();
        }
        if self.zenoh_config.is_some() && self.listen.is_empty() && self.connect.is_empty() {
            // The file says where to listen and whom to dial.
            c.listen.clear();
            c.connect.clear();
        }
        c.file = self.zenoh_config.clone();
        c.connect_timeout_ms = self.connect_timeout_ms;
        c
    }
}

/// The run name (key prefix `skein/<run>/`): the one given, or the scenario's name with
/// everything but letters, digits and `-` replaced by `_`.
pub fn run_name(scenario_name: &str, given: Option<&str>) -> String {
    given.map(str::to_string).unwrap_or_else(|| {
        scenario_name.chars().map(|c| if c.is_alphanumeric() || c == '-' { c } else { '_' }).collect()
    })
}

fn serde_json_list(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|e| format!("\"{}\"", e.replace('"', ""))).collect();
    format!("[{}]", items.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_mesh_dials_each_link_once() {
        let w = NetConfig::loopback(7600, 0, 3, false);
        assert_eq!(w.listen, vec!["tcp/127.0.0.1:7600"]);
        assert!(w.connect.is_empty());
        let a2 = NetConfig::loopback(7600, 2, 3, false);
        assert_eq!(a2.connect, vec!["tcp/127.0.0.1:7600", "tcp/127.0.0.1:7601"]);
        let r2 = NetConfig::loopback(7600, 2, 3, true);
        assert_eq!(r2.connect.len(), 3);
        let z = a2.zenoh().unwrap();
        let text = format!("{z}");
        assert!(text.contains("127.0.0.1:7601"));
    }

    fn with_file(text: &str) -> Result<zenoh::Config, NetError> {
        let f = std::env::temp_dir().join(format!("skein-zcfg-{}-{}.json5", std::process::id(), text.len()));
        std::fs::write(&f, text).unwrap();
        let e = Endpoints { port_base: 7600, zenoh_config: Some(f.clone()), ..Default::default() };
        let r = e.config(2, 3, false).zenoh();
        std::fs::remove_file(&f).unwrap();
        r
    }

    #[test]
    fn a_users_file_is_honoured_or_refused_never_silently_changed() {
        // No listen entry: loopback, not every interface.
        let c = with_file("{ connect: { endpoints: [\"tcp/127.0.0.1:7600\"] } }").unwrap();
        assert_eq!(endpoints(&c, "listen/endpoints"), vec!["tcp/127.0.0.1:7602"]);
        // Its mode is kept.
        let c = with_file("{ mode: \"client\", connect: { endpoints: [\"tcp/127.0.0.1:7447\"] } }").unwrap();
        assert!(c.get_json("mode").unwrap().contains("client"));
        let e = with_file("{ mode: \"router\" }").unwrap_err().to_string();
        assert!(e.contains("router"), "{e}");
        let e = with_file("{ transport: { auth: { usrpwd: { user: \"a\", password: \"b\" } } } }").unwrap_err();
        assert!(e.to_string().contains("usrpwd"), "{e}");
        let e = with_file("{ listen: { endpoints: [\"tls/127.0.0.1:7447\"] } }").unwrap_err();
        assert!(e.to_string().contains("use quic/"), "{e}");
        let e = with_file("{ listen: { endpoints: [\"udp/127.0.0.1:7447\"] } }").unwrap_err();
        assert!(e.to_string().contains("only tcp/ and quic/"), "{e}");
        let mut flags = NetConfig::loopback(7600, 1, 2, false);
        flags.listen = vec!["quic/127.0.0.1:7447".into()];
        assert!(flags.zenoh().unwrap_err().to_string().contains("need the team's certificates"));
    }

    #[test]
    fn a_quic_mesh_uses_the_team_certificates_with_mutual_authentication() {
        let dir = std::env::temp_dir().join(format!("skein-quic-cfg-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        crate::security::init_keys(&dir, "t", 2).unwrap();
        let e = Endpoints { port_base: 7600, quic: true, keys: Some(dir.clone()), ..Default::default() };
        let c = e.config(2, 2, false);
        assert_eq!(c.listen, vec!["quic/127.0.0.1:7602"]);
        assert_eq!(c.connect, vec!["quic/127.0.0.1:7600", "quic/127.0.0.1:7601"]);
        let z = c.zenoh().unwrap();
        assert_eq!(z.get_json("transport/link/tls/enable_mtls").unwrap(), "true");
        assert!(z.get_json("transport/link/tls/listen_private_key").unwrap().contains("agent-2.tls.key"));
        // Without keys a quic/ link is refused, not opened without certificates.
        let e = Endpoints { port_base: 7600, quic: true, ..Default::default() };
        assert!(e.config(2, 2, false).zenoh().unwrap_err().to_string().contains("--keys"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn loopback_endpoints_are_told_apart() {
        for e in ["tcp/127.0.0.1:7600", "tcp/[::1]:7600", "tcp/localhost:7600", "udp/127.0.0.2:1"] {
            assert!(is_loopback(e), "{e}");
        }
        for e in ["tcp/0.0.0.0:7447", "tcp/192.168.1.10:7447", "tcp/[::]:7447"] {
            assert!(!is_loopback(e), "{e}");
        }
    }
}
