//! The force pass: how pairs are laid out (force blocks, slots, incidence), how a work
//! item batches its candidates for the law, and the pass over every work item.

pub(crate) mod batch;
pub(crate) mod layout;
pub(crate) mod pass;
