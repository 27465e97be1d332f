//! Tasks built on motion matching.
