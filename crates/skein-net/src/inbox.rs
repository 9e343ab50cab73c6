//! Subscriptions that feed one channel: every process (agent or world) handles its inputs —
//! ticks, bundles, commands, liveliness changes — one at a time from a single
//! `std::sync::mpsc` channel, so its state machine needs no locks. Each Zenoh callback only
//! turns a sample into an input (or drops it) and sends it.

use std::sync::mpsc::Sender;

use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::NetError;

/// The callback that turns a sample into an input and sends it (dropped if `input` says so).
fn forward<T: Send + 'static>(
    tx: &Sender<T>,
    input: impl Fn(&Sample) -> Option<T> + Send + Sync + 'static,
) -> impl Fn(Sample) + Send + Sync + 'static {
    let tx = tx.clone();
    move |s| {
        if let Some(x) = input(&s) {
            let _ = tx.send(x);
        }
    }
}

/// Subscribes to `key`; every sample that `input` maps to `Some` goes into `tx`.
pub(crate) fn subscribe<T: Send + 'static>(
    session: &Session,
    key: String,
    tx: &Sender<T>,
    input: impl Fn(&Sample) -> Option<T> + Send + Sync + 'static,
) -> Result<Subscriber<()>, NetError> {
    session
        .declare_subscriber(key.clone())
        .callback(forward(tx, input))
        .wait()
        .map_err(|e| NetError::Zenoh(format!("subscribe {key}: {e}")))
}

/// Subscribes to the liveliness tokens under `key`, the ones already alive included (history).
pub(crate) fn subscribe_liveliness<T: Send + 'static>(
    session: &Session,
    key: String,
    tx: &Sender<T>,
    input: impl Fn(&Sample) -> Option<T> + Send + Sync + 'static,
) -> Result<Subscriber<()>, NetError> {
    session
        .liveliness()
        .declare_subscriber(key.clone())
        .history(true)
        .callback(forward(tx, input))
        .wait()
        .map_err(|e| NetError::Zenoh(format!("liveliness {key}: {e}")))
}
