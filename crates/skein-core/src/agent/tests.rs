//! Transition tests of the agent (one harness, a test per rule).
