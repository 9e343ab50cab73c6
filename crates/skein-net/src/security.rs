//! Identity, message authentication and replay protection (docs/network.md, "Security").
//!
//! Every process of a run — the world (id 0) and agents 1..=N — has an Ed25519 key pair
//! (`ed25519-dalek`); the **roster** lists every member's public key and a random run id; the
//! members share a random **team key** (never in the roster). Every payload on the wire (tick,
//! command, bundle) is **sealed**:
//!
//! ```text
//! sealed = postcard(SEAL_VERSION, run_id, signer, kind, seq, ChaCha20-Poly1305(team key,
//!          nonce = signer ‖ seq, aad = the header before it, body)) ‖ Ed25519 signature (64 bytes)
//! ```
//!
//! so only the team can read a payload (confidentiality, without Zenoh's TLS link: see
//! docs/network.md) and only its signer can have made it (authenticity); the nonce never repeats
//! because a signer's `seq` only grows.
//!
//! The receiver checks, in this order and before it decodes the body: the size
//! ([`MAX_PAYLOAD`]), the envelope, the run id, that the signer is a roster member allowed to
//! send that kind on that key (ticks only from the world, a command or a bundle only from the
//! agent whose key it came on), the signature, and the replay window: per (signer, kind), `seq`
//! must grow, and it must not be older than the receiver's own start by more than
//! [`CLOCK_SKEW`] (sequence numbers start at the sender's start time in microseconds, so a
//! restarted process goes on above its old numbers, and a capture of an earlier run with the
//! same roster is refused).
//!
//! Signatures (not per-link MACs) because a bundle is one publication read by every neighbour:
//! one signature serves them all, and anyone holding only the roster can check it.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use chacha20poly1305::aead::{Aead, KeyInit, Payload};
use chacha20poly1305::{ChaCha20Poly1305, Key, Nonce};
use ed25519_dalek::{Signature, Signer, SigningKey, Verifier, VerifyingKey};
use serde::{Deserialize, Serialize};
use skein_core::agent::DropReason;

/// Version of the envelope.
pub const SEAL_VERSION: u16 = 2;
/// Domain tag of a plan's author signature.
const PLAN_DOMAIN: &[u8] = b"skein/plan/1";
/// The world's id in the roster.
pub const WORLD: u32 = 0;
/// Largest payload a receiver looks at, bytes (a bundle with a 64-agent region is ~50 kB).
pub const MAX_PAYLOAD: usize = 1 << 20;
/// How much older than the receiver's own start a sequence number may be, µs (the clocks of
/// the team's computers must agree to within this; NTP does).
pub const CLOCK_SKEW: u64 = 60_000_000;
/// Bytes a seal adds to a payload (header ≤ 37, AEAD tag 16, signature 64).
pub const SEAL_OVERHEAD: usize = 117;

/// What a sealed payload is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Kind {
    /// World → agent: a control step.
    Tick,
    /// Agent → world: the step's command.
    Command,
    /// Agent → neighbours: the step's messages.
    Bundle,
}

/// Why a roster or key could not be made or read.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A file that is not what it should be.
    #[error("{path}: {what}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong (field and allowed values).
        what: String,
    },
    /// `keys init` would overwrite files.
    #[error("{0}: already holds a roster or keys; choose an empty or new folder (nothing was overwritten)")]
    Exists(PathBuf),
    /// The system's random source failed.
    #[error("random source: {0}")]
    Random(String),
    /// A TLS certificate could not be made.
    #[error("certificate: {0}")]
    Certificate(String),
}

/// The team's public keys and the run id (`roster.toml`).
#[derive(Clone, PartialEq, Eq)]
pub struct Roster {
    /// Random id of the roster: part of every seal.
    pub run_id: [u8; 16],
    /// Public key of member id (0: the world, i: agent i).
    pub keys: Vec<VerifyingKey>,
}

impl fmt::Debug for Roster {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Roster {{ run_id: {}, members: {} }}", hex(&self.run_id), self.keys.len())
    }
}

/// One member's private key and the team key. Never printed (Debug shows the id only).
#[derive(Clone)]
pub struct Identity {
    /// Roster id (0: the world).
    pub id: u32,
    key: SigningKey,
    team: [u8; 32],
}

impl fmt::Debug for Identity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Identity {{ id: {}, key: <private> }}", self.id)
    }
}

