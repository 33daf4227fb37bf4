//! verity: a CPU path-traced reference renderer for fog and lights.
