//! Feature unification for the vbi workspace: this crate has no code. Its manifest depends on
//! the crates whose features differ between the members, with the union of those features, so
//! that `cargo build -p vbi-server`, `cargo build -p vbi-worker` and `cargo build --workspace`
//! compile each dependency once, the same way (`docs/architecture.md` §6, `.ci/features-agree`).