/// How a process seals and opens payloads.
#[derive(Debug, Clone)]
pub enum Security {
    /// Signed with the process's key, checked against the roster.
    Keys {
        /// The team.
        roster: Roster,
        /// This process.
        me: Box<Identity>,
    },
    /// Nothing is signed or checked (debugging only: any peer can forge anything). The seal
    /// carries a zero signature, so the wire format is the same.
    Insecure {
        /// This process's id (0: the world).
        id: u32,
    },
}

#[derive(Serialize, Deserialize)]
struct Header<'a> {
    version: u16,
    run_id: [u8; 16],
    signer: u32,
    kind: Kind,
    seq: u64,
    #[serde(borrow)]
    body: &'a [u8],
}

/// A payload whose seal checked out (replays not yet ruled out: [`ReplayGuard`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Opened {
    /// Who signed it.
    pub signer: u32,
    /// What it is.
    pub kind: Kind,
    /// Its sequence number.
    pub seq: u64,
    /// The payload.
    pub body: Vec<u8>,
}

impl Security {
    /// This process's roster id.
    pub fn id(&self) -> u32 {
        match self {
            Security::Keys { me, .. } => me.id,
            Security::Insecure { id } => *id,
        }
    }

    fn run_id(&self) -> [u8; 16] {
        match self {
            Security::Keys { roster, .. } => roster.run_id,
            Security::Insecure { .. } => [0; 16],
        }
    }

    /// Seals `body` as a `kind` with sequence number `seq`.
    pub fn seal(&self, kind: Kind, seq: u64, body: &[u8]) -> Vec<u8> {
        let (run_id, signer) = (self.run_id(), self.id());
        let sealed_body;
        let body = match self {
            Security::Keys { me, .. } => {
                let aad = aad(run_id, signer, kind, seq);
                sealed_body = aead(&me.team)
                    .encrypt(&nonce(signer, seq), Payload { msg: body, aad: &aad })
                    .expect("encryption of a bounded payload does not fail");
                &sealed_body[..]
            }
            Security::Insecure { .. } => body,
        };
        let h = Header { version: SEAL_VERSION, run_id, signer, kind, seq, body };
        let mut out = postcard::to_allocvec(&h).expect("a header always serialises");
        let sig = match self {
            Security::Keys { me, .. } => me.key.sign(&out).to_bytes(),
            Security::Insecure { .. } => [0; 64],
        };
        out.extend_from_slice(&sig);
        out
    }

    /// The author's signature over a plan it made (`bytes`: the plan's encoding), for the
    /// plan to be relayed with; None when insecure. Signed over a domain tag, the run id and
    /// the author's id, so that it is never a valid seal of anything else.
    pub fn sign_plan(&self, bytes: &[u8]) -> Option<[u8; 64]> {
        match self {
            Security::Keys { me, .. } => Some(me.key.sign(&plan_message(self.run_id(), me.id, bytes)).to_bytes()),
            Security::Insecure { .. } => None,
        }
    }

    /// Whether `sig` is agent `origin`'s signature over the plan `bytes` (always true when
    /// insecure: nothing is checked).
    pub fn verify_plan(&self, origin: u32, bytes: &[u8], sig: &[u8]) -> bool {
        match self {
            Security::Keys { roster, .. } => {
                let (Some(key), Ok(sig)) = (roster.keys.get(origin as usize), Signature::from_slice(sig)) else {
                    return false;
                };
                origin != WORLD && key.verify(&plan_message(roster.run_id, origin, bytes), &sig).is_ok()
            }
            Security::Insecure { .. } => true,
        }
    }

    /// Whether payloads are signed and checked.
    pub fn is_secure(&self) -> bool {
        matches!(self, Security::Keys { .. })
    }

