//! # newheel-sim-agent
//!
//! The sim agent of newheel. This crate is a workspace member that builds;
//! its state machine and Zenoh shell arrive with the agents issue.
