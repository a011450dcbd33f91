//! fastslow-propagate (work in progress).
