//! Research code, apart from the product: the look-ahead planner of setting v
//! ([`planner`]) and the peers experiment's chart ([`peers`]) that the example programs in `research/examples/` and the scripts in
//! `research/scripts/` use. The workspace builds and tests it, so nothing here rots; nothing
//! in the product depends on it.

pub mod peers;
pub mod planner;
