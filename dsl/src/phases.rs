//! What each phase of the pipeline cost, and what a phase left undone because it was
//! over a budget: `liectl inspect --timings` prints the first, every report the second.

use std::time::Instant;

/// One phase: how long it took, the arena's size after it (nodes only ever get added, so
/// that is its peak), and why it gave something up, if it did.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// The phase's name, as reports print it.
    pub name: &'static str,
    /// How long it took, in seconds (0 for a phase that was only noted).
    pub seconds: f64,
    /// The arena's size after it, in nodes.
    pub nodes: usize,
    /// Why it gave something up, if it did.
    pub note: Option<String>,
}

/// The phases in the order they ran.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Phases(pub Vec<Phase>);

impl Phases {
    /// Records the phase `name` that began at `start`, the arena holding `nodes` nodes.
    pub fn record(&mut self, name: &'static str, start: Instant, nodes: usize) {
        self.0.push(Phase { name, seconds: start.elapsed().as_secs_f64(), nodes, note: None });
    }

    /// Says why the last phase recorded as `name` gave something up.
    pub fn note(&mut self, name: &'static str, note: impl Into<String>) {
        let note = note.into();
        match self.0.iter_mut().rev().find(|p| p.name == name) {
            Some(p) => p.note = Some(note),
            None => self.0.push(Phase { name, seconds: 0.0, nodes: 0, note: Some(note) }),
        }
    }

    /// The notes of the phases that gave something up: (phase, why).
    pub fn notes(&self) -> impl Iterator<Item = (&'static str, &str)> {
        self.0.iter().filter_map(|p| p.note.as_deref().map(|n| (p.name, n)))
    }
}
