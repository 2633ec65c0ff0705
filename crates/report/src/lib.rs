//! pgl-report (see ARCHITECTURE.md).
