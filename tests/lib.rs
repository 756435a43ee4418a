//! Workspace-level integration tests live in  beside this file.
