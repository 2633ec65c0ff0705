//! pgl-nn (see ARCHITECTURE.md).
