//! fastslow-experiments (work in progress).
