//! Zenoh session configuration: explicit endpoints, no scouting (docs/network.md).
//!
//! Zenoh's defaults listen on every interface and scout the LAN by multicast; a swarm (and a
//! test) must say exactly whom it talks to. Every session here is a `peer` with explicit
//! `listen` and `connect` endpoints, multicast and gossip scouting off, and a connect timeout
//! with exit on failure, so a missing peer is an error instead of a hang.

use std::path::PathBuf;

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
        Self { listen: vec![loopback_endpoint(base_port, me)], connect, connect_timeout_ms: 15_000, file: None }
    }

    /// The Zenoh configuration.
    pub fn zenoh(&self) -> Result<zenoh::Config, NetError> {
        let mut c = match &self.file {
            Some(f) => zenoh::Config::from_file(f).map_err(|e| NetError::Config(format!("{}: {e}", f.display())))?,
            None => zenoh::Config::default(),
        };
        let json = |v: &[String]| serde_json_list(v);
        let mut set = |k: &str, v: String| c.insert_json5(k, &v).map_err(|e| NetError::Config(format!("{k}: {e}")));
        set("mode", "\"peer\"".into())?;
        if self.file.is_none() || !self.listen.is_empty() {
            set("listen/endpoints", json(&self.listen))?;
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
}

impl Endpoints {
    /// The configuration of process `me` (0: the world) of a team of `n` (`dial_all`: a
    /// restarted agent dials everyone on the mesh).
    pub fn config(&self, me: u32, n: u32, dial_all: bool) -> NetConfig {
        let mut c = NetConfig::loopback(self.port_base, me, n, dial_all);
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
}
