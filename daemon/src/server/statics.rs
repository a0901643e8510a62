//! The static links' side of the loop: saving them off the serving thread (a saver thread
//! coalesces a burst into one write of the newest generation: file + fsync + directory fsync),
//! and answering each static insert, removal or clear once its generation is on disk, with
//! "persisted" or not, exactly.

use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;

use frametree::StampedTransform;

use crate::persist;
use tracing::{debug, warn};

use super::Core;
use super::pass::respond;
use crate::gateway::Gateway;
use crate::gateway::message::Before;
use crate::handler::Answer;
use frametree::wire::Persisted;

/// A saved generation, or why it could not be saved.
pub type Saved = (u64, Result<(), String>);

/// The saver thread of one state file.
#[derive(Debug)]
pub struct Saver {
    jobs: Option<Sender<(u64, Vec<StampedTransform>)>>,
    done: Receiver<Saved>,
    thread: Option<JoinHandle<()>>,
}

impl Saver {
    /// Starts the thread for `path` (shared with `group` for reading, if any).
    pub fn spawn(path: PathBuf, group: Option<u32>) -> Saver {
        let (jobs, todo) = mpsc::channel::<(u64, Vec<StampedTransform>)>();
        let (report, done) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("frametree-saver".into())
            .spawn(move || {
                while let Ok(mut job) = todo.recv() {
                    // A burst: only the newest generation is worth writing.
                    while let Ok(newer) = todo.try_recv() {
                        job = newer;
                    }
                    let result = persist::save(&path, &job.1, group).map_err(|e| e.to_string());
                    if report.send((job.0, result)).is_err() {
                        return;
                    }
                }
            })
            .expect("spawn the saver thread");
        Saver { jobs: Some(jobs), done, thread: Some(thread) }
    }

    /// Asks for `statics` (generation `generation`) to be saved.
    pub fn save(&self, generation: u64, statics: Vec<StampedTransform>) {
        if let Some(jobs) = &self.jobs {
            let _ = jobs.send((generation, statics));
        }
    }

    /// The saves finished since the last call, oldest first.
    pub fn finished(&self) -> Vec<Saved> {
        self.done.try_iter().collect()
    }

    /// Waits until every save asked for is done; their outcomes.
    pub fn finish(mut self) -> Vec<Saved> {
        self.jobs.take();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        self.done.try_iter().collect()
    }
}

/// An answer waiting until the statics of its generation are saved.
pub(super) struct Waiting {
    pub(super) generation: u64,
    /// The gateway's handle of the request.
    pub(super) token: u64,
    pub(super) answer: Answer,
    pub(super) client_id: u64,
}

impl Waiting {
    /// Answers with the persistence of the save that covered it.
    pub(super) fn answer_with(mut self, gateway: &mut Gateway, persisted: Persisted) {
        self.answer.reply.persisted = persisted as u8;
        respond(gateway, self.token, &self.answer, self.client_id, Before::Nothing);
    }
}

impl Core {
    /// Hands a new generation of the statics to the saver, and answers whoever waited for
    /// the saves that finished.
    pub(super) fn save_statics(&mut self, gateway: &mut Gateway) {
        if let Some(saver) = &self.saver {
            let generation = self.ingest.generation();
            if generation != self.asked {
                saver.save(generation, self.ingest.statics());
                self.asked = generation;
            }
            let finished = saver.finished();
            for (generation, result) in finished {
                self.saved(gateway, generation, &result);
            }
        }
    }

    /// A save finished: answer every request waiting for a generation it covers.
    pub(super) fn saved(&mut self, gateway: &mut Gateway, generation: u64, result: &Result<(), String>) {
        match result {
            Ok(()) => debug!(generation, "static links saved"),
            Err(e) => {
                self.stats.totals.save_failures += 1;
                warn!(error = %e, "static links not saved");
            }
        }
        let code = if result.is_ok() { Persisted::Saved } else { Persisted::Failed };
        if self.last_save.is_none_or(|(saved, _)| generation >= saved) {
            self.last_save = Some((generation, code));
        }
        let (ready, still): (Vec<Waiting>, Vec<Waiting>) =
            std::mem::take(&mut self.waiting).into_iter().partition(|w| w.generation <= generation);
        self.waiting = still;
        for w in ready {
            w.answer_with(gateway, code);
        }
    }

    /// Saves what is left and answers everyone still waiting (at shutdown).
    pub(super) fn finish_saving(&mut self, gateway: &mut Gateway) {
        let Some(saver) = self.saver.take() else { return };
        let generation = self.ingest.generation();
        if generation != self.asked {
            saver.save(generation, self.ingest.statics());
        }
        for (generation, result) in saver.finish() {
            self.saved(gateway, generation, &result);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::{Se2, Stamp};

    #[test]
    fn a_burst_is_coalesced_and_every_generation_is_reported_as_covered() {
        let dir = std::env::temp_dir().join(format!("ft-saver-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let saver = Saver::spawn(dir.join("state.json"), None);
        for g in 1..=50 {
            let t = StampedTransform::new("a", "b", Stamp::ZERO, Se2::new(g as f64, 0.0, 0.0));
            saver.save(g, vec![t]);
        }
        let done = saver.finish();
        assert!(done.len() < 50, "coalesced: {} writes", done.len());
        assert_eq!(done.last().map(|d| d.0), Some(50));
        assert!(done.iter().all(|d| d.1.is_ok()));
        assert_eq!(persist::load(&dir.join("state.json")).unwrap()[0].transform.x(), 50.0);
        let bad = Saver::spawn(dir.join("missing/dir/state.json"), None);
        bad.save(1, Vec::new());
        assert!(bad.finish()[0].1.is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
