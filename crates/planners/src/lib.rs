//! pgl-planners (see ARCHITECTURE.md).
