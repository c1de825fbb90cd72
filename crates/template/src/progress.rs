//! Progress reporting for slow preparation work, without printing.

/// Receives progress of long work (building the default model, preparing a
/// cache). Libraries never print; the binary turns this into a progress bar.
pub trait Progress: Sync {
    /// A new stage begins, with `total` units of work (0 when unknown).
    fn stage(&self, name: &str, total: u64);
    /// `n` more units of the current stage are done.
    fn advance(&self, n: u64);
    /// Something the user should hear about even without a progress display
    /// (a cache that cannot be written, so every run rebuilds it). The default
    /// reports it as a stage.
    fn warn(&self, message: &str) {
        self.stage(message, 0);
    }
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn stage(&self, _name: &str, _total: u64) {}
    fn advance(&self, _n: u64) {}
}
