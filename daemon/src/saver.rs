//! Saving the static links off the serving thread: the loop hands each new generation of the
//! statics to a saver thread and goes on serving; the thread coalesces a burst into one write
//! (file + fsync + directory fsync) of the newest generation and reports which generation is
//! on disk, so the loop can still answer each static insert with "persisted" or not, exactly.

use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;

use frametree::StampedTransform;

use crate::persist;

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
    /// Starts the thread for `path`.
    pub fn spawn(path: PathBuf) -> Saver {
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
                    let result = persist::save(&path, &job.1).map_err(|e| e.to_string());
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

#[cfg(test)]
mod tests {
    use super::*;
    use frametree::{Se2, Stamp};

    #[test]
    fn a_burst_is_coalesced_and_every_generation_is_reported_as_covered() {
        let dir = std::env::temp_dir().join(format!("ft-saver-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let saver = Saver::spawn(dir.join("state.json"));
        for g in 1..=50 {
            let t = StampedTransform::new("a", "b", Stamp::ZERO, Se2::new(g as f64, 0.0, 0.0));
            saver.save(g, vec![t]);
        }
        let done = saver.finish();
        assert!(done.len() < 50, "coalesced: {} writes", done.len());
        assert_eq!(done.last().map(|d| d.0), Some(50));
        assert!(done.iter().all(|d| d.1.is_ok()));
        assert_eq!(persist::load(&dir.join("state.json")).unwrap()[0].transform.x(), 50.0);
        let bad = Saver::spawn(dir.join("missing/dir/state.json"));
        bad.save(1, Vec::new());
        assert!(bad.finish()[0].1.is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
