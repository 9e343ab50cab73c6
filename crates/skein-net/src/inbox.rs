//! Subscriptions that feed one bounded channel: every process (agent or world) handles its
//! inputs — ticks, bundles, commands, liveliness changes — one at a time from a single
//! `std::sync::mpsc::sync_channel`, so its state machine needs no locks. Each Zenoh callback
//! only turns a sample into an input — checking its size and seal first ([`Gate`]) — or drops
//! it, counted by kind.
//!
//! Bounds (docs/network.md, "Security"): at most [`QUEUE_INPUTS`] inputs and [`QUEUE_BYTES`]
//! payload bytes wait in the channel; beyond either, new inputs are dropped and counted as
//! `queue_full`. Forged payloads never reach the queue: the seal is checked in the callback.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex};

use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::security::{Kind, Opened, Security};
use crate::NetError;

/// Most inputs waiting in a process's channel.
pub const QUEUE_INPUTS: usize = 8192;
/// Most payload bytes waiting in a process's channel.
pub const QUEUE_BYTES: usize = 64 << 20;

/// Drops counted by kind, as measured by this receiver (shared with the callbacks).
#[derive(Debug, Default)]
pub struct Tally(Mutex<BTreeMap<&'static str, u64>>);

impl Tally {
    /// Counts one drop of `kind`.
    pub fn add(&self, kind: &'static str) {
        if let Ok(mut m) = self.0.lock() {
            *m.entry(kind).or_default() += 1;
        }
    }
    /// The counts so far.
    pub fn counts(&self) -> BTreeMap<String, u64> {
        self.0.lock().map(|m| m.iter().map(|(k, v)| (k.to_string(), *v)).collect()).unwrap_or_default()
    }
}

/// What every callback checks before anything is queued: size, seal, signer and kind.
#[derive(Debug, Clone)]
pub struct Gate {
    security: Arc<Security>,
    /// Drops by kind.
    pub tally: Arc<Tally>,
    queued: Arc<AtomicUsize>,
}

impl Gate {
    /// A gate for a process with `security`.
    pub fn new(security: Security) -> Self {
        Self { security: Arc::new(security), tally: Arc::default(), queued: Arc::default() }
    }

    /// The process's security (for sealing).
    pub fn security(&self) -> &Security {
        &self.security
    }

    /// Opens a sample as a `kind` that came on the key of agent `on`; None (counted) if it
    /// is too large, forged, of another kind or sender, or the queue is full.
    pub fn open(&self, s: &Sample, kind: Kind, on: Option<u32>) -> Option<Opened> {
        let bytes = s.payload().to_bytes();
        match self.security.open(&bytes, kind, on) {
            Ok(o) => {
                let len = o.body.len();
                if self.queued.fetch_add(len, Ordering::Relaxed) + len > QUEUE_BYTES {
                    self.queued.fetch_sub(len, Ordering::Relaxed);
                    self.tally.add("queue_full");
                    return None;
                }
                Some(o)
            }
            Err(reason) => {
                self.tally.add(reason.kind());
                None
            }
        }
    }

    /// An opened payload of `len` bytes left the queue.
    pub fn release(&self, len: usize) {
        self.queued.fetch_sub(len, Ordering::Relaxed);
    }
}

/// The callback that turns a sample into an input and queues it (dropped if `input` says so,
/// or counted as `queue_full`).
fn forward<T: Send + 'static>(
    tx: &SyncSender<T>,
    tally: &Arc<Tally>,
    input: impl Fn(&Sample) -> Option<T> + Send + Sync + 'static,
) -> impl Fn(Sample) + Send + Sync + 'static {
    let tx = tx.clone();
    let tally = tally.clone();
    move |s| {
        if let Some(x) = input(&s) {
            if tx.try_send(x).is_err() {
                tally.add("queue_full");
            }
        }
    }
}

/// Subscribes to `key`; every sample that `input` maps to `Some` goes into `tx`.
pub(crate) fn subscribe<T: Send + 'static>(
    session: &Session,
    key: String,
    tx: &SyncSender<T>,
    tally: &Arc<Tally>,
    input: impl Fn(&Sample) -> Option<T> + Send + Sync + 'static,
) -> Result<Subscriber<()>, NetError> {
    session
        .declare_subscriber(key.clone())
        .callback(forward(tx, tally, input))
        .wait()
        .map_err(|e| NetError::Zenoh(format!("subscribe {key}: {e}")))
}

/// Subscribes to the liveliness tokens under `key`, the ones already alive included (history).
pub(crate) fn subscribe_liveliness<T: Send + 'static>(
    session: &Session,
    key: String,
    tx: &SyncSender<T>,
    tally: &Arc<Tally>,
    input: impl Fn(&Sample) -> Option<T> + Send + Sync + 'static,
) -> Result<Subscriber<()>, NetError> {
    session
        .liveliness()
        .declare_subscriber(key.clone())
        .history(true)
        .callback(forward(tx, tally, input))
        .wait()
        .map_err(|e| NetError::Zenoh(format!("liveliness {key}: {e}")))
}