    /// Opens a payload that came on the key of `on` (the agent id in the key expression; None
    /// for a tick, which only the world sends) and must be a `kind`.
    pub fn open(&self, bytes: &[u8], kind: Kind, on: Option<u32>) -> Result<Opened, DropReason> {
        if bytes.len() > MAX_PAYLOAD {
            return Err(DropReason::TooLarge);
        }
        let Some(split) = bytes.len().checked_sub(64) else { return Err(DropReason::Undecodable) };
        let (signed, sig) = bytes.split_at(split);
        let h: Header<'_> = postcard::from_bytes(signed).map_err(|_| DropReason::Undecodable)?;
        if h.version != SEAL_VERSION {
            return Err(DropReason::WrongVersion { version: h.version });
        }
        // Who may send what: ticks only from the world; commands and bundles only from the
        // agent whose key they came on.
        let allowed = match kind {
            Kind::Tick => h.signer == WORLD,
            Kind::Command | Kind::Bundle => h.signer != WORLD && Some(h.signer) == on,
        };
        if h.kind != kind || !allowed || h.run_id != self.run_id() {
            return Err(DropReason::Unauthenticated);
        }
        let body = match self {
            Security::Keys { roster, me } => {
                let key = roster.keys.get(h.signer as usize).ok_or(DropReason::Unauthenticated)?;
                let sig = Signature::from_slice(sig).map_err(|_| DropReason::Unauthenticated)?;
                key.verify(signed, &sig).map_err(|_| DropReason::Unauthenticated)?;
                let aad = aad(h.run_id, h.signer, h.kind, h.seq);
                aead(&me.team)
                    .decrypt(&nonce(h.signer, h.seq), Payload { msg: h.body, aad: &aad })
                    .map_err(|_| DropReason::Unauthenticated)?
            }
            Security::Insecure { .. } => h.body.to_vec(),
        };
        Ok(Opened { signer: h.signer, kind: h.kind, seq: h.seq, body })
    }
}

fn plan_message(run_id: [u8; 16], origin: u32, bytes: &[u8]) -> Vec<u8> {
    let mut m = Vec::with_capacity(PLAN_DOMAIN.len() + 20 + bytes.len());
    m.extend_from_slice(PLAN_DOMAIN);
    m.extend_from_slice(&run_id);
    m.extend_from_slice(&origin.to_le_bytes());
    m.extend_from_slice(bytes);
    m
}

fn aead(team: &[u8; 32]) -> ChaCha20Poly1305 {
    ChaCha20Poly1305::new(Key::from_slice(team))
}

/// The nonce of a payload: its signer and sequence number (unique: a signer's `seq` only grows).
fn nonce(signer: u32, seq: u64) -> Nonce {
    let mut n = [0u8; 12];
    n[..4].copy_from_slice(&signer.to_be_bytes());
    n[4..].copy_from_slice(&seq.to_be_bytes());
    *Nonce::from_slice(&n)
}

/// What the AEAD binds besides the body: the header's fields.
fn aad(run_id: [u8; 16], signer: u32, kind: Kind, seq: u64) -> Vec<u8> {
    postcard::to_allocvec(&(SEAL_VERSION, run_id, signer, kind, seq)).expect("a header always serialises")
}

/// Per (signer, kind), the newest sequence number taken; refuses anything not newer, and
/// anything older than this process's start by more than [`CLOCK_SKEW`]. Bounded: one entry
/// per roster member and kind (signers are checked before this).
#[derive(Debug, Clone, Default)]
pub struct ReplayGuard {
    floor: u64,
    last: BTreeMap<(u32, Kind), u64>,
}

impl ReplayGuard {
    /// A guard for a process that started at `start_us` (µs since the Unix epoch).
    pub fn new(start_us: u64) -> Self {
        Self { floor: start_us.saturating_sub(CLOCK_SKEW), last: BTreeMap::new() }
    }

    /// Takes `o` if it is newer than everything taken from its signer and kind.
    pub fn admit(&mut self, o: &Opened) -> Result<(), DropReason> {
        if o.seq < self.floor {
            return Err(DropReason::Replayed);
        }
        match self.last.get_mut(&(o.signer, o.kind)) {
            Some(last) if o.seq <= *last => Err(DropReason::Replayed),
            Some(last) => {
                *last = o.seq;
                Ok(())
            }
            None => {
                self.last.insert((o.signer, o.kind), o.seq);
                Ok(())
            }
        }
    }
}

/// Sequence numbers of one process: microseconds since the Unix epoch at its start, then one
/// more per payload (so they keep growing across restarts).
#[derive(Debug, Clone)]
pub struct Sequence(u64);

impl Sequence {
    /// Starts at the current time.
    pub fn now() -> Self {
        Self(now_us())
    }
    /// The next number.
    pub fn advance(&mut self) -> u64 {
        self.0 += 1;
        self.0
    }
}

/// Microseconds since the Unix epoch.
pub fn now_us() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as u64)
}

