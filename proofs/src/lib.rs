//! Property-based verification of fastslow's identities; see `tests/` and the derivations beside them.
