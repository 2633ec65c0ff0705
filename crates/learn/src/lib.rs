//! pgl-learn (see ARCHITECTURE.md).