/// A fresh roster and every member's identity for a team of `n` agents (keys from the
/// operating system's random source).
pub fn generate(n: usize) -> Result<(Roster, Vec<Identity>), SecurityError> {
    let mut run_id = [0u8; 16];
    getrandom::getrandom(&mut run_id).map_err(|e| SecurityError::Random(e.to_string()))?;
    let mut team = [0u8; 32];
    getrandom::getrandom(&mut team).map_err(|e| SecurityError::Random(e.to_string()))?;
    let mut ids = Vec::with_capacity(n + 1);
    for id in 0..=n as u32 {
        let mut seed = [0u8; 32];
        getrandom::getrandom(&mut seed).map_err(|e| SecurityError::Random(e.to_string()))?;
        ids.push(Identity { id, key: SigningKey::from_bytes(&seed), team });
    }
    let keys = ids.iter().map(|i| i.key.verifying_key()).collect();
    Ok((Roster { run_id, keys }, ids))
}

#[derive(Serialize, Deserialize)]
struct RosterFile {
    /// The scenario the roster was made for (informative).
    scenario: String,
    run_id: String,
    member: Vec<MemberFile>,
}

#[derive(Serialize, Deserialize)]
struct MemberFile {
    id: u32,
    role: String,
    public_key: String,
}

/// The file of member `id`'s private key in a keys folder.
pub fn key_file(dir: &Path, id: u32) -> PathBuf {
    if id == WORLD {
        dir.join("world.key")
    } else {
        dir.join(format!("agent-{id}.key"))
    }
}

/// Writes a new roster for `n` agents into `dir` (created if missing; refused if it already
/// holds a roster or keys): `roster.toml` (public), one `*.key` file per member, readable by
/// the owner only (0600), and the TLS certificates of the QUIC links ([`crate::link_tls`]).
pub fn init_keys(dir: &Path, scenario: &str, n: usize) -> Result<Roster, SecurityError> {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SecurityError + '_ {
        move |source| SecurityError::Io { path: path.to_path_buf(), source }
    }
    let roster_path = dir.join("roster.toml");
    let team_path = dir.join("team.key");
    if roster_path.exists()
        || team_path.exists()
        || (0..=n as u32).any(|i| key_file(dir, i).exists())
        || crate::link_tls::all_files(dir, n).iter().any(|p| p.exists())
    {
        return Err(SecurityError::Exists(dir.to_path_buf()));
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let (roster, ids) = generate(n)?;
    for me in &ids {
        let path = key_file(dir, me.id);
        write_private(&path, format!("{}\n", hex(&me.key.to_bytes())).as_bytes()).map_err(io(&path))?;
    }
    if let Some(me) = ids.first() {
        write_private(&team_path, format!("{}\n", hex(&me.team)).as_bytes()).map_err(io(&team_path))?;
    }
    let file = RosterFile {
        scenario: scenario.to_string(),
        run_id: hex(&roster.run_id),
        member: roster
            .keys
            .iter()
            .enumerate()
            .map(|(i, k)| MemberFile {
                id: i as u32,
                role: if i == 0 { "world".into() } else { "agent".into() },
                public_key: hex(k.as_bytes()),
            })
            .collect(),
    };
    let text = format!(
        "# skein roster: the public keys of the world (id 0) and the agents; share it with every process.\n{}",
        toml::to_string(&file).expect("a roster always serialises")
    );
    crate::link_tls::write_certificates(dir, &hex(&roster.run_id[..4]), n)?;
    std::fs::write(&roster_path, text).map_err(io(&roster_path))?;
    Ok(roster)
}

/// Creates `path` for the owner only (0600 on Unix) and writes `bytes`; refuses to replace a file.
fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(0o600);
    }
    o.open(path)?.write_all(bytes)
}

/// Reads the roster of `dir` and member `id`'s key: the security of one process.
pub fn load_keys(dir: &Path, n: usize, id: u32) -> Result<Security, SecurityError> {
    let roster = read_roster(&dir.join("roster.toml"), n)?;
    let path = key_file(dir, id);
    let text = std::fs::read_to_string(&path).map_err(|source| SecurityError::Io { path: path.clone(), source })?;
    let seed: [u8; 32] = unhex(text.trim())
        .and_then(|v| v.try_into().ok())
        .ok_or_else(|| SecurityError::Invalid { path: path.clone(), what: "must hold 64 hex digits".into() })?;
    let key = SigningKey::from_bytes(&seed);
    if roster.keys.get(id as usize) != Some(&key.verifying_key()) {
        return Err(SecurityError::Invalid { path, what: format!("is not the key of member {id} in roster.toml") });
    }
    let team_path = dir.join("team.key");
    let text =
        std::fs::read_to_string(&team_path).map_err(|source| SecurityError::Io { path: team_path.clone(), source })?;
    let team: [u8; 32] = unhex(text.trim())
        .and_then(|v| v.try_into().ok())
        .ok_or_else(|| SecurityError::Invalid { path: team_path, what: "must hold 64 hex digits".into() })?;
    Ok(Security::Keys { roster, me: Box::new(Identity { id, key, team }) })
}

