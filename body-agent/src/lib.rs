//! # newheel-body-agent
//!
//! The body agent of newheel. This crate is a workspace member that builds;
//! its state machine and Zenoh shell arrive with the agents issue.
