//! The same frames as [`FeatureStream`], on two threads: the pitch track (decimation, Boersma's
//! candidates, the Viterbi path: about half the work) runs on a worker while the caller's thread
//! computes cepstra and assembles frames. For files and batches, where what counts is
//! throughput: a frame is released only once the worker has caught up, so the release timing of
//! [`FeatureStream`] does not hold, and the worker's channel and thread make it unfit for a
//! real-time path.

use super::assemble::Assembly;
use super::config::FeatureConfig;
use super::stream::{FeatureError, Frame, scale_into};
use super::tracks::{CepstrumTrack, PitchTrack};
use super::viterbi::Decision;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, channel, sync_channel};
use std::thread::JoinHandle;

/// Chunks in flight to the worker before `push` waits for it (bounds memory whatever the
/// input's length).
const CHUNKS_IN_FLIGHT: usize = 4;

enum Work {
    Samples(Vec<f32>),
    Finish,
}

/// [`FeatureStream`](super::FeatureStream)'s frames, pitch on a second thread.
pub struct ParallelStream {
    received: u64,
    finished: bool,
    cepstra: CepstrumTrack,
    assembly: Assembly,
    work: SyncSender<Work>,
    decisions: Receiver<Vec<Decision>>,
    worker: Option<JoinHandle<()>>,
    /// Jobs sent to the worker, and batches of decisions received back.
    sent: u64,
    answered: u64,
}

impl ParallelStream {
    /// A stream with the given settings, its worker started.
    pub fn new(cfg: &FeatureConfig) -> Result<Self, FeatureError> {
        cfg.validate()?;
        let (work, inbox) = sync_channel::<Work>(CHUNKS_IN_FLIGHT);
        // Unbounded back: the worker never waits for the caller, so neither can wait for the other.
        let (outbox, decisions) = channel::<Vec<Decision>>();
        let mut pitch = PitchTrack::new(cfg);
        let worker = std::thread::Builder::new()
            .name("nod-pitch".into())
            .spawn(move || {
                for job in inbox {
                    let mut done = Vec::new();
                    match job {
                        Work::Samples(x) => pitch.push(&x, &mut |f0| done.push(f0)),
                        Work::Finish => pitch.finish(&mut |f0| done.push(f0)),
                    }
                    if outbox.send(done).is_err() {
                        return;
                    }
                }
            })
            .map_err(|e| FeatureError::Worker(e.to_string()))?;
        Ok(Self {
            received: 0,
            finished: false,
            cepstra: CepstrumTrack::new(),
            assembly: Assembly::new(cfg),
            work,
            decisions,
            worker: Some(worker),
            sent: 0,
            answered: 0,
        })
    }

    /// Feeds 16 kHz mono samples in [-1, 1].
    pub fn push(&mut self, samples: &[f32]) -> Result<(), FeatureError> {
        let mut scaled = Vec::with_capacity(samples.len());
        scale_into(samples, self.received, self.finished, &mut scaled)?;
        self.received += samples.len() as u64;
        let assembly = &mut self.assembly;
        self.cepstra
            .push(&scaled, &mut |k, cep| assembly.cepstrum(k, cep));
        self.send(Work::Samples(scaled))?;
        loop {
            match self.decisions.try_recv() {
                Ok(batch) => self.take(batch),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return Err(self.worker_failed()),
            }
        }
        self.assembly.drain();
        Ok(())
    }

    /// Marks the end of the input, waits for the worker, and makes the remaining frames
    /// available to [`Self::pop`].
    pub fn finish(&mut self) -> Result<(), FeatureError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        self.send(Work::Finish)?;
        // The worker answers every job with one batch; the last answers Finish.
        while self.answered < self.sent {
            let batch = self.decisions.recv().map_err(|_| self.worker_failed())?;
            self.take(batch);
        }
        self.assembly.finish();
        self.assembly.drain();
        Ok(())
    }

    /// The next finished frame, if any.
    pub fn pop(&mut self) -> Option<Frame> {
        self.assembly.pop()
    }

    fn take(&mut self, batch: Vec<Decision>) {
        self.answered += 1;
        for f0 in batch {
            self.assembly.pitch(f0);
        }
    }

    fn send(&mut self, job: Work) -> Result<(), FeatureError> {
        self.sent += 1;
        self.work.send(job).map_err(|_| self.worker_failed())
    }

    fn worker_failed(&mut self) -> FeatureError {
        let why = match self.worker.take().map(JoinHandle::join) {
            Some(Err(panic)) => panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "it panicked".into()),
            _ => "it stopped".into(),
        };
        FeatureError::Worker(why)
    }
}
