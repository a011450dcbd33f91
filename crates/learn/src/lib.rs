//! fastslow-learn (work in progress).
