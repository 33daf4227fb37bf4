//! `verity validate` (in progress).