/// The security of process `id` (0: the world) of a team of `n`: the keys in `keys`, or
/// insecure when asked (with a warning on stderr), or an error saying how to get keys.
pub fn select(keys: Option<&Path>, insecure: bool, n: usize, id: u32) -> Result<Security, String> {
    match (keys, insecure) {
        (Some(dir), _) => load_keys(dir, n, id).map_err(|e| e.to_string()),
        (None, true) => {
            eprintln!(
                "warning: --insecure: messages are not signed or checked; anyone who can reach this process can forge any of them (debugging only)"
            );
            Ok(Security::Insecure { id })
        }
        (None, false) => Err(
            "no keys: pass --keys DIR (made by `skein keys init --scenario S --out DIR`), or --insecure for debugging"
                .to_string(),
        ),
    }
}

/// Reads a roster for a team of `n` agents.
pub fn read_roster(path: &Path, n: usize) -> Result<Roster, SecurityError> {
    let bad = |what: String| SecurityError::Invalid { path: path.to_path_buf(), what };
    let text =
        std::fs::read_to_string(path).map_err(|source| SecurityError::Io { path: path.to_path_buf(), source })?;
    let f: RosterFile = toml::from_str(&text).map_err(|e| bad(e.message().to_string()))?;
    let run_id: [u8; 16] =
        unhex(&f.run_id).and_then(|v| v.try_into().ok()).ok_or_else(|| bad("run_id must be 32 hex digits".into()))?;
    if f.member.len() != n + 1 {
        return Err(bad(format!("{} members; the scenario needs the world and {n} agents", f.member.len())));
    }
    let mut keys = Vec::with_capacity(n + 1);
    for (i, m) in f.member.iter().enumerate() {
        if m.id as usize != i {
            return Err(bad(format!("member {i} has id {}; ids must be 0..={n} in order", m.id)));
        }
        let k = unhex(&m.public_key)
            .and_then(|v| <[u8; 32]>::try_from(v).ok())
            .and_then(|b| VerifyingKey::from_bytes(&b).ok())
            .ok_or_else(|| bad(format!("member {i}: public_key must be 64 hex digits of an Ed25519 key")))?;
        keys.push(k);
    }
    Ok(Roster { run_id, keys })
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) || !s.is_ascii() {
        return None;
    }
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).ok()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn team() -> (Security, Security, Security) {
        let (roster, ids) = generate(2).unwrap();
        let s = |i: usize| Security::Keys { roster: roster.clone(), me: Box::new(ids[i].clone()) };
        (s(0), s(1), s(2))
    }

    #[test]
    fn a_seal_opens_only_for_its_signer_kind_and_key() {
        let (world, a1, a2) = team();
        let tick = world.seal(Kind::Tick, 7, b"tick");
        let o = a1.open(&tick, Kind::Tick, None).unwrap();
        assert_eq!((o.signer, o.seq, o.body.as_slice()), (0, 7, &b"tick"[..]));
        // A tick signed by an agent, a bundle on another agent's key, a command sent as a bundle.
        assert_eq!(a2.open(&a1.seal(Kind::Tick, 1, b"x"), Kind::Tick, None), Err(DropReason::Unauthenticated));
        let b = a1.seal(Kind::Bundle, 1, b"b");
        assert!(a2.open(&b, Kind::Bundle, Some(1)).is_ok());
        assert_eq!(a2.open(&b, Kind::Bundle, Some(2)), Err(DropReason::Unauthenticated));
        assert_eq!(world.open(&b, Kind::Command, Some(1)), Err(DropReason::Unauthenticated));
    }

    #[test]
    fn a_changed_byte_a_foreign_roster_or_no_signature_is_refused() {
        let (world, a1, _) = team();
        let mut b = a1.seal(Kind::Command, 3, b"jerk");
        let last = b.len() - 70;
        b[last] ^= 1;
        assert!(world.open(&b, Kind::Command, Some(1)).is_err());
        let (_, outsider, _) = team();
        let forged = outsider.seal(Kind::Command, 3, b"jerk");
        assert_eq!(world.open(&forged, Kind::Command, Some(1)), Err(DropReason::Unauthenticated));
        let insecure = Security::Insecure { id: 1 }.seal(Kind::Command, 3, b"jerk");
        assert_eq!(world.open(&insecure, Kind::Command, Some(1)), Err(DropReason::Unauthenticated));
        assert_eq!(world.open(&[1, 2, 3], Kind::Command, Some(1)), Err(DropReason::Undecodable));
        assert_eq!(world.open(&vec![0; MAX_PAYLOAD + 1], Kind::Command, Some(1)), Err(DropReason::TooLarge));
        assert!(a1.seal(Kind::Command, u64::MAX, &[0; 1000]).len() <= 1000 + SEAL_OVERHEAD + 2);
    }

    #[test]
    fn only_the_team_can_read_a_payload() {
        let (world, a1, _) = team();
        let secret = b"the team's plan: 0123456789";
        let sealed = a1.seal(Kind::Bundle, 5, secret);
        assert!(!sealed.windows(10).any(|w| w == &secret[..10]), "the body is not in the clear");
        assert_eq!(world.open(&sealed, Kind::Bundle, Some(1)).unwrap().body, secret);
        // The same roster and signing key but another team key (a member of another team).
        let (roster, ids) = generate(2).unwrap();
        let (_, others) = generate(2).unwrap();
        let mut mixed = ids[1].clone();
        mixed.team = others[1].team;
        let writer = Security::Keys { roster: roster.clone(), me: Box::new(mixed) };
        let reader = Security::Keys { roster, me: Box::new(ids[0].clone()) };
        assert_eq!(
            reader.open(&writer.seal(Kind::Bundle, 5, secret), Kind::Bundle, Some(1)),
            Err(DropReason::Unauthenticated)
        );
    }

    #[test]
    fn replays_and_old_captures_are_refused_and_restarts_go_on() {
        let (world, a1, _) = team();
        let start = 10 * CLOCK_SKEW;
        let mut g = ReplayGuard::new(start);
        let open = |seq: u64| world.open(&a1.seal(Kind::Command, seq, b"c"), Kind::Command, Some(1)).unwrap();
        assert!(g.admit(&open(start + 5)).is_ok());
        assert_eq!(g.admit(&open(start + 5)), Err(DropReason::Replayed));
        assert_eq!(g.admit(&open(start + 4)), Err(DropReason::Replayed));
        assert!(g.admit(&open(start + 6)).is_ok());
        // A capture from an earlier run (sequence numbers of a process that started long before).
        assert_eq!(g.admit(&open(start - 2 * CLOCK_SKEW)), Err(DropReason::Replayed));
        // A restarted process starts at its new start time: above everything it sent before.
        let mut s = Sequence::now();
        assert!(s.advance() > now_us() - 1_000_000);
    }

    #[test]
    fn keys_init_writes_private_keys_for_the_owner_only_and_never_overwrites() {
        let dir = std::env::temp_dir().join(format!("skein-keys-test-{}", now_us()));
        let roster = init_keys(&dir, "paper", 4).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(key_file(&dir, 3)).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        assert!(matches!(init_keys(&dir, "paper", 4), Err(SecurityError::Exists(_))));
        let s = load_keys(&dir, 4, 3).unwrap();
        assert!(matches!(&s, Security::Keys { roster: r, .. } if *r == roster));
        let secret = std::fs::read_to_string(key_file(&dir, 3)).unwrap();
        assert!(!format!("{s:?}").contains(secret.trim()) && format!("{s:?}").contains("<private>"));
        assert!(matches!(load_keys(&dir, 5, 3), Err(SecurityError::Invalid { .. })), "another team size");
        std::fs::copy(key_file(&dir, 2), dir.join("swap")).unwrap();
        std::fs::remove_file(key_file(&dir, 3)).unwrap();
        std::fs::rename(dir.join("swap"), key_file(&dir, 3)).unwrap();
        assert!(matches!(load_keys(&dir, 4, 3), Err(SecurityError::Invalid { .. })), "agent 2's key as 3's");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
